"""First contact and collisions of every candidate as one fused Pallas kernel (GPU; Triton),
and the slice pass as another.

The XLA passes of :mod:`jaxgrasp.kernel` evaluate each (gripper, grasp point, angle) row as its
own reduction, so every row reads its angle's points again from memory. Here one program owns
one (group, angle, gripper) triple: it loads a tile of the angle's point list once and tests it
against the frames of all ``m`` grasp points of the group in registers (an ``(m, tile)`` block),
first the centre pass over the inner part of the list, then the collision pass over all of it,
each for as many tiles as that list's own count needs. :func:`slices` does the same for the
slice pass of the scoring (a program per surviving candidate). The maths is
:mod:`jaxgrasp.geometry`'s (:func:`~jaxgrasp.geometry.band`,
:func:`~jaxgrasp.geometry.grasped_slices`) and the point rules' masks of :mod:`jaxgrasp.rules`,
on the same local coordinates. On a CPU both run in Pallas' interpreter (tests).

Collision flags: Triton has no lowering for an OR reduction, so each tile counts the points
that break each rule with int32 sums, several rules packed into one sum in fields wide enough
for a tile's count (:func:`count_fields`: one sum for up to 5 rules with tiles of 32 points),
and sets a rule's bit where its count is positive.

jax and numpy only (Pallas is part of jax).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax.experimental import pallas as pl

from .geometry import band, dot3, grasped_slices, raised
from .plans import FUSED_WARPS

FRAME_ROWS = 16
"""Rows of a frame block: ``u (3), y (3), n (3), q.u, q.y, q.n`` then padding (a power of 2)."""

FLAG_VALID, FLAG_SEEN = 1, 2


def interpret() -> bool:
    """Whether the kernel runs in Pallas' interpreter: on a CPU backend (no Triton there)."""
    return jax.default_backend() == "cpu"


def frame_rows(q, n, u, y):
    """``(..., 12)``: ``u, y, n`` (camera frame) and the offsets ``q.u, q.y, q.n`` [m] of
    candidates with grasp points ``q`` (relative to their group's origin), normals ``n``, axes
    ``u`` and closing directions ``y`` (broadcastable ``(..., 3)``), so that a point's local
    coordinates are ``x.u - q.u`` etc. (as :func:`jaxgrasp.geometry.project`)."""
    shape = jnp.broadcast_shapes(q.shape, n.shape, u.shape, y.shape)
    q, n, u, y = (jnp.broadcast_to(v, shape) for v in (q, n, u, y))
    return jnp.concatenate([u, y, n, jnp.stack([dot3(q, u), dot3(q, y), dot3(q, n)], -1)], -1)


def frames(q, n, U, Y):
    """Per-candidate frames in the layout of :func:`passes`.

    Args:
      q: ``(NG, m, 3)`` grasp points relative to their group's origin [m]; n: ``(NG, m, 3)``
        unit normals; U, Y: ``(NG, G, m, K, 3)`` cylinder axes and closing directions (unit).
    Returns:
      ``(NG, G, K, FRAME_ROWS, m)``: the :func:`frame_rows`, then zero rows.
    """
    rows = frame_rows(q[:, None, :, None], n[:, None, :, None], U, Y)  # (NG, G, m, K, 12)
    rows = jnp.pad(rows, [(0, 0)] * 4 + [(0, FRAME_ROWS - rows.shape[-1])])
    return jnp.moveaxis(rows, (2, 3, 4), (4, 2, 3))  # (NG, G, m, K, R) -> (NG, G, K, R, m)


def count_fields(tile: int, num_rules: int) -> list[list[tuple[int, int]]]:
    """How the collision pass packs the per-rule point counts of one tile into int32 sums: a
    list of sums, each a list of ``(rule bit, shift)``; a field of ``tile.bit_length()`` bits
    holds a count of at most ``tile``, and the fields of one sum stay below bit 31 (no carry
    between fields, no overflow)."""
    width = int(tile).bit_length()
    per = max(31 // width, 1)
    return [[(i, (i - s) * width) for i in range(s, min(s + per, num_rules))] for s in range(0, num_rules, per)]


def _kernel(kb_ref, cnt_ref, px_ref, py_ref, pz_ref, fl_ref, fr_ref, gr_ref, org_ref, lift_ref, zc_ref, hit_ref, *,
            tile_blocks, block, unseen_in_centre, masks, max_lift):
    ng, k, g = pl.program_id(0), pl.program_id(1), pl.program_id(2)
    TB = tile_blocks
    T = TB * block
    col = lambda j: fr_ref[j, :][:, None]  # (m, 1)
    ux, uy, uz, yx, yy, yz, nx, ny, nz, qu, qv, qn = (col(j) for j in range(12))
    r1, r2, w, eps = gr_ref[g, 0], gr_ref[g, 1], gr_ref[g, 2], gr_ref[g, 3]
    ox, oy, oz = org_ref[ng, 0], org_ref[ng, 1], org_ref[ng, 2]
    n_all, n_in = cnt_ref[ng, k, 0], cnt_ref[ng, k, 1]
    lane = jax.lax.broadcasted_iota(jnp.int32, (TB, block), 1)
    dtype = zc_ref.dtype

    def load(t):  # one tile of this angle's list: (1, T) coordinates relative to the origin
        ids = kb_ref[ng, k, pl.ds(t * TB, TB)]
        off = (ids[:, None] * block + lane).reshape(T)
        x, y, z = px_ref[off] - ox, py_ref[off] - oy, pz_ref[off] - oz
        return x[None, :], y[None, :], z[None, :], fl_ref[off][None, :]

    def project(x, y, z):  # as geometry.project: (m, T) each
        return (x * ux + y * uy + z * uz - qu, x * yx + y * yy + z * yz - qv, x * nx + y * ny + z * nz - qn)

    def centre_step(t, zc):
        x, y, z, f = load(t)
        ok = (f & FLAG_VALID) != 0
        if not unseen_in_centre:
            ok = ok & ((f & FLAG_SEEN) != 0)
        inband, lower = band(*project(x, y, z), ok, r1, w)
        return jnp.maximum(zc, jnp.max(jnp.where(inband, lower, -jnp.inf), axis=1))

    m = zc_ref.shape[0]
    zc = jax.lax.fori_loop(0, (n_in + T - 1) // T, centre_step, jnp.full((m,), -jnp.inf, dtype))
    z_c = jnp.where(zc > -jnp.inf, raised(zc, lift_ref[...], max_lift), 0.0)[:, None]  # the support rule

    fields = count_fields(T, len(masks))
    top = (1 << T.bit_length()) - 1  # a field's bits

    def collision_step(t, acc):
        x, y, z, f = load(t)
        qx, qy, c = project(x, y, z)
        valid = (f & FLAG_VALID) != 0
        hits = [jnp.broadcast_to(mask(qx, qy, c, valid, z_c, r1, r2, w, eps), qx.shape).astype(jnp.int32)
                for mask in masks]  # (m, T) each
        for word in fields:  # one int32 sum over the tile per word of packed counts
            packed = None
            for i, shift in word:
                v = hits[i] << shift if shift else hits[i]
                packed = v if packed is None else packed + v
            s = jnp.sum(packed, axis=1, dtype=jnp.int32)
            for i, shift in word:
                field = (s >> shift) & top if shift else s & top
                acc = acc | ((field > 0).astype(jnp.int32) << i if i else (field > 0).astype(jnp.int32))
        return acc

    hit = jax.lax.fori_loop(0, (n_all + T - 1) // T, collision_step, jnp.zeros((m,), jnp.int32))
    zc_ref[...] = zc
    hit_ref[...] = hit


@functools.partial(jax.jit, static_argnames=("tile", "block", "unseen_in_centre", "masks", "max_lift", "num_warps",
                                             "interpret"))
def passes(kb, counts, px, py, pz, flags, frame, grip, origin, lift, *, tile, block, unseen_in_centre, masks,
           max_lift=float("inf"), num_warps=FUSED_WARPS, interpret=False):
    """First-contact heights and collision flags of all candidates.

    Args:
      kb: ``(NG, K, L)`` int32 block indices of each (group, angle) point list (padding: an
        empty block; ``L * block`` a multiple of ``tile``).
      counts: ``(NG, K, 2)`` int32 points of each list to read: all, and the inner part (at
        most ``L * block``).
      px, py, pz: ``(NP,)`` point coordinates [m] (camera frame) in block order; flags:
        ``(NP,)`` int32, ``FLAG_VALID | FLAG_SEEN`` bits.
      frame: ``(NG, G, K, FRAME_ROWS, m)`` from :func:`frames`; grip: ``(G, 4)`` ``r1, r2, w,
        eps`` [m]; origin: ``(NG, 3)`` each group's origin [m]; lift: ``(NG, G, K, m)`` the height
        [m] each centre is raised to (ALGORITHM.md 6b; ``-inf``: none), where that is at most
        ``max_lift`` [m] (static) above first contact (:func:`jaxgrasp.geometry.raised`).
      tile: points per step (a power of 2, a multiple of ``block``); masks: the point rules'
        masks in bit order (:func:`jaxgrasp.rules.point_rules`; static).
    Returns:
      ``zc (NG, G, K, m)``: the highest first-contact height [m] (``-inf``: no band point), and
      ``hit (NG, G, K, m)`` int32 flag bits: bit ``i`` where some point breaks ``masks[i]``
      (against the raised centre, or 0 where there is none).
    """
    NG, G, K, R, m = frame.shape
    dtype = frame.dtype
    whole = pl.no_block_spec
    out_spec = pl.BlockSpec((None, None, None, m), lambda i, k, g: (i, g, k, 0))
    kernel = functools.partial(_kernel, tile_blocks=tile // block, block=block, unseen_in_centre=unseen_in_centre,
                               masks=tuple(masks), max_lift=float(max_lift))
    params = None
    if not interpret:
        from jax.experimental.pallas import triton as pltr

        params = pltr.CompilerParams(num_warps=num_warps, num_stages=1)
    return pl.pallas_call(
        kernel,
        out_shape=(jax.ShapeDtypeStruct((NG, G, K, m), dtype), jax.ShapeDtypeStruct((NG, G, K, m), jnp.int32)),
        grid=(NG, K, G),
        in_specs=[whole, whole, whole, whole, whole, whole,
                  pl.BlockSpec((None, None, None, R, m), lambda i, k, g: (i, g, k, 0, 0)), whole, whole, out_spec],
        out_specs=(out_spec, out_spec),
        compiler_params=params,
        interpret=interpret,
        name="jaxgrasp_passes",
    )(kb, counts, px, py, pz, flags, frame, grip, origin, lift.astype(dtype))


SCORE_ROWS = 20
"""Columns of a scoring row: ``u (3), y (3), n (3), q.u, q.y, q.n, z_c, r1, w, eps, o (3), r2``."""


def _slices_kernel(meta_ref, kb_ref, px_ref, py_ref, pz_ref, fl_ref, row_ref, lo_ref, hi_ref, cnt_ref, *,
                   tile_blocks, block, ds, finger_thickness):
    c = pl.program_id(0)
    TB = tile_blocks
    T = TB * block
    S = lo_ref.shape[0]
    gr, ki, n_pts = meta_ref[c, 0], meta_ref[c, 1], meta_ref[c, 2]
    ux, uy, uz, yx, yy, yz, nx, ny, nz, qu, qv, qn, z_c, r1, w, eps, ox, oy, oz, r2 = (row_ref[c, j] for j in range(20))
    lane = jax.lax.broadcasted_iota(jnp.int32, (TB, block), 1)
    j = jax.lax.broadcasted_iota(jnp.int32, (S, 1), 0)
    dtype = lo_ref.dtype
    inf, ninf = jnp.asarray(jnp.inf, dtype), jnp.asarray(-jnp.inf, dtype)  # (no negation of a constant in Triton)

    def step(t, acc):
        lo, hi, cnt = acc
        ids = kb_ref[gr, ki, pl.ds(t * TB, TB)]
        off = (ids[:, None] * block + lane).reshape(T)
        x, y, z = px_ref[off] - ox, py_ref[off] - oy, pz_ref[off] - oz
        f = fl_ref[off]
        qx = x * ux + y * uy + z * uz - qu  # as geometry.project
        qy = x * yx + y * yy + z * yz - qv
        c = x * nx + y * ny + z * nz - qn
        ok = ((f & FLAG_VALID) != 0) & ((f & FLAG_SEEN) != 0)
        grasped, s = grasped_slices(qx, qy, c, ok, z_c, r1, w, eps, ds, r2, finger_thickness)
        member = grasped[None, :] & (s[None, :] == j)  # (S, T)
        qyb = qy[None, :]
        lo = jnp.minimum(lo, jnp.min(jnp.where(member, qyb, inf), axis=1))
        hi = jnp.maximum(hi, jnp.max(jnp.where(member, qyb, ninf), axis=1))
        return lo, hi, cnt + jnp.sum(grasped, dtype=jnp.int32)

    init = (jnp.full((S,), jnp.inf, dtype), jnp.full((S,), -jnp.inf, dtype), jnp.int32(0))
    lo, hi, cnt = jax.lax.fori_loop(0, (n_pts + T - 1) // T, step, init)
    lo_ref[...] = lo
    hi_ref[...] = hi
    cnt_ref[0] = cnt


@functools.partial(jax.jit, static_argnames=("num_slices", "tile", "block", "ds", "finger_thickness", "num_warps",
                                             "interpret"))
def slices(meta, kb, px, py, pz, flags, row, *, num_slices, tile, block, ds, finger_thickness=None,
           num_warps=FUSED_WARPS, interpret=False):
    """Per-slice contact extremes of the grasped set of ``C`` candidates (ALGORITHM.md 6), one
    program per candidate (the maths of :func:`jaxgrasp.geometry.slices_part`).

    Args:
      meta: ``(C, 4)`` int32: the candidate's group, its angle, the points of its list to read
        (0: nothing), padding.
      kb: ``(NG, K, L)`` int32 block lists; px, py, pz, flags: as :func:`passes`.
      row: ``(C, SCORE_ROWS)`` float, see :data:`SCORE_ROWS` (camera frame, metres).
      num_slices: S; tile: points per step; ds: slice step [m]; finger_thickness: the fingers'
        reach in the grasped set (:func:`jaxgrasp.geometry.grasped_slices`; None: off) (static).
    Returns:
      ``lo, hi (C, S)`` [m]: the smallest and largest ``q_y`` of the grasped points in each slice
      (``+inf``/``-inf`` where none), and ``count (C,)`` int32 grasped points.
    """
    C = meta.shape[0]
    S2 = 1 << max(int(num_slices) - 1, 0).bit_length()  # a power of 2 for the block
    dtype = row.dtype
    whole = pl.no_block_spec
    spec = pl.BlockSpec((None, S2), lambda c: (c, 0))
    kernel = functools.partial(_slices_kernel, tile_blocks=tile // block, block=block, ds=ds,
                               finger_thickness=finger_thickness)
    params = None
    if not interpret:
        from jax.experimental.pallas import triton as pltr

        params = pltr.CompilerParams(num_warps=num_warps, num_stages=1)
    lo, hi, cnt = pl.pallas_call(
        kernel,
        out_shape=(jax.ShapeDtypeStruct((C, S2), dtype), jax.ShapeDtypeStruct((C, S2), dtype),
                   jax.ShapeDtypeStruct((C, 1), jnp.int32)),
        grid=(C,),
        in_specs=[whole] * 7,
        out_specs=(spec, spec, pl.BlockSpec((None, 1), lambda c: (c, 0))),
        compiler_params=params,
        interpret=interpret,
        name="jaxgrasp_slices",
    )(meta, kb, px, py, pz, flags, row)
    return lo[:, :num_slices], hi[:, :num_slices], cnt[:, 0]

"""The mathematics of one candidate (ALGORITHM.md sections 3 to 7), in jax only.

A candidate is a grasp point ``q`` with unit normal ``n``, a cylinder axis ``u`` normal to it
and the closing direction ``y = n x u``: a point ``x`` has local coordinates ``(q_x, q_y, q_z)
= ((x - q).u, (x - q).y, (x - q).n)`` [m] (:func:`project`). Everything here works on those, for
one candidate, on arrays of any broadcastable shape, so that the kernel's XLA passes
(:mod:`jaxgrasp.kernel`, vmapped) and the fused Pallas kernels (:mod:`jaxgrasp.fused`, on
``(grasp points, tile)`` blocks) share one formula for each step:

* the first axis from neighbourhood moments (:func:`first_axis`) and the axes of every angle
  (:func:`axes`);
* first contact: band points and the height at which the inner cylinder touches each
  (:func:`band`, :func:`centre_part`);
* the point rules of :mod:`jaxgrasp.rules` as one int32 of flag bits (:func:`point_bits`,
  :func:`collision_part`);
* the grasped set and its slices (:func:`grasped_slices`, :func:`slices_part`) and the force
  balance (:func:`force_balance`);
* operability against the support plane (ALGORITHM.md 6b): the lowest point of the hand's
  volume and the centre height that clears the plane (:func:`support_floor`).

Lengths are metres, angles radians; "camera frame" is the cloud's frame (any translated copy of
it: the kernel works relative to each group's origin).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp

__all__ = [
    "first_axis", "axes", "dot3", "project", "band", "centre_part", "point_bits", "collision_part",
    "grasped_slices", "Slices", "slices_part", "slope", "force_balance", "object_centre", "open_hand", "in_reach", "in_hand_path", "raised", "hand_depth", "support_floor",
]


def dot3(x, e):
    """``x . e`` over the last axis (length 3) as three multiply-adds: exact float arithmetic on
    every backend (a matrix unit may round float32 products to fewer bits), fused with the
    consumer. Any broadcastable ``(..., 3)`` shapes."""
    return x[..., 0] * e[..., 0] + x[..., 1] * e[..., 1] + x[..., 2] * e[..., 2]


def first_axis(moments, n):
    """First cylinder axis ``u_0`` of one grasp point for one gripper (ALGORITHM.md 3).

    Args:
      moments: ``(13,)`` sums over the neighbourhood ``L_i`` (object points within r1 of the grasp
        point) of ``[x x^T (9, row-major), x (3), 1]``, ``x`` in any translated frame [m].
      n: ``(3,)`` unit normal (camera frame).
    Returns:
      ``(3,)`` unit vector normal to ``n`` (sign fixed: ``u_0 . (1, sqrt 2, sqrt 3) >= 0``, as in
      :data:`jaxgrasp.reference.SIGN_REFERENCE`).
    """
    cnt = moments[12]
    safe = jnp.maximum(cnt, 1.0)
    mean = moments[9:12] / safe
    cov = moments[:9].reshape(3, 3) / safe - mean[:, None] * mean[None, :]  # population covariance
    _, vecs = jnp.linalg.eigh(cov)
    v = vecs[:, -1]
    proj = v - (v @ n) * n
    norm = jnp.linalg.norm(proj)
    e = jax.nn.one_hot(jnp.argmin(jnp.abs(n)), 3, dtype=n.dtype)
    fb = e - (e @ n) * n
    fb = fb / jnp.linalg.norm(fb)
    use_pca = (cnt >= 3) & (norm >= 1e-6)
    u0 = jnp.where(use_pca, proj / jnp.where(use_pca, norm, 1.0), fb)
    sign_ref = jnp.asarray([1.0, 2.0**0.5, 3.0**0.5], n.dtype) / 6.0**0.5
    return jnp.where(u0 @ sign_ref < 0, -u0, u0)


def axes(u0, v0, cos, sin):
    """Cylinder axis ``u_k = cos u0 + sin v0`` and closing direction ``y_k = n x u_k = cos v0 -
    sin u0`` (ALGORITHM.md 3, unit vectors, camera frame) for tangent bases ``u0, v0 = n x u0``
    and the angles' ``cos, sin``, all broadcast."""
    return cos * u0 + sin * v0, cos * v0 - sin * u0


def project(x, q, n, u, y):
    """Local coordinates ``(q_x, q_y, q_z)``, ``(T,)`` each [m], of points ``x (T, 3)`` for one
    candidate (ALGORITHM.md 3): grasp point ``q (3,)`` (``x`` and ``q`` relative to one origin),
    normal ``n``, cylinder axis ``u`` and closing direction ``y = n x u`` (unit, ``(3,)``)."""

    def dot(e):  # three multiply-adds, fused with the consumer
        return x[:, 0] * e[0] + x[:, 1] * e[1] + x[:, 2] * e[2] - dot3(q, e)

    return dot(u), dot(y), dot(n)


def band(qx, qy, c, incentre, r1, w):
    """``(band, lower)``: which points are band points (in the slab, ``|q_y| <= r1``, among
    ``incentre``) and the height ``q_z - sqrt(r1^2 - q_y^2)`` [m] at which the inner cylinder
    first touches each (ALGORITHM.md 4); local coordinates ``qx, qy, c = q_z`` [m] as
    :func:`project` gives them, gripper ``r1, w`` [m], any broadcastable shapes."""
    band = incentre & (jnp.abs(qx) <= 0.5 * w) & (jnp.abs(qy) <= r1)
    return band, c - jnp.sqrt(jnp.maximum(r1 * r1 - qy * qy, 0.0))


def centre_part(x, incentre, q, n, u, y, r1, w):
    """First-contact height [m] of one candidate over some of its points (ALGORITHM.md 4): the
    maximum of ``q_z - sqrt(r1^2 - q_y^2)`` over the band points among them, ``-inf`` if none.

    Args:
      x: ``(T, 3)`` points [m] (relative to the origin of ``q``); incentre: ``(T,)`` bool, real
        points that take part in first contact; q, n, u, y: the candidate's frame (see
        :func:`project`); r1, w: gripper [m].
    """
    inband, lower = band(*project(x, q, n, u, y), incentre, r1, w)
    return jnp.max(jnp.where(inband, lower, -jnp.inf))


def point_bits(masks: Sequence, qx, qy, c, valid, z_c, r1, r2, w, eps):
    """``int32`` flag bits per point: bit ``i`` set where ``masks[i]`` (a point rule's mask,
    :data:`jaxgrasp.rules.Mask`) flags the point. Arguments as the masks take them
    (broadcastable; lengths [m])."""
    bits = None
    for i, mask in enumerate(masks):
        b = mask(qx, qy, c, valid, z_c, r1, r2, w, eps).astype(jnp.int32)
        b = b if i == 0 else b << i
        bits = b if bits is None else bits | b
    return jnp.zeros(jnp.shape(qx), jnp.int32) if bits is None else bits


def collision_part(masks: Sequence, x, valid, q, n, u, y, z_c, r1, r2, w, eps):
    """Flag bits (int32) of one candidate over some of its points (ALGORITHM.md 5): the OR over
    the points of :func:`point_bits` (one reduction for every rule).

    Args:
      masks: the point rules' masks in bit order (:func:`jaxgrasp.rules.point_rules`);
      x: ``(T, 3)`` points [m]; valid: ``(T,)`` real points (object and unseen); q, n, u, y:
        the candidate's frame (:func:`project`); z_c: its centre height [m]; r1, r2, w, eps:
        gripper and tolerance [m].
    """
    bits = point_bits(masks, *project(x, q, n, u, y), valid, z_c, r1, r2, w, eps)
    return jax.lax.reduce(bits, jnp.int32(0), jax.lax.bitwise_or, (0,))


def in_reach(qy, dz, r1, r2, finger_thickness, xp=jnp):
    """Whether the closing fingers can touch a point at ``(q_y, q_z - z_c)`` [m] (ALGORITHM.md
    6c): within the finger's length plus its pad radius of the base joint on the point's side,
    ``(|q_y| - base_y)^2 + (dz - base_z)^2 <= (base_z + reach + t/2)^2`` (:func:`open_hand`). No
    part of a finger gets farther from its joint, so a contact outside this disc is one the
    hand cannot make (it closes past it)."""
    rad, base_y, base_z, reach = open_hand(r1, r2, finger_thickness, xp)
    dy = xp.abs(qy) - base_y
    dh = dz - base_z
    length = base_z + reach + rad
    return dy * dy + dh * dh <= length * length


def grasped_slices(qx, qy, c, valid, z_c, r1, w, eps, ds, r2=None, finger_thickness=None):
    """``(grasped, slice)``: the grasped set (seen points among ``valid`` in the slab within
    ``r1 + eps`` of the centre; with ``finger_thickness``, also within the fingers' reach,
    :func:`in_reach`, which needs ``r2``) and each point's slice index in ``[0, ceil(w / ds))``
    (ALGORITHM.md 6); local coordinates and lengths [m], any broadcastable shapes."""
    dz = c - z_c
    grasped = valid & (jnp.abs(qx) <= 0.5 * w) & (qy * qy + dz * dz <= (r1 + eps) ** 2)
    if finger_thickness is not None:
        grasped = grasped & in_reach(qy, dz, r1, r2, finger_thickness)
    s_g = jnp.ceil(w / ds - 1e-9).astype(jnp.int32)
    return grasped, jnp.clip(jnp.floor((qx + 0.5 * w) / ds).astype(jnp.int32), 0, s_g - 1)


class Slices(NamedTuple):
    """Running per-slice contact extremes of one candidate: the smallest and largest ``q_y``
    [m] of the grasped points in each slice, ``(S,)`` each (``+inf``/``-inf`` where none), and
    the count of grasped points (int32)."""

    y_lo: jax.Array
    y_hi: jax.Array
    count: jax.Array


def slices_part(acc: Slices, x, valid, q, n, u, y, z_c, r1, w, eps, ds, r2=None, *, scatter=False,
                finger_thickness=None) -> Slices:
    """Fold some points of one candidate into its per-slice extremes (ALGORITHM.md 6).

    Args:
      acc: the :class:`Slices` so far; x: ``(T, 3)`` points [m]; valid: ``(T,)`` real object
        points (the grasped set is seen points only); q, n, u, y: the candidate's frame
        (:func:`project`); z_c, r1, w, eps, ds: centre height, gripper, tolerance, slice step [m];
      r2, finger_thickness: the fingers' reach (:func:`grasped_slices`; None: not applied).
      scatter: segment min/max (O(T), good on CPUs) or a dense (S, T) masked reduction
        (good on GPUs). Same result.
    """
    S = acc.y_lo.shape[0]
    qx, qy, c = project(x, q, n, u, y)
    grasped, s = grasped_slices(qx, qy, c, valid, z_c, r1, w, eps, ds, r2, finger_thickness)
    inf = jnp.asarray(jnp.inf, qy.dtype)
    if scatter:
        seg = jnp.where(grasped, s, S)  # non-grasped points go to a dropped segment
        y_lo = acc.y_lo.at[seg].min(qy, mode="drop")
        y_hi = acc.y_hi.at[seg].max(qy, mode="drop")
    else:
        j = jnp.arange(S, dtype=jnp.int32)
        member = grasped[None, :] & (s[None, :] == j[:, None])  # (S, T), fused into the reduction
        lo, hi = jax.lax.reduce(
            (jnp.where(member, qy[None, :], inf), jnp.where(member, qy[None, :], -inf)),
            (inf, -inf),
            lambda a, b: (jnp.minimum(a[0], b[0]), jnp.maximum(a[1], b[1])),
            (1,),
        )
        y_lo, y_hi = jnp.minimum(acc.y_lo, lo), jnp.maximum(acc.y_hi, hi)
    return Slices(y_lo, y_hi, acc.count + jnp.sum(grasped, dtype=jnp.int32))


def slope(x, y, occ):
    """Least-squares slope ``k`` of ``y = k x + b`` over the occupied slices ``occ`` (bool),
    ``x, y (S,)``."""
    f = occ.astype(x.dtype)
    n = jnp.sum(f)
    sx, sy = jnp.sum(f * x), jnp.sum(f * y)
    sxx, sxy = jnp.sum(f * x * x), jnp.sum(f * x * y)
    den = n * sxx - sx * sx
    return (n * sxy - sx * sy) / jnp.where(den == 0, 1.0, den)


def force_balance(acc: Slices, w, ds):
    """``(sigma_s [rad], scored, n_grasped, width [m])`` of one candidate from its per-slice
    extremes: slice contacts at the slice centre's x, least-squares lines, the angle between
    them; scored with >= 2 occupied slices (ALGORITHM.md 6, 7). ``w, ds`` [m]."""
    S = acc.y_lo.shape[0]
    occ = acc.y_lo <= acc.y_hi
    j = jnp.arange(S, dtype=jnp.int32)
    lo = -0.5 * w + j * ds
    x = 0.5 * (lo + jnp.minimum(lo + ds, 0.5 * w))
    y_lo = jnp.where(occ, acc.y_lo, 0.0)
    y_hi = jnp.where(occ, acc.y_hi, 0.0)
    scored = jnp.sum(occ) >= 2
    sigma = jnp.abs(jnp.arctan(slope(x, y_lo, occ)) - jnp.arctan(slope(x, y_hi, occ)))
    width = jnp.where(acc.count > 0, jnp.max(acc.y_hi) - jnp.min(acc.y_lo), 0.0)
    return jnp.where(scored, sigma, jnp.nan), scored, acc.count, width


# ------------------------------------------------------------------ operability (6b)


def object_centre(points, mask, plane, xp=jnp):
    """An estimate of the object's centre [m] from its seen points (camera frame), for the
    ranking (ALGORITHM.md 6c): the mean of the real points ``points (N, 3)`` (``mask (N,)``);
    with a support plane ``(m, d)`` (non-zero ``plane (4,)``), that mean moved along ``m`` to
    half the highest point's height above the plane (an object resting on a table has its
    middle there; the seen surface alone is biased towards the camera and the top)."""
    w = mask.astype(points.dtype)
    count = xp.maximum(xp.sum(w), 1.0)
    mean = xp.sum(points * w[:, None], axis=0) / count
    m, d = plane[:3], plane[3]
    h = points @ m + d
    top = xp.max(xp.where(mask, h, -xp.inf))
    has = xp.any(plane != 0)
    lifted = mean + (0.5 * top - (mean @ m + d)) * m
    return xp.where(has, lifted, mean)


def open_hand(r1, r2, finger_thickness, xp=jnp):
    """Sizes of the open hand the physics builds (:class:`jaxgrasp.sim.HandGeometry`), one
    definition for the kernel and the simulation [m]: ``(pad_radius, base_y, base_z, reach)``.

    The finger is ``t = finger_thickness (r2 - r1)`` thick (pad radius ``t/2``); its base joint
    sits at ``(|y|, z) = (base_y, base_z)`` with ``base_y = r1 + c + t/2`` (clearance ``c = 0.1
    (r2 - r1 - t)``) and ``base_z = r1 + t/2``; open, it hangs straight along ``-z`` and its
    fingertip centre lies ``reach`` below the axis, where its outer surface meets ``0.995 r2``
    (inside the annulus: ``reach = sqrt((0.995 r2 - t/2)^2 - base_y^2)``)."""
    t = finger_thickness * (r2 - r1)
    rad = 0.5 * t
    base_y = r1 + 0.1 * (r2 - r1 - t) + rad
    base_z = r1 + rad
    reach = xp.sqrt(xp.maximum((0.995 * r2 - rad) ** 2 - base_y * base_y, 0.0))
    return rad, base_y, base_z, reach


def in_hand_path(qx, qy, dz, r2, w, wrist_radius, clearance, xp=jnp):
    """Whether a point of *another* object at ``(q_x, q_y, q_z - z_c)`` [m] (candidate frame,
    relative to the centre) lies in the space the hand occupies or sweeps (ALGORITHM.md 6d),
    grown by ``clearance`` [m]:

    * the **slab** ``|q_x| <= w/2 + c``, ``|q_y| <= r2 + c``, from the lower half of the disc
      ``rho <= r2 + c`` upwards (``q_z - z_c >= -sqrt((r2 + c)^2 - q_y^2)``): the fingers, the
      space between them (a neighbour there would be grasped too), the palm, and everything
      above along the approach;
    * the **wrist column** ``q_x^2 + q_y^2 <= (R_w + c)^2`` from ``q_z - z_c >= r2`` upwards
      (``R_w`` = ``wrist_radius``: the flange adapter, the arm's last link and the approach).

    Both are open upwards: the hand comes down along ``-z`` from its pre-grasp and the arm is
    behind it. Any broadcastable shapes; ``r2, w, wrist_radius, clearance`` [m]."""
    rr = r2 + clearance
    slab = (xp.abs(qx) <= 0.5 * w + clearance) & (xp.abs(qy) <= rr)
    fingers = slab & (dz >= -xp.sqrt(xp.maximum(rr * rr - qy * qy, 0.0)))
    wr = wrist_radius + clearance
    wrist = (qx * qx + qy * qy <= wr * wr) & (dz >= r2)
    return fingers | wrist


def raised(contact, lift, max_lift, xp=jnp):
    """The centre height after the support rule (ALGORITHM.md 6b): ``lift`` (the floor, or
    ``-inf`` for none) where it lies at most ``max_lift`` above first contact ``contact`` [m],
    else ``contact`` (a hand that would have to rise further is ``hits_support`` and stays at
    first contact)."""
    return xp.where(lift - contact <= max_lift, xp.maximum(contact, lift), contact)


def hand_depth(m_u, m_y, m_n, r1, r2, w, finger_thickness, behind, wrist_radius, xp=jnp):
    """How far the open hand reaches below its centre along a unit direction ``m`` [m]
    (ALGORITHM.md 6b): the largest ``-(v . m)`` over the points ``v`` of its volume (grasp frame,
    relative to the centre), a union of boxes and a cylinder that holds every solid of the
    simulated hand (:meth:`jaxgrasp.sim.HandGeometry.shapes`, tested):

    * the two **open fingers** (:func:`open_hand`): boxes ``|x| <= max(w/2, t/2)``,
      ``|y -+ base_y| <= t/2``, ``-reach - t/2 <= z <= base_z + t/2``;
    * the **palm**: ``|x| <= max(w/2, t/2)``, ``|y| <= base_y + t/2``, ``r1 <= z <= r1 + t``;
    * the **wrist column**: a cylinder about the z axis of radius ``wrist_radius`` from
      ``z = r2`` to ``z = r2 + behind`` (the flange adapter and the arm's last link).

    Args:
      m_u, m_y, m_n: ``m``'s components along the axis x, the closing direction y and the
        normal z (any broadcastable shapes).
      r1, r2, w [m], finger_thickness (fraction of ``r2 - r1``), behind, wrist_radius [m]:
        broadcast against them.
      xp: the array module (``jax.numpy``; ``numpy`` for the reference).
    Returns:
      the depth [m] (negative where the whole volume lies above the centre along ``m``).
    """
    rad, base_y, base_z, reach = open_hand(r1, r2, finger_thickness, xp)
    hx = xp.maximum(0.5 * w, rad) * xp.abs(m_u)
    finger = (-0.5 * (base_z - reach) * m_n + 0.5 * (base_z + reach + 2 * rad) * xp.abs(m_n)
              + base_y * xp.abs(m_y) + rad * xp.abs(m_y) + hx)
    palm = -(r1 + rad) * m_n + rad * xp.abs(m_n) + (base_y + rad) * xp.abs(m_y) + hx
    lateral = xp.sqrt(xp.maximum(1.0 - m_n * m_n, 0.0))
    column = -(r2 + 0.5 * behind) * m_n + 0.5 * behind * xp.abs(m_n) + wrist_radius * lateral
    return xp.maximum(xp.maximum(finger, palm), column)


def support_floor(height, m_u, m_y, m_n, r1, r2, w, clearance, min_elevation_sin, finger_thickness, behind,
                  wrist_radius, xp=jnp):
    """The lowest centre height along the normal at which the hand clears the support plane,
    and whether the approach comes from below the allowed cone (ALGORITHM.md 6b).

    Args:
      height: the grasp point's height above the plane [m] (``m . p + d``).
      m_u, m_y, m_n: the plane's unit normal (towards the camera side) in the candidate's
        frame: its components along the axis, the closing direction and the grasp normal.
      r1, r2, w: gripper [m]; clearance: the gap to keep [m]; min_elevation_sin: sine of the
        smallest elevation of the approach above the plane; finger_thickness, behind,
        wrist_radius: the hand of :func:`hand_depth`. All broadcast.
      xp: the array module.
    Returns:
      ``(floor, below)``: ``floor`` [m] the centre height ``z`` (from the grasp point along its
      normal, as ``z_c``) from which the hand's lowest point lies ``clearance`` or more above
      the plane, ``(clearance + depth - height) / m_n``; ``below`` (bool): the approach ``-n``
      descends at less than the allowed elevation (``m_n < min_elevation_sin -``
      :data:`ELEVATION_TOL`; ``floor`` is ``+inf`` there).
    """
    below = m_n < min_elevation_sin - ELEVATION_TOL
    depth = hand_depth(m_u, m_y, m_n, r1, r2, w, finger_thickness, behind, wrist_radius, xp)
    floor = (clearance + depth - height) / xp.where(below, 1.0, xp.maximum(m_n, 1e-9))
    return xp.where(below, xp.inf, floor), below


ELEVATION_TOL = 1e-6
"""Approaches within this (as a sine) of the smallest elevation are allowed: a horizontal
normal is horizontal in float32 and float64 alike (the floor then divides by at least 1e-9)."""

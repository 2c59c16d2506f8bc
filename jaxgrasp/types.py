"""Values that flow through jaxgrasp: grippers, search settings, clouds, candidates, grasps.

Conventions used everywhere in this package:

* Lengths are metres, angles radians, unless a field's name ends in ``_deg``.
* "Camera frame" is the frame of the depth camera that saw the cloud (or any fixed world frame in
  which the camera centre is known: the kernel only needs ``ObjectCloud.camera``).
* A pytree dataclass has array fields (leaves: traced under ``jit``) and static fields (Python
  ints, floats, bools: part of the compiled program's identity). Sizes are static, gripper
  parameters are arrays, so evaluating another gripper of the same batch shape never recompiles.

Construction validates and converts (``numpy`` inputs become arrays of one float dtype); errors are
:class:`jaxgrasp.errors.InputError` naming the field and its valid range. ``jax`` rebuilds these
values from leaves without running the checks (so tracing works).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import rules
from .cloudcheck import check_metres, check_not_degenerate
from .errors import InputError
from .rules import Reason
from .settings import ARRAY, check, degrees, fail, setting, specs
from .settings import value as settings_value

__all__ = [
    "Reason",
    "Gripper",
    "Search",
    "ObjectCloud",
    "Candidates",
    "Grasp",
    "bucket_size",
    "coarse_padding",
    "COARSE_MINIMUM",
]


# --------------------------------------------------------------------------------------------
# pytree machinery: leaves are the array fields, everything else is static metadata.


def _pytree_dataclass(cls, data: Sequence[str], meta: Sequence[str] = ()):
    """Register frozen dataclass ``cls`` as a pytree whose unflatten skips ``__post_init__``."""
    data = tuple(data)
    meta = tuple(meta)

    def flatten_with_keys(obj):
        children = [(jax.tree_util.GetAttrKey(k), getattr(obj, k)) for k in data]
        return children, tuple(getattr(obj, k) for k in meta)

    def flatten(obj):
        return [getattr(obj, k) for k in data], tuple(getattr(obj, k) for k in meta)

    def unflatten(aux, children):
        obj = object.__new__(cls)
        for k, v in zip(data, children):
            object.__setattr__(obj, k, v)
        for k, v in zip(meta, aux):
            object.__setattr__(obj, k, v)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _float_dtype(arr: np.ndarray):
    """The float dtype jaxgrasp keeps ``arr`` in: its own if floating (float64 only with
    ``jax_enable_x64``), else float32."""
    dtype = arr.dtype if np.issubdtype(arr.dtype, np.floating) else np.dtype(np.float32)
    if dtype == np.float64 and not jax.config.jax_enable_x64:
        dtype = np.dtype(np.float32)
    return dtype


def _float_array(name: str, value, shape_tail: tuple[int, ...] | None = None, dtype=None):
    """Convert ``value`` to a float array, checking finiteness and the trailing shape."""
    if not _is_concrete(value):
        return value
    try:
        arr = np.asarray(value)
    except Exception as exc:  # noqa: BLE001 - reported with the field name
        raise InputError(f"{name}: cannot be read as a numeric array ({exc})") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InputError(f"{name}: must be numeric, got dtype {arr.dtype}")
    arr = arr.astype(_float_dtype(arr) if dtype is None else dtype)
    if shape_tail is not None:
        nt = len(shape_tail)
        if arr.ndim < nt or tuple(arr.shape[arr.ndim - nt:]) != shape_tail:
            raise InputError(
                f"{name}: expected shape (..., {', '.join(map(str, shape_tail))}), got {arr.shape}"
            )
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise InputError(f"{name}: {bad} non-finite value(s) (NaN or inf); all values must be finite")
    return jnp.asarray(arr)


def bucket_size(n: int, minimum: int = 64) -> int:
    """Padded size for ``n`` items: the next of 64, 96, 128, 192, 256, 384, ... (>= ``n``).

    Two steps per octave keep the padding under 50 % while a new cloud of a similar size reuses
    the compiled kernel.
    """
    n = max(int(n), 1)
    size = minimum
    while size < n:
        half = size // 2
        size = size + half if (size & (size - 1)) == 0 else size + size // 3
    return size


# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Gripper:
    """An under-actuated gripper as a two-layer cylinder (ALGORITHM.md section 0); the
    ``gripper`` section of a configuration.

    Fields share one shape ``(*G,)``: ``()`` for one gripper, ``(G,)`` for a sweep. The sizes are
    validated here, once, for the kernel, the sweeps and the simulated hand alike.

    Attributes:
      r1: inner radius [m], in (0, 0.5]: the space the closed fingers envelop. ``r1 < r2``.
      r2: outer radius [m], in (0, 1]: the outer surface of the closed fingers.
      w: finger width [m] along the cylinder axis, in (0, 0.5].
      name: a label (free text; not part of the value: equal sizes are equal grippers, and jax
        does not carry it through transformations).
    """

    r1: jax.Array = setting(unit="m", lo=0.0, hi=0.5, lo_open=True, kind=ARRAY,
                            help="inner radius: the space the closed fingers envelop")
    r2: jax.Array = setting(unit="m", lo=0.0, hi=1.0, lo_open=True, kind=ARRAY,
                            help="outer radius: the closed fingers' outer surface (> r1)")
    w: jax.Array = setting(unit="m", lo=0.0, hi=0.5, lo_open=True, kind=ARRAY,
                           help="finger width along the cylinder axis")
    name: str = setting("", kind=str, compare=False, help="label of the gripper (free text)")

    def __post_init__(self):
        if not all(_is_concrete(getattr(self, k)) for k in ("r1", "r2", "w")):
            return
        check(self)  # r1, r2, w become numpy arrays (their given dtypes)
        given = [getattr(self, k) for k in ("r1", "r2", "w")]
        r1, r2, w = np.broadcast_arrays(*given)
        if np.any(r1 >= r2):
            i = int(np.argmax((r1 >= r2).ravel()))
            fail(self, "r2", f"must be > r1 (valid: r1 < r2 <= 1 m), got r1={r1.ravel()[i]:.6g} m, "
                             f"r2={r2.ravel()[i]:.6g} m")
        dtype = _float_dtype(given[0])
        object.__setattr__(self, "_given", {"r1": r1, "r2": r2, "w": w})
        for k, v in zip(("r1", "r2", "w"), (r1, r2, w)):
            object.__setattr__(self, k, jnp.asarray(v, dtype=dtype))

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape ``(*G,)``."""
        return tuple(np.shape(self.r1))

    def values(self) -> tuple[float, float, float]:
        """``(r1, r2, w)`` [m] of a single gripper as host floats: the values given (before the
        conversion to the kernel's dtype)."""
        if np.size(self.r1) != 1:
            raise InputError(f"Gripper: one gripper needed for its values, got shape {self.shape}")
        given = self.__dict__.get("_given") or {}
        return tuple(float(np.asarray(given.get(k, getattr(self, k))).reshape(())) for k in ("r1", "r2", "w"))

    def batched(self) -> "Gripper":
        """This gripper with a leading batch axis: shape ``(G,)`` (``G = 1`` for a single one).
        Already validated: no checks again (they would copy the values to the host: about 5 ms
        per call on a GPU)."""
        if len(self.shape) == 1:
            return self
        cached = self.__dict__.get("_batched")
        if cached is not None:
            return cached
        out = object.__new__(Gripper)
        object.__setattr__(out, "name", self.name)
        for k in ("r1", "r2", "w"):
            object.__setattr__(out, k, jnp.reshape(getattr(self, k), (-1,)))
        if all(_is_concrete(getattr(self, k)) for k in ("r1", "r2", "w")):
            # Kept with this (immutable) gripper: a call that reuses it dispatches no reshapes
            # and reads no values back from the device again.
            object.__setattr__(self, "_batched", out)
        return out

    def __getitem__(self, idx) -> "Gripper":
        return Gripper(self.r1[idx], self.r2[idx], self.w[idx], self.name)

    @staticmethod
    def grid(r1: Sequence[float], r2_minus_r1: Sequence[float] | float, w: Sequence[float]) -> "Gripper":
        """Every combination of ``r1`` x ``r2 - r1`` x ``w`` [m], flattened to shape ``(G,)``
        in C order (r1 slowest)."""
        a, b, c = np.meshgrid(
            np.atleast_1d(r1), np.atleast_1d(r2_minus_r1), np.atleast_1d(w), indexing="ij"
        )
        return Gripper(a.ravel(), (a + b).ravel(), c.ravel())


_pytree_dataclass(Gripper, ["r1", "r2", "w"])


@dataclasses.dataclass(frozen=True)
class Search:
    """Search settings (static: changing one compiles a new kernel); the ``search`` section of a
    configuration (where the increment is ``angle_step_deg``, in degrees).

    Attributes:
      angle_step: increment ``da`` between cylinder axes around a normal [rad], in (0, pi].
        The number of axes is ``K = ceil(pi / da)`` (angles ``k * da``, ``k = 0..K-1``).
      slice_step: force-balance slice width ``ds`` [m], in (0, 0.1].
      eps: contact tolerance [m], in [0, 0.001]: a point with ``rho <= r1 + eps`` is grasped,
        not a collision (ALGORITHM.md section 5).
      unseen_in_centre: whether unseen points take part in first contact (section 4).
      corridor: whether the approach corridor is checked (section 5, an addition to the paper).
      score_all: compute ``sigma_s``, ``n_grasped`` and ``width`` for every candidate with band
        points; when False (default) only collision-free candidates are scored and the others
        report ``sigma = nan``, ``n_grasped = -1``, ``width = nan``.
      max_slices: static cap on slices per candidate (``None``: derived from the grippers,
        ``ceil(max w / ds)`` rounded up to a multiple of 8).
      neighbour_capacity: static cap on points considered per grasp point (``None``: derived
        from the cloud and grippers, rounded up to a bucket; it is exact, never truncating).
      memory_budget_mb: bound on the kernel's working memory per chunk [MiB], in (0, 1e6].
      num_normals: how many grasp points the commands search (None: every point), an evenly
        strided subsample (:func:`jaxgrasp.sources.grasp_indices`). Not part of the kernel's
        identity (excluded from equality and hash): the kernel takes the indices themselves.
      support: what the support plane (``ObjectCloud.plane``, when the cloud has one) does to a
        candidate whose hand volume would come within ``support_clearance`` of it
        (ALGORITHM.md 6b): ``"lift"`` stops the hand higher along the approach, at the first
        height that clears the plane (the fingers then close from there, as a real hand whose
        fingertips reach the table does); ``"reject"`` rejects it (``hits_support``);
        ``"off"`` ignores the plane.
      support_clearance: the gap the hand keeps to the plane [m], in [0, 0.05].
      max_lift: the most the hand may be raised above first contact with ``support == "lift"``
        [m], in [0, 0.5]; a candidate that needs more is ``hits_support`` (measured on the
        benchmark, 10 random feasible candidates x 126 cases: raised by 4 cm or more, 0 of 579
        held; by 2-4 cm, 8 %; a centred top-down grasp on a box 2.8 cm tall, raised 28-43 mm,
        held).
      min_elevation_deg: the smallest angle [deg] at which the approach direction may descend
        towards the plane, in [-45, 89] (0: horizontal; default -10: rising by up to 10 deg
        allowed, so that side grasps whose estimated normals tilt a little downwards are kept);
        flatter or rising approaches are ``approach_below`` (with a plane, unless ``support`` is
        off). A rising approach cannot be lifted clear of the plane: it is ``hits_support``
        where the hand at first contact does not clear it.
      finger_thickness: the simulated hand's finger thickness as a fraction of ``r2 - r1``, in
        (0, 1] (``sim.finger_thickness``; a configuration copies it here so that the kernel's
        hand volume is the simulated hand's, :func:`jaxgrasp.geometry.hand_depth`).
      max_sigma_deg: the largest ``sigma_s`` [deg] a feasible candidate may have, in [0, 180]
        (180: no bound, the paper's); a scored candidate above it is ``unbalanced`` (ALGORITHM.md
        6): its two contact lines meet at more than that angle (at the default 80, within 10 deg
        of perpendicular or beyond: a corner or an edge that the squeeze pushes out of the hand).
        Default 80: measured on the quality benchmark's simulated candidates, 2 of 661 with
        ``sigma_s`` of 80 deg or more held, 5-43 % in each 5 deg band from 50 to 80 deg.
      reach_contacts: whether the grasped set (force balance, ``n_grasped``, ``width``) keeps
        only points the closing fingers can reach (:func:`jaxgrasp.geometry.in_reach`,
        ALGORITHM.md 6c; default True); False: the paper's grasped set (``rho <= r1``).
      rank: how :func:`jaxgrasp.select.ranking` orders the feasible candidates (ALGORITHM.md
        6c): ``"paper"`` the smallest ``sigma_s`` first; ``"centred"`` (default) those within
        ``rank_sigma_tol_deg`` of the smallest ``sigma_s`` first, nearest the object's centre
        (``Candidates.object_centre``) first. Not part of the kernel's identity.
      rank_sigma_tol_deg: that tolerance [deg], in [0, 180].
      rank_min_grasped: with ``"centred"``, candidates that grasp fewer points than this
        fraction of the most any feasible candidate grasps go after the others, in [0, 1].
      rank_oblique_deg: with ``"centred"`` and a plane, approaches whose elevation above the
        table lies strictly between these two angles [deg] (in [0, 90]) go after the others
        within their tier (measured: 2-6 % held against 16-83 % horizontal, 11-39 % top-down).
      rank_width_tol: with ``"centred"``, a candidate whose grasped width exceeds the smallest
        grasped width of the feasible candidates at its grasp point (same gripper, every axis
        angle) by more than this [m] goes to the second tier (the fingers close along a locally
        shortest chord: a squeeze along a longer one turns the object towards the shorter), in
        [0, 1] (1: off).
      rank_centre_step: with ``"centred"``, centre distances are compared in steps of this size
        [m], in [0, 0.1] (0: exactly): candidates whose distances fall in the same step are
        ordered by ``sigma_s`` (distances closer than the centre estimate's noise tie).
      rank_centre: with ``"centred"``, how the object's centre is estimated
        (:func:`jaxgrasp.select.object_centre`, ALGORITHM.md 6c): ``"columns"`` (default) the
        centroid of the solid that fills each 5 mm column of the support plane from the table up
        to the highest seen or near unseen point in it, less the space the camera saw through (a
        volume's centre: a screwdriver's thick handle outweighs its thin shaft; the space under
        a drill's motor is not filled), ``"mean"`` the mean of those points (a surface's
        centre). Without a plane both are the mean.
      hand_behind: length [m] of the wrist column behind the fingers (from ``z = r2`` along the
        normal: the flange adapter and the arm's last link), in [0, 1].
      wrist_radius: radius [m] of that column, in [0, 0.2] (the UR5's wrist link: 38 mm).
      neighbour_clearance: the gap [m] the hand's volume keeps to the other objects of a scene
        (``hits_neighbour``, :func:`jaxgrasp.geometry.in_hand_path`), in [0, 0.05].
    """

    angle_step: float = setting(math.radians(10.0), "rad", 0.0, math.pi, lo_open=True,
                                alias=degrees("angle_step_deg"),
                                help="axis increment da; K = ceil(180 deg / da) axes")
    slice_step: float = setting(0.002, "m", 0.0, 0.1, lo_open=True, help="force-balance slice width ds")
    eps: float = setting(1e-6, "m", 0.0, 1e-3, help="contact tolerance")
    unseen_in_centre: bool = setting(True, kind=bool, help="unseen points take part in first contact")
    corridor: bool = setting(True, kind=bool, help="check the approach corridor (an addition to the paper)")
    score_all: bool = setting(False, kind=bool,
                              help="score every candidate with band points, not only collision-free ones")
    max_slices: int | None = setting(None, lo=1, kind=int, nullable=True,
                                     help="static cap on slices per candidate (null: derived from w / ds)")
    neighbour_capacity: int | None = setting(None, lo=1, kind=int, nullable=True,
                                             help="static cap on points per grasp point (null: derived, exact)")
    memory_budget_mb: float = setting(256.0, "MiB", 0.0, 1e6, lo_open=True,
                                      help="kernel working memory per chunk")
    num_normals: int | None = setting(None, lo=1, kind=int, nullable=True, compare=False,
                                      help="grasp points searched (null: every point)")
    support: str = setting("lift", kind=str, choices=("lift", "reject", "off"),
                           help="a hand that would reach the support plane: lift it, reject it, or ignore the plane")
    support_clearance: float = setting(0.005, "m", 0.0, 0.05, help="gap the hand keeps to the support plane")
    max_lift: float = setting(0.04, "m", 0.0, 0.5, help="most the hand may be raised above first contact (lift)")
    min_elevation_deg: float = setting(-10.0, "deg", -45.0, 89.0,
                                       help="smallest descent angle of the approach towards the plane")
    max_sigma_deg: float = setting(80.0, "deg", 0.0, 180.0,
                                   help="largest sigma_s of a feasible grasp (above: unbalanced; 180: no bound)")
    reach_contacts: bool = setting(True, kind=bool, help="grasped set: only points the closing fingers can reach")
    rank: str = setting("centred", kind=str, choices=("centred", "paper"), compare=False,
                        help="ranking of feasible grasps: centred (near-best sigma, nearest the object centre) or paper")
    rank_sigma_tol_deg: float = setting(5.0, "deg", 0.0, 180.0, compare=False,
                                        help="sigma_s tolerance of the centred ranking")
    rank_min_grasped: float = setting(0.25, "", 0.0, 1.0, compare=False,
                                      help="centred ranking: fraction of the largest grasped count a first-tier grasp needs")
    rank_oblique_deg: tuple = setting((15.0, 65.0), "deg", 0.0, 90.0, kind=list, item=float, length=2, compare=False,
                                      help="centred ranking: approach elevations strictly between these go last")
    rank_width_tol: float = setting(0.01, "m", 0.0, 1.0, compare=False,
                                    help="centred ranking: first tier only within this of the narrowest width at the grasp point")
    rank_centre_step: float = setting(0.0, "m", 0.0, 0.1, compare=False,
                                      help="centred ranking: centre distances compared in steps of this size (0: exactly)")
    rank_centre: str = setting("columns", kind=str, choices=("columns", "mean"), compare=False,
                               help="centred ranking: object centre as the centroid of its columns over the table (carved by the view), or the points' mean")
    finger_thickness: float = setting(0.5, "", 0.0, 1.0, lo_open=True,
                                      help="finger thickness / (r2 - r1) of the hand volume (copied from sim.finger_thickness)")
    hand_behind: float = setting(0.15, "m", 0.0, 1.0, help="wrist column behind the fingers (flange adapter, last link)")
    wrist_radius: float = setting(0.038, "m", 0.0, 0.2, help="radius of the wrist column (UR5 wrist: 38 mm)")
    neighbour_clearance: float = setting(0.005, "m", 0.0, 0.05,
                                         help="gap the hand keeps to the other objects of a scene (hits_neighbour)")

    def __post_init__(self):
        check(self)

    @property
    def angle_step_deg(self) -> float:
        """The increment [deg] (as a configuration gives it)."""
        return specs(self)["angle_step"].alias.to_yaml(self.angle_step)

    @property
    def num_angles(self) -> int:
        """``K = ceil(pi / angle_step)`` (robust to rounding: pi/(pi/18) gives 18)."""
        return max(1, int(math.ceil(math.pi / self.angle_step - 1e-9)))

    @property
    def angles(self) -> np.ndarray:
        """Axis angles ``k * da`` [rad], shape ``(K,)``."""
        return np.arange(self.num_angles) * self.angle_step

    @staticmethod
    def from_degrees(angle_step_deg: float = 10.0, **kw) -> "Search":
        """``Search`` with the increment given in degrees, in (0, 180]."""
        deg = settings_value("Search.angle_step_deg", angle_step_deg, specs(Search)["angle_step"].yaml_view())
        return Search(angle_step=math.radians(deg), **kw)

    @staticmethod
    def or_default(search) -> "Search":
        """``search`` itself, or ``Search()`` for None; anything else is an
        :class:`~jaxgrasp.errors.InputError` naming the argument."""
        if search is None:
            return Search()
        if not isinstance(search, Search):
            raise InputError(f"search: must be a jaxgrasp.Search or None, got {type(search).__name__}")
        return search


@dataclasses.dataclass(frozen=True)
class ObjectCloud:
    """One object's partial point cloud, padded to bucket sizes (camera frame, metres).

    Attributes:
      points: ``(N, 3)`` object points ``P``; rows where ``mask`` is False are padding.
      normals: ``(N, 3)`` unit normals, oriented towards the camera (``n . (camera - p) > 0``).
      mask: ``(N,)`` bool, True for real points.
      unseen: ``(U, 3)`` unseen points behind the silhouette (ALGORITHM.md section 2).
      unseen_mask: ``(U,)`` bool, True for real unseen points.
      camera: ``(3,)`` camera centre ``o``.
      plane: ``(4,)`` the support plane ``(m, d)``: unit normal ``m`` towards the camera's side
        and offset ``d`` [m], so that ``m . p + d`` is a point's height above it (camera
        frame); all zeros when the cloud has none (a bare object cloud). Perception fills it
        from its RANSAC table fit; the kernel's support rules use it (ALGORITHM.md 6b).

    Build with :meth:`ObjectCloud.create`, which validates, normalises, orients and pads.
    """

    points: jax.Array
    normals: jax.Array
    mask: jax.Array
    unseen: jax.Array
    unseen_mask: jax.Array
    camera: jax.Array
    plane: jax.Array = None

    def __post_init__(self):
        if self.plane is None:  # a cloud built without a plane (positional construction)
            object.__setattr__(self, "plane", jnp.zeros((4,), jnp.asarray(self.points).dtype))

    @staticmethod
    def create(
        points,
        normals,
        unseen=None,
        camera=(0.0, 0.0, 0.0),
        plane=None,
        *,
        pad: bool = True,
        orient: bool = True,
        min_points: int = 3,
    ) -> "ObjectCloud":
        """Validate and pad a cloud.

        Args:
          points: ``(n, 3)`` object points [m], camera frame, all finite.
          normals: ``(n, 3)`` normals (any non-zero length; normalised here).
          unseen: ``(u, 3)`` unseen points [m] or None (no unseen part).
          camera: ``(3,)`` camera centre [m].
          plane: ``(4,)`` support plane ``(a, b, c, d)``, ``a x + b y + c z + d = 0`` in the camera
            frame (any scale and sign: normalised and oriented towards the camera here), or None.
          pad: pad ``n`` and ``u`` to :func:`bucket_size` (so similar clouds share a compile).
          orient: flip normals that point away from the camera.
          min_points: fewer valid points than this is an error (the search needs >= 3).

        Raises:
          InputError: naming the field: a wrong shape, a non-finite value, too few points, a
            zero normal; points that look like millimetres or a degenerate cloud (all points
            on a line or in a speck), with the bounds of :mod:`jaxgrasp.cloudcheck`.
        """
        pts = np.asarray(_float_array("ObjectCloud.points", points, (3,)))
        if pts.ndim != 2:
            raise InputError(f"ObjectCloud.points: expected shape (N, 3), got {pts.shape}")
        nrm = np.asarray(_float_array("ObjectCloud.normals", normals, (3,)), dtype=pts.dtype)
        if nrm.shape != pts.shape:
            raise InputError(f"ObjectCloud.normals: shape {nrm.shape} must equal points' {pts.shape}")
        if pts.shape[0] < max(3, min_points):
            raise InputError(
                f"ObjectCloud.points: {pts.shape[0]} valid point(s); at least {max(3, min_points)} are needed"
            )
        length = np.linalg.norm(nrm, axis=1)
        if np.any(length < 1e-12):
            raise InputError(
                f"ObjectCloud.normals: {int(np.sum(length < 1e-12))} zero-length normal(s) "
                "(first at row %d); every normal must have length > 0" % int(np.argmax(length < 1e-12))
            )
        nrm = nrm / length[:, None]
        cam = np.asarray(_float_array("ObjectCloud.camera", camera, (3,)), dtype=pts.dtype)
        if cam.shape != (3,):
            raise InputError(f"ObjectCloud.camera: expected shape (3,), got {cam.shape}")
        check_metres(pts, "ObjectCloud.points", cam, object_cloud=True)
        check_not_degenerate(pts, "ObjectCloud.points")
        if orient:
            flip = np.einsum("ij,ij->i", nrm, cam[None] - pts) < 0
            nrm = np.where(flip[:, None], -nrm, nrm)
        if unseen is None:
            uns = np.zeros((0, 3), pts.dtype)
        else:
            uns = np.asarray(_float_array("ObjectCloud.unseen", unseen, (3,)), dtype=pts.dtype)
            if uns.ndim != 2:
                raise InputError(f"ObjectCloud.unseen: expected shape (U, 3), got {uns.shape}")
        n, u = pts.shape[0], uns.shape[0]
        N = bucket_size(n) if pad else n
        U = bucket_size(u, minimum=16) if pad else max(u, 1)

        def padded(a, size):
            out = np.zeros((size, 3), pts.dtype)
            out[: a.shape[0]] = a
            return out

        mask = np.arange(N) < n
        umask = np.arange(U) < u
        return ObjectCloud(
            jnp.asarray(padded(pts, N)),
            jnp.asarray(padded(nrm, N)),
            jnp.asarray(mask),
            jnp.asarray(padded(uns, U)),
            jnp.asarray(umask),
            jnp.asarray(cam),
            jnp.asarray(support_plane(plane, cam, pts.dtype)),
        )

    @property
    def has_plane(self) -> bool:
        """Whether the cloud carries a support plane."""
        return bool(np.any(np.asarray(self.plane) != 0))

    @property
    def num_points(self) -> int:
        """Number of real (unpadded) object points."""
        return int(np.count_nonzero(np.asarray(self.mask)))

    @property
    def num_unseen(self) -> int:
        """Number of real unseen points."""
        return int(np.count_nonzero(np.asarray(self.unseen_mask)))

    def valid_points(self) -> np.ndarray:
        """``(n, 3)`` numpy array of the real object points [m]."""
        return np.asarray(self.points)[np.asarray(self.mask)]

    def valid_normals(self) -> np.ndarray:
        """``(n, 3)`` numpy array of the real normals."""
        return np.asarray(self.normals)[np.asarray(self.mask)]

    def valid_unseen(self) -> np.ndarray:
        """``(u, 3)`` numpy array of the real unseen points [m]."""
        return np.asarray(self.unseen)[np.asarray(self.unseen_mask)]

    def save(self, path) -> None:
        """Write the unpadded cloud to ``path`` (.npz) atomically (temporary name, then rename)."""
        from .files import save_npz_atomic

        save_npz_atomic(
            path,
            points=self.valid_points(),
            normals=self.valid_normals(),
            unseen=self.valid_unseen(),
            camera=np.asarray(self.camera),
            plane=np.asarray(self.plane),
        )

    @staticmethod
    def load(path, **kw) -> "ObjectCloud":
        """Read a cloud written by :meth:`save` (keys points, normals, optional unseen, camera,
        plane: all zeros or absent for none); ``kw`` as for :meth:`create`. Errors
        (:class:`InputError`) name the file, then the field."""
        from .files import load_npz

        d = load_npz(path, required=("points", "normals"))
        plane = d.get("plane")
        if plane is not None and not np.any(np.asarray(plane) != 0):
            plane = None
        try:
            return ObjectCloud.create(
                d["points"], d["normals"], d.get("unseen"), d.get("camera", (0.0, 0.0, 0.0)), plane, **kw
            )
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None


def support_plane(plane, camera, dtype=np.float64) -> np.ndarray:
    """``(4,)`` ``(m, d)``: ``plane`` ``(a, b, c, d)`` [m] (``a x + b y + c z + d = 0``, any
    scale and sign) normalised, ``m`` towards ``camera`` ``(3,)``; zeros for None. Raises
    :class:`InputError` for a plane that is not 4 finite numbers with a non-zero normal, or one
    through the camera."""
    if plane is None:
        return np.zeros(4, dtype)
    p = np.asarray(_float_array("ObjectCloud.plane", plane, ()), np.float64).ravel()
    norm = np.linalg.norm(p[:3]) if p.shape == (4,) else 0.0
    if p.shape != (4,) or not norm > 1e-12:
        raise InputError(f"ObjectCloud.plane: expected 4 finite numbers (a, b, c, d) with a non-zero normal "
                         f"(a, b, c), got {np.asarray(plane).tolist()}")
    p = p / norm
    side = p[:3] @ np.asarray(camera, np.float64) + p[3]
    if abs(side) < 1e-9:
        raise InputError("ObjectCloud.plane: the plane passes through the camera centre; "
                         "it must separate the camera from the table")
    return (p if side > 0 else -p).astype(dtype)


_pytree_dataclass(ObjectCloud, ["points", "normals", "mask", "unseen", "unseen_mask", "camera", "plane"])


def _axes_field(axes: str, trailing: str = ""):
    """A :class:`Candidates` field with leading axes ``axes`` (letters of ``g``, ``m``, ``k``:
    gripper, grasp point, axis angle) and ``trailing`` other axes (documentation)."""
    return dataclasses.field(metadata={"axes": axes, "trailing": trailing})


@dataclasses.dataclass(frozen=True)
class Candidates:
    """Every evaluated candidate; leading axes ``(G, M, K)`` = (gripper, grasp point, axis angle).

    Attributes:
      reason: ``(G, M, K)`` int32 reason code (:class:`Reason`, or a registered rule's code,
        :mod:`jaxgrasp.rules`; 0 = OK: feasible and scored).
      flags: ``(G, M, K)`` int32 bits of the point rules (:func:`jaxgrasp.rules.point_rules`):
        bit ``i`` is set where some point of P or U breaks rule ``i`` (0 ``fingers_collide``,
        1 ``corridor_collides``, 2 ``palm_collides``, then registered rules), whether or not that rule rejects under
        the search (the corridor is flagged even when ``Search.corridor`` is off, so both can be
        compared); 0 without band points. See :meth:`flag`, :attr:`collide_fingers`,
        :attr:`collide_corridor`.
      z_c: ``(G, M, K)`` centre height along the normal from the grasp point [m] (nan: no band
        points): first contact (ALGORITHM.md 4), raised by ``lift``.
      lift: ``(G, M, K)`` how far the centre was raised above first contact so that the hand
        clears the support plane [m] (``Search.support == "lift"``, ALGORITHM.md 6b; 0 where not
        raised, nan without band points).
      centre: ``(G, M, K, 3)`` grasp centre ``c = p_i + z_c n_i`` [m], camera frame.
      axis: ``(G, M, K, 3)`` unit cylinder axis ``x = u_k``, camera frame.
      normal: ``(M, 3)`` unit normal ``z = n_i`` of each grasp point (approach is ``-z``),
        camera frame.
      n_grasped: ``(G, M, K)`` int32 number of object points with ``rho <= r1 + eps`` in the slab
        (-1 where not scored).
      width: ``(G, M, K)`` grasped width [m]: max - min ``q_y`` of the grasped set (0 if empty,
        nan where not scored).
      sigma: ``(G, M, K)`` force-balance angle ``sigma_s`` [rad] (nan where not scored).
      point_index: ``(M,)`` int32 index of each grasp point into ``ObjectCloud.points``.
      angles: ``(K,)`` axis angles [rad].
      object_centre: ``(3,)`` the object's estimated centre [m], camera frame
        (:func:`jaxgrasp.geometry.object_centre`; the ranking's reference point).
      gripper: the :class:`Gripper` evaluated, shape ``(G,)`` [m].

    Each field declares its leading axes (``dataclasses.fields(Candidates)[i].metadata["axes"]``);
    :meth:`take` and :meth:`concatenate` slice and join every field along one of them.

    Scored candidates are those with band points that no active point rule rejects
    (``fingers_collide``, ``corridor_collides`` when ``Search.corridor``, registered rules), or
    every candidate with band points when ``Search.score_all``: the grasped set is only formed
    for them.
    """

    reason: jax.Array = _axes_field("gmk")
    flags: jax.Array = _axes_field("gmk")
    z_c: jax.Array = _axes_field("gmk")
    lift: jax.Array = _axes_field("gmk")
    centre: jax.Array = _axes_field("gmk", "3")
    axis: jax.Array = _axes_field("gmk", "3")
    normal: jax.Array = _axes_field("m", "3")
    n_grasped: jax.Array = _axes_field("gmk")
    width: jax.Array = _axes_field("gmk")
    sigma: jax.Array = _axes_field("gmk")
    point_index: jax.Array = _axes_field("m")
    angles: jax.Array = _axes_field("k")
    object_centre: jax.Array = _axes_field("", "3")
    gripper: Gripper = _axes_field("g")

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(G, M, K)``."""
        return tuple(self.reason.shape)

    @property
    def size(self) -> int:
        """Number of candidates ``G * M * K`` (padding included)."""
        return int(np.prod(self.shape))

    @property
    def valid(self) -> jax.Array:
        """``(G, M, K)`` bool: collision-free and scored (reason OK)."""
        return self.reason == Reason.OK

    def flag(self, name: str):
        """``(G, M, K)`` bool: where some point breaks point rule ``name`` (:attr:`flags`)."""
        return (self.flags & (1 << rules.bit(name))) != 0

    @property
    def collide_fingers(self):
        """``(G, M, K)`` bool: some point of P or U lies in C_gripper (``flag("fingers_collide")``)."""
        return self.flag("fingers_collide")

    @property
    def collide_corridor(self):
        """``(G, M, K)`` bool: some point lies in the approach corridor (computed even when
        ``Search.corridor`` is off; ``flag("corridor_collides")``)."""
        return self.flag("corridor_collides")

    @property
    def pose(self) -> jax.Array:
        """``(G, M, K, 4, 4)`` grasp poses in the camera frame [m]: rotation columns ``x``
        (axis), ``y = z x x`` (closing direction), ``z`` (normal; approach ``-z``), origin the
        centre."""
        z = jnp.broadcast_to(self.normal[None, :, None, :], self.axis.shape)
        return pose_matrix(self.axis, z, self.centre)

    def counts(self) -> dict[str, int]:
        """Number of real candidates per reason name (padding excluded), every rule of the table
        (:mod:`jaxgrasp.rules`), by code."""
        r = np.asarray(self.reason).ravel()
        return {row.name: int(np.count_nonzero(r == row.code)) for row in rules.by_code()
                if row.code != Reason.PADDING}

    def take(self, axis: str, index) -> "Candidates":
        """Every field indexed by ``index`` (a slice, an integer array, ...) along ``axis``
        (``"g"``, ``"m"`` or ``"k"``); fields without that axis are kept. Works on jax and numpy
        leaves, inside ``jit`` too."""

        def one(value, axes):
            if axis not in axes:
                return value
            key = (slice(None),) * axes.index(axis) + (index,)
            return jax.tree.map(lambda x: x[key], value)

        return dataclasses.replace(self, **{f.name: one(getattr(self, f.name), f.metadata["axes"])
                                            for f in dataclasses.fields(self)})

    @staticmethod
    def concatenate(parts: Sequence["Candidates"], axis: str = "g") -> "Candidates":
        """Candidates of ``parts`` joined along ``axis`` (``"g"``: a gripper batch evaluated in
        parts); fields without that axis are the first part's."""

        def one(name, axes):
            values = [getattr(p, name) for p in parts]
            if axis not in axes:
                return values[0]
            pos = axes.index(axis)
            return jax.tree.map(lambda *xs: jnp.concatenate(xs, pos), *values)

        return dataclasses.replace(parts[0], **{f.name: one(f.name, f.metadata["axes"])
                                                for f in dataclasses.fields(Candidates)})

    @staticmethod
    def from_axes(fn, gripper_fn=None) -> "Candidates":
        """A :class:`Candidates` whose fields are ``fn(axes)`` (e.g. sharding specs from each
        field's leading axes); the ``gripper`` field ``gripper_fn(fn("g"))`` where given."""
        out = {f.name: fn(f.metadata["axes"]) for f in dataclasses.fields(Candidates)}
        if gripper_fn is not None:
            out["gripper"] = gripper_fn(out["gripper"])
        return Candidates(**out)

    def __getitem__(self, g) -> "Candidates":
        """The candidates of gripper(s) ``g`` (an int keeps a length-1 gripper axis)."""
        return self.take("g", slice(g, g + 1) if isinstance(g, (int, np.integer)) else g)


_pytree_dataclass(Candidates, [f.name for f in dataclasses.fields(Candidates)])


def pose_matrix(x, z, origin):
    """``(..., 4, 4)`` rigid transforms with rotation columns ``x``, ``y = z x x``, ``z`` (unit,
    ``(..., 3)``) and translation ``origin (..., 3)`` [m] (jax arrays)."""
    y = jnp.cross(z, x)
    rot = jnp.stack([x, y, z], axis=-1)
    top = jnp.concatenate([rot, origin[..., :, None]], axis=-1)
    bottom = jnp.broadcast_to(jnp.asarray([0.0, 0.0, 0.0, 1.0], dtype=x.dtype), top.shape[:-2] + (1, 4))
    return jnp.concatenate([top, bottom], axis=-2)


@dataclasses.dataclass(frozen=True)
class Grasp:
    """One chosen grasp (host values, numpy).

    Attributes:
      pose: ``(4, 4)`` rigid transform in the camera frame: columns x (cylinder axis), y (closing
        direction), z (outward normal; approach along -z), origin the cylinder centre [m].
      sigma: force-balance angle ``sigma_s`` [rad].
      z_c: centre height above the grasp point along its normal [m].
      width: grasped width [m].
      n_grasped: number of grasped object points.
      gripper: ``(r1, r2, w)`` [m] of the gripper it was planned for.
      index: ``(g, m, k)`` index of the candidate in its :class:`Candidates`.
      point_index: index of the grasp point into ``ObjectCloud.points``.
      angle: axis angle [rad].
      lift: how far the centre was raised above first contact along the normal so that the open
        hand clears the support plane [m] (:attr:`Candidates.lift`; 0 where it was not): the
        physics episode sinks the hand back by up to this much while the fingertips close
        (``verify.sink``, ALGORITHM.md 6b).
      volume: the estimated volume of the object it holds [m^3] (:func:`jaxgrasp.select.object_volume`,
        carried from the planner's :class:`jaxgrasp.select.Reference`; 0.0: not estimated). The
        physics commands the hand's grip force from it (:meth:`jaxgrasp.sim.HandConfig.grip_command`).
    """

    pose: np.ndarray
    sigma: float
    z_c: float
    width: float
    n_grasped: int
    gripper: tuple[float, float, float]
    index: tuple[int, int, int]
    point_index: int
    angle: float
    lift: float = 0.0
    volume: float = 0.0

    @property
    def centre(self) -> np.ndarray:
        """``(3,)`` grasp centre [m], camera frame."""
        return self.pose[:3, 3]

    @property
    def approach(self) -> np.ndarray:
        """``(3,)`` unit approach direction (``-z``), camera frame."""
        return -self.pose[:3, 2]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lists and floats)."""
        return {
            "pose": np.asarray(self.pose).tolist(),
            "sigma_rad": float(self.sigma),
            "sigma_deg": float(np.degrees(self.sigma)),
            "z_c_m": float(self.z_c),
            "width_m": float(self.width),
            "n_grasped": int(self.n_grasped),
            "gripper_m": {"r1": self.gripper[0], "r2": self.gripper[1], "w": self.gripper[2]},
            "index": list(map(int, self.index)),
            "point_index": int(self.point_index),
            "angle_rad": float(self.angle),
            "lift_m": float(self.lift),
            "object_volume_m3": float(self.volume),
        }


COARSE_MINIMUM = 256
"""Smallest padded size of a cloud's object and unseen parts in :func:`coarse_padding`."""


def coarse_padding(cloud, minimum: int = COARSE_MINIMUM, unseen_minimum: int | None = None):
    """``cloud`` (an :class:`~jaxgrasp.types.ObjectCloud`) with its object points and its
    unseen points each padded to a power of two (at least ``minimum``, and ``unseen_minimum``
    (default ``minimum``) for the unseen part): coarser than
    :func:`~jaxgrasp.types.bucket_size`'s two steps per octave, so that fewer kernels compile
    across clouds. Measured on the 126 views of the development set (248-6144 object points,
    259-16787 unseen): 20 padded shapes instead of 49, and with the whole-cloud capacities of
    :data:`jaxgrasp.plans.CPU_WHOLE_CLOUD` 20 compiled kernels instead of 98. Padding rows are
    masked: results are unchanged (candidates of padding grasp points, when every point is a
    grasp point, have reason PADDING). Same frame and units as ``cloud``."""
    def grow(a, m, least):
        n = int(a.shape[0])
        want = max(int(least), 1 << max(0, (n - 1).bit_length()))
        if want == n:
            return a, m
        return (jnp.concatenate([jnp.asarray(a), jnp.zeros((want - n, 3), a.dtype)]),
                jnp.concatenate([jnp.asarray(m), jnp.zeros((want - n,), bool)]))

    uns, umask = grow(cloud.unseen, cloud.unseen_mask, minimum if unseen_minimum is None else unseen_minimum)
    pts, mask = grow(cloud.points, cloud.mask, minimum)
    nrm = cloud.normals
    if pts.shape[0] != nrm.shape[0]:
        pad = jnp.zeros((pts.shape[0] - nrm.shape[0], 3), nrm.dtype).at[:, 2].set(1.0)
        nrm = jnp.concatenate([jnp.asarray(nrm), pad])
    if pts is cloud.points and uns is cloud.unseen:
        return cloud
    return ObjectCloud(pts, nrm, mask, uns, umask, cloud.camera, cloud.plane)

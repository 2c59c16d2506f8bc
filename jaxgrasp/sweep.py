"""Sweeps over grippers and axis-angle increments, as batch axes of the kernel.

**Grippers** are the kernel's ``G`` batch axis: ``r1``, ``r2``, ``w`` are arrays of shape ``(G,)``
in one :class:`jaxgrasp.Gripper` (:meth:`Gripper.grid`, :func:`gripper_list`), so a sweep of 64
grippers is one call and one compile, not 64 (the swept fields are traced leaves; every other
setting is static).

**Angle increments** change ``K = ceil(180 / da)``, a static size. This module evaluates the
**finest increment once and takes sub-grids** for every increment that is an integer multiple of
it: the axes of increment ``s = m * b`` are ``k * s = (k m) * b``, exactly every ``m``-th axis of
the finer grid ``b`` (the first axis ``u_0`` does not depend on the increment), and
``ceil(K_b / m) = K_s``. So 5, 10, 15 and 30 deg cost one compile and 36 axes, where grouping by
``K`` would cost four compiles and 36 + 18 + 12 + 6 = 72 axes; on a CPU a compile costs seconds
while an extra axis costs a fraction of the steady-state time. An increment that is not a multiple
of a finer one requested (10 and 15 deg) gets its own group (its own ``K``: grouping by ``K``);
no unrequested finer base is inserted. ``strategy="group"`` forces one evaluation per increment
(bitwise-independent results), ``"subsample"`` demands that every increment be a multiple of the
finest. Sub-grid and direct evaluation agree up to float rounding of the angle ``k * da``
(``test_sweep.py`` checks it).

The result is a tidy table: one row per (increment, gripper) in that order (increment slowest),
a dict of equal-length numpy columns (:data:`COLUMNS` lists them with units) that converts to a
pandas DataFrame where pandas is installed and saves to CSV and NPZ atomically. With
``verify=True`` the best grasp of every sweep point goes to physics in one batch and the table
gains ``success`` (1.0 / 0.0, NaN where not verified) and ``verify_reason``.

Rejection counts (``n_<reason>`` columns) follow the rule table (:mod:`jaxgrasp.rules`): a
registered rule gets its own column. :class:`count_compiles` counts the kernel's compilations
by the jitted functions' cache sizes.

This module imports jax and numpy only (physics and pandas lazily, when asked for).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import time
from typing import Any, Callable, Iterable, Mapping, Sequence

import jax
import numpy as np

from . import kernel, rules
from .errors import InputError, SimulationError
from .files import atomic_write, load_npz, save_npz_atomic
from .settings import check, fail, setting
from .rules import Reason
from .select import best_per_gripper, reference
from .types import Candidates, Gripper, ObjectCloud, Search

__all__ = [
    "sweep", "sweep_config", "SweepConfig", "SweepResult", "IncrementGroup", "plan_increments", "gripper_list",
    "subsample_angles", "table_to_csv", "table_to_npz", "load_table", "to_pandas", "concat_tables",
    "COLUMNS", "columns", "count_compiles", "sim_verifier",
]


def _rejections() -> list:
    """The rule table's rejection rows (not OK, not padding), by code."""
    return [r for r in rules.by_code() if r.code not in (Reason.OK, Reason.PADDING)]


#: Columns of a sweep table with the built-in rules: name -> unit and meaning. Vector columns
#: have a trailing axis. :func:`columns` adds the registered rules' counts.
COLUMNS = {
    "object": "label of the cloud (str)",
    "gripper": "index of the gripper in the sweep's G axis",
    "r1": "inner radius [m]", "r2": "outer radius [m]", "w": "finger width [m]",
    "angle_step_deg": "axis increment [deg]", "num_angles": "K axes per grasp point",
    "num_grasp_points": "M grasp points searched", "candidates": "real candidates (M x K)",
    "n_ok": "feasible (collision-free, scored) candidates",
    **{f"n_{r.name}": f"candidates rejected: {r.name}" for r in _rejections()},
    "feasible_fraction": "n_ok / candidates",
    "best_sigma": "best sigma_s [rad] (NaN: no feasible candidate)",
    "best_sigma_deg": "best sigma_s [deg]",
    "best_point_index": "grasp point of the best grasp (index into cloud.points; -1: none)",
    "best_angle_deg": "axis angle of the best grasp [deg]",
    "best_z_c": "centre height above the grasp point [m]", "best_width": "grasped width [m]",
    "best_n_grasped": "grasped points of the best grasp",
    "best_centre": "(3,) grasp centre [m], camera frame",
    "best_approach": "(3,) unit approach direction (-z of the pose), camera frame",
    "best_axis": "(3,) unit cylinder axis (x of the pose), camera frame",
    "best_pose": "(4, 4) grasp pose in the camera frame (NaN: none)",
    "time_s": "evaluation wall time per sweep point [s]: its group's time / the group's rows "
              "(the first group's includes compiling)",
    "group_time_s": "wall time of the evaluation the row came from [s]",
    "success": "verified in physics: 1.0 success, 0.0 failure, NaN not verified",
    "verify_reason": "physics outcome reason (str; '' if not verified)",
}


def columns() -> dict[str, str]:
    """:data:`COLUMNS` with an ``n_<name>`` column for every rejection rule of the current table
    (registered rules after the built-in ones)."""
    out: dict[str, str] = {}
    for k, v in COLUMNS.items():
        if k == "feasible_fraction":
            for r in _rejections():
                out.setdefault(f"n_{r.name}", f"candidates rejected: {r.name}")
        out[k] = v
    return out


# ------------------------------------------------------------------------------ increments


@dataclasses.dataclass(frozen=True)
class IncrementGroup:
    """One evaluation of a sweep: at ``base_deg``, giving each member ``(step_deg, stride)`` as
    the sub-grid ``angles[::stride]``."""

    base_deg: float
    members: tuple

    @property
    def num_angles(self) -> int:
        return Search.from_degrees(self.base_deg).num_angles


def _num_angles(step_deg: float) -> int:
    return Search(angle_step=math.radians(step_deg)).num_angles


def plan_increments(steps_deg: Sequence[float], strategy: str = "auto") -> list[IncrementGroup]:
    """Group the increments [deg] into evaluations (see the module docstring).

    Args:
      steps_deg: increments, each in (0, 180] deg (duplicates are merged).
      strategy: ``auto`` (sub-grids where exact, else own group), ``group`` (one evaluation per
        increment) or ``subsample`` (all from the finest; an error if one is not a multiple).
    """
    if strategy not in ("auto", "group", "subsample"):
        raise InputError(f"strategy: must be one of auto, group, subsample, got {strategy!r}")
    steps = []
    for s in steps_deg:
        if isinstance(s, bool) or not isinstance(s, (int, float, np.integer, np.floating)) or not (0 < float(s) <= 180):
            raise InputError(f"angle_steps_deg: each must lie in (0, 180] deg, got {s!r}")
        if not any(abs(float(s) - t) < 1e-9 for t in steps):
            steps.append(float(s))
    if not steps:
        raise InputError("angle_steps_deg: at least one increment is needed")
    groups: list[list] = []
    for s in sorted(steps):
        placed = False
        if strategy != "group":
            for grp in groups:
                b = grp[0]
                m = round(s / b)
                if m >= 1 and abs(s - m * b) <= 1e-9 * s and -(-_num_angles(b) // m) == _num_angles(s):
                    grp[1].append((s, int(m)))
                    placed = True
                    break
        if not placed:
            if strategy == "subsample" and groups:
                raise InputError(
                    f"angle_steps_deg: {s:g} deg is not an integer multiple of the finest increment "
                    f"{groups[0][0]:g} deg; use strategy='auto' or 'group'"
                )
            groups.append([s, [(s, 1)]])
    order = {s: i for i, s in enumerate(steps)}
    out = [IncrementGroup(b, tuple(sorted(ms, key=lambda t: order[t[0]]))) for b, ms in groups]
    return sorted(out, key=lambda g: min(order[s] for s, _ in g.members))


def subsample_angles(cands: Candidates, stride: int) -> Candidates:
    """The candidates of every ``stride``-th axis angle: ``(G, M, ceil(K / stride))``."""
    return cands if stride == 1 else cands.take("k", slice(None, None, stride))


# ------------------------------------------------------------------------------ grippers


def gripper_list(grippers) -> Gripper:
    """A ``(G,)`` :class:`Gripper` from a Gripper (any batch shape), a sequence of Grippers, of
    ``(r1, r2, w)`` triples [m], or of objects with ``r1``, ``r2``, ``w`` attributes (e.g.
    :class:`jaxgrasp.config.GripperConfig`)."""
    if isinstance(grippers, Gripper):
        return grippers.batched()
    items = list(grippers)
    if not items:
        raise InputError("grippers: at least one gripper is needed")
    vals = []
    for i, g in enumerate(items):
        if isinstance(g, Gripper) or all(hasattr(g, k) for k in ("r1", "r2", "w")):
            vals.append([np.ravel(np.asarray(getattr(g, k), float)) for k in ("r1", "r2", "w")])
        else:
            t = np.asarray(g, float).reshape(-1)
            if t.size != 3:
                raise InputError(f"grippers[{i}]: expected (r1, r2, w) [m] or a Gripper, got {g!r}")
            vals.append([t[:1], t[1:2], t[2:]])
    r1, r2, w = (np.concatenate([v[j] for v in vals]) for j in range(3))
    return Gripper(r1, r2, w)


# ------------------------------------------------------------------------------ compiles


class count_compiles:
    """Context manager counting compilations of the kernel's jitted functions (by default
    :func:`jaxgrasp.kernel.evaluate_planned` and :func:`~jaxgrasp.kernel.evaluate_sharded`) from
    the growth of their caches (``f._cache_size()``)::

        with count_compiles() as n:
            sweep(cloud, grippers, [10, 30])
        assert n.count == 1          # 64 grippers, two increments, one compile

    Args:
      *functions: jitted functions to watch instead of the kernel's.
    Attributes:
      count: compilations so far (inside the block) or in the block (after it).
    """

    def __init__(self, *functions):
        self.functions = functions or (kernel.evaluate_planned, kernel.evaluate_sharded)
        self._start: int | None = None
        self._end: int | None = None

    def _size(self) -> int:
        return sum(f._cache_size() for f in self.functions)

    @property
    def count(self) -> int:
        if self._start is None:
            return 0
        return (self._size() if self._end is None else self._end) - self._start

    def __enter__(self):
        self._start, self._end = self._size(), None
        return self

    def __exit__(self, *exc):
        self._end = self._size()
        return False


# ------------------------------------------------------------------------------ the sweep


@dataclasses.dataclass
class SweepResult:
    """What :func:`sweep` returns.

    Attributes:
      table: dict of numpy columns (:data:`COLUMNS`), one row per (increment, gripper).
      grasps: the best :class:`Grasp` of each row (None where none is feasible).
      groups: the evaluations made (:class:`IncrementGroup`).
      candidates: ``{base increment [deg]: Candidates (G, M, K)}`` when ``keep_candidates``.
      outcomes: the physics outcome of each verified row (None elsewhere), when verified.
    """

    table: dict[str, np.ndarray]
    grasps: list
    groups: list
    candidates: dict | None = None
    outcomes: list | None = None

    def __len__(self) -> int:
        return len(self.grasps)

    def row(self, i: int) -> dict[str, Any]:
        """Row ``i`` as a dict of Python values."""
        return {k: (v[i].tolist() if np.ndim(v[i]) else v[i].item()) for k, v in self.table.items()}

    def best_row(self, by: str = "best_sigma") -> int:
        """Index of the row with the smallest ``by`` (default best sigma_s; NaN rows last; ties to
        the first row); -1 when every row is NaN."""
        v = np.asarray(self.table[by], float)
        if not np.isfinite(v).any():
            return -1
        return int(np.nanargmin(v))

    def to_pandas(self):
        """The table as a pandas DataFrame (needs pandas; vector columns become _x/_y/_z)."""
        return to_pandas(self.table)

    def to_csv(self, path):
        """Write the table to ``path`` as CSV, atomically."""
        return table_to_csv(self.table, path)

    def to_npz(self, path):
        """Write the table to ``path`` as NPZ (one array per column), atomically."""
        return table_to_npz(self.table, path)


def _time_call(fn):
    t0 = time.perf_counter()
    out = fn()
    jax.block_until_ready(out)
    return out, time.perf_counter() - t0


def sweep(
    cloud: ObjectCloud,
    grippers,
    angle_steps_deg: Sequence[float] = (10.0,),
    search: Search = Search(),
    *,
    indices=None,
    strategy: str = "auto",
    gripper_batch: int | None = None,
    verify: bool = False,
    verifier: Callable | None = None,
    verify_options: Any = None,
    label: str = "",
    keep_candidates: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
) -> SweepResult:
    """Evaluate ``cloud`` for every gripper x increment and tabulate the best grasp of each.

    Args:
      cloud: the :class:`ObjectCloud` (camera frame, metres).
      grippers: a :class:`Gripper` of shape ``(G,)`` (e.g. :meth:`Gripper.grid`) or anything
        :func:`gripper_list` accepts. All G go through the kernel as one batch axis.
      angle_steps_deg: axis increments [deg], grouped by :func:`plan_increments`.
      search: the other search settings (its ``angle_step`` is replaced per group).
      indices: ``(M,)`` grasp-point indices into ``cloud.points`` (None: every point).
      strategy: ``auto``, ``group`` or ``subsample`` (see :func:`plan_increments`).
      gripper_batch: evaluate at most this many grippers per kernel call (None: all G at once).
        The last batch is padded by repeating its last gripper so that batches share one shape.
      verify: send each row's best grasp to physics, all in one batch (``jaxgrasp.sim``).
      verifier: ``verifier(cloud, grasps, options) -> list of outcomes`` used instead of the
        default (``jaxgrasp.sim``); an outcome has ``success`` (bool) and ``reason`` (str), as
        attributes or keys.
      verify_options: passed to the verifier (e.g. a :class:`jaxgrasp.config.VerifyConfig`).
      label: the ``object`` column.
      keep_candidates: keep each evaluation's :class:`Candidates` in the result (memory:
        about 60 bytes per candidate).
      progress: ``progress(done, total, message)`` after each evaluation (e.g. a progress bar).

    Returns:
      :class:`SweepResult`.
    """
    if not isinstance(cloud, ObjectCloud):
        raise InputError(f"cloud: expected an ObjectCloud, got {type(cloud).__name__}")
    if not isinstance(search, Search):
        raise InputError(f"search: expected a Search, got {type(search).__name__}")
    evaluate = kernel.evaluate
    g_all = gripper_list(grippers)
    G = g_all.shape[0]
    groups = plan_increments(angle_steps_deg, strategy)
    if gripper_batch is not None and (not isinstance(gripper_batch, int) or gripper_batch < 1):
        raise InputError(f"gripper_batch: must be a positive integer or None, got {gripper_batch!r}")
    B = G if gripper_batch is None else min(gripper_batch, G)
    batches = [(s, min(s + B, G)) for s in range(0, G, B)]
    total = len(groups) * len(batches) + (1 if verify else 0)
    done = 0
    per_group: list[tuple[IncrementGroup, list, float]] = []  # (group, [cands per batch], time)
    kept = {} if keep_candidates else None
    for grp in groups:
        s_base = dataclasses.replace(search, angle_step=math.radians(grp.base_deg))
        parts, t_group = [], 0.0
        for lo, hi in batches:
            sel = np.arange(lo, hi)
            if hi - lo < B:
                sel = np.concatenate([sel, np.full(B - (hi - lo), hi - 1)])
            gb = g_all[sel] if B < G else g_all
            cands, dt = _time_call(lambda: evaluate(cloud, gb, s_base, indices))
            if hi - lo < B:
                cands = cands[slice(0, hi - lo)]
            parts.append(cands)
            t_group += dt
            done += 1
            if progress:
                progress(done, total, f"da={grp.base_deg:g} deg, grippers {lo}-{hi - 1} ({dt:.2f} s)")
        per_group.append((grp, parts, t_group))
        if kept is not None:
            kept[grp.base_deg] = parts[0] if len(parts) == 1 else Candidates.concatenate(parts, "g")

    codes = [int(r.code) for r in rules.by_code()]
    centre = reference(cloud, search)
    rows: dict[float, tuple] = {}
    for grp, parts, t_group in per_group:
        n_rows = len(grp.members) * G
        for step, stride in grp.members:
            counts, best, shape = [], [], None
            for (lo, _), cands in zip(batches, parts):
                sub = subsample_angles(cands, stride)
                r = np.asarray(sub.reason)
                shape = r.shape
                counts.append({code: (r == code).sum(axis=(1, 2)) for code in codes})
                for gr in best_per_gripper(sub, search, centre):  # gripper index: into the whole sweep
                    if gr is not None and lo:
                        gr = dataclasses.replace(gr, index=(gr.index[0] + lo,) + tuple(gr.index[1:]))
                    best.append(gr)
            merged = {c: np.concatenate([d[c] for d in counts]) for c in counts[0]}
            rows[step] = (merged, best, shape, t_group, t_group / n_rows)

    order = []  # the user's increments, in their order, duplicates merged
    for x in angle_steps_deg:
        step = next(s for s in rows if abs(s - float(x)) < 1e-9)
        if step not in order:
            order.append(step)
    table, grasps = _build_table(g_all, order, rows, label)
    result = SweepResult(table=table, grasps=grasps, groups=groups, candidates=kept)
    if verify:
        _verify_rows(result, cloud, verifier, verify_options)
        done += 1
        if progress:
            progress(done, total, f"verified {sum(g is not None for g in grasps)} grasps")
    return result


def _decimal(x) -> np.ndarray:
    x = np.asarray(x)
    return x.astype(str).astype(np.float64) if x.dtype == np.float32 else x.astype(np.float64)


def _build_table(g_all: Gripper, order, rows, label):
    G = g_all.shape[0]
    # shortest decimals of the evaluated (float32) values: 0.05, not 0.0500000007
    r1, r2, w = (_decimal(getattr(g_all, k)) for k in ("r1", "r2", "w"))
    cols: dict[str, list] = {k: [] for k in columns()}
    grasps: list = []
    for step in order:
        merged, best, shape, t_group, t_row = rows[step]
        _, M, K = shape
        n_real = sum(merged[c] for c in merged if c != Reason.PADDING)
        for g in range(G):
            gr = best[g]
            grasps.append(gr)
            cols["object"].append(label)
            cols["gripper"].append(g)
            cols["r1"].append(r1[g]); cols["r2"].append(r2[g]); cols["w"].append(w[g])
            cols["angle_step_deg"].append(step)
            cols["num_angles"].append(K)
            cols["num_grasp_points"].append(int(n_real[g]) // max(K, 1))
            cols["candidates"].append(int(n_real[g]))
            cols["n_ok"].append(int(merged[int(Reason.OK)][g]))
            for r in _rejections():
                cols[f"n_{r.name}"].append(int(merged[int(r.code)][g]))
            cols["feasible_fraction"].append(merged[int(Reason.OK)][g] / max(int(n_real[g]), 1))
            nan3 = np.full(3, np.nan)
            if gr is None:
                vals = dict(best_sigma=np.nan, best_sigma_deg=np.nan, best_point_index=-1,
                            best_angle_deg=np.nan, best_z_c=np.nan, best_width=np.nan,
                            best_n_grasped=0, best_centre=nan3, best_approach=nan3, best_axis=nan3,
                            best_pose=np.full((4, 4), np.nan))
            else:
                pose = np.asarray(gr.pose, np.float64)
                vals = dict(best_sigma=float(gr.sigma), best_sigma_deg=math.degrees(gr.sigma),
                            best_point_index=int(gr.point_index), best_angle_deg=math.degrees(gr.angle),
                            best_z_c=float(gr.z_c), best_width=float(gr.width),
                            best_n_grasped=int(gr.n_grasped), best_centre=pose[:3, 3],
                            best_approach=-pose[:3, 2], best_axis=pose[:3, 0], best_pose=pose)
            for k, v in vals.items():
                cols[k].append(v)
            cols["time_s"].append(t_row)
            cols["group_time_s"].append(t_group)
            cols["success"].append(np.nan)
            cols["verify_reason"].append("")
    table = {}
    for k, v in cols.items():
        if k in ("object", "verify_reason"):
            table[k] = np.asarray(v, dtype=str)
        elif k in ("gripper", "num_angles", "num_grasp_points", "candidates", "best_point_index",
                   "best_n_grasped") or (k.startswith("n_")):
            table[k] = np.asarray(v, dtype=np.int64)
        else:
            table[k] = np.asarray(v, dtype=np.float64)
    return table, grasps


def _outcome_fields(o) -> tuple[bool, str]:
    if o is None:
        return False, "not_run"
    get = (lambda k, d=None: o.get(k, d)) if isinstance(o, Mapping) else (lambda k, d=None: getattr(o, k, d))
    success = bool(np.asarray(get("success", False)))
    reason = get("reason", "")
    reason = getattr(reason, "name", reason)
    return success, str(reason).lower() if reason is not None else ""


def sim_verifier(scene, progress: Callable[[int, int, str], None] | None = None, **verify_kw):
    """A verifier for :func:`sweep` that runs :func:`jaxgrasp.sim.verify_many` on ``scene`` (a
    :class:`jaxgrasp.objects.base.TableScene`; grasps in its camera frame).

    Every sweep point's best grasp, whatever its gripper, goes to physics in ONE parallel batch:
    one scene per distinct gripper (same topology, different sizes), one ``mujoco.rollout`` call
    over all episodes on the CPU, one jitted ``vmap`` over the stacked models on MJX. The episode
    settings come from the ``options`` (a :class:`jaxgrasp.config.VerifyConfig`: backend,
    threads, episode). ``verify_kw`` go to :func:`~jaxgrasp.sim.verify_many` (``config``,
    ``episode``, ``backend``, ``nthread``, ``timings``).
    """

    def verify(cloud, grasps, options):
        from .sim import verify_many

        kw = dict(verify_kw)
        kw.pop("batch", None)  # one batch by construction
        if options is not None and hasattr(options, "native"):
            kw.setdefault("episode", options.native())
            kw.setdefault("backend", options.backend)
            kw.setdefault("nthread", options.threads or None)
        n = len(grasps)
        ngrip = len({tuple(round(float(v), 9) for v in g.gripper) for g in grasps})
        if progress:
            progress(0, 1, f"verifying {n} grasps of {ngrip} grippers in one batch")
        out = verify_many(list(grasps), scene, **kw)
        if progress:
            progress(1, 1, f"verified {n} grasps of {ngrip} grippers")
        return out

    return verify


def _default_verifier(cloud, grasps, options):
    raise SimulationError(
        "verify=True: pass verifier=sim_verifier(scene) with the object's TableScene (the physics "
        "needs the object's model; a bare cloud has none)"
    )


def _verify_rows(result: SweepResult, cloud, verifier, options) -> None:
    idx = [i for i, g in enumerate(result.grasps) if g is not None]
    outcomes: list = [None] * len(result.grasps)
    if idx:
        fn = verifier or _default_verifier
        outs = list(fn(cloud, [result.grasps[i] for i in idx], options))
        if len(outs) != len(idx):
            raise SimulationError(f"verifier returned {len(outs)} outcomes for {len(idx)} grasps")
        for i, o in zip(idx, outs):
            outcomes[i] = o
    success = np.full(len(result.grasps), np.nan)
    reasons = np.full(len(result.grasps), "no_grasp", dtype=object)
    for i in idx:
        ok, why = _outcome_fields(outcomes[i])
        success[i] = 1.0 if ok else 0.0
        reasons[i] = why or ("success" if ok else "failure")
    result.table["success"] = success
    result.table["verify_reason"] = reasons.astype(str)
    result.outcomes = outcomes


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A sweep for :func:`jaxgrasp.sweep.sweep`: grippers x angle increments.

    Attributes:
      layout: ``grid`` (every combination of r1 x r2_minus_r1 x w, r1 slowest) or ``list``
        (the i-th gripper is (r1[i], r1[i] + r2_minus_r1[i], w[i]); length-1 lists broadcast).
      r1: inner radii [m], each in (0, 0.5].
      r2_minus_r1: finger thickness ``r2 - r1`` [m], each in (0, 0.5].
      w: finger widths [m], each in (0, 0.5].
      angle_steps_deg: axis increments [deg], each in (0, 180].
      verify: send each sweep point's best grasp to physics (needs ``jaxgrasp.sim``).
    """

    layout: str = setting("grid", kind=str, choices=("grid", "list"),
                          help="grid: r1 x r2_minus_r1 x w; list: zipped (length-1 lists broadcast)")
    r1: tuple = setting([0.03, 0.04, 0.05], "m", 0.0, 0.5, lo_open=True, kind=list, item=float, help="inner radii")
    r2_minus_r1: tuple = setting([0.02], "m", 0.0, 0.5, lo_open=True, kind=list, item=float,
                                 help="finger thickness r2 - r1")
    w: tuple = setting([0.03, 0.05], "m", 0.0, 0.5, lo_open=True, kind=list, item=float, help="finger widths")
    angle_steps_deg: tuple = setting([10.0, 30.0], "deg", 0.0, 180.0, lo_open=True, kind=list, item=float,
                                     help="axis increments")
    verify: bool = setting(False, kind=bool, help="send each sweep point's best grasp to physics")

    def __post_init__(self):
        check(self)
        if self.layout == "list":
            n = {len(self.r1), len(self.r2_minus_r1), len(self.w)} - {1}
            if len(n) > 1:
                fail(self, "r1/r2_minus_r1/w",
                     "with layout 'list' the lists must have one length (or length 1), got "
                     f"{len(self.r1)}, {len(self.r2_minus_r1)}, {len(self.w)}")

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r1, r2, w)`` [m], each ``(G,)`` float64, in the sweep's gripper order."""
        if self.layout == "grid":
            a, b, c = np.meshgrid(self.r1, self.r2_minus_r1, self.w, indexing="ij")
            a, b, c = a.ravel(), b.ravel(), c.ravel()
        else:
            a, b, c = np.broadcast_arrays(
                np.asarray(self.r1, float), np.asarray(self.r2_minus_r1, float), np.asarray(self.w, float)
            )
        return a.astype(float), (a + b).astype(float), c.astype(float)

    def grippers(self):
        """The swept grippers as one :class:`jaxgrasp.Gripper` of batch shape ``(G,)``."""
        return Gripper(*self.arrays())

    @property
    def size(self) -> int:
        """Number of sweep points: grippers x increments."""
        return int(self.arrays()[0].size) * len(self.angle_steps_deg)


def sweep_config(cloud: ObjectCloud, cfg, **kw) -> SweepResult:
    """:func:`sweep` driven by a :class:`jaxgrasp.config.Config`: its ``sweep`` section (grippers,
    increments, verify), ``search`` section (settings and ``num_normals``) and ``verify``
    section (options for the verifier). Keyword arguments override."""
    from .sources import grasp_indices

    args = dict(
        grippers=cfg.sweep.grippers(), angle_steps_deg=cfg.sweep.angle_steps_deg,
        search=cfg.search_value(), indices=grasp_indices(cloud, cfg.search.num_normals), verify=cfg.sweep.verify,
        verify_options=cfg.verify,
    )
    args.update(kw)
    return sweep(cloud, **args)


# ------------------------------------------------------------------------------ tables


def _flat_columns(table: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Vector columns split: ``(R, 3)`` -> ``name_x/_y/_z``; ``(R, a, b)`` -> ``name_ij``."""
    out = {}
    for k, v in table.items():
        v = np.asarray(v)
        if v.ndim == 1:
            out[k] = v
        elif v.ndim == 2 and v.shape[1] == 3:
            for j, s in enumerate("xyz"):
                out[f"{k}_{s}"] = v[:, j]
        else:
            flat = v.reshape(v.shape[0], -1)
            shape = v.shape[1:]
            for j in range(flat.shape[1]):
                out[k + "_" + "".join(map(str, np.unravel_index(j, shape)))] = flat[:, j]
    return out


def table_to_csv(table: Mapping[str, Any], path):
    """Write a table (dict of columns) to CSV atomically; vector columns are split
    (``best_centre_x``, ``best_pose_03``, ...); floats with 9 significant digits."""
    flat = _flat_columns(table)
    n = len(next(iter(flat.values()))) if flat else 0
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(list(flat))
    for i in range(n):
        row = []
        for v in flat.values():
            x = v[i]
            if isinstance(x, (float, np.floating)):
                row.append(f"{float(x):.9g}")
            else:
                row.append(x.item() if hasattr(x, "item") else x)
        wr.writerow(row)
    text = buf.getvalue()

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            f.write(text)

    return atomic_write(path, write, suffix=".csv")


def table_to_npz(table: Mapping[str, Any], path):
    """Write a table to ``.npz`` atomically, one array per column (vector columns kept whole)."""
    return save_npz_atomic(path, **{k: np.asarray(v) for k, v in table.items()})


def load_table(path) -> dict[str, np.ndarray]:
    """Read a table written by :func:`table_to_npz`."""
    return load_npz(path)


def to_pandas(table: Mapping[str, Any]):
    """The table as a ``pandas.DataFrame`` (vector columns split as in CSV). Needs pandas."""
    try:
        import pandas as pd
    except ImportError:
        raise InputError("to_pandas: pandas is not installed (the table is a dict of numpy columns; "
                         "save it with table_to_csv / table_to_npz)") from None
    return pd.DataFrame(_flat_columns(table))


def concat_tables(tables: Iterable[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Rows of several tables with the same columns, one after another (e.g. several objects)."""
    tables = [t.table if isinstance(t, SweepResult) else t for t in tables]
    if not tables:
        return {}
    keys = list(tables[0])
    for t in tables[1:]:
        if list(t) != keys:
            raise InputError("concat_tables: tables must have the same columns")
    return {k: np.concatenate([np.asarray(t[k]) for t in tables]) for k in keys}

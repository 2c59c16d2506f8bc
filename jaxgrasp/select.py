"""Choosing grasps from :class:`~jaxgrasp.types.Candidates` (numpy, on the host).

The ranking (ALGORITHM.md 6c, ``Search.rank``) orders the feasible (reason OK) candidates:

* ``"paper"``: ascending ``sigma_s``, ties to the lowest flattened ``(g, m, k)`` index
  (ALGORITHM.md 6);
* ``"centred"`` (default): the candidates whose ``sigma_s`` lies within
  ``Search.rank_sigma_tol_deg`` of the smallest come first; among them (and then among the
  rest) the grasp centre nearest the object's estimated centre (``Candidates.object_centre``)
  first, then ascending ``sigma_s``, then the lowest index.

With an arm (:class:`jaxgrasp.reach.Arm`) :func:`best` and :func:`top_k` return the best
*reachable* ones (:func:`reachable_ranking`). Everything is deterministic. Poses are built in
float64 from the candidates' axis, normal and centre (camera frame, metres).
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .rules import Reason
from .types import Candidates, Grasp, Search

__all__ = ["best", "top_k", "best_per_gripper", "to_grasp", "ranking", "reachable_ranking"]


def _rule(search) -> tuple[str, float]:
    search = Search() if search is None else search
    if not isinstance(search, Search):
        raise InputError(f"search: must be a jaxgrasp.Search or None, got {type(search).__name__}")
    return search.rank, float(np.radians(search.rank_sigma_tol_deg))


def ranking(c: Candidates, search: Search | None = None) -> np.ndarray:
    """Flattened ``(g, m, k)`` indices of every feasible candidate, best first, by the rule
    ``search.rank`` (module docstring; default ``Search()``'s). Shape ``(F,)`` for ``F``
    feasible candidates."""
    rank, tol = _rule(search)
    reason = np.asarray(c.reason).ravel()
    sigma = np.asarray(c.sigma, dtype=np.float64).ravel()
    feasible = np.nonzero((reason == Reason.OK) & np.isfinite(sigma))[0]
    s = sigma[feasible]
    if rank == "paper" or not feasible.size:
        return feasible[np.lexsort((feasible, s))]
    G, M, K = c.shape
    centre = np.asarray(c.centre, np.float64).reshape(-1, 3)[feasible]
    dist = np.linalg.norm(centre - np.asarray(c.object_centre, np.float64)[None], axis=1)
    tier = s > s.min() + tol
    return feasible[np.lexsort((feasible, s, dist, tier))]


def reachable_ranking(c: Candidates, arm, k: int | None = None, chunk: int = 64, order=None,
                      search: Search | None = None):
    """``(order, candidates)``: the first ``k`` (default: every) feasible candidates of
    ``order`` (default :func:`ranking` by ``search``) that ``arm`` (a :class:`jaxgrasp.reach.Arm`) can reach,
    best first, and ``c`` with the reason ``unreachable`` on those found unreachable on the
    way (ALGORITHM.md 6b). The ranking is walked in chunks of ``chunk`` (one IK batch each)
    until ``k`` reachable ones are found; candidates after that keep their reason."""
    from .reach import mark_unreachable

    if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1):
        raise InputError(f"k: must be an integer >= 1 or None, got {k!r}")
    order = ranking(c, search) if order is None else np.asarray(order, np.int64)
    found: list[np.ndarray] = []
    n = 0
    for start in range(0, order.size, chunk):
        part = order[start:start + chunk]
        c, ok = mark_unreachable(c, part, arm)
        found.append(part[ok])
        n += int(ok.sum())
        if k is not None and n >= k:
            break
    out = np.concatenate(found) if found else np.zeros(0, np.int64)
    return (out if k is None else out[:k]), c


def to_grasp(c: Candidates, flat_index: int) -> Grasp:
    """The :class:`Grasp` of candidate ``flat_index`` (into the flattened ``(G, M, K)`` axes)."""
    G, M, K = c.shape
    if not 0 <= int(flat_index) < G * M * K:
        raise InputError(f"flat_index: must lie in [0, {G * M * K}), got {flat_index}")
    g, m, k = (int(v) for v in np.unravel_index(int(flat_index), (G, M, K)))
    axis = np.asarray(c.axis[g, m, k], np.float64)
    z = np.asarray(c.normal[m], np.float64)
    y = np.cross(z, axis)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = axis, y, z
    pose[:3, 3] = np.asarray(c.centre[g, m, k], np.float64)
    gr = c.gripper
    return Grasp(
        pose=pose,
        sigma=float(c.sigma[g, m, k]),
        z_c=float(c.z_c[g, m, k]),
        width=float(c.width[g, m, k]),
        n_grasped=int(c.n_grasped[g, m, k]),
        gripper=(float(gr.r1[g]), float(gr.r2[g]), float(gr.w[g])),
        index=(g, m, k),
        point_index=int(c.point_index[m]),
        angle=float(c.angles[k]),
    )


def best(c: Candidates, arm=None, search: Search | None = None) -> Grasp | None:
    """The best feasible grasp over every gripper, grasp point and angle by the ranking of
    ``search`` (:func:`ranking`); None if none is. With ``arm`` (a :class:`jaxgrasp.reach.Arm`):
    the best one the arm can reach."""
    order = ranking(c, search) if arm is None else reachable_ranking(c, arm, 1, search=search)[0]
    return to_grasp(c, int(order[0])) if order.size else None


def top_k(c: Candidates, k: int, arm=None, search: Search | None = None) -> list[Grasp]:
    """The ``k`` best feasible grasps (fewer if fewer are feasible), best first by the ranking
    of ``search``; with ``arm``, the ``k`` best reachable ones."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k: must be an integer >= 1, got {k!r}")
    order = ranking(c, search)[:k] if arm is None else reachable_ranking(c, arm, k, search=search)[0]
    return [to_grasp(c, int(i)) for i in order]


def best_per_gripper(c: Candidates, search: Search | None = None) -> list[Grasp | None]:
    """For each gripper ``g`` of a sweep (``G`` of them), its best feasible grasp (None where it
    has none): the rule of :func:`best` within each gripper, ``index`` into the whole ``c``."""
    G = c.shape[0]
    per = c.size // max(G, 1)
    order = ranking(c, search)
    out: list[Grasp | None] = [None] * G
    if order.size:
        g_of = order // per
        _, first = np.unique(g_of, return_index=True)  # the first (best) of each gripper
        for j in first:
            out[int(g_of[j])] = to_grasp(c, int(order[j]))
    return out

"""Choosing grasps from :class:`~jaxgrasp.types.Candidates` (numpy, on the host).

The best grasp is the feasible (reason OK) candidate with the smallest ``sigma_s``; ties go to
the lowest flattened ``(g, m, k)`` index, so results are deterministic (ALGORITHM.md 6). Poses
are built in float64 from the candidates' axis, normal and centre (camera frame, metres).
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .rules import Reason
from .types import Candidates, Grasp

__all__ = ["best", "top_k", "best_per_gripper", "to_grasp", "ranking"]


def ranking(c: Candidates) -> np.ndarray:
    """Flattened ``(g, m, k)`` indices of every feasible candidate, best first: ascending
    ``sigma_s``, ties to the lowest index. Shape ``(F,)`` for ``F`` feasible candidates."""
    reason = np.asarray(c.reason).ravel()
    sigma = np.asarray(c.sigma, dtype=np.float64).ravel()
    feasible = np.nonzero((reason == Reason.OK) & np.isfinite(sigma))[0]
    order = np.lexsort((feasible, sigma[feasible]))
    return feasible[order]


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


def best(c: Candidates) -> Grasp | None:
    """The best feasible grasp over every gripper, grasp point and angle; None if none is."""
    order = ranking(c)
    return to_grasp(c, int(order[0])) if order.size else None


def top_k(c: Candidates, k: int) -> list[Grasp]:
    """The ``k`` best feasible grasps (fewer if fewer are feasible), best first."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k: must be an integer >= 1, got {k!r}")
    return [to_grasp(c, int(i)) for i in ranking(c)[:k]]


def best_per_gripper(c: Candidates) -> list[Grasp | None]:
    """For each gripper ``g`` of a sweep (``G`` of them), its best feasible grasp (None where it
    has none): the rule of :func:`best` within each gripper, ``index`` into the whole ``c``."""
    G = c.shape[0]
    reason = np.asarray(c.reason).reshape(G, -1)
    sigma = np.asarray(c.sigma, dtype=np.float64).reshape(G, -1)
    key = np.where((reason == Reason.OK) & np.isfinite(sigma), sigma, np.inf)
    first = np.argmin(key, axis=1)  # the smallest sigma, ties to the lowest (m, k)
    per = key.shape[1]
    return [to_grasp(c, g * per + int(j)) if np.isfinite(key[g, j]) else None for g, j in enumerate(first)]

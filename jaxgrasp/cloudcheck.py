"""Plausibility checks of a cloud's numbers, one definition for every entry point.

Two mistakes give numbers that every later step accepts and plans to nothing (``best grasp:
none``, exit 0) or to nonsense (a grasp of width 0 m):

* **millimetres** for metres (:func:`check_metres`): a tabletop scene in millimetres lies 100
  to 2000 units from the camera, and an object spans tens to hundreds of units. Refused when
  the points' median distance from the camera exceeds :data:`MAX_CAMERA_RANGE`, or (an object
  cloud only) the object spans more than :data:`MAX_OBJECT_EXTENT`.
* a **degenerate** cloud (:func:`check_not_degenerate`): all points coincide, or lie on a line
  (or within a speck), so that no cylinder closes across them. Refused when the extent along
  the second principal axis is below :data:`MIN_SECOND_EXTENT`.

The readers of :mod:`jaxgrasp.perception.io` (point files, depth images), the preprocessing
(:func:`jaxgrasp.perception.preprocess.preprocess`, arrays too) and
:meth:`jaxgrasp.types.ObjectCloud.create` (and so :meth:`~jaxgrasp.types.ObjectCloud.load`) call
these, so the bounds are the same wherever a cloud enters. numpy only.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .errors import InputError

__all__ = [
    "MAX_CAMERA_RANGE", "MAX_OBJECT_EXTENT", "MIN_SECOND_EXTENT", "MM_HINT",
    "millimetre_problem", "check_metres", "degenerate_problem", "check_not_degenerate",
]

#: [m] the farthest median distance of a cloud's points from its camera taken for metres. No
#: tabletop depth camera (structured light, time of flight, stereo) returns points beyond about
#: 10 m, and ``preprocess.d_max`` (the arm's reach) is at most 10 m; a tabletop scene in
#: millimetres lies at 100 to 2000 "metres".
MAX_CAMERA_RANGE = 20.0

#: [m] the widest object cloud (1-99 % bounding-box diagonal) taken for metres: the widest valid
#: gripper (``Gripper.r2 <= 1 m``) closes on 2 m at most, and a millimetre object of 2 mm or more
#: spans more than this.
MAX_OBJECT_EXTENT = 2.0

#: [m] the smallest extent along a cloud's second principal axis (its points' range across the
#: best-fitting line): below it the points lie on a line, or in a speck, and every grasp found
#: has a width of about 0 m.
MIN_SECOND_EXTENT = 0.001

#: the advice every millimetre refusal ends with
MM_HINT = "looks like millimetres; jaxgrasp uses metres: divide by 1000"


def _points(points) -> np.ndarray:
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    return pts[np.all(np.isfinite(pts), axis=1)]


def millimetre_problem(points, camera=(0.0, 0.0, 0.0), object_cloud: bool = False) -> Optional[str]:
    """What makes a cloud look like millimetres, or None if it looks like metres.

    Args:
      points: ``(n, 3)`` points [m, supposedly], in the frame of ``camera``.
      camera: ``(3,)`` the camera centre [m] in that frame (the origin of the camera frame).
      object_cloud: the points are one object (an :class:`~jaxgrasp.types.ObjectCloud`), not a
        whole scene: its extent is also checked against :data:`MAX_OBJECT_EXTENT` (a scene may
        hold a room).

    Returns:
      a sentence (``"the points lie a median of 612 m from the camera if these are metres, ...:
      the cloud looks like millimetres; ..."``) or None. Non-finite rows are ignored.
    """
    pts = _points(points)
    if len(pts) == 0:
        return None
    dist = float(np.median(np.linalg.norm(pts - np.asarray(camera, np.float64).reshape(3), axis=1)))
    if dist > MAX_CAMERA_RANGE:
        return (f"the points lie a median of {dist:.4g} m from the camera if these are metres, farther than "
                f"{MAX_CAMERA_RANGE:g} m (no tabletop depth camera sees that far): the cloud {MM_HINT}")
    if object_cloud:
        lo, hi = np.percentile(pts, [1.0, 99.0], axis=0)
        size = float(np.linalg.norm(hi - lo))
        if size > MAX_OBJECT_EXTENT:
            return (f"the object spans {size:.4g} m if these are metres (1-99 % bounding-box diagonal), more than "
                    f"{MAX_OBJECT_EXTENT:g} m (no valid gripper closes on more: Gripper.r2 <= 1 m): the cloud {MM_HINT}")
    return None


def check_metres(points, where: str, camera=(0.0, 0.0, 0.0), object_cloud: bool = False,
                 error: type = InputError) -> None:
    """Raise ``error`` (:class:`~jaxgrasp.errors.InputError` by default) naming ``where`` (a
    file, or a field such as ``ObjectCloud.points``) when :func:`millimetre_problem` finds the
    ``(n, 3)`` points [m] (camera frame, ``camera`` ``(3,)`` [m] its centre) to be millimetres."""
    why = millimetre_problem(points, camera, object_cloud)
    if why is not None:
        raise error(f"{where}: {why}")


def degenerate_problem(points) -> Optional[str]:
    """What makes a cloud degenerate, or None.

    Args:
      points: ``(n, 3)`` points [m], any frame (non-finite rows ignored).

    Returns:
      a sentence, when all points coincide, or their extent along the second principal axis
      (the range of their projections on it) is below :data:`MIN_SECOND_EXTENT` (a line, or a
      speck); else None.
    """
    pts = _points(points)
    if len(pts) == 0:
        return None
    centred = pts - pts.mean(0)
    if float(np.max(np.abs(centred))) <= 1e-9:
        return (f"all {len(pts)} points coincide (at {np.array2string(pts[0], precision=4)} m): the cloud is "
                "degenerate, there is no surface to grasp")
    _, vecs = np.linalg.eigh(centred.T @ centred)  # ascending eigenvalues
    extents = [float(np.ptp(centred @ vecs[:, i])) for i in (2, 1)]
    if extents[1] < MIN_SECOND_EXTENT:
        shape = "in a speck" if extents[0] < MIN_SECOND_EXTENT else "on a line"
        return (f"the cloud is degenerate: its {len(pts)} points lie {shape} (extent {extents[0] * 1e3:.3g} mm "
                f"along the first principal axis, {extents[1] * 1e3:.3g} mm along the second, less than "
                f"{MIN_SECOND_EXTENT * 1e3:g} mm), so every grasp would close on a width of 0 m")
    return None


def check_not_degenerate(points, where: str, error: type = InputError) -> None:
    """Raise ``error`` naming ``where`` when :func:`degenerate_problem` finds the ``(n, 3)``
    points [m] degenerate."""
    why = degenerate_problem(points)
    if why is not None:
        raise error(f"{where}: {why}")

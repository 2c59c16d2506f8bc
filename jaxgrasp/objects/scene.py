"""Placing an object on a table in front of a camera (numpy only).

:class:`ViewConfig` holds the viewpoint of a rendered scene; :func:`make_scene` turns it into a
:class:`TableScene` (world frame: z up, table top at ``table_z``; camera pose in OpenCV
convention: x right, y down, z forward).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..settings import check, setting
from .base import Intrinsics, ObjectModel, TableScene
from .mesh import object_mesh

__all__ = ["ViewConfig", "look_at", "make_scene", "object_bounds"]


@dataclasses.dataclass(frozen=True)
class ViewConfig:
    """Viewpoint of a rendered scene.

    Attributes:
      distance: camera centre to the object's bounding-box centre [m], in (0.05, 10].
      elevation_deg: angle of the camera above the table plane, seen from the object [deg], in
        (0, 90] (90: straight down; a tiny offset keeps the look-at frame defined).
      azimuth_deg: camera direction around the world z axis, seen from the object [deg], in
        [-360, 360].
      object_yaw_deg: rotation of the object about world z on the table [deg], in [-360, 360].
      table_z: world height of the table top [m], in [-10, 10].
      table_half_extent: half side of the square table top [m], in (0, 10].
    """

    distance: float = setting(0.6, "m", 0.05, 10.0, lo_open=True,
                              help="camera centre to the object's bounding-box centre")
    elevation_deg: float = setting(45.0, "deg", 0.0, 90.0, lo_open=True,
                                   help="camera above the table plane, seen from the object")
    azimuth_deg: float = setting(-60.0, "deg", -360.0, 360.0, help="camera direction around the world z axis")
    object_yaw_deg: float = setting(0.0, "deg", -360.0, 360.0, help="object's rotation about world z on the table")
    table_z: float = setting(0.0, "m", -10.0, 10.0, help="world height of the table top")
    table_half_extent: float = setting(0.4, "m", 0.0, 10.0, lo_open=True, help="half side of the square table top")

    def __post_init__(self):
        check(self)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``(4, 4)`` world-from-camera pose of a camera at ``eye`` looking at ``target`` (OpenCV
    convention: z forward, x right, y down; ``up`` is the world's up)."""
    eye, target, up = (np.asarray(a, float) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along up: pick any right
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def object_bounds(obj: ObjectModel) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` corners of the object's axis-aligned bounding box in its frame [m]."""
    v, _ = object_mesh(obj, resolution=16)
    return v.min(0), v.max(0)


def make_scene(obj: ObjectModel, view: ViewConfig = ViewConfig(), intrinsics: Intrinsics = Intrinsics()) -> TableScene:
    """The object resting on the table at the world origin (yawed by ``view.object_yaw_deg``),
    seen from ``view``: the camera looks at the object's bounding-box centre."""
    yaw = math.radians(view.object_yaw_deg)
    T_obj = np.eye(4)
    T_obj[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T_obj[2, 3] = view.table_z
    lo, hi = object_bounds(obj)
    target = T_obj[:3, :3] @ ((lo + hi) / 2) + T_obj[:3, 3]
    el = math.radians(min(view.elevation_deg, 89.99))
    az = math.radians(view.azimuth_deg)
    eye = target + view.distance * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return TableScene(
        obj=obj,
        object_pose=T_obj,
        camera_pose=look_at(eye, target),
        intrinsics=intrinsics,
        table_z=view.table_z,
        table_half_extent=view.table_half_extent,
    )

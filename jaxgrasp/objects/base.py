"""Object and scene descriptions shared by the camera (perception) and physics (sim).

numpy only. An object is a union of primitives in its own frame: z up, origin at the centre of
its footprint, resting on the plane z = 0. Primitive sizes follow MuJoCo's conventions so that
``jaxgrasp.sim`` writes them as MJCF geoms unchanged, and ``jaxgrasp.objects`` meshes them for
the virtual camera. Cylinders are deliberately absent (MJX collides them poorly): model round
parts as capsules, ellipsoids or small convex meshes.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from .. import settings
from ..errors import InputError

__all__ = ["Primitive", "ObjectModel", "Intrinsics", "TableScene", "PRIMITIVE_KINDS"]

PRIMITIVE_KINDS = ("box", "capsule", "sphere", "ellipsoid", "mesh")


@dataclasses.dataclass(frozen=True)
class Primitive:
    """One rigid part of an object, in the object frame.

    Attributes:
      kind: one of ``box`` (size = 3 half-extents [m]), ``capsule`` (size = (radius, half-length
        of the cylindrical part) [m], axis along the part's local z), ``sphere`` (size = (radius,)),
        ``ellipsoid`` (size = 3 semi-axes [m]), ``mesh`` (a convex mesh: ``vertices`` (V, 3) [m]
        and ``faces`` (F, 3) int, in the part's local frame; size unused).
      size: sizes as above [m].
      pos: ``(3,)`` position of the part's frame in the object frame [m].
      quat: ``(4,)`` orientation (w, x, y, z) of the part's frame in the object frame.
      vertices, faces: for ``mesh`` only.
    """

    kind: str
    size: tuple = ()
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    vertices: Optional[np.ndarray] = None
    faces: Optional[np.ndarray] = None

    def __post_init__(self):
        if self.kind not in PRIMITIVE_KINDS:
            raise InputError(f"Primitive.kind: must be one of {PRIMITIVE_KINDS}, got {self.kind!r}")
        want = {"box": 3, "capsule": 2, "sphere": 1, "ellipsoid": 3, "mesh": None}[self.kind]
        if want is not None:
            size = tuple(float(s) for s in self.size)
            if len(size) != want or not all(np.isfinite(s) and s > 0 for s in size):
                raise InputError(
                    f"Primitive.size: a {self.kind} needs {want} finite sizes > 0 m, got {self.size!r}"
                )
            object.__setattr__(self, "size", size)
        elif self.vertices is None or self.faces is None:
            raise InputError("Primitive.vertices/faces: a mesh part needs both")
        object.__setattr__(self, "pos", tuple(float(v) for v in self.pos))
        q = np.asarray(self.quat, float)
        if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
            raise InputError(f"Primitive.quat: must be 4 finite numbers (w, x, y, z), got {self.quat!r}")
        object.__setattr__(self, "quat", tuple(float(v) for v in q / np.linalg.norm(q)))


_MASS = settings.Spec(unit="kg", lo=0.0, lo_open=True)
_FRICTION = settings.Spec(lo=0.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class ObjectModel:
    """A graspable object: primitives (for physics and rendering) and its physical properties.

    Attributes:
      name: identifier (e.g. ``"spray_bottle"``).
      parts: the primitives, object frame (z up, resting on z = 0).
      mass: total mass [kg], > 0.
      friction: sliding friction coefficient (MuJoCo's first friction value), > 0.
      mesh_vertices, mesh_faces: optional explicit render mesh (V, 3) [m] / (F, 3) int in the object
        frame (a user's mesh file); when None the parts are meshed.
    """

    name: str
    parts: tuple
    mass: float
    friction: float = 0.8
    mesh_vertices: Optional[np.ndarray] = None
    mesh_faces: Optional[np.ndarray] = None

    def __post_init__(self):
        if not self.parts:
            raise InputError(f"ObjectModel.parts: object {self.name!r} has no parts")
        settings.value("ObjectModel.mass", self.mass, _MASS)
        settings.value("ObjectModel.friction", self.friction, _FRICTION)
        object.__setattr__(self, "parts", tuple(self.parts))


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics: focal lengths and principal point [pixels], image size [pixels]."""

    fx: float = 525.0
    fy: float = 525.0
    cx: float = 319.5
    cy: float = 239.5
    width: int = 640
    height: int = 480

    def matrix(self) -> np.ndarray:
        """``(3, 3)`` camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def scaled(self, factor: float) -> "Intrinsics":
        """The same camera at ``factor`` times the resolution (0.5: 640x480 -> 320x240); the
        principal point follows the pixel-centre convention (pixel ``u`` spans ``[u-0.5, u+0.5]``)."""
        f = float(factor)
        if not (np.isfinite(f) and f > 0):
            raise InputError(f"Intrinsics.scaled: factor must be > 0, got {factor!r}")
        return Intrinsics(
            fx=self.fx * f, fy=self.fy * f,
            cx=(self.cx + 0.5) * f - 0.5, cy=(self.cy + 0.5) * f - 0.5,
            width=max(1, int(round(self.width * f))), height=max(1, int(round(self.height * f))),
        )


@dataclasses.dataclass(frozen=True)
class TableScene:
    """An object on a table seen by one camera (world frame: z up, table top at ``table_z``),
    optionally with other objects beside it (clutter).

    Attributes:
      obj: the object (the target: the one to grasp).
      object_pose: ``(4, 4)`` world-from-object transform [m] (object frame rests on the table).
      camera_pose: ``(4, 4)`` world-from-camera transform [m]; camera looks along its +z, image
        x right, y down (OpenCV convention).
      intrinsics: the camera's :class:`Intrinsics`.
      table_z: world height of the table top [m].
      table_half_extent: half side of the square table top [m].
      others: the other objects on the table, a tuple of ``(ObjectModel, pose)`` pairs, ``pose``
        ``(4, 4)`` world-from-object [m] (stored as float64 arrays); empty (the default) for a
        single object. The camera renders them (:func:`jaxgrasp.perception.camera.render`) and
        physics simulates them as free bodies (:func:`jaxgrasp.sim.build_scene`); see
        :func:`jaxgrasp.objects.scene.make_clutter_scene` for seeded arrangements.
      fixed: indices into ``others`` of the immovable ones (a wall behind the table,
        :func:`jaxgrasp.objects.scene.with_wall`), a tuple of distinct ints in
        ``[0, len(others))``, empty (the default) when every other object is free. They are
        rendered as the others are; physics holds them still, as static geoms the hand, the arm
        and the objects collide with (:func:`jaxgrasp.sim.build_scene`).
    """

    obj: ObjectModel
    object_pose: np.ndarray
    camera_pose: np.ndarray
    intrinsics: Intrinsics = Intrinsics()
    table_z: float = 0.0
    table_half_extent: float = 0.4
    others: tuple = ()
    fixed: tuple = ()

    def __post_init__(self):
        others = []
        for i, item in enumerate(tuple(self.others or ())):
            try:
                obj, pose = item
            except (TypeError, ValueError):
                raise InputError(f"TableScene.others[{i}]: must be an (ObjectModel, (4, 4) pose) pair, "
                                 f"got {type(item).__name__}") from None
            if not isinstance(obj, ObjectModel):
                raise InputError(f"TableScene.others[{i}]: the first item must be an ObjectModel, "
                                 f"got {type(obj).__name__}")
            T = np.asarray(pose, float)
            if T.shape != (4, 4) or not np.isfinite(T).all():
                raise InputError(f"TableScene.others[{i}]: pose must be a finite (4, 4) world-from-object "
                                 f"transform [m], got shape {T.shape}")
            others.append((obj, T))
        object.__setattr__(self, "others", tuple(others))
        try:
            fixed = tuple(int(i) for i in (self.fixed or ()))
            exact = all(float(i) == int(i) and not isinstance(i, bool) for i in (self.fixed or ()))
        except (TypeError, ValueError):
            fixed, exact = (), False
        if not exact or len(set(fixed)) != len(fixed) or any(not 0 <= i < len(others) for i in fixed):
            raise InputError(f"TableScene.fixed: must be distinct integer indices into others, in [0, {len(others)}), "
                             f"got {self.fixed!r}")
        object.__setattr__(self, "fixed", fixed)

    @property
    def objects(self) -> tuple:
        """Every object on the table with its pose: ``((obj, object_pose), *others)``, the target
        first; each pose ``(4, 4)`` world-from-object [m]."""
        return ((self.obj, np.asarray(self.object_pose, float)),) + tuple(self.others)

    @property
    def n_objects(self) -> int:
        """Number of objects on the table (the target and the others)."""
        return 1 + len(self.others)

    def camera_to_world(self, T_cam: np.ndarray) -> np.ndarray:
        """Map ``(..., 4, 4)`` poses from the camera frame to the world frame."""
        return np.asarray(self.camera_pose) @ np.asarray(T_cam)

"""Where a cloud comes from, and which of its points are grasp points.

:func:`load_object_cloud` turns any source a command or benchmark accepts into an
:class:`~jaxgrasp.types.ObjectCloud`:

* a saved ObjectCloud ``.npz`` (``points`` and ``normals``; read as it is, without open3d);
* a point file (``.ply``, ``.pcd``, ``.npz``/``.npy`` points) or a depth image (16-bit ``.png``
  [mm], float ``.npy`` [m]) through the perception pipeline; a depth image without its sidecar
  JSON takes the configuration's camera intrinsics;
* ``object:NAME``: a library object rendered by the configuration's virtual camera, through the
  perception pipeline;
* ``shape:NAME`` (or None): a synthetic shape of :mod:`jaxgrasp.synthetic` (numpy only; None and
  ``shape:`` are the demo's bottle);
* ``clutter:SEED``: a seeded table of :data:`CLUTTER_OBJECTS` development-set objects
  (:func:`clutter_scene`) rendered by the virtual camera, through the perception pipeline (the
  target as asked; :func:`target_point` is the arrangement's own target).

:func:`grasp_indices` picks the grasp points: an evenly strided, deterministic subsample of the
real points. The perception stack (open3d) is imported only for the sources that need it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .errors import InputError
from .files import is_object_cloud_file

__all__ = ["LoadedCloud", "load_object_cloud", "grasp_indices", "source_label", "clutter_scene", "target_point",
           "CLUTTER_OBJECTS"]

CLUTTER_OBJECTS = 4
"""Objects on the table of a ``clutter:SEED`` source."""


@dataclasses.dataclass(frozen=True)
class LoadedCloud:
    """A cloud and where it came from.

    Attributes:
      cloud: the :class:`~jaxgrasp.types.ObjectCloud` (camera frame, metres).
      label: a short name (file stem, object or shape name) for outputs.
      perception: the :class:`~jaxgrasp.perception.PerceptionResult` when the perception
        pipeline made the cloud, else None.
      scene: the library object's :class:`~jaxgrasp.objects.base.TableScene` for ``object:NAME``
        (physics needs it), else None.
      info: the synthetic scene's :class:`~jaxgrasp.synthetic.SceneInfo` for ``shape:NAME``,
        else None.
    """

    cloud: Any
    label: str
    perception: Any = None
    scene: Any = None
    info: Any = None

    @property
    def obstacles(self):
        """The other objects of the scene (:class:`jaxgrasp.neighbours.Obstacles`: their seen and
        unseen points, camera frame [m], with object ids), or None when perception found none
        (or did not run)."""
        res = self.perception
        pts = None if res is None else getattr(res, "obstacles", None)
        if pts is None or len(pts) == 0:
            return None
        from .neighbours import Obstacles

        return Obstacles.create(pts, getattr(res, "obstacle_ids", None))

    @property
    def world_pose(self) -> Optional[np.ndarray]:
        """``(4, 4)`` world-from-camera (z up, table top at the scene's ``table_z``, else 0): the
        library scene's camera, else the perception's (the pose given with the input, else its
        estimate from the table plane), else the synthetic scene's, else None (a saved
        ObjectCloud)."""
        if self.scene is not None:
            return np.asarray(self.scene.camera_pose, float)
        if self.perception is not None and self.perception.world_pose is not None:
            return np.asarray(self.perception.world_pose, float)
        if self.info is not None and getattr(self.info, "camera_from_world", None) is not None:
            return np.linalg.inv(np.asarray(self.info.camera_from_world, float))
        return None

    def arm(self, cfg=None):
        """The :class:`jaxgrasp.reach.Arm` for this cloud (ALGORITHM.md 6b): the UR5 placed as
        the physics places it (``sim.base_distance`` from the object towards the camera, on the
        table), in the world of :attr:`world_pose`; None when the world is unknown (a saved
        ObjectCloud without a plane: then reachability is not checked). The library scene's
        own object pose places the base; otherwise the object's centre estimate
        (:func:`jaxgrasp.select.object_centre`) projected on the table."""
        from .reach import arm_for_cloud
        from .select import object_centre

        Twc = self.world_pose
        if Twc is None:
            return None
        sim = None if cfg is None else cfg.sim
        episode = None if cfg is None else cfg.verify.episode()
        table_z = float(self.scene.table_z) if self.scene is not None else 0.0
        if self.scene is not None:
            obj = np.asarray(self.scene.object_pose, float)[:3, 3]
        else:
            obj = Twc[:3, :3] @ object_centre(self.cloud) + Twc[:3, 3]
            obj[2] = table_z
        return arm_for_cloud(Twc, obj, sim, episode, table_z)


def load_object_cloud(source, cfg=None, target="largest") -> LoadedCloud:
    """The :class:`LoadedCloud` of ``source`` (see the module docstring for the kinds).

    Args:
      source: a path (str or Path), ``"object:NAME"``, ``"shape:NAME"``, or None.
      cfg: a :class:`jaxgrasp.config.Config` (its ``preprocess`` and ``camera`` sections); None:
        ``configs/default.yaml``, read only when the source needs it. Its
        ``preprocess.min_points`` also applies to a saved ObjectCloud.
      target: which object of a scene to plan for, where the perception pipeline runs
        (:func:`jaxgrasp.perception.preprocess.preprocess`): ``"largest"``, ``"nearest"`` (to
        the camera), an object id (int) or a point ``(3,)`` [m] in the camera frame; the other
        objects become :attr:`LoadedCloud.obstacles`.

    Raises:
      InputError: a missing file, an unknown object or shape, or an unreadable input.
    """
    text = "" if source is None else str(source)
    if source is None or text.startswith("shape:"):
        return _synthetic(text.split(":", 1)[1] if text else "")
    if text.startswith("object:"):
        return _library_object(text.split(":", 1)[1], _config(cfg), target)
    if text.startswith("clutter:"):
        cfg = _config(cfg)
        scene = clutter_scene(text.split(":", 1)[1], cfg)
        return _rendered(scene, cfg, target, f"clutter{text.split(':', 1)[1].strip()}")
    path = Path(text)
    if not path.exists():
        raise InputError(f"{path}: file does not exist")
    if is_object_cloud_file(path):
        from .types import ObjectCloud

        min_points = 3 if cfg is None else cfg.preprocess.min_points
        return LoadedCloud(ObjectCloud.load(path, min_points=min_points), path.stem)
    from .perception import cloud_from_file
    from .perception.io import sidecar_path

    cfg = _config(cfg)
    pre, unseen = cfg.preprocess, cfg.unseen
    intr = None
    if path.suffix.lower() in (".png", ".npy") and not sidecar_path(path).exists():
        intr = cfg.camera.intrinsics()  # a depth image without sidecar: the configuration's camera
    res = cloud_from_file(path, pre, unseen, intrinsics=intr, target=target)
    return LoadedCloud(res.cloud, path.stem, perception=res)


def _config(cfg):
    if cfg is not None:
        return cfg
    from .config import load_config

    return load_config()


def _library_object(name: str, cfg, target="largest") -> LoadedCloud:
    from .objects import get_object, make_scene

    intr, view, _ = cfg.camera.native()
    obj = get_object(name)
    return _rendered(make_scene(obj, view, intr), cfg, target, obj.name)


def _rendered(scene, cfg, target, label: str) -> LoadedCloud:
    from .perception import cloud_from_scene

    _, _, noise = cfg.camera.native()
    res = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen, target=target)
    return LoadedCloud(res.cloud, label, perception=res, scene=scene)


def clutter_scene(seed, cfg=None):
    """The :class:`~jaxgrasp.objects.base.TableScene` of ``clutter:SEED``: :data:`CLUTTER_OBJECTS`
    development-set objects drawn and arranged from ``seed`` (an integer >= 0;
    :func:`jaxgrasp.objects.scene.clutter_names`, :func:`~jaxgrasp.objects.scene.make_clutter_scene`),
    seen by the configuration's camera (``cfg``: a :class:`jaxgrasp.config.Config`, default
    ``configs/default.yaml``)."""
    from .objects.scene import clutter_names, make_clutter_scene

    text = str(seed).strip()
    if not text.isdigit():
        raise InputError(f"clutter:SEED: the seed must be an integer >= 0, got {seed!r}")
    cfg = _config(cfg)
    intr, view, _ = cfg.camera.native()
    return make_clutter_scene(clutter_names(CLUTTER_OBJECTS, int(text)), int(text), view=view, intrinsics=intr)


def target_point(scene, noise=None, rendering=None) -> np.ndarray:
    """``(3,)`` [m], camera frame: the point a user would click to name ``scene``'s own target
    object (``scene.obj``) in the image the camera takes (``noise``: its
    :class:`~jaxgrasp.perception.camera.CameraNoise`, None for none; every object of the scene
    present): of the target's pixels, the one whose point is nearest the mean of their points,
    the middle of what is seen of it, away from its edges (which the pipeline's filters may
    drop); the target's bounding-box centre where the camera sees none of it (hidden behind its
    neighbours: perception then refuses to name it). ``target=`` this point plans on that object
    (the object nearest it). (The box centre alone lies more than
    :data:`jaxgrasp.perception.preprocess.TARGET_RADIUS` inside objects over 10 cm across.)
    ``rendering``: that image already taken (``render(scene, noise)``, which perception can then
    reuse: :func:`~jaxgrasp.perception.cloud_from_scene`'s ``rendering``), None: taken here."""
    from .objects.scene import object_bounds
    from .perception.camera import OBJECT_LABEL, render

    r = render(scene, noise) if rendering is None else rendering
    seen = r.points[r.point_labels == OBJECT_LABEL]
    if len(seen):
        return np.asarray(seen[np.argmin(np.linalg.norm(seen - seen.mean(axis=0), axis=1))], float)
    lo, hi = object_bounds(scene.obj)
    centre_w = np.asarray(scene.object_pose, float) @ np.r_[(lo + hi) / 2, 1.0]
    return (np.linalg.inv(np.asarray(scene.camera_pose, float)) @ centre_w)[:3]


def _synthetic(name: str) -> LoadedCloud:
    from . import synthetic

    if not name:
        cloud, info = synthetic.default_scene()
        return LoadedCloud(cloud, "bottle", info=info)
    if name not in synthetic.SHAPES:
        raise InputError(f"shape: unknown synthetic shape {name!r}; valid: {', '.join(synthetic.SHAPES)}")
    cloud, info = synthetic.SHAPES[name]()
    return LoadedCloud(cloud, name, info=info)


def grasp_indices(cloud, count: Optional[int]) -> Optional[np.ndarray]:
    """``(min(count, n),)`` int32 indices into ``cloud.points`` of ``count`` grasp points, or None
    (all points) when ``count`` is None.

    An evenly strided subsample of the real (unpadded) points, in index order, so the same cloud
    and count always give the same grasp points; ``count >= n`` gives every real point.

    Args:
      cloud: an :class:`~jaxgrasp.types.ObjectCloud` (or anything with a boolean ``mask``).
      count: number of grasp points, an integer >= 1, or None.

    Raises:
      InputError: ``count`` is not an integer >= 1.
    """
    if count is None:
        return None
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"grasp points: the count must be an integer >= 1, got {count!r}")
    real = np.flatnonzero(np.asarray(cloud.mask))
    if count >= real.size:
        return real.astype(np.int32)
    pick = np.floor(np.arange(count) * (real.size / count)).astype(np.int64)
    return real[pick].astype(np.int32)


def source_label(source) -> str:
    """The label :func:`load_object_cloud` gives ``source`` (file stem, object or shape name),
    found without reading it: output files are named before the work starts."""
    text = "" if source is None else str(source)
    if source is None or text.startswith("shape:"):
        return text.split(":", 1)[1] if ":" in text and text.split(":", 1)[1] else "bottle"
    if text.startswith("object:"):
        return text.split(":", 1)[1]
    return Path(text).stem

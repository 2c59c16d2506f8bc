"""Perception: files and a virtual depth camera -> :class:`~jaxgrasp.types.ObjectCloud`.

The only package of jaxgrasp that imports open3d, and only when a function needs it: the
settings (:class:`PreprocessConfig`, :class:`UnseenConfig`, :class:`CameraNoise`,
:class:`CameraConfig`) load without open3d, the readers and the pipeline on first use.
Modules: :mod:`.io` (PLY, PCD, NPZ/NPY, depth images), :mod:`.preprocess` (ALGORITHM.md
section 1), :mod:`.unseen` (section 2), :mod:`.camera` (virtual depth camera), :mod:`.pipeline`
(all of it, with per-step counts).
"""

from __future__ import annotations

import importlib

# light modules (open3d inside their functions)
from .camera import NO_NOISE, CameraConfig, CameraNoise, Rendering, render
from .preprocess import PreprocessConfig, Preprocessed, SceneObject, Step, preprocess
from .unseen import Unseen, UnseenConfig, unseen_points

# modules that import open3d: loaded on first use of one of their names
_LAZY = {
    ".io": ["RawCloud", "depth_to_points", "read_cloud", "read_depth", "read_point_file", "write_depth",
            "write_point_cloud"],
    ".pipeline": ["PerceptionResult", "cloud_from_file", "cloud_from_scene", "perceive"],
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}

__all__ = [
    "NO_NOISE", "CameraConfig", "CameraNoise", "Rendering", "render",
    "PreprocessConfig", "Preprocessed", "SceneObject", "Step", "preprocess",
    "Unseen", "UnseenConfig", "unseen_points",
    *_WHERE,
]


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

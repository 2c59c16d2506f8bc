"""The object centre estimate of the ranking (ALGORITHM.md 6c) on rendered, perceived views of
library objects, against the simulated objects' centres of mass."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from jaxgrasp import select
from jaxgrasp.benchmarks import quality
from jaxgrasp.config import load_config
from jaxgrasp.objects import get_object, make_scene
from jaxgrasp.perception import cloud_from_scene
from jaxgrasp.sim.scene import build_scene

#: objects with thin and thick parts, overhangs and a handle; each on its first benchmark view
OBJECTS = ("electric_drill", "glue_gun", "screwdriver", "hammer", "mug", "spray_bottle")


@pytest.fixture(scope="module")
def views():
    """Per object: the perceived cloud (camera frame) and the true centre of mass (camera frame)."""
    cfg = load_config()
    g = cfg.gripper_value()
    key = tuple(float(np.asarray(getattr(g, k)).reshape(-1)[0]) for k in ("r1", "r2", "w"))
    out = {}
    for name in OBJECTS:
        view = quality.make_views(name, 3, 0, cfg.camera)[0]  # the quality benchmark's first view
        intr, vc, noise = quality.view_config(cfg, view)
        scene = make_scene(get_object(name), vc, intr)
        cloud = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen).cloud
        sim = build_scene(scene, key, quality._sim_config(cfg, scene))
        data = mujoco.MjData(sim.model)
        mujoco.mj_forward(sim.model, data)
        com_world = data.xipos[sim.model.body("object").id]
        T = np.linalg.inv(scene.camera_to_world(np.eye(4)))  # camera-from-world
        out[name] = (cloud, T[:3, :3] @ com_world + T[:3, 3])
    return out



def _errors(views):
    """Per object, the distance [m] to the true centre of mass of: the default estimate, the
    points' mean, and the column solid of the seen points alone, carved and not carved."""
    out = {}
    for name, (cloud, com) in views.items():
        P = np.asarray(cloud.valid_points(), np.float64)
        m, d0 = np.asarray(cloud.plane[:3], np.float64), float(cloud.plane[3])
        camera = np.asarray(cloud.camera, np.float64)
        out[name] = dict(
            default=np.linalg.norm(select.object_centre(cloud) - com),
            mean=np.linalg.norm(select.object_centre(cloud, "mean") - com),
            carved=np.linalg.norm(select._column_centroid(P, m, d0, P, camera) - com),
            uncarved=np.linalg.norm(select._column_centroid(P, m, d0) - com))
    return out


def test_column_centre_is_nearer_the_centre_of_mass_than_the_mean(views):
    """Measured (mm, default / mean): drill 10 / 16, glue gun 20 / 31, screwdriver 13 / 29,
    hammer 2.5 / 16, mug 17 / 16, spray bottle 7.6 / 15."""
    err = _errors(views)
    default = np.array([e["default"] for e in err.values()])
    mean = np.array([e["mean"] for e in err.values()])
    assert np.median(default) < 0.8 * np.median(mean)
    assert np.sum(default < mean) >= len(OBJECTS) - 1
    assert default.max() < 0.025


def test_carving_removes_the_space_under_an_overhang(views):
    """The drill's motor and the glue gun's barrel overhang their grips: the columns under them
    fill space the camera saw through. Carved by the seen points' rays, the seen points' column
    centre comes nearer the centre of mass (measured: 24 against 33 mm, 9 against 37 mm)."""
    err = _errors(views)
    for name in ("electric_drill", "glue_gun"):
        assert err[name]["carved"] < 0.8 * err[name]["uncarved"], (name, err[name])

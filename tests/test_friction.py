"""The judge's friction is Coulomb's: a contact sticks below ``mu N`` and slides above it, in
every tangent direction.

MuJoCo's pyramidal cone (four edges ``n +- mu t1``, ``n +- mu t2``) is a square inscribed in
Coulomb's circle: along a tangent basis vector it allows ``mu N``, between two of them only
``mu N / sqrt(2)`` (29 % less), so with it a grasp slipped under loads that the stated friction
holds. The elliptic cone is the circle itself (``sim.cone``, default ``elliptic``). Below the
limit a contact must hold, not creep (``sim.impratio``). Measured on the compiled scene (C
MuJoCo): a block on the table pushed horizontally at its centre of mass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mujoco  # a hard dependency: a missing install fails, it does not skip

from jaxgrasp.errors import InputError
from jaxgrasp.objects.base import ObjectModel, Primitive, TableScene
from jaxgrasp.sim import SimConfig, build_scene
from jaxgrasp.sim.ur5 import HOME

from test_hand import FETCH

MASS = 0.3  # [kg]
HALF = 0.03  # [m] half side of the cube


def slide(config: SimConfig, ratio: float, angle_deg: float, seconds: float = 0.5) -> float:
    """Horizontal distance [m] a cube resting on the table moves in ``seconds`` under a
    horizontal force of ``ratio * table_friction * weight`` at ``angle_deg`` from world x,
    applied at its centre of mass (no tipping: the force stays below the weight)."""
    block = ObjectModel("block", (Primitive("box", (HALF, HALF, HALF), pos=(0.0, 0.0, HALF)),), MASS, 0.5)
    scene = build_scene(TableScene(obj=block, object_pose=np.eye(4), camera_pose=None), FETCH, config)
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[scene.arm_qadr] = HOME
    d.ctrl[:6] = HOME
    body = m.body("object").id
    for _ in range(50):  # settle on the table
        mujoco.mj_step(m, d)
    p0 = d.xpos[body, :2].copy()
    weight = MASS * -m.opt.gravity[2]
    a = math.radians(angle_deg)
    force = ratio * config.table_friction * weight * np.array([math.cos(a), math.sin(a), 0.0])
    for _ in range(int(round(seconds / config.timestep))):
        d.xfrc_applied[body, :3] = force
        mujoco.mj_step(m, d)
    return float(np.linalg.norm(d.xpos[body, :2] - p0))


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 22.5, 45.0])
def test_default_friction_sticks_below_and_slides_above_coulombs_limit(angle):
    """With the default settings the cube stays within 1 mm at 0.9 of the Coulomb limit and
    slides more than 3 cm at 1.1 of it, along a tangent basis direction and between two
    (measured: 0.1-0.2 mm at 0.95, 26-38 mm at 1.05 in all three directions)."""
    cfg = SimConfig()
    assert slide(cfg, 0.9, angle) < 1e-3
    assert slide(cfg, 1.1, angle) > 0.03


@pytest.mark.slow
def test_the_pyramidal_cone_slides_below_the_limit_between_its_edges():
    """Why the cone is elliptic: with the pyramidal one a push at 0.8 of the Coulomb limit
    slides at 45 deg (its limit there is 0.71 of Coulomb's; measured 45 mm in 0.5 s) and one at
    0.65 holds along world x."""
    cfg = SimConfig(cone="pyramidal")
    assert slide(cfg, 0.65, 0.0) < 1e-3
    assert slide(cfg, 0.8, 45.0) > 0.03


@pytest.mark.slow
def test_impratio_stops_the_creep_below_the_limit_and_keeps_the_limit():
    """MuJoCo's soft friction lets a contact loaded below its limit creep (a regulariser, not
    Coulomb's law): at MuJoCo's default ``impratio`` 1 the cube pushed at 0.9 of the limit creeps
    0.30 mm in 1 s, at the default 10 0.03 mm (measured). Above the limit both slide alike
    (1.03 of it: 61.7 and 61.6 mm in 1 s): the judge is not made more lenient, only exact."""
    exact, soft = SimConfig(), SimConfig(impratio=1.0)
    assert exact.impratio == 10.0
    creep_exact, creep_soft = slide(exact, 0.9, 0.0, 1.0), slide(soft, 0.9, 0.0, 1.0)
    assert creep_exact < 1e-4 < 2e-4 < creep_soft
    over_exact, over_soft = slide(exact, 1.03, 0.0, 1.0), slide(soft, 1.03, 0.0, 1.0)
    assert over_exact > 0.03 and over_soft > 0.03
    assert abs(over_exact - over_soft) < 0.02 * over_soft


def test_impratio_reaches_the_model_and_is_validated():
    scene = build_scene(TableScene(obj=ObjectModel("b", (Primitive("box", (HALF, HALF, HALF), pos=(0, 0, HALF)),), MASS, 0.5),
                                   object_pose=np.eye(4), camera_pose=None), FETCH, SimConfig(impratio=25.0))
    assert scene.model.opt.impratio == pytest.approx(25.0)
    for bad in (0.5, 0.0, 101.0):
        with pytest.raises(InputError, match="impratio"):
            SimConfig(impratio=bad)


def test_cone_is_validated():
    with pytest.raises(InputError, match="cone"):
        SimConfig(cone="square")

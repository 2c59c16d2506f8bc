"""The commanded grip force (``sim.grip_force`` / ``max_grip_force`` / ``grip_per_litre``,
:meth:`jaxgrasp.sim.HandConfig.grip_command`): the planner's estimate of the object's volume
(:func:`jaxgrasp.select.object_volume`, carried by every chosen :class:`jaxgrasp.Grasp`) sets the
force each simulated hand is built with. The estimate is checked on rendered, perceived views
against the true solids; the physics test (``slow``) runs C MuJoCo episodes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxgrasp import select
from jaxgrasp.benchmarks import quality
from jaxgrasp.config import load_config
from jaxgrasp.errors import InputError
from jaxgrasp.objects import get_object, make_scene
from jaxgrasp.objects.base import TableScene
from jaxgrasp.perception import cloud_from_scene
from jaxgrasp.sim import SimConfig, verify, verify_many
from jaxgrasp.sim.gripper import GRIP_STEP
from jaxgrasp.sim.scene import object_volume as true_volume

from test_hand import FETCH, QUICK, side_grasp, standing_box


def test_grip_command_rises_with_the_volume_within_its_bounds():
    """``clip(grip_force + grip_per_litre * litres, grip_force, max_grip_force)`` rounded down to
    5 N steps; unknown (0 or nan) volumes get the least force; ``grip_per_litre`` 0 fixes it."""
    c = SimConfig()
    assert (c.grip_force, c.max_grip_force, c.grip_per_litre) == (20.0, 70.0, 50.0)
    vol = np.array([0.0, np.nan, 50e-6, 1e-4, 3e-4, 6e-4, 1e-3, 5e-3])  # [m^3]
    np.testing.assert_array_equal(c.grip_command(vol), [20, 20, 20, 25, 35, 50, 70, 70])
    f = c.grip_command(np.linspace(0, 2e-3, 101))
    assert np.all(np.diff(f) >= 0) and np.all(f % GRIP_STEP == 0) and f.min() == 20 and f.max() == 70
    np.testing.assert_array_equal(SimConfig(grip_per_litre=0.0).grip_command(vol), 20.0)
    # a least force off the step grid is still the least
    assert SimConfig(grip_force=12.0).grip_command(0.0) == 12.0
    assert SimConfig(grip_force=12.0).grip_command(1e-4) == 15.0


def test_grip_settings_refuse_bad_values_with_their_names():
    """Out-of-range settings and volumes are errors naming the field; a least force above the
    most (``--set sim.grip_force=100``: a stronger fixed hand) is every grasp's force."""
    with pytest.raises(InputError, match="grip_per_litre"):
        SimConfig(grip_per_litre=-1.0)
    with pytest.raises(InputError, match="max_grip_force"):
        load_config(overrides=["sim.max_grip_force=0"])
    with pytest.raises(InputError, match="max_grip_force"):
        SimConfig(max_grip_force=600.0)
    np.testing.assert_array_equal(SimConfig(grip_force=100.0).grip_command([0.0, 1e-3, 1.0]), 100.0)
    with pytest.raises(InputError, match="volume"):
        verify_many(np.eye(4)[None], TableScene(obj=standing_box(0.025, 0.3), object_pose=np.eye(4),
                                                camera_pose=None), FETCH, frame="world", volume=[-1.0])


@pytest.fixture(scope="module")
def perceived():
    """Per object: the perceived cloud of its first quality-benchmark view."""
    cfg = load_config()
    out = {}
    for name in ("soda_can", "cracker_box", "golf_ball", "hammer"):
        view = quality.make_views(name, 3, 0, cfg.camera)[0]
        intr, vc, noise = quality.view_config(cfg, view)
        scene = make_scene(get_object(name), vc, intr)
        out[name] = cloud_from_scene(scene, noise, cfg.preprocess, cfg.unseen).cloud
    return out


def test_object_volume_of_perceived_views_is_near_the_true_solid(perceived):
    """The carved column solid of one noisy view against the true solid (measured: soda can 439
    against 411 cm^3, cracker box 2094 / 1991, golf ball 44 / 41, hammer 296 / 332)."""
    for name, cloud in perceived.items():
        est, true = select.object_volume(cloud), true_volume(get_object(name))
        assert 0.8 * true < est < 1.25 * true, (name, est * 1e6, true * 1e6)


def test_reference_carries_the_volume_and_the_chosen_grasps_carry_it(perceived):
    """One column solid gives the ranking's centre and the volume; the grasps ``choose`` returns
    carry the volume (and write it), a bare centre gives 0."""
    cloud = perceived["soda_can"]
    ref = select.reference(cloud)
    assert ref.volume == select.object_volume(cloud) > 0
    np.testing.assert_array_equal(ref.centre, select.object_centre(cloud))
    bare = dataclasses.replace(cloud, plane=np.zeros_like(np.asarray(cloud.plane)))
    assert select.object_volume(bare) == 0.0 and select.reference(bare).volume == 0.0
    from jaxgrasp.kernel import evaluate

    cfg = load_config()
    c = evaluate(cloud, cfg.gripper_value(), cfg.search_value(), np.arange(0, cloud.num_points, 16, dtype=np.int32))
    grasps, _ = select.choose(c, 2, None, cfg.search_value(), ref)
    assert grasps and all(g.volume == ref.volume for g in grasps)
    assert grasps[0].to_dict()["object_volume_m3"] == ref.volume
    plain, _ = select.choose(c, 1, None, cfg.search_value(), ref.centre)
    assert plain[0].volume == 0.0


@pytest.mark.slow
def test_a_heavy_box_slips_at_the_least_force_and_is_held_when_its_volume_says_it_is_big():
    """The same 2 kg box at low friction (0.3), grasped from the side: with no volume (the least
    force, 20 N: 2 x 0.3 x 20 = 12 N of friction for 19.6 N of weight) it slips; commanded from a
    2-litre estimate (70 N) it is held. ``verify`` splits the batch into one hand per force."""
    half = 0.025
    T = side_grasp(half, FETCH[0], box=True)
    ts = TableScene(obj=standing_box(half, 2.0), object_pose=np.eye(4), camera_pose=None)
    cfg = SimConfig(object_friction=0.3)
    assert list(cfg.grip_command([0.0, 2e-3])) == [20.0, 70.0]
    stats: dict = {}
    weak, strong = verify_many(np.stack([T, T]), ts, FETCH, episode=QUICK, config=cfg, frame="world",
                               volume=[0.0, 2e-3], timings=stats)
    assert stats["grip_forces"] == [20.0, 70.0] and stats["physics_calls"] == 1
    assert not weak.success and weak.reason_name in ("slipped", "dropped_in_disturbance"), weak.reason_name
    assert strong.success, f"70 N: {strong.reason_name}, lift {strong.lift:.3f} m"
    # verify() gives the same verdicts through verify_many
    again = verify(np.stack([T, T]), ts, FETCH, episode=QUICK, config=cfg, frame="world", volume=[0.0, 2e-3])
    assert [o.reason_name for o in again] == [weak.reason_name, strong.reason_name]

"""Figures: reason colouring, the gripper's cross-section, heat maps, bars, plotly, atomic PNGs;
the world frame (table horizontal), the simulated hand where the grasp puts it, self-contained HTML.

Candidates here are built by hand (no kernel): the figures are checked against known inputs."""

from __future__ import annotations

import math
import re

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import synthetic, viz
from jaxgrasp.errors import InputError
from jaxgrasp.sim.gripper import HandConfig, HandGeometry
from jaxgrasp.types import Candidates, Grasp, Gripper, ObjectCloud, Reason

R1, R2, W = 0.03, 0.045, 0.02


@pytest.fixture(scope="module")
def cloud():
    t = np.linspace(np.pi * 1.1, np.pi * 1.9, 12)
    x = np.linspace(-0.05, 0.05, 10)
    X, T = np.meshgrid(x, t, indexing="ij")
    pts = np.stack([X.ravel(), 0.03 * np.cos(T).ravel(), 0.5 + 0.03 * np.sin(T).ravel()], 1)
    nrm = np.stack([0 * X.ravel(), np.cos(T).ravel(), np.sin(T).ravel()], 1)
    return ObjectCloud.create(pts, nrm, pts[:20] + [0, 0, 0.02])


@pytest.fixture(scope="module")
def cands(cloud):
    """G = 2 grippers, M = 6 grasp points, K = 3 angles with chosen reasons."""
    reason = np.array([
        [[0, 2, 2], [2, 2, 2], [1, 1, 1], [4, 2, 1], [3, 2, 2], [5, 5, 5]],
        [[2, 2, 2], [0, 0, 2], [1, 1, 1], [2, 2, 2], [2, 3, 1], [5, 5, 5]],
    ], np.int32)
    G, M, K = reason.shape
    idx = np.arange(M, dtype=np.int32) * 10
    normal = np.asarray(cloud.normals)[idx]
    ang = np.arange(K) * np.pi / K
    axis = np.zeros((G, M, K, 3))
    axis[..., 0] = np.cos(ang)
    axis[..., 1] = np.sin(ang) * 0  # keep x orthogonal to the normal (normals have no x part)
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    centre = np.asarray(cloud.points)[idx][None, :, None, :] + 0.01 * normal[None, :, None, :] + np.zeros((G, M, K, 3))
    sigma = np.where(reason == 0, 0.01, np.nan)
    return Candidates(
        reason=jnp.asarray(reason), flags=jnp.asarray((reason == 2) * 1 + (reason == 3) * 2, jnp.int32),
        z_c=jnp.full((G, M, K), 0.01), lift=jnp.zeros((G, M, K)),
        centre=jnp.asarray(centre), axis=jnp.asarray(axis), normal=jnp.asarray(normal),
        n_grasped=jnp.full((G, M, K), 5, jnp.int32), width=jnp.full((G, M, K), 0.05),
        sigma=jnp.asarray(sigma), point_index=jnp.asarray(idx), angles=jnp.asarray(ang),
        object_centre=jnp.asarray(np.asarray(cloud.points)[idx].mean(0)),
        gripper=Gripper([R1, 0.04], [R2, 0.06], [W, 0.03]),
    )


@pytest.fixture(scope="module")
def grasp(cands):
    pose = np.asarray(cands.pose)[0, 0, 0]
    return Grasp(pose=pose, sigma=0.01, z_c=0.01, width=0.05, n_grasped=5, gripper=(R1, R2, W),
                 index=(0, 0, 0), point_index=0, angle=0.0)


def test_point_reasons(cands):
    np.testing.assert_array_equal(viz.point_reasons(cands, 0), [0, 2, 1, 4, 3, 5])
    np.testing.assert_array_equal(viz.point_reasons(cands, 1), [2, 0, 1, 2, 3, 5])


def _area(poly):
    y, z = poly[:, 0], poly[:, 1]
    return 0.5 * (np.dot(y, np.roll(z, -1)) - np.dot(z, np.roll(y, -1)))


def test_gripper_outline_is_annulus_minus_shadow():
    poly = viz.gripper_outline(R1, R2, n_arc=400)
    rho = np.hypot(poly[:, 0], poly[:, 1])
    assert np.all(rho >= R1 - 1e-12) and np.all(rho <= R2 + 1e-12)
    inside_shadow = (np.abs(poly[:, 0]) < R1 - 1e-9) & (poly[:, 1] < -1e-9)
    assert not inside_shadow.any()
    h = math.sqrt(R2 ** 2 - R1 ** 2)
    shadow_in_annulus = R1 * h + R2 ** 2 * math.asin(R1 / R2) - math.pi * R1 ** 2 / 2
    expected = math.pi * (R2 ** 2 - R1 ** 2) - shadow_in_annulus
    assert _area(poly) == pytest.approx(expected, rel=1e-3)


def test_gripper_walls_span_the_width(grasp):
    q = viz.gripper_wall_quads(grasp.pose, R1, R2, W)
    local = (q.reshape(-1, 3) - grasp.pose[:3, 3]) @ grasp.pose[:3, :3]
    assert np.allclose(np.abs(local[:, 0]), W / 2, atol=1e-6)
    assert np.all(np.hypot(local[:, 1], local[:, 2]) <= R2 + 1e-6)


def _labels(fig):
    ax = fig.axes[0]
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_cloud_figure_and_atomic_png(tmp_path, cloud, cands, grasp):
    fig = viz.cloud_figure(cloud, cands, grasp)
    labels = _labels(fig)
    assert "ok (1)" in labels and "fingers_collide (1)" in labels and "too_few_slices (1)" in labels
    assert "sigma_s = 0.57 deg" in fig.axes[0].get_title()
    p = viz.save_png(fig, tmp_path / "figs" / "cloud.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
    assert [x.name for x in (tmp_path / "figs").iterdir()] == ["cloud.png"]
    fig1 = viz.cloud_figure(cloud, cands, g=1)
    assert "ok (1)" in _labels(fig1) and "corridor_collides (1)" in _labels(fig1)


def test_save_png_leaves_nothing_when_writing_fails(tmp_path, monkeypatch):
    fig = viz.reason_bar_figure({"ok": 1, "fingers_collide": 2})

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(fig, "savefig", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        viz.save_png(fig, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


def test_reason_bars(cands):
    fig = viz.reason_bar_figure(cands, g=0)
    ax = fig.axes[0]
    bars = {t.get_text(): p.get_width() for t, p in zip(ax.get_yticklabels(), ax.patches)}
    assert bars == {"ok": 1, "no_band_points": 4, "fingers_collide": 8, "corridor_collides": 1, "too_few_slices": 1,
                    "approach_below": 0, "hits_support": 0, "palm_collides": 0, "unreachable": 0,
                    "hits_neighbour": 0, "unbalanced": 0}
    table = {"n_ok": np.array([2, 3]), "n_fingers_collide": np.array([5, 5]), "n_no_band_points": np.array([0, 1])}
    ax2 = viz.reason_bar_figure(table).axes[0]
    assert [p.get_width() for p in ax2.patches] == [5, 1, 10]
    with pytest.raises(ValueError, match="reason counts"):
        viz.reason_bar_figure({"nothing": 1})


@pytest.fixture(scope="module")
def table():
    r1 = np.repeat([0.03, 0.04], 6)
    w = np.tile(np.repeat([0.02, 0.03, 0.05], 2), 2)
    step = np.tile([10.0, 30.0], 6)
    n_ok = np.arange(12)
    sigma = np.where(n_ok > 0, 1.0 / (1 + n_ok), np.nan)
    return {"r1": r1, "r2": r1 + 0.02, "w": w, "angle_step_deg": step, "n_ok": n_ok,
            "best_sigma_deg": sigma, "success": np.full(12, np.nan)}


def test_heatmap_cells(table):
    fig = viz.sweep_heatmap(table, "n_ok", x="w", y="r1", where={"angle_step_deg": 30})
    ax = fig.axes[0]
    grid = np.asarray(ax.images[0].get_array())
    np.testing.assert_array_equal(grid, [[1, 3, 5], [7, 9, 11]])
    assert [t.get_text() for t in ax.get_xticklabels()] == ["20", "30", "50"]
    assert ax.get_xlabel() == "w [mm]" and ax.get_ylabel() == "r1 [mm]"
    fig = viz.sweep_heatmap(table, "best_sigma_deg", x="angle_step_deg", y="r1", agg="min")
    grid = np.ma.filled(fig.axes[0].images[0].get_array(), np.nan)
    np.testing.assert_allclose(grid, [[1 / 5, 1 / 6], [1 / 11, 1 / 12]])


def test_heatmaps_skip_unverified_success(table):
    fig = viz.sweep_heatmaps(table, x="w", y="r1", where={"angle_step_deg": 10})
    assert len(fig.axes) == 4  # two heat maps and their colour bars; success is all NaN
    t2 = dict(table, success=(np.arange(12) % 2).astype(float))
    assert len(viz.sweep_heatmaps(t2, where={"angle_step_deg": 10}).axes) == 6
    with pytest.raises(KeyError, match="no column 'nope'"):
        viz.sweep_heatmap(table, "nope")


def test_plotly_figure(cloud, cands, grasp):
    fig = viz.plotly_figure(cloud, cands, grasp)
    names = [t.name for t in fig.data]
    assert names[:2] == ["cloud", "unseen"]
    assert "ok (1)" in names and "two-layer cylinder" in names and "approach" in names
    assert names[names.index("two-layer cylinder") + 1:][:7] == ["palm", "mount", "wrist", "L1", "L2", "R1", "R2"]
    mesh = next(t for t in fig.data if t.name == "two-layer cylinder")
    quads = viz.gripper_wall_quads(grasp.pose, R1, R2, W)
    assert len(mesh.x) == quads.shape[0] * 4 and len(mesh.i) == quads.shape[0] * 2
    assert "0.57 deg" in fig.layout.title.text


# ---------------------------------------------------------------------------------------------
# world frame, the simulated hand, HTML

RADIUS = 0.03  # the synthetic cylinder lying on the table: its top at z = 2 RADIUS


@pytest.fixture(scope="module")
def scene():
    """A lying cylinder seen by the synthetic camera (world: table z = 0, z up), its
    world-from-camera pose, and a top-down grasp over its middle built in the world (centre at
    the axis height, x along the cylinder, approach -z), expressed in the camera frame."""
    cloud, info = synthetic.cylinder(radius=RADIUS, length=0.15, camera=synthetic.Camera(width=60, height=45))
    Twc = np.linalg.inv(info.camera_from_world)
    Tw = np.eye(4)
    Tw[:3, 0] = np.asarray(info.axis) / np.linalg.norm(info.axis)
    Tw[:3, 2] = [0.0, 0.0, 1.0]
    Tw[:3, 1] = np.cross(Tw[:3, 2], Tw[:3, 0])
    Tw[:3, 3] = [0.0, 0.0, RADIUS]
    g = Grasp(pose=np.linalg.inv(Twc) @ Tw, sigma=0.01, z_c=0.03, width=0.06, n_grasped=5,
              gripper=(0.04, 0.06, 0.03), index=(0, 0, 0), point_index=0, angle=0.0)
    return cloud, Twc, g, Tw


def _trace(fig, name):
    t = next(t for t in fig.data if t.name == name)
    return np.stack([np.asarray(t.x, float), np.asarray(t.y, float), np.asarray(t.z, float)], 1)


def test_world_frame_table_is_horizontal_under_the_object(scene):
    cloud, Twc, g, _ = scene
    fig = viz.plotly_figure(cloud, grasp=g, world_pose=Twc)
    table, pts = _trace(fig, "table"), _trace(fig, "cloud")
    np.testing.assert_allclose(table[:, 2], 0.0, atol=1e-6)  # horizontal, at the support plane (world z = 0)
    assert pts[:, 2].min() > -1e-3 and pts[:, 2].max() == pytest.approx(2 * RADIUS, abs=2e-3)  # on the table
    assert (table[:, :2].min(0) < pts[:, :2].min(0)).all() and (table[:, :2].max(0) > pts[:, :2].max(0)).all()
    scene_ = fig.layout.scene
    assert (scene_.xaxis.title.text, scene_.zaxis.title.text) == ("x [m] (world)", "z [m] (world)")
    assert (scene_.camera.up.x, scene_.camera.up.y, scene_.camera.up.z) == (0, 0, 1)
    # an explicit table height; a cloud without a plane sits on the world's z = 0
    np.testing.assert_allclose(viz.table_patch(cloud, Twc, table_z=0.25)[:, 2], 0.25)
    bare = ObjectCloud.create(cloud.valid_points(), cloud.valid_normals())
    np.testing.assert_allclose(viz.table_patch(bare, Twc)[:, 2], 0.0)
    fig = viz.cloud_figure(cloud, grasp=g, world_pose=Twc)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m] (world)", "y [m] (world)", "z [m] (world)")
    assert {"table", "hand (simulated)", "two-layer cylinder"} <= set(_labels(fig))
    assert ax.get_zlim()[0] < 0.0 < 2 * RADIUS < ax.get_zlim()[1]
    with pytest.raises(InputError, match="world_pose"):
        viz.cloud_figure(cloud, world_pose=np.eye(3))


def test_the_hand_is_drawn_where_the_grasp_puts_it(scene):
    """The drawn solids are the simulated hand's (same names, same sizes), placed by the grasp
    pose: top-down, the palm box reaches down to its lowest pad (on the inner arc, below r1;
    ``HandGeometry.behind_shapes``) and up to r1 + t;
    the open fingers hang inside the annulus r1..r2 beside the centre; the wrist is behind the
    flange at palm_offset."""
    cloud, Twc, g, Tw = scene
    r1, r2, w = g.gripper
    hand = HandGeometry.from_gripper(g.gripper)
    meshes = {m.name: m.vertices for m in viz.hand_meshes(g, Twc)}
    assert list(meshes) == [s.name for s in hand.shapes("open")]
    c = Tw[:3, 3]
    palm = meshes["palm"] - c  # world: the approach is -z, so "behind" is up
    lowest = hand.behind_shapes()[0]
    assert palm[:, 2].min() == pytest.approx(lowest.centre[2] - lowest.size[2], abs=1e-9)
    assert palm[:, 2].min() < r1
    assert palm[:, 2].max() == pytest.approx(r1 + hand.thickness, abs=1e-9)
    local = palm @ Tw[:3, :3]
    assert np.abs(local[:, 0]).max() == pytest.approx(w / 2) and np.abs(local[:, 1]).max() == pytest.approx(
        hand.base_y + hand.pad_radius)
    for name in ("L1", "L2", "R1", "R2"):
        f = (meshes[name] - c) @ Tw[:3, :3]
        assert np.abs(f[:, 1]).min() >= r1 - 1e-9 and np.abs(f[:, 1]).max() <= r2 + 1e-9
        assert np.sign(f[:, 1]).min() == np.sign(f[:, 1]).max() == (1 if name[0] == "L" else -1)
    wrist = meshes["wrist"] - c
    assert wrist[:, 2].min() > hand.palm_offset - hand.behind_shapes()[2].size[0] - 1e-9
    assert wrist[:, 2].max() > hand.palm_offset
    # the figures draw exactly these: plotly's traces, matplotlib's drawn vertices
    fig = viz.plotly_figure(cloud, grasp=g, world_pose=Twc)
    np.testing.assert_allclose(_trace(fig, "palm"), meshes["palm"])
    drawn = viz.draw_grasp(viz._new_figure().add_subplot(projection="3d"), g, transform=Twc)
    assert all(np.isclose(drawn, v).all(1).any() for v in meshes["palm"])
    # the hand's options come from the simulation's settings: a thicker finger, a thicker palm
    thick = {m.name: m.vertices for m in viz.hand_meshes(g, Twc, hand=HandConfig(finger_thickness=0.9))}
    assert (thick["palm"] - c)[:, 2].max() == pytest.approx(r1 + 0.9 * (r2 - r1), abs=1e-9)


def test_save_html_is_self_contained_and_atomic(tmp_path, scene, monkeypatch):
    cloud, Twc, g, _ = scene
    fig = viz.plotly_figure(cloud, grasp=g, world_pose=Twc)
    p = viz.save_html(fig, tmp_path / "html" / "view.html")
    assert p == tmp_path / "html" / "view.html" and [x.name for x in p.parent.iterdir()] == ["view.html"]
    text = p.read_text()
    assert text.lstrip().lower().startswith("<!doctype html>") and "plotly.js v" in text  # the bundle, embedded
    assert p.stat().st_size > 1_000_000
    assert not re.search(r"<script[^>]*\bsrc\s*=", text)  # nothing fetched
    for name in ("cloud", "table", "palm", "wrist", "L1", "approach"):
        assert f'"name":"{name}"' in text
    with pytest.raises(TypeError, match="plotly Figure"):
        viz.save_html(viz.reason_bar_figure({"ok": 1}), tmp_path / "x.html")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(type(fig), "write_html", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        viz.save_html(fig, tmp_path / "html" / "again.html")
    assert [x.name for x in p.parent.iterdir()] == ["view.html"]


def test_camera_frame_without_world_pose(cloud, cands, grasp):
    """Without a world pose: the camera frame, upright (image up = -y vertical), no table."""
    fig = viz.cloud_figure(cloud, cands, grasp)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == (
        "x [m] (camera)", "z [m] (camera, depth)", "-y [m] (camera, up)")
    assert "table" not in _labels(fig) and "hand (simulated)" in _labels(fig)
    drawn = viz.draw_cloud(viz._new_figure().add_subplot(projection="3d"), cloud, legend=False, show_unseen=False,
                           transform=viz._CAMERA_UPRIGHT)
    p = cloud.valid_points()
    np.testing.assert_allclose(drawn, np.stack([p[:, 0], p[:, 2], -p[:, 1]], 1), atol=1e-12)
    pf = viz.plotly_figure(cloud, cands, grasp)
    np.testing.assert_allclose(_trace(pf, "cloud"), p, atol=1e-12)  # plotly keeps the camera coordinates
    up = pf.layout.scene.camera.up
    assert (up.x, up.y, up.z) == (0, -1, 0) and pf.layout.scene.zaxis.title.text == "z [m] (camera, depth)"
    assert "table" not in [t.name for t in pf.data]
    eye = pf.layout.scene.camera.eye
    assert eye.z < 0 and eye.y < 0  # from behind the camera, above

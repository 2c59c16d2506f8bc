"""The batched kernel against the NumPy/SciPy reference, analytic cases, and compile behaviour."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from jaxgrasp import kernel, reference, synthetic
from jaxgrasp.errors import InputError
from jaxgrasp.types import Gripper, ObjectCloud, Reason, Search

RTOL = 1e-5  # relative agreement of z_c and sigma (float64 on both sides)
ATOL_M = 1e-9  # [m] absolute floor for lengths near zero
ATOL_RAD = 1e-7  # [rad] absolute floor for sigma near zero
N_TEST = 1400  # points and unseen points per test cloud (pads to 1536 each)
CAP = 1536 * 2 + 1  # neighbour capacity covering every point of such a cloud


def _clouds():
    """Varied synthetic clouds: cylinders of several radii, boxes, cones, spheres, a noisy one."""
    yield "cylinder_r2", synthetic.cylinder(radius=0.02, length=0.16)[0]
    yield "cylinder_r35", synthetic.cylinder(radius=0.035, length=0.2, yaw_deg=30.0)[0]
    yield "standing_cyl", synthetic.cylinder(radius=0.03, length=0.12, standing=True)[0]
    yield "box", synthetic.box(size=(0.08, 0.05, 0.06), yaw_deg=20.0)[0]
    yield "cone", synthetic.cone(radius=0.04, height=0.12)[0]
    yield "sphere", synthetic.sphere(radius=0.035)[0]
    yield "noisy_bottle", synthetic.bottle(noise=0.002, seed=3)[0]


def _compare(kc, rc, where: str, check_sigma_everywhere: bool):
    kr, rr = np.asarray(kc.reason), np.asarray(rc.reason)
    bad = np.argwhere(kr != rr)
    assert bad.size == 0, f"{where}: reasons differ at {bad[:5].tolist()}: kernel {kr[tuple(bad[0])]} ref {rr[tuple(bad[0])]}"
    for f in ("collide_fingers", "collide_corridor", "n_grasped"):
        np.testing.assert_array_equal(np.asarray(getattr(kc, f)), np.asarray(getattr(rc, f)), err_msg=f"{where}: {f}")
    np.testing.assert_allclose(np.asarray(kc.z_c), rc.z_c, rtol=RTOL, atol=ATOL_M, err_msg=f"{where}: z_c")
    np.testing.assert_allclose(np.asarray(kc.width), rc.width, rtol=RTOL, atol=ATOL_M, err_msg=f"{where}: width")
    np.testing.assert_allclose(np.asarray(kc.axis), rc.axis, atol=1e-9, err_msg=f"{where}: axis")
    np.testing.assert_allclose(np.asarray(kc.centre), rc.centre, rtol=RTOL, atol=ATOL_M, err_msg=f"{where}: centre")
    ks, rs = np.asarray(kc.sigma), np.asarray(rc.sigma)
    if check_sigma_everywhere:
        np.testing.assert_allclose(ks, rs, rtol=RTOL, atol=ATOL_RAD, err_msg=f"{where}: sigma")
    else:
        scored = np.isfinite(ks)
        # sigma is computed exactly where the candidate could be selected, and equals the reference
        np.testing.assert_array_equal(scored, np.isin(kr, [Reason.OK, Reason.UNBALANCED])
                                          | (np.isfinite(rs) & np.isin(kr, [Reason.OK, Reason.TOO_FEW_SLICES])))
        np.testing.assert_allclose(ks[scored], rs[scored], rtol=RTOL, atol=ATOL_RAD, err_msg=f"{where}: sigma")


@pytest.fixture(scope="module")
def x64():
    with jax.enable_x64(True):
        yield


@pytest.fixture(params=["xla", "fused"])
def passes(request, monkeypatch):
    """First contact and collisions by XLA passes (the CPU's own) or by the fused Pallas kernel
    (a GPU's; here in Pallas' interpreter)."""
    for backend in ("cpu", "gpu"):  # (on a GPU this picks Triton or XLA passes)
        monkeypatch.setitem(kernel.FUSED, backend, 64 if request.param == "fused" else 0)
    monkeypatch.setattr(kernel, "_PLANS", {})
    return request.param


def test_kernel_equals_reference_on_varied_clouds(x64, passes):
    """>= 200 random candidates per setting over seven clouds, two grippers, float64, with
    either implementation of the first-contact and collision passes."""
    rng = np.random.default_rng(7)
    grippers = Gripper(np.array([0.03, 0.045]), np.array([0.042, 0.06]), np.array([0.02, 0.035]))
    total = 0
    reasons = set()
    for name, cloud32 in _clouds():
        # Same sizes for every cloud (and a fixed neighbour capacity): one compile per setting.
        p, n, u = cloud32.valid_points(), cloud32.valid_normals(), cloud32.valid_unseen()
        keep = rng.choice(len(p), size=min(len(p), N_TEST), replace=False)
        ukeep = rng.choice(len(u), size=min(len(u), N_TEST), replace=False)
        cloud = ObjectCloud.create(
            np.asarray(p[keep], np.float64), np.asarray(n[keep], np.float64), np.asarray(u[ukeep], np.float64)
        )
        idx = rng.choice(cloud.num_points, size=4, replace=False)
        for search in (
            Search.from_degrees(20.0, slice_step=0.003, score_all=True, neighbour_capacity=CAP),
            Search.from_degrees(30.0, slice_step=0.002, unseen_in_centre=False, corridor=False, neighbour_capacity=CAP),
        ):
            kc = kernel.evaluate(cloud, grippers, search, indices=idx)
            rc = reference.evaluate(cloud, grippers, search, indices=idx)
            assert kc.shape == (2, 4, search.num_angles)
            assert all(bool(p.fused_tile) == (passes == "fused") for p in kernel._PLANS.values())
            _compare(kc, rc, f"{name} {search}", search.score_all)
            total += kc.size
            reasons |= set(np.unique(np.asarray(kc.reason)).tolist())
    assert total >= 200
    # the comparison covered feasible and rejected candidates of several kinds
    assert {Reason.OK, Reason.FINGERS_COLLIDE} <= reasons


def test_kernel_equals_reference_adversarial(x64):
    """Tiny clouds where the fallback axis, too few slices and missing band points occur."""
    rng = np.random.default_rng(1)
    # a flat strip narrower than one slice: too few slices; isolated far points: fallback axis
    pts = np.concatenate([
        np.c_[rng.uniform(-0.001, 0.001, 40), rng.uniform(-0.02, 0.02, 40), np.zeros(40)],
        np.array([[0.3, 0.3, 0.0], [-0.3, 0.2, 0.01]]),
    ])
    nrm = np.tile([0.0, 0.0, -1.0], (len(pts), 1))
    cloud = ObjectCloud.create(pts + [0, 0, 0.5], nrm)
    g = Gripper(0.01, 0.02, 0.01)
    s = Search.from_degrees(45.0, slice_step=0.002, score_all=True)
    kc = kernel.evaluate(cloud, g, s)
    rc = reference.evaluate(cloud, g, s)
    n = cloud.num_points
    kr = np.asarray(kc.reason)
    np.testing.assert_array_equal(kr[:, n:], Reason.PADDING)
    sub = kernel._head(kc, n)
    _compare(sub, rc, "adversarial", True)
    assert Reason.TOO_FEW_SLICES in set(kr.ravel().tolist())


def test_all_points_centre_equals_hull_centre(x64):
    """ALGORITHM.md 4: the kernel's all-points first contact equals the hull-vertex centre."""
    cloud, _ = synthetic.cone(radius=0.04, height=0.12)
    s = Search.from_degrees(30.0)
    idx = np.arange(0, cloud.num_points, max(1, cloud.num_points // 6))[:6]
    kc = kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), s, indices=idx)
    rc = reference.evaluate(cloud, (0.04, 0.05, 0.03), s, indices=idx, centre="hull")
    np.testing.assert_allclose(np.asarray(kc.z_c), rc.z_c, rtol=1e-5, atol=1e-6)


def _most_parallel(c, direction, g=0):
    ax = np.abs(np.asarray(c.axis)[g] @ direction)  # (M, K)
    return ax


def test_lying_cylinder_side_grasp_parallel_axis():
    """The paper's geometry without the table (its plane dropped: ALGORITHM.md 6b would put the
    fingers below it; tests/test_support.py covers that)."""
    cloud, info = synthetic.cylinder(radius=0.03, length=0.2)
    cloud = ObjectCloud.create(cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen())
    # camera-facing points near the middle of the cylinder
    p, n = cloud.valid_points(), cloud.valid_normals()
    along = (p - info.centre) @ info.axis
    facing = -(n * p / np.linalg.norm(p, axis=1, keepdims=True)).sum(1)
    idx = np.argsort(-(facing - 10 * np.abs(along)))[:8]
    c = kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), Search.from_degrees(10.0), indices=idx)
    par = np.abs(np.asarray(c.axis)[0] @ info.axis)
    best_k = np.argmax(par, axis=1)
    reasons = np.asarray(c.reason)[0, np.arange(len(idx)), best_k]
    sig = np.asarray(c.sigma)[0, np.arange(len(idx)), best_k]
    assert np.all(reasons == Reason.OK), reasons
    assert np.all(sig < math.radians(3.0)), np.degrees(sig)
    perp = np.argmin(par, axis=1)
    assert np.all(np.asarray(c.reason)[0, np.arange(len(idx)), perp] == Reason.FINGERS_COLLIDE)


def test_wide_box_rejected_by_fingers():
    cloud, info = synthetic.box(size=(0.14, 0.14, 0.06))
    n = cloud.valid_normals()
    up = info.pose[:3, 2]
    top = np.nonzero(n @ up > 0.99)[0][:10]
    assert top.size == 10
    c = kernel.evaluate(cloud, Gripper(0.03, 0.04, 0.02), Search.from_degrees(15.0), indices=top)
    assert np.all(np.asarray(c.reason) == Reason.FINGERS_COLLIDE)


def test_cone_scores_twice_half_angle():
    radius, height = 0.04, 0.12
    cloud, info = synthetic.cone(radius=radius, height=height)
    half = math.atan(radius / height)
    p = cloud.valid_points()
    along = (p - info.centre) @ info.axis
    idx = np.argsort(np.abs(along - height * 0.4))[:20]
    s = Search.from_degrees(5.0, slice_step=0.002, corridor=False, score_all=True)
    c = kernel.evaluate(cloud, Gripper(0.045, 0.06, 0.03), s, indices=idx)
    par = np.abs(np.asarray(c.axis)[0] @ info.axis)
    best_k = np.argmax(par, axis=1)
    sig = np.asarray(c.sigma)[0, np.arange(len(idx)), best_k]
    ok = np.isfinite(sig)
    assert ok.sum() >= 10
    np.testing.assert_allclose(np.median(sig[ok]), 2 * half, rtol=0.15)


def test_another_gripper_does_not_recompile():
    cloud, _ = synthetic.sphere(radius=0.03)
    s = Search.from_degrees(30.0)
    idx = np.arange(16)
    before = kernel.evaluate_planned._cache_size()
    kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), s, indices=idx)
    mid = kernel.evaluate_planned._cache_size()
    a = kernel.evaluate(cloud, Gripper(0.035, 0.048, 0.028), s, indices=idx)
    b = kernel.evaluate(cloud, Gripper(0.041, 0.051, 0.029), s, indices=idx)
    # one compile (a GPU plan compiles a second time on the first call: the survivor capacity
    # is then sized from what that call needed)
    assert mid == before + 1 or (jax.default_backend() != "cpu" and mid == before + 2)
    assert kernel.evaluate_planned._cache_size() == mid, "a gripper of the same shape recompiled"
    assert not np.array_equal(np.asarray(a.z_c), np.asarray(b.z_c))


def test_reused_plan_too_small_for_a_new_cloud_is_replanned(monkeypatch):
    """A plan is reused without counting; when a new cloud of the same shapes needs more room
    the kernel says so and the call is repeated with a larger plan: results as from scratch.
    (Counted capacities, as on a GPU: the CPU default takes the whole cloud, see the next test.)"""
    from jaxgrasp import plans

    monkeypatch.setattr(plans, "CPU_WHOLE_CLOUD", False)
    s = Search.from_degrees(10.0)
    g = Gripper(0.04, 0.055, 0.03)
    base, _ = synthetic.cylinder(radius=0.03, length=0.16)

    def cloud_of(scale, n=2000):  # same point counts, so same padded shapes; denser when smaller
        p, nrm, u = base.valid_points()[:n], base.valid_normals()[:n], base.valid_unseen()[:n]
        ctr = p.mean(0)
        return ObjectCloud.create(ctr + (p - ctr) * scale, nrm, ctr + (u - ctr) * scale)

    sparse, dense = cloud_of(4.0), cloud_of(0.5)
    assert sparse.points.shape == dense.points.shape and sparse.unseen.shape == dense.unseen.shape
    idx = np.arange(0, 2000, 60)
    kernel._PLANS.clear()
    kernel.evaluate(sparse, g, s, indices=idx)
    (key, small), = kernel._PLANS.items()
    reused = kernel.evaluate(dense, g, s, indices=idx)
    assert kernel._PLANS[key].capacity > small.capacity, "the dense cloud should need a larger plan"
    kernel._PLANS.clear()
    fresh = kernel.evaluate(dense, g, s, indices=idx)
    assert kernel._PLANS[key].capacity <= small.capacity * 2  # planned from its own counts
    for f in ("reason", "collide_fingers", "collide_corridor", "n_grasped"):
        np.testing.assert_array_equal(np.asarray(getattr(reused, f)), np.asarray(getattr(fresh, f)), err_msg=f)
    np.testing.assert_allclose(np.asarray(reused.z_c), np.asarray(fresh.z_c), rtol=1e-6, atol=1e-7)


def test_cpu_plans_take_the_whole_cloud_without_counting(monkeypatch):
    """plans.CPU_WHOLE_CLOUD: the CPU plan's capacities are the whole cloud (no counting pass),
    with the same candidates as counted capacities."""
    from jaxgrasp import plans

    cloud, _ = synthetic.cylinder(radius=0.03, length=0.6)  # long: a group's neighbourhood is a part of it
    s, g = Search.from_degrees(20.0), Gripper(0.04, 0.055, 0.03)
    idx = np.arange(0, cloud.num_points, 37)
    kernel._PLANS.clear()
    counted = []
    monkeypatch.setattr(kernel, "_both_counts", lambda *a, **k: counted.append(1) or np.zeros((1, 2), int))
    whole = kernel.evaluate(cloud, g, s, indices=idx)
    (plan,) = kernel._PLANS.values()
    assert not counted and plan.capacity == plan.inner_capacity >= plans.points_capacity(cloud)
    monkeypatch.undo()
    monkeypatch.setattr(plans, "CPU_WHOLE_CLOUD", False)
    kernel._PLANS.clear()
    ref = kernel.evaluate(cloud, g, s, indices=idx)
    (small,) = kernel._PLANS.values()
    assert small.capacity < plan.capacity
    for f in ("reason", "n_grasped", "sigma", "z_c"):
        np.testing.assert_array_equal(np.asarray(getattr(whole, f)), np.asarray(getattr(ref, f)), err_msg=f)
    kernel._PLANS.clear()


def test_sweep_of_grippers_equals_single_calls():
    cloud, _ = synthetic.cone(radius=0.04, height=0.1)
    s = Search.from_degrees(20.0, score_all=True)
    idx = np.arange(0, cloud.num_points, 97)[:12]
    gs = Gripper(np.array([0.03, 0.04, 0.05]), np.array([0.04, 0.05, 0.065]), np.array([0.02, 0.03, 0.025]))
    all_ = kernel.evaluate(cloud, gs, s, indices=idx)
    for gi in range(3):
        one = kernel.evaluate(cloud, gs[gi], s, indices=idx)
        np.testing.assert_array_equal(np.asarray(one.reason)[0], np.asarray(all_.reason)[gi])
        np.testing.assert_allclose(np.asarray(one.sigma)[0], np.asarray(all_.sigma)[gi], rtol=1e-5, atol=1e-6)


def test_default_indices_cover_every_point_with_padding():
    cloud, _ = synthetic.sphere(radius=0.03)
    c = kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), Search.from_degrees(45.0))
    r = np.asarray(c.reason)
    assert r.shape[1] == cloud.points.shape[0]
    np.testing.assert_array_equal(r[0, cloud.num_points:], Reason.PADDING)
    assert np.all(r[0, : cloud.num_points] != Reason.PADDING)
    np.testing.assert_array_equal(np.asarray(c.point_index), np.arange(cloud.points.shape[0]))
    pose = np.asarray(c.pose)[0, 0, 0]
    np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-5)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(indices=np.array([0, 10**6])), "indices"),
        (dict(indices=np.array([0.5])), "indices"),
        (dict(search=Search(max_slices=1)), "Search.max_slices"),
    ],
)
def test_evaluate_bad_input_names_field(kwargs, field):
    cloud, _ = synthetic.sphere(radius=0.03)
    with pytest.raises(InputError, match=field.replace(".", r"\.")):
        kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), **kwargs)


@pytest.mark.parametrize("depth", [0.045, 0.079, 0.085])
def test_pruning_is_exact_for_points_below_the_grasp_point(x64, depth):
    """A plate seen from above and a second plate ``depth`` below it (inside and beyond the
    r1 + r2 depth bound of the pruning): kernel and (unpruned) reference agree."""
    rng = np.random.default_rng(int(depth * 1e4))
    top = np.c_[rng.uniform(-0.06, 0.06, (300, 2)), np.zeros(300)]
    low = np.c_[rng.uniform(-0.06, 0.06, (300, 2)), np.full(300, -depth)]
    pts = np.concatenate([top, low]) + [0.0, 0.0, -0.5]  # camera at the origin, looking down -z
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    cloud = ObjectCloud.create(pts, nrm)
    g = Gripper(0.03, 0.05, 0.03)
    s = Search.from_degrees(30.0, score_all=True)
    idx = np.arange(0, 300, 37)
    kc = kernel.evaluate(cloud, g, s, indices=idx)
    rc = reference.evaluate(cloud, g, s, indices=idx)
    _compare(kc, rc, f"plates {depth}", True)
    expect = Reason.FINGERS_COLLIDE if depth < 0.05 else None
    if expect is not None:
        assert (np.asarray(kc.reason) == expect).any()


@pytest.mark.parametrize("field, value", [("max_slices", 2), ("neighbour_capacity", 10)])
def test_static_caps_too_small_name_the_field(field, value):
    cloud, _ = synthetic.sphere(radius=0.03)
    s = Search(**{field: value})
    with pytest.raises(InputError, match=rf"Search\.{field}: {value} is fewer than .*valid: >= \d+ or None"):
        kernel.evaluate(cloud, Gripper(0.04, 0.05, 0.03), s, indices=np.arange(4))


def test_gpu_plan_equals_cpu_plan(x64):
    """The GPU plan (dense slices, scoring in static batches up to a survivor capacity,
    per-angle capacities sized from a first call; also with static unrolled tile loops), run
    here on the CPU, gives the CPU plan's candidates; a survivor capacity that is too small is
    reported."""
    cloud, _ = synthetic.bottle(noise=0.001, seed=5)
    g = Gripper(np.array([0.03, 0.04]), np.array([0.045, 0.055]), np.array([0.03, 0.02]))
    s = Search.from_degrees(30.0, slice_step=0.003)
    idx = np.arange(0, cloud.num_points, max(1, cloud.num_points // 96))[:96].astype(np.int32)
    want = kernel.evaluate(cloud, g, s, indices=idx)
    group = kernel.group_size("gpu")
    cnt = kernel._both_counts(cloud, g, s, idx, np.ones(idx.shape, bool), group).max(axis=0)
    plan = kernel.plan_sizes(cloud, g, s, len(idx), int(cnt[0]), group, backend="gpu", max_inner=int(cnt[1]))
    assert not plan.scatter_slices and plan.groups_per_chunk > 1
    assert plan.score_capacity >= 2 * len(idx) * s.num_angles  # first plan: every candidate
    ii, mm = kernel._pad_to(idx, np.ones(idx.shape, bool), plan.chunk)
    first, need = kernel.evaluate_planned(cloud, g, ii, mm, s, plan)
    need = [int(x) for x in np.asarray(need)]
    assert kernel._fits(plan, need) and 0 < need[4] < plan.score_capacity
    assert need[2] <= need[0] and need[3] <= need[1]  # per-angle lists are parts of the group's
    tight = kernel.plan_sizes(cloud, g, s, len(idx), int(cnt[0]), group, backend="gpu", max_inner=int(cnt[1]),
                              max_angle=(need[2], need[3]), max_survivors=need[4])
    assert tight.score_capacity < plan.score_capacity and tight.angle_caps() <= plan.angle_caps()
    second, need2 = kernel.evaluate_planned(cloud, g, ii, mm, s, tight)
    assert kernel._fits(tight, [int(x) for x in np.asarray(need2)])
    unrolled, _ = kernel.evaluate_planned(cloud, g, ii, mm, s, tight._replace(dynamic_tiles=not tight.dynamic_tiles))
    for got in (first, second, unrolled):
        got = kernel._head(got, len(idx))
        for f in ("reason", "collide_fingers", "collide_corridor", "n_grasped"):
            np.testing.assert_array_equal(np.asarray(getattr(got, f)), np.asarray(getattr(want, f)), err_msg=f)
        for f in ("z_c", "sigma", "width"):
            np.testing.assert_allclose(np.asarray(getattr(got, f)), np.asarray(getattr(want, f)), rtol=1e-9, atol=1e-12, err_msg=f)
    small = tight._replace(score_batch=8, score_capacity=16)  # fewer than the survivors
    _, need3 = kernel.evaluate_planned(cloud, g, ii, mm, s, small)
    need3 = [int(x) for x in np.asarray(need3)]
    assert need3 == need and not kernel._fits(small, need3)

"""hits_neighbour (jaxgrasp.neighbours, ALGORITHM.md 6d): the hand against the other objects of a
scene, kernel = reference."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import geometry, kernel, neighbours, reference, select, synthetic
from jaxgrasp.errors import InputError
from jaxgrasp.neighbours import Obstacles
from jaxgrasp.rules import Reason
from jaxgrasp.sweep import count_compiles
from jaxgrasp.types import Gripper, ObjectCloud, Search

GRIPPER = Gripper(0.04, 0.06, 0.05)
SEARCH = Search.from_degrees(20.0)


@pytest.fixture(scope="module")
def can():
    """A standing can (radius 3 cm) seen by the synthetic camera, with its table plane."""
    cloud, info = synthetic.cylinder(radius=0.03, length=0.12, standing=True)
    return cloud


def _horizontal(v, plane):
    m = np.asarray(plane[:3], np.float64)
    h = np.asarray(v, np.float64) - (np.asarray(v, np.float64) @ m) * m
    return h / np.linalg.norm(h)


def _shifted(cloud: ObjectCloud, offset) -> np.ndarray:
    """A copy of the object (its seen and unseen points) moved by ``offset (3,)`` [m]."""
    return np.concatenate([cloud.valid_points(), cloud.valid_unseen()]).astype(np.float64) + offset


def test_in_hand_path_regions():
    r2, w, rw, c = 0.06, 0.05, 0.038, 0.0
    pts = np.array([
        [0.0, 0.0, 0.0],      # the centre: between the fingers
        [0.0, 0.055, -0.01],  # at a finger
        [0.0, 0.0, -0.059],   # the bottom of the disc
        [0.0, 0.0, -0.061],   # below it
        [0.0, 0.059, 0.5],    # high above, in the slab: the approach
        [0.026, 0.0, 0.0],    # beside the slab (w/2 = 0.025), below the wrist column
        [0.03, 0.0, 0.07],    # beside the slab, in the wrist column (r2 up)
        [0.03, 0.03, 0.07],   # beside the slab, outside the column's radius
        [0.0, 0.061, 0.0],    # beyond r2 across
    ])
    got = geometry.in_hand_path(pts[:, 0], pts[:, 1], pts[:, 2], r2, w, rw, c, xp=np)
    assert got.tolist() == [True, True, True, False, True, False, True, False, False]
    # the clearance grows every region
    grown = geometry.in_hand_path(pts[:, 0], pts[:, 1], pts[:, 2], r2, w, rw, 0.005, xp=np)
    assert grown[[3, 5, 8]].all()


def test_a_neighbour_in_the_hand_path_rejects_the_best_grasp(can):
    free = kernel.evaluate(can, GRIPPER, SEARCH)
    best = select.best(free, search=SEARCH)
    assert best is not None
    y = _horizontal(best.pose[:3, 1], can.plane)
    # a second can whose surface is 1.5 cm from the target's, on the closing side of the best grasp
    near = _shifted(can, y * (2 * 0.03 + 0.015))
    cands = kernel.evaluate(can, GRIPPER, SEARCH, obstacles=near)
    g, m, k = best.index
    assert int(cands.reason[g, m, k]) == Reason.HITS_NEIGHBOUR
    r_free, r_now = np.asarray(free.reason), np.asarray(cands.reason)
    changed = r_free != r_now
    assert changed.any() and (r_free[changed] == Reason.OK).all() and (r_now[changed] == Reason.HITS_NEIGHBOUR).all()
    assert (r_now == Reason.OK).any()  # grasps from the other side are still free
    other = select.best(cands, search=SEARCH)
    assert other is not None and other.index != best.index
    assert cands.counts()["hits_neighbour"] == int(changed.sum())
    # the same neighbour 1 m away changes nothing
    far = kernel.evaluate(can, GRIPPER, SEARCH, obstacles=_shifted(can, y * 1.0))
    np.testing.assert_array_equal(np.asarray(far.reason), r_free)
    # no obstacles: the same as none given
    none = kernel.evaluate(can, GRIPPER, SEARCH, obstacles=np.zeros((0, 3)))
    np.testing.assert_array_equal(np.asarray(none.reason), r_free)


def test_kernel_equals_reference_in_clutter(can):
    rng = np.random.default_rng(3)
    idx = rng.choice(can.num_points, size=24, replace=False)
    plane = np.asarray(can.plane, np.float64)
    up = plane[:3]
    side = _horizontal(np.cross(up, [1.0, 0.0, 0.0]), plane)
    other = _horizontal(np.cross(up, side), plane)
    # two neighbours: one 1 cm from the can (touching the hand on that side), one 5 cm away
    obstacles = Obstacles.create(np.concatenate([_shifted(can, side * 0.07), _shifted(can, -other * 0.11)]),
                                 ids=np.repeat([1, 2], [can.num_points + can.num_unseen] * 2))
    grippers = Gripper(np.array([0.035, 0.04]), np.array([0.05, 0.06]), np.array([0.04, 0.05]))
    with jax.enable_x64(True):
        c64 = ObjectCloud.create(can.valid_points().astype(np.float64), can.valid_normals().astype(np.float64),
                                 can.valid_unseen().astype(np.float64), plane=plane)
        kc = kernel.evaluate(c64, grippers, SEARCH, indices=idx, obstacles=obstacles)
        rc = reference.evaluate(c64, grippers, SEARCH, indices=idx, obstacles=obstacles)
    kr = np.asarray(kc.reason)
    np.testing.assert_array_equal(kr, rc.reason)
    assert (kr == Reason.HITS_NEIGHBOUR).any() and (kr == Reason.OK).any()


def test_a_gripper_sweep_does_not_recompile_the_neighbour_test(can):
    near = _shifted(can, np.array([0.07, 0.0, 0.0]))
    kernel.evaluate(can, GRIPPER, SEARCH, obstacles=near)
    with count_compiles() as n:
        for r1 in (0.036, 0.042):
            kernel.evaluate(can, Gripper(r1, r1 + 0.02, 0.05), SEARCH, obstacles=near)
    assert n.count == 0


def test_obstacles_create_validates():
    spaced = np.arange(15.0).reshape(5, 3) * 0.01
    o = Obstacles.create(spaced, ids=np.array([1, 1, 2, 2, 2]))
    assert o.num_points == 5 and o.points.shape[0] >= 5 and (o.ids[5:] == -1).all()
    # thinning: one point per 4 mm cube and object, the first one kept
    near = np.array([[0.0, 0.0, 0.0], [0.001, 0.001, 0.0], [0.001, 0.0, 0.001], [0.02, 0.0, 0.0]]) + 0.0005
    t = Obstacles.create(near, ids=np.array([0, 0, 1, 0]))
    np.testing.assert_allclose(t.valid_points(), near[[0, 2, 3]])
    assert t.ids[t.mask].tolist() == [0, 1, 0]
    assert Obstacles.create(near, voxel=0).num_points == 4
    with pytest.raises(InputError, match=r"voxel: must lie in \[0, 0.05\]"):
        Obstacles.create(near, voxel=-1.0)
    assert Obstacles.create(np.zeros((0, 3))).num_points == 0
    with pytest.raises(InputError, match=r"Obstacles.points: expected shape \(n, 3\)"):
        Obstacles.create(np.ones((4, 2)))
    with pytest.raises(InputError, match="non-finite"):
        Obstacles.create(np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(InputError, match="Obstacles.ids"):
        Obstacles.create(np.ones((3, 3)), ids=np.array([0, 1]))
    with pytest.raises(InputError, match="Obstacles.ids"):
        Obstacles.create(np.ones((2, 3)), ids=np.array([0, -2]))


def test_hits_pads_feasible_and_obstacles(can):
    c = kernel.evaluate(can, GRIPPER, SEARCH)
    flat = np.flatnonzero(np.asarray(c.reason).ravel() == Reason.OK)
    big = _shifted(can, np.array([0.065, 0.0, 0.0]))
    assert big.shape[0] > neighbours.BLOCK  # several blocks of obstacle points
    got = neighbours.hits(c, big, SEARCH, flat[:7])
    want = [reference.neighbour_hit(np.asarray(c.centre).reshape(-1, 3)[f], np.asarray(c.axis).reshape(-1, 3)[f],
                                    np.asarray(c.normal)[(f % (c.shape[1] * c.shape[2])) // c.shape[2]],
                                    0.06, 0.05, big, SEARCH) for f in flat[:7]]
    assert got.tolist() == want


@pytest.mark.parametrize("pruned", [True, False])
def test_apply_many_equals_apply_per_object(can, pruned, monkeypatch):
    """Every object's obstacle test in one vmapped call gives the reasons of one apply per object:
    obstacle sets of different sizes (one over a block), a None set, and an object whose
    candidates are all infeasible (nothing to test), in any order; with the pruned test (the
    CPU's) and the dense one (a GPU's: :data:`jaxgrasp.neighbours.PRUNED`), the same reasons."""
    monkeypatch.setitem(neighbours.PRUNED, jax.default_backend(), pruned)
    lying = synthetic.cylinder(radius=0.02, length=0.15)[0]
    from jaxgrasp.sources import grasp_indices

    a = kernel.evaluate(can, GRIPPER, SEARCH, grasp_indices(can, 60))
    b = kernel.evaluate(lying, GRIPPER, SEARCH, grasp_indices(lying, 60))
    none_ok = dataclasses.replace(a, reason=jnp.full_like(a.reason, int(Reason.FINGERS_COLLIDE)))
    big = _shifted(can, np.array([0.065, 0.0, 0.0]))
    small = _shifted(lying, np.array([0.0, 0.045, 0.0]))[:300]
    assert big.shape[0] > neighbours.BLOCK > small.shape[0]
    cands, obs = [a, b, none_ok, a], [big, small, big, None]
    got = neighbours.apply_many(cands, obs, SEARCH)
    for c, o, g in zip(cands, obs, got):
        want = c if o is None else neighbours.apply(c, o, SEARCH)
        np.testing.assert_array_equal(np.asarray(g.reason), np.asarray(want.reason))
        if o is not None:  # and the other test's
            monkeypatch.setitem(neighbours.PRUNED, jax.default_backend(), not pruned)
            np.testing.assert_array_equal(np.asarray(neighbours.apply(c, o, SEARCH).reason), np.asarray(want.reason))
            monkeypatch.setitem(neighbours.PRUNED, jax.default_backend(), pruned)
    assert (np.asarray(got[0].reason) == Reason.HITS_NEIGHBOUR).any()
    assert (np.asarray(got[1].reason) == Reason.HITS_NEIGHBOUR).any()
    assert got[3] is a and got[2].reason is none_ok.reason
    with pytest.raises(InputError, match="obstacles: expected one obstacle set per candidate set"):
        neighbours.apply_many(cands, obs[:2], SEARCH)


def test_evaluate_objects_equals_one_call_per_object(can, monkeypatch):
    """Every object in one call (the object axis vmapped, as on a GPU) gives the reasons of one
    evaluate call per object, obstacles included; here with the fused Pallas kernels of the GPU
    path (in Pallas' interpreter on a CPU; the XLA passes: the test below). So does the CPU's
    default, one evaluate call per object (kernel.OBJECT_BATCH)."""
    from jaxgrasp.sources import grasp_indices

    for backend in ("cpu", "gpu"):
        monkeypatch.setitem(kernel.FUSED, backend, 64)
    monkeypatch.setattr(kernel, "_PLANS", {})
    lying = synthetic.cylinder(radius=0.02, length=0.15)[0]
    s = Search.from_degrees(30.0)
    obstacles = [_shifted(lying, 0.0), None]
    ones = [kernel.evaluate(cloud, GRIPPER, s, grasp_indices(cloud, 40), obstacles=obs)
            for cloud, obs in zip([can, lying], obstacles)]
    for batch in (True, False):
        monkeypatch.setitem(kernel.OBJECT_BATCH, "cpu", batch)
        groups = []
        real = kernel._evaluate_group
        monkeypatch.setattr(kernel, "_evaluate_group", lambda padded, *a: groups.append(len(padded)) or real(padded, *a))
        outs = kernel.evaluate_objects([can, lying], GRIPPER, s, 40, obstacles=obstacles)
        assert bool(groups) == batch
        assert all(p.fused_tile for p in kernel._PLANS.values())
        for one, got in zip(ones, outs):
            assert got.shape == one.shape
            np.testing.assert_array_equal(np.asarray(got.reason), np.asarray(one.reason))
            np.testing.assert_allclose(np.asarray(got.z_c), np.asarray(one.z_c), atol=1e-5, equal_nan=True)
    assert (np.asarray(outs[0].reason) == Reason.HITS_NEIGHBOUR).any()
    with pytest.raises(InputError, match="obstacles: expected one obstacle set per cloud"):
        kernel.evaluate_objects([can, lying], GRIPPER, s, 40, obstacles=[None])


def test_evaluate_objects_groups_by_padded_size(can, monkeypatch):
    """Where objects are vmapped (a GPU; here forced on the CPU's XLA passes) they are padded per
    size bucket, not all to the largest: one vmapped call per bucket (two objects of one size
    share a call), the results those of one call per object."""
    from jaxgrasp.sources import grasp_indices
    from jaxgrasp.types import coarse_padding

    monkeypatch.setitem(kernel.OBJECT_BATCH, "cpu", True)

    small = synthetic.cylinder(radius=0.02, length=0.06)[0]
    off = np.array([0.0, 0.002, 0.0])
    twin = ObjectCloud.create(np.asarray(small.valid_points()) + off, np.asarray(small.valid_normals()),
                              np.asarray(small.valid_unseen()) + off, np.zeros(3), None)
    clouds = [can, small, twin]
    sizes = [coarse_padding(c).points.shape[0] for c in clouds]
    assert sizes[1] == sizes[2] < sizes[0]  # two buckets
    calls = []
    real = kernel._evaluate_group
    monkeypatch.setattr(kernel, "_evaluate_group", lambda padded, *a: calls.append(
        [p.points.shape[0] for p in padded]) or real(padded, *a))
    s = Search.from_degrees(30.0)
    outs = kernel.evaluate_objects(clouds, GRIPPER, s, 24)
    assert sorted(calls) == sorted([[sizes[0]], [sizes[1], sizes[1]]])
    for cloud, got in zip(clouds, outs):
        one = kernel.evaluate(cloud, GRIPPER, s, grasp_indices(cloud, 24))
        np.testing.assert_array_equal(np.asarray(got.reason), np.asarray(one.reason))
        np.testing.assert_allclose(np.asarray(got.sigma), np.asarray(one.sigma), atol=1e-5, equal_nan=True)


def test_pruned_test_equals_the_dense_one():
    """The pruned obstacle test (blocks of points with bounding spheres, candidate groups, only
    the pairs whose boxes can meet tested point by point) marks exactly the candidates the dense
    test of every candidate against every point marks: random hand frames and two grippers among
    obstacle points spread over and around their paths, the point count not a multiple of the
    block, a feasible count not a multiple of the candidate group."""
    rng = np.random.default_rng(11)
    F, n = 300, 700
    centre = rng.uniform(-1.0, 1.0, (F, 3)) * [1.0, 1.0, 0.02]
    normal = rng.normal(size=(F, 3)) * [0.3, 0.3, 0.0] + [0.0, 0.0, 1.0]  # approaches from above, tilted
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    axis = np.cross(normal, rng.normal(size=(F, 3)))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    y = np.cross(normal, axis)
    r2 = np.where(np.arange(F) % 2 == 0, 0.06, 0.05)
    w = np.where(np.arange(F) % 2 == 0, 0.05, 0.03)
    pts = rng.uniform(-1.1, 1.1, (n, 3)) * [1.0, 1.0, 0.1]  # a table of neighbours around the hands
    obs = Obstacles.create(pts, voxel=0)
    static = dict(wrist_radius=float(SEARCH.wrist_radius), clearance=float(SEARCH.neighbour_clearance))
    Fp = 512
    frames = [np.concatenate([a, np.repeat(a[-1:], Fp - F, axis=0)]).astype(np.float32)
              for a in (centre, axis, y, normal, r2, w)]
    dp, dm = neighbours._padded_points(obs, neighbours._block_size(obs.points.shape[0]))
    dense = np.asarray(neighbours._hits_dense_jit(*frames, dp.astype(np.float32), dm, **static))[:F]
    bp, bm, bc, br = neighbours._blocks(obs, neighbours._group_size(obs.points.shape[0]))
    bc, br = bc.astype(np.float32), br.astype(np.float32)
    count = int(neighbours._count(*frames, bc, br, **static))
    assert 0 < count < (Fp // neighbours.CANDIDATE_GROUP) * bc.shape[0]  # it prunes, and keeps some
    pruned = np.asarray(neighbours._hits(*frames, bp.astype(np.float32), bm, bc, br,
                                         capacity=neighbours._capacity(count), **static))[:F]
    assert 0 < dense.sum() < F
    np.testing.assert_array_equal(pruned, dense)
    # and the reference's float64 test of every point agrees with both
    ref = [reference.neighbour_hit(centre[f], axis[f], normal[f], r2[f], w[f], obs.valid_points(), SEARCH)
           for f in range(0, F, 10)]
    assert dense[::10].tolist() == ref

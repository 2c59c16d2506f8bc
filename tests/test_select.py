"""Selection: best (ties to the lowest index), top-k, best per gripper; the paper's rule and the
centred default (more in tests/test_support.py)."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import kernel, select, synthetic
from jaxgrasp.errors import InputError
from jaxgrasp.types import Gripper, ObjectCloud, Reason, Search

PAPER = Search(rank="paper")


@pytest.fixture(scope="module")
def cands():
    cloud, _ = synthetic.cylinder(radius=0.03, length=0.2)
    g = Gripper(np.array([0.035, 0.04]), np.array([0.05, 0.055]), np.array([0.02, 0.03]))
    return kernel.evaluate(cloud, g, Search.from_degrees(15.0), indices=np.arange(0, cloud.num_points, 11))


def test_best_is_smallest_feasible_sigma(cands):
    b = select.best(cands, search=PAPER)
    sig = np.where(np.asarray(cands.reason) == Reason.OK, np.asarray(cands.sigma), np.inf)
    assert b is not None and b.sigma == pytest.approx(float(sig.min()))
    g, m, k = b.index
    assert np.asarray(cands.reason)[g, m, k] == Reason.OK
    np.testing.assert_allclose(b.pose, np.asarray(cands.pose)[g, m, k], atol=1e-6)
    np.testing.assert_allclose(b.pose[:3, :3].T @ b.pose[:3, :3], np.eye(3), atol=1e-5)


def test_ties_go_to_lowest_index(cands):
    reason = np.asarray(cands.reason)
    sigma = np.where(reason == Reason.OK, 0.5, np.nan)  # every feasible candidate ties
    tied = dataclasses.replace(cands, sigma=jnp.asarray(sigma))
    first = int(np.flatnonzero(reason.ravel() == Reason.OK)[0])
    assert select.best(tied, search=PAPER).index == tuple(int(v) for v in np.unravel_index(first, reason.shape))
    # the centred rule breaks the tie by the distance to the object centre, then by index
    dist = np.linalg.norm(np.asarray(cands.centre).reshape(-1, 3) - np.asarray(cands.object_centre), axis=1)
    dist = np.where(reason.ravel() == Reason.OK, dist, np.inf)
    assert select.best(tied).index == tuple(int(v) for v in np.unravel_index(int(np.argmin(dist)), reason.shape))


def test_top_k_sorted_and_bounded(cands):
    top = select.top_k(cands, 5, search=PAPER)
    assert len(top) == 5
    assert [t.sigma for t in top] == sorted(t.sigma for t in top)
    assert [t.index for t in select.top_k(cands, 5)] == [select.to_grasp(cands, int(i)).index
                                                         for i in select.ranking(cands)[:5]]
    n_ok = int((np.asarray(cands.reason) == Reason.OK).sum())
    assert len(select.top_k(cands, 10**6)) == n_ok
    with pytest.raises(InputError, match="k: must be an integer >= 1"):
        select.top_k(cands, 0)


def test_best_per_gripper(cands):
    per = select.best_per_gripper(cands)
    assert len(per) == 2
    for g, b in enumerate(per):
        assert b is not None and b.index[0] == g
        assert b.gripper == pytest.approx((float(cands.gripper.r1[g]), float(cands.gripper.r2[g]), float(cands.gripper.w[g])))
        one = select.best(cands[g])
        assert one.sigma == b.sigma


def test_no_feasible_gives_none(cands):
    none = dataclasses.replace(cands, reason=jnp.full(cands.shape, int(Reason.FINGERS_COLLIDE)))
    assert select.best(none) is None and select.top_k(none, 3) == []


def _screwdriver_cloud(plane=True):
    """A screwdriver-like part on a table 0.6 m in front of the camera (camera frame, z towards
    the table): a handle 4 x 3 cm, 3 cm tall, and a shaft 10 cm x 6 mm, 6 mm tall, seen from
    above (their tops and the handle's front face on a 1 mm grid). Returns the cloud and the
    true centre of mass of the two solids (uniform density)."""
    def grid(x0, x1, y0, y1, h):
        x, y = np.meshgrid(np.arange(x0, x1 + 1e-9, 0.001), np.arange(y0, y1 + 1e-9, 0.001))
        return np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.6 - h)], axis=1)

    handle, shaft = grid(-0.06, -0.02, -0.015, 0.015, 0.03), grid(-0.02, 0.08, -0.003, 0.003, 0.006)
    x, z = np.meshgrid(np.arange(-0.06, -0.02 + 1e-9, 0.001), np.arange(0.001, 0.03, 0.001))
    front = np.stack([x.ravel(), np.full(x.size, -0.015), 0.6 - z.ravel()], axis=1)
    P = np.concatenate([handle, shaft, front])
    N = np.tile([0.0, 0.0, -1.0], (len(P), 1))
    N[len(handle) + len(shaft):] = (0.0, -1.0, 0.0)
    cloud = ObjectCloud.create(P, N, plane=(0.0, 0.0, -1.0, 0.6) if plane else None)
    v1, v2 = 0.04 * 0.03 * 0.03, 0.1 * 0.006 * 0.006  # handle, shaft [m^3]
    com = (v1 * np.array([-0.04, 0.0, 0.6 - 0.015]) + v2 * np.array([0.03, 0.0, 0.6 - 0.003])) / (v1 + v2)
    return cloud, com


def test_column_centre_weighs_a_thick_part_by_its_volume():
    """The default centre estimate (the column solid's centroid) lands within 5 mm of the true
    centre of mass of a thick handle and a thin shaft (4.8 mm: the 5 mm cells widen the 6 mm
    shaft); the points' mean, which weighs the two parts by their seen areas, lies over 1 cm
    away towards the shaft (10.9 mm), more than twice as far."""
    cloud, com = _screwdriver_cloud()
    columns = select.object_centre(cloud)
    mean = select.object_centre(cloud, "mean")
    assert np.linalg.norm(columns - com) < 0.005
    assert np.linalg.norm(mean - com) > max(0.01, 2 * np.linalg.norm(columns - com))
    assert mean[0] > columns[0]  # towards the shaft (+x)
    np.testing.assert_allclose(select.reference(cloud).centre, columns)
    np.testing.assert_allclose(select.reference(cloud, Search(rank_centre="mean")).centre, mean)
    np.testing.assert_allclose(select.reference(cloud).up, (0.0, 0.0, -1.0))


def test_column_centre_without_a_plane_is_the_mean():
    cloud, _ = _screwdriver_cloud(plane=False)
    P = np.asarray(cloud.valid_points(), np.float64)
    np.testing.assert_allclose(select.object_centre(cloud), P.mean(0), atol=1e-9)
    np.testing.assert_allclose(select.object_centre(cloud, "mean"), P.mean(0), atol=1e-9)
    assert select.reference(cloud).up is None


def test_centre_estimate_rejects_unknown_methods():
    cloud, _ = _screwdriver_cloud()
    with pytest.raises(InputError, match="method"):
        select.object_centre(cloud, "median")
    with pytest.raises(InputError, match="rank_centre"):
        Search(rank_centre="median")
    with pytest.raises(InputError, match="search"):
        select.reference(cloud, "columns")

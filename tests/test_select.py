"""Selection: best (ties to the lowest index), top-k, best per gripper; the paper's rule and the
centred default (more in tests/test_support.py)."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import kernel, select, synthetic
from jaxgrasp.errors import InputError
from jaxgrasp.types import Gripper, Reason, Search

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

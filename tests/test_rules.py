"""The rule table (jaxgrasp.rules): a rule registered here, in a test module, without editing
any other file, reaches the kernel (XLA passes and the fused Pallas kernels), the reference,
``Candidates.counts()``, the reason names, the figures' colours and the sweep table; and goes
away again when unregistered."""

from __future__ import annotations

import contextlib

import jax
import numpy as np
import pytest

from jaxgrasp import fused, kernel, reference, rules, synthetic, viz
from jaxgrasp.errors import InputError
from jaxgrasp.rules import Reason
from jaxgrasp.sweep import count_compiles, sweep
from jaxgrasp.types import Gripper, ObjectCloud, Search

COLOUR = "#17becf"


def deep_inside(qx, qy, c, valid, z_c, r1, r2, w, eps):
    """A test rule: a point of the slab within 0.3 r1 of the centre (the object fills the core
    of the closed fingers). Inside the kernel's pruning bounds (|q_y| < r1, q_z > z_c - r1)."""
    dz = c - z_c
    return valid & (abs(qx) <= 0.5 * w) & (qy * qy + dz * dz < (0.3 * r1) ** 2)


@pytest.fixture
def deep():
    before = rules.table()
    with rules.registered("deep_inside", deep_inside, colour=COLOUR, doc="a point near the centre") as rule:
        yield rule
    assert rules.table() == before  # unregistered: the built-in table again


@pytest.fixture(params=["xla", "fused"])
def passes(request, monkeypatch):
    """XLA passes, or the fused Pallas kernels (in Pallas' interpreter on a CPU)."""
    for backend in ("cpu", "gpu"):
        monkeypatch.setitem(kernel.FUSED, backend, 64 if request.param == "fused" else 0)
    monkeypatch.setattr(kernel, "_PLANS", {})
    return request.param


def _cloud(n=600):
    rng = np.random.default_rng(0)
    base = synthetic.cylinder(radius=0.02, length=0.16)[0]
    p, nrm, u = base.valid_points(), base.valid_normals(), base.valid_unseen()
    keep = rng.choice(len(p), size=n, replace=False)
    ukeep = rng.choice(len(u), size=n, replace=False)
    cloud = ObjectCloud.create(p[keep].astype(np.float64), nrm[keep].astype(np.float64), u[ukeep].astype(np.float64))
    return cloud, rng.choice(cloud.num_points, size=8, replace=False)


GRIPPERS = dict(r1=np.array([0.03, 0.045]), r2=np.array([0.045, 0.065]), w=np.array([0.02, 0.03]))


def test_builtin_table():
    assert Reason.names() == ["ok", "no_band_points", "fingers_collide", "corridor_collides", "too_few_slices",
                              "padding", "approach_below", "hits_support", "palm_collides", "unreachable",
                              "hits_neighbour", "unbalanced"]
    assert [r.name for r in rules.table()] == ["padding", "approach_below", "no_band_points", "hits_support",
                                               "fingers_collide", "palm_collides", "corridor_collides",
                                               "too_few_slices", "unbalanced", "hits_neighbour", "unreachable", "ok"]
    assert [r.name for r in rules.point_rules()] == ["fingers_collide", "corridor_collides", "palm_collides"]
    assert rules.bit("fingers_collide") == 0 and rules.bit("corridor_collides") == 1
    assert rules.bit("palm_collides") == 2
    assert rules.by_name("corridor_collides").active(Search(corridor=False)) is False


def test_registered_rule_in_kernel_reference_and_counts(deep, passes):
    assert deep.code == 12 and rules.bit("deep_inside") == 3
    with jax.enable_x64(True):
        cloud, idx = _cloud()
        g = Gripper(**GRIPPERS)
        s = Search.from_degrees(20.0, corridor=False)
        kc = kernel.evaluate(cloud, g, s, indices=idx)
        rc = reference.evaluate(cloud, g, s, indices=idx)
    assert all(p.rules == rules.table() for p in kernel._PLANS.values())
    assert all(bool(p.fused_tile) == (passes == "fused") for p in kernel._PLANS.values())
    kr, rr = np.asarray(kc.reason), rc.reason
    np.testing.assert_array_equal(kr, rr)
    np.testing.assert_array_equal(np.asarray(kc.flags), rc.flags)
    for f in ("collide_fingers", "collide_corridor"):
        np.testing.assert_array_equal(np.asarray(getattr(kc, f)), getattr(rc, f))
    flag = np.asarray(kc.flag("deep_inside"))
    assert flag.any() and not flag.all()  # fires on some candidates and not on others
    assert (kr == deep.code).any() and (kr == Reason.OK).any()
    # precedence: fingers before the registered rule; the rule's candidates are not scored
    both = np.asarray(kc.collide_fingers) & flag
    assert both.any() and (kr[both] == Reason.FINGERS_COLLIDE).all()
    assert np.isnan(np.asarray(kc.sigma)[kr == deep.code]).all()
    for counts in (kc.counts(), rc.counts()):
        assert counts["deep_inside"] == int((kr == deep.code).sum())
        assert sum(counts.values()) == kr.size


def _within(k):
    def mask(qx, qy, c, valid, z_c, r1, r2, w, eps):
        dz = c - z_c
        return valid & (abs(qx) <= 0.5 * w) & (qy * qy + dz * dz < (k * r1) ** 2)

    return mask


def test_count_fields_pack_without_overlap():
    assert fused.count_fields(32, 2) == [[(0, 0), (1, 6)]]  # the built-in rules: one sum
    words = fused.count_fields(64, 9)
    assert [len(w) for w in words] == [4, 4, 1] and [i for w in words for i, _ in w] == list(range(9))
    for w in words:  # fields of 7 bits hold a count of 64; the top one stays below bit 31
        assert all(b - a == 7 for (_, a), (_, b) in zip(w, w[1:])) and w[-1][1] + 7 <= 31


def test_many_rules_in_several_packed_sums(passes):
    """Seven point rules: the fused kernel (tiles of 64 points) packs their counts into two sums;
    flags equal the reference's bit for bit."""
    with contextlib.ExitStack() as stack:
        for i, k in enumerate((0.2, 0.3, 0.4, 0.5)):
            stack.enter_context(rules.registered(f"within_{i}", _within(k), colour=COLOUR))
        assert len(rules.point_rules()) == 7
        with jax.enable_x64(True):
            cloud, idx = _cloud()
            g = Gripper(**GRIPPERS)
            s = Search.from_degrees(30.0, corridor=False)
            kc = kernel.evaluate(cloud, g, s, indices=idx)
            rc = reference.evaluate(cloud, g, s, indices=idx)
        np.testing.assert_array_equal(np.asarray(kc.reason), rc.reason)
        np.testing.assert_array_equal(np.asarray(kc.flags), rc.flags)
        seen = np.bitwise_or.reduce(np.asarray(kc.flags).ravel())
        assert seen >> 3 == 0b1111  # every registered rule fired somewhere (bits 3-6)


def test_registration_recompiles_and_unregistration_restores():
    cloud, _ = synthetic.sphere(radius=0.03)
    g = Gripper(0.04, 0.05, 0.03)
    s = Search.from_degrees(45.0)
    idx = np.arange(0, cloud.num_points, 37)[:16]
    plain = kernel.evaluate(cloud, g, s, indices=idx)
    with count_compiles() as n:
        kernel.evaluate(cloud, g, s, indices=idx)
    assert n.count == 0
    with rules.registered("deep_inside", deep_inside, colour=COLOUR):
        with count_compiles() as n:
            ruled = kernel.evaluate(cloud, g, s, indices=idx)
        assert n.count >= 1, "a new rule set must not reuse the kernel compiled without it"
        assert "deep_inside" in ruled.counts() and "deep_inside" in Reason.names()
    with count_compiles() as n:
        again = kernel.evaluate(cloud, g, s, indices=idx)
    assert n.count == 0  # the plan and kernel of the built-in table again
    assert "deep_inside" not in again.counts() and "deep_inside" not in Reason.names()
    for f in ("reason", "flags", "z_c", "sigma"):
        np.testing.assert_array_equal(np.asarray(getattr(again, f)), np.asarray(getattr(plain, f)))
    # the built-in bits are those of the registered run too
    np.testing.assert_array_equal(np.asarray(ruled.flags) & 3, np.asarray(plain.flags))


def test_sweep_table_and_figures_read_the_table(deep):
    cloud, _ = synthetic.cylinder(radius=0.02, length=0.16)
    idx = np.arange(0, cloud.num_points, max(1, cloud.num_points // 16))[:16]
    res = sweep(cloud, Gripper(**GRIPPERS), [30.0], Search(corridor=False), indices=idx)
    t = res.table
    n = sum(t[f"n_{r.name}"] for r in rules.by_code() if r.code not in (Reason.OK, Reason.PADDING)) + t["n_ok"]
    np.testing.assert_array_equal(n, t["candidates"])
    assert "n_deep_inside" in t
    assert viz.REASON_COLOURS[deep.code] == COLOUR and deep.code in list(viz.REASON_COLOURS)
    # a grasp point's "furthest test": the registered rule comes after fingers, before slices
    D = deep.code
    reason = np.array([[[2, D], [D, 4], [5, 5], [D, 0]]], np.int32)
    from types import SimpleNamespace

    np.testing.assert_array_equal(viz.point_reasons(SimpleNamespace(reason=reason), 0), [D, 4, 5, 0])
    fig = viz.reason_bar_figure({"ok": 1, "fingers_collide": 2, "deep_inside": 3})
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert labels == ["ok", "fingers_collide", "deep_inside"]


def test_register_checks_its_arguments(deep):
    with pytest.raises(InputError, match="already in the table"):
        rules.register("deep_inside", deep_inside, colour=COLOUR)
    with pytest.raises(InputError, match="already in the table"):
        rules.register("fingers_collide", deep_inside, colour=COLOUR)
    with pytest.raises(InputError, match="precedence"):
        rules.register("early", deep_inside, colour=COLOUR, precedence=5.0)
    with pytest.raises(InputError, match="lower-case identifier"):
        rules.register("Bad Name", deep_inside, colour=COLOUR)
    with pytest.raises(InputError, match="not a registered rule"):
        rules.unregister("fingers_collide")
    with rules.registered("later", deep_inside, colour=COLOUR) as later:
        assert later.code == 13 and later.precedence > deep.precedence
        assert [r.name for r in rules.point_rules()][-2:] == ["deep_inside", "later"]


def test_unbalanced_rule_in_kernel_and_reference(passes):
    """``unbalanced`` (ALGORITHM.md 6): a scored candidate with ``sigma_s`` above
    ``Search.max_sigma_deg`` (a box's corners and edges: the contact lines nearly perpendicular),
    the same in the kernel and the reference; the bound at 180 deg makes them feasible again with
    the same scores."""
    with jax.enable_x64(True):
        base = synthetic.box(size=(0.07, 0.05, 0.04))[0]
        p, nrm, u = base.valid_points(), base.valid_normals(), base.valid_unseen()
        cloud = ObjectCloud.create(p.astype(np.float64), nrm.astype(np.float64), u.astype(np.float64))
        idx = np.random.default_rng(3).choice(cloud.num_points, size=48, replace=False)
        g = Gripper(0.04, 0.06, 0.05)
        s = Search.from_degrees(15.0, corridor=False, max_sigma_deg=60.0)
        kc = kernel.evaluate(cloud, g, s, indices=idx)
        rc = reference.evaluate(cloud, g, s, indices=idx)
        off = kernel.evaluate(cloud, g, Search.from_degrees(15.0, corridor=False, max_sigma_deg=180.0), indices=idx)
    kr = np.asarray(kc.reason)
    np.testing.assert_array_equal(kr, rc.reason)
    bad, ok = kr == Reason.UNBALANCED, kr == Reason.OK
    assert bad.any() and ok.any()
    sig = np.asarray(kc.sigma)
    np.testing.assert_allclose(sig[bad], np.asarray(rc.sigma)[bad], atol=1e-5)
    assert (sig[bad] > np.radians(60.0)).all() and (sig[ok] <= np.radians(60.0)).all()
    # without the bound they are feasible, with the same sigma; nothing else changes
    ro = np.asarray(off.reason)
    assert (ro[bad] == Reason.OK).all() and (ro[~bad] == kr[~bad]).all()
    np.testing.assert_allclose(np.asarray(off.sigma)[bad], sig[bad], atol=1e-9)
    assert kc.counts()["unbalanced"] == int(bad.sum()) == rc.counts()["unbalanced"]
    with pytest.raises(InputError, match="max_sigma_deg"):
        Search(max_sigma_deg=181.0)

"""The NumPy/SciPy reference (jaxgrasp.reference): conventions, analytic cases, hull centre."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxgrasp import reference as ref
from jaxgrasp import synthetic as sy
from jaxgrasp.errors import InputError
from jaxgrasp.types import Gripper, ObjectCloud, Reason, Search

R1, R2, W = 0.04, 0.05, 0.03
HULL_TOL = 1e-12  # [m] float64: the hull and all-points centres are the same maximum


# --------------------------------------------------------------------------------------------
# a hand-made strip: every quantity can be written down


def _strip():
    """Points on z = 0 in |x| <= 0.014, y in {-0.01, 0, 0.01}; grasp point 0 at the origin."""
    xs = np.round(np.arange(-0.014, 0.0141, 0.002), 6)
    pts = [(0.0, 0.0, 0.0)] + [(x, y, 0.0) for x in xs for y in (-0.01, 0.0, 0.01) if (x, y) != (0.0, 0.0)]
    pts = np.asarray(pts)
    return pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1))


def test_first_axis_pca_and_sign():
    pts, nrm = _strip()
    u0 = ref.first_axis(pts, nrm[0], 0, R1)
    np.testing.assert_allclose(u0, [1.0, 0.0, 0.0], atol=1e-12)
    # same line, other orientation of the data: same sign after the rule
    u0b = ref.first_axis(pts * [-1, 1, 1], nrm[0], 0, R1)
    np.testing.assert_allclose(u0b, [1.0, 0.0, 0.0], atol=1e-12)


def test_first_axis_projected_and_unit():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(200, 3)) * [0.03, 0.01, 0.02]
    n = np.array([0.3, -0.4, 0.866])
    n /= np.linalg.norm(n)
    nrm = np.tile(n, (200, 1))
    for i in range(0, 200, 17):
        u0 = ref.first_axis(pts, nrm[i], i, R1)
        assert abs(np.linalg.norm(u0) - 1) < 1e-12
        assert abs(u0 @ n) < 1e-12
        assert u0 @ ref.SIGN_REFERENCE >= 0  # the sign rule


def test_first_axis_fallback_few_neighbours():
    # an isolated point: fewer than 3 neighbours -> least-aligned world axis, projected
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    n = np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(ref.first_axis(pts, n, 0, R1), [1.0, 0.0, 0.0], atol=1e-15)
    n2 = np.array([0.8, 0.1, 0.59])
    n2 /= np.linalg.norm(n2)
    e = np.array([0.0, 1.0, 0.0])  # argmin |n2_j| = 1
    want = e - (e @ n2) * n2
    want /= np.linalg.norm(want)
    np.testing.assert_allclose(ref.first_axis(pts, n2, 0, R1), want, atol=1e-15)


def test_candidate_frame_angles():
    n = np.array([0.0, 0.0, 1.0])
    u0 = np.array([1.0, 0.0, 0.0])
    da = math.radians(10)
    for k in range(18):
        R = ref.candidate_frame(u0, n, k, da)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 0], [math.cos(k * da), math.sin(k * da), 0.0], atol=1e-15)
        np.testing.assert_allclose(R[:, 1], np.cross(n, R[:, 0]), atol=1e-15)


def test_strip_candidate_by_hand():
    pts, nrm = _strip()
    s = Search(corridor=False)
    r = ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, W, s)
    assert r["z_c"] == pytest.approx(-math.sqrt(R1**2 - 0.01**2), abs=1e-15)
    np.testing.assert_allclose(r["centre"], [0.0, 0.0, r["z_c"]], atol=1e-15)
    np.testing.assert_allclose(r["axis"], [1.0, 0.0, 0.0], atol=1e-15)
    assert r["n_grasped"] == len(pts)  # the contact points lie on rho = r1 (eps keeps them)
    assert r["width"] == pytest.approx(0.02)
    assert r["sigma"] == pytest.approx(0.0, abs=1e-12)
    assert r["reason"] == Reason.OK
    assert not r["collide_fingers"] and not r["collide_corridor"]


def test_corridor_fingers_shadow_and_precedence():
    pts, nrm = _strip()
    tall = np.array([[0.0, 0.045, 0.05]])  # in the corridor, rho > r2: not the fingers
    P = np.concatenate([pts, tall])
    N = np.concatenate([nrm, [[0.0, 0.0, 1.0]]])
    on, off = Search(corridor=True), Search(corridor=False)
    r = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, on)
    assert r["collide_corridor"] and not r["collide_fingers"]
    assert r["reason"] == Reason.CORRIDOR_COLLIDES and math.isnan(r["sigma"])
    r = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, Search(corridor=True, score_all=True))
    assert r["reason"] == Reason.CORRIDOR_COLLIDES and r["sigma"] == pytest.approx(0.0, abs=1e-12)
    r = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, off)
    assert r["collide_corridor"] and r["reason"] == Reason.OK
    # an unseen point in the shadow (|y| < r1, below z_c, r1 < rho <= r2): no collision
    shadow = np.array([[0.0, 0.03, -0.07]])
    r = ref.evaluate_candidate(pts, nrm, shadow, 0, 0, R1, R2, W, off)
    assert not r["collide_fingers"] and r["reason"] == Reason.OK
    # an unseen point in the fingers' region: FINGERS_COLLIDE wins over the corridor
    finger = np.array([[0.0, 0.042, -0.02]])
    r = ref.evaluate_candidate(P, N, finger, 0, 0, R1, R2, W, on)
    assert r["collide_fingers"] and r["collide_corridor"] and r["reason"] == Reason.FINGERS_COLLIDE
    # outside the slab it does not count
    r = ref.evaluate_candidate(pts, nrm, finger + [0.02, 0, 0], 0, 0, R1, R2, W, off)
    assert not r["collide_fingers"]


def test_contact_tolerance_eps():
    """A point within eps outside the inner circle is grasped, not a collision."""
    pts, nrm = _strip()
    z_c = -math.sqrt(R1**2 - 0.01**2)
    y = R1 + 2e-5  # outside the band: leaves z_c alone; |y| >= r1: not in the shadow
    z = z_c + math.sqrt((R1 + 5e-5) ** 2 - y**2)  # rho = r1 + 5e-5
    P = np.concatenate([pts, [[0.0, y, z]]])
    N = np.concatenate([nrm, [[0.0, 0.0, 1.0]]])
    wide = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, Search(corridor=False, eps=1e-4))
    assert not wide["collide_fingers"] and wide["n_grasped"] == len(pts) + 1
    assert wide["z_c"] == pytest.approx(z_c, abs=1e-15)
    tight = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, Search(corridor=False, eps=1e-6, score_all=True))
    assert tight["collide_fingers"] and tight["n_grasped"] == len(pts)
    assert tight["reason"] == Reason.FINGERS_COLLIDE
    # without score_all a rejected candidate has no grasped set computed
    unscored = ref.evaluate_candidate(P, N, None, 0, 0, R1, R2, W, Search(corridor=False, eps=1e-6))
    assert unscored["reason"] == Reason.FINGERS_COLLIDE
    assert unscored["n_grasped"] == -1 and math.isnan(unscored["width"]) and math.isnan(unscored["sigma"])


def test_unseen_in_centre_flag():
    pts, nrm = _strip()
    above = np.array([[0.0, 0.0, 0.01]])
    r_on = ref.evaluate_candidate(pts, nrm, above, 0, 0, R1, R2, W, Search(unseen_in_centre=True, score_all=True))
    r_off = ref.evaluate_candidate(pts, nrm, above, 0, 0, R1, R2, W, Search(unseen_in_centre=False, score_all=True))
    assert r_on["z_c"] == pytest.approx(0.01 - R1, abs=1e-15)
    assert r_off["z_c"] == pytest.approx(-math.sqrt(R1**2 - 0.01**2), abs=1e-15)
    # unseen points never join the grasped set
    assert r_on["n_grasped"] == r_off["n_grasped"] == len(pts)


def test_too_few_slices():
    pts = np.array([[0.0, 0.0, 0.0], [0.0005, 0.01, 0.0], [0.0005, -0.01, 0.0]])
    nrm = np.tile([0.0, 0.0, 1.0], (3, 1))
    u0 = np.array([1.0, 0.0, 0.0])  # (PCA would pick y here)
    r = ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, W, Search(slice_step=0.002), u0=u0)
    assert r["reason"] == Reason.TOO_FEW_SLICES and math.isnan(r["sigma"])
    assert r["n_grasped"] == 3


def test_slice_fit_conventions():
    w, ds = 0.03, 0.002
    assert ref.num_slices(w, ds) == 15
    assert ref.num_slices(0.031, ds) == 16  # a partial last slice
    assert ref.num_slices(0.02, 0.002) == 10  # 0.02/0.002 = 9.999... in floats
    x = np.linspace(-0.0149, 0.0149, 60)
    alpha = math.radians(12)
    gx = np.concatenate([x, x])
    gy = np.concatenate([0.02 - x * math.tan(alpha), -0.02 + x * math.tan(alpha)])
    sigma, occ = ref.slice_fit(gx, gy, w, ds)
    assert occ == 15
    # the slice centres' x with the extremes' y: exact for points spread across each slice
    # only approximately; with a uniform spread the error is small
    assert sigma == pytest.approx(2 * alpha, abs=math.radians(1.0))
    # parallel contact lines: exactly 0
    sigma, _ = ref.slice_fit(gx, np.concatenate([np.full(60, 0.02), np.full(60, -0.02)]), w, ds)
    assert sigma == pytest.approx(0.0, abs=1e-12)
    # the fit uses each slice's centre x, clipped to the slab (a partial last slice: w = 0.031)
    w2 = 0.031
    S = ref.num_slices(w2, ds)
    lo = -w2 / 2 + np.arange(S) * ds
    hi = np.minimum(lo + ds, w2 / 2)
    xc = (lo + hi) / 2
    px = lo + 0.3 * (hi - lo)  # the points are not at the centres
    gx = np.concatenate([px, px, px])
    gy = np.concatenate([-0.01 + 0.2 * xc, 0.01 - 0.1 * xc, np.zeros(S)])
    sigma, occ = ref.slice_fit(gx, gy, w2, ds)
    assert occ == S == 16
    assert sigma == pytest.approx(abs(math.atan(0.2) - math.atan(-0.1)), abs=1e-12)
    # one occupied slice: no score
    sigma, occ = ref.slice_fit(np.array([0.0, 0.0001]), np.array([0.01, -0.01]), w, ds)
    assert math.isnan(sigma) and occ == 1


def test_axis_sign_invariance():
    """u0 -> -u0 flips every axis; reasons, z_c, sigma, width and counts are unchanged."""
    _, info = sy.cylinder(radius=0.03, length=0.15)
    P, N, U = info.points, info.normals, info.unseen
    s = Search(score_all=True)
    for i in (5, len(P) // 2, len(P) - 7):
        u0 = ref.first_axis(P, N[i], i, R1)
        for k in (0, 4, 11):
            a = ref.evaluate_candidate(P, N, U, i, k, R1, R2, W, s, u0=u0)
            b = ref.evaluate_candidate(P, N, U, i, k, R1, R2, W, s, u0=-u0)
            np.testing.assert_allclose(a["axis"], -b["axis"], atol=1e-15)
            for key in ("reason", "n_grasped", "collide_fingers", "collide_corridor"):
                assert a[key] == b[key]
            for key in ("z_c", "width", "sigma"):
                assert a[key] == pytest.approx(b[key], abs=1e-12, nan_ok=True)


# --------------------------------------------------------------------------------------------
# the centre: all points vs convex hull


def test_centre_hull_edge_crossing_example():
    # the top edge of the slab hull crosses the band above every band point
    qy = np.array([-2.0, 2.0, 0.0, 0.5]) * R1
    qz = np.array([0.0, 0.0, -5.0, -4.0]) * R1
    allp = ref.centre_all_points(qy, qz, R1)
    h = ref.centre_hull(qy, qz, R1, band_only=False)
    assert not h.from_vertex and h.z_c == pytest.approx(0.0, abs=1e-15)
    assert h.z_c > allp
    assert h.z_c_vertices == pytest.approx(allp, abs=HULL_TOL)
    assert ref.centre_hull(qy, qz, R1).z_c == pytest.approx(allp, abs=HULL_TOL)


def test_centre_hull_degenerate_falls_back():
    qy, qz = np.array([0.0, 0.01]), np.array([0.0, 0.0])
    h = ref.centre_hull(qy, qz, R1)
    assert h.degenerate and h.z_c == ref.centre_all_points(qy, qz, R1)
    qy, qz = np.linspace(-0.03, 0.03, 7), np.zeros(7)  # collinear: Qhull fails
    h = ref.centre_hull(qy, qz, R1, band_only=False)
    assert h.degenerate and h.z_c == pytest.approx(ref.centre_all_points(qy, qz, R1), abs=0)
    assert math.isnan(ref.centre_all_points(np.array([0.05]), np.array([0.0]), R1))


def test_centre_hull_random_clouds():
    rng = np.random.default_rng(7)
    n_vertex = 0
    for trial in range(300):
        n = int(rng.integers(3, 60))
        qy = rng.normal(scale=rng.uniform(0.01, 0.08), size=n)
        qz = rng.normal(scale=0.03, size=n)
        allp = ref.centre_all_points(qy, qz, R1)
        band = ref.centre_hull(qy, qz, R1)
        slab = ref.centre_hull(qy, qz, R1, band_only=False)
        if math.isnan(allp):
            assert math.isnan(band.z_c)
            continue
        assert band.z_c == pytest.approx(allp, abs=HULL_TOL)
        assert slab.z_c >= allp - HULL_TOL  # an upper bound
        if not math.isnan(slab.z_c_vertices):
            assert slab.z_c_vertices <= allp + HULL_TOL  # the vertices' value: a lower bound
        if slab.from_vertex:
            n_vertex += 1
            assert slab.z_c == pytest.approx(allp, abs=HULL_TOL)
    assert n_vertex > 30  # the equality case is exercised


@pytest.mark.parametrize("shape", ["cylinder", "box", "cone", "sphere", "bottle"])
def test_centre_hull_synthetic_clouds(shape):
    _, info = sy.SHAPES[shape](noise=0.0005 if shape == "sphere" else 0.0)
    P, N, U = info.points, info.normals, info.unseen
    X = np.concatenate([P, U])
    s = Search()
    rng = np.random.default_rng(3)
    n_vertex = total = 0
    for i in rng.choice(len(P), 12, replace=False):
        u0 = ref.first_axis(P, N[i], i, R1)
        for k in range(0, s.num_angles, 3):
            R = ref.candidate_frame(u0, N[i], k, s.angle_step)
            q = (X - P[i]) @ R
            q = q[np.abs(q[:, 0]) <= W / 2]
            allp = ref.centre_all_points(q[:, 1], q[:, 2], R1)
            band = ref.centre_hull(q[:, 1], q[:, 2], R1)
            slab = ref.centre_hull(q[:, 1], q[:, 2], R1, band_only=False)
            total += 1
            assert band.z_c == pytest.approx(allp, abs=HULL_TOL)  # every candidate
            assert slab.z_c >= allp - HULL_TOL
            if slab.from_vertex:
                n_vertex += 1
                assert slab.z_c == pytest.approx(allp, abs=HULL_TOL)
    assert total == 72


def test_candidate_centre_methods_agree():
    _, info = sy.bottle()
    idx = np.arange(0, len(info.points), 400)
    cloud = (info.points, info.normals, info.unseen)
    a = ref.evaluate(cloud, (R1, R2, W), Search(angle_step=math.radians(30)), idx)
    b = ref.evaluate(cloud, (R1, R2, W), Search(angle_step=math.radians(30)), idx, centre="hull")
    np.testing.assert_array_equal(a.reason, b.reason)
    np.testing.assert_allclose(a.z_c, b.z_c, atol=HULL_TOL)


# --------------------------------------------------------------------------------------------
# analytic cases on synthetic clouds


def _facing(info):
    view = -info.points / np.linalg.norm(info.points, axis=1, keepdims=True)
    return np.einsum("ij,ij->i", info.normals, view)


@pytest.mark.parametrize("radius", [0.02, 0.03, 0.035])
def test_lying_cylinder_graspable_along_its_axis(radius):
    """Radius < r1, seen from the side: the grasp points on the top side facing the camera
    admit the candidate whose axis is most parallel to the cylinder's: OK and sigma < 3 deg."""
    _, info = sy.cylinder(radius=radius, length=0.2)
    P, N = info.points, info.normals
    along = (P - info.centre) @ info.axis
    sel = np.nonzero(np.abs(along) < 0.06)[0]
    idx = sel[np.argsort(-_facing(info)[sel])[:40:5]]  # the 8 (of the 40) most camera-facing
    # they lie on the upper half of the cylinder
    assert np.all((P[idx] - info.centre) @ info.table_plane[:3] > 0)
    C = ref.evaluate((P, N, info.unseen), (R1, R2, W), Search(), idx)
    par = np.abs(C.axis[0] @ info.axis)  # (M, K)
    k = np.argmax(par, axis=1)
    m = np.arange(len(idx))
    assert np.all(par[m, k] > math.cos(math.radians(5)))
    assert np.all(C.reason[0, m, k] == Reason.OK)
    assert np.all(C.sigma[0, m, k] < math.radians(3))
    # the perpendicular candidates cannot be grasped (the cylinder's length is in the way)
    kp = np.argmin(par, axis=1)
    assert np.all(C.reason[0, m, kp] == Reason.FINGERS_COLLIDE)


def test_wide_box_top_face_rejected():
    size = (0.14, 0.12, 0.06)  # both horizontal sides > 2 r2 = 0.10
    _, info = sy.box(size=size, yaw_deg=20)
    P, N = info.points, info.normals
    R, c = info.pose[:3, :3], info.pose[:3, 3]
    q = (P - c) @ R  # box frame
    top = (np.abs(q[:, 2] - size[2] / 2) < 1e-9)
    inner = top & (np.abs(q[:, 0]) <= size[0] / 2 - R2) & (np.abs(q[:, 1]) <= size[1] / 2 - R2)
    idx = np.nonzero(inner)[0]
    assert idx.size > 50
    idx = idx[:: max(1, idx.size // 10)]
    C = ref.evaluate((P, N, info.unseen), (R1, R2, W), Search(), idx)
    assert np.all(C.reason == Reason.FINGERS_COLLIDE)
    assert np.all(C.collide_fingers)
    # a flat top: the contact is at the band's edge, z_c = -sqrt(r1^2 - max q_y^2) <= 0, close
    # to 0 for a pixel spacing h of about 2 mm (>= -sqrt(2 r1 h))
    assert np.all(C.z_c <= 1e-12) and np.all(C.z_c > -math.sqrt(2 * R1 * 0.003))


def test_cone_sigma_twice_half_angle():
    radius, height = 0.04, 0.15
    _, info = sy.cone(radius=radius, height=height)
    P, N = info.points, info.normals
    half = math.atan(radius / height)
    h = (P - info.centre) @ info.axis
    sel = np.nonzero((h > 0.04) & (h < 0.09))[0]
    idx = sel[np.argsort(-_facing(info)[sel])[:30:3]]
    C = ref.evaluate((P, N, info.unseen), (R1, R2, W), Search(), idx)
    par = np.abs(C.axis[0] @ info.axis)
    k = np.argmax(par, axis=1)
    m = np.arange(len(idx))
    # the best axis in the tangent plane is the generator, at the half angle from the cone axis
    np.testing.assert_allclose(par[m, k], math.cos(half), atol=0.01)
    assert np.all(C.reason[0, m, k] == Reason.OK)
    np.testing.assert_allclose(C.sigma[0, m, k], 2 * half, atol=math.radians(3))


# --------------------------------------------------------------------------------------------
# evaluate: shapes, consistency, validation


def test_evaluate_shapes_and_consistency():
    cloud, info = sy.sphere(radius=0.03)
    grip = Gripper(np.array([0.035, 0.045]), np.array([0.045, 0.055]), np.array([0.02, 0.03]))
    s = Search(angle_step=math.radians(45))
    idx = np.array([0, 10, 200])
    C = ref.evaluate(cloud, grip, s, idx)
    assert C.shape == (2, 3, 4)
    assert C.centre.shape == C.axis.shape == (2, 3, 4, 3)
    assert C.normal.shape == (3, 3) and C.point_index.tolist() == [0, 10, 200]
    np.testing.assert_allclose(C.angles, np.arange(4) * math.radians(45))
    P, N, U = cloud.valid_points(), cloud.valid_normals(), cloud.valid_unseen()
    g, m, k = 1, 2, 3
    r = ref.evaluate_candidate(P, N, U, 200, k, 0.045, 0.055, 0.03, s, plane=np.asarray(cloud.plane))
    assert r["reason"] == C.reason[g, m, k]
    assert r["z_c"] == pytest.approx(C.z_c[g, m, k], abs=1e-7)
    np.testing.assert_allclose(C.centre[g, m, k], P[200] + C.z_c[g, m, k] * N[200], atol=1e-7)
    assert set(C.counts()) == {"ok", "no_band_points", "fingers_collide", "corridor_collides", "too_few_slices",
                               "approach_below", "hits_support", "palm_collides", "unreachable",
                               "hits_neighbour", "unbalanced"}
    # the grasp point lies in its own band: NO_BAND_POINTS cannot occur for a real grasp point
    assert not np.any(C.reason == Reason.NO_BAND_POINTS)
    # tuples and default indices
    C2 = ref.evaluate((P[:50], N[:50]), (0.04, 0.05, 0.03), s)
    assert C2.shape == (1, 50, 4)


def test_validation_errors():
    pts, nrm = _strip()
    s = Search()
    cases = [
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, 0.05, 0.04, W, s), "Gripper.r2"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, -0.01, 0.04, W, s), "Gripper.r1"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, 0.0, s), "Gripper.w"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, math.nan, s), "Gripper.w"),
        (lambda: ref.evaluate_candidate(pts[:, :2], nrm, None, 0, 0, R1, R2, W, s), "points"),
        (lambda: ref.evaluate_candidate(pts, nrm[:-1], None, 0, 0, R1, R2, W, s), "normals"),
        (lambda: ref.evaluate_candidate(pts, nrm, np.zeros((2, 2)), 0, 0, R1, R2, W, s), "unseen"),
        (lambda: ref.evaluate_candidate(pts * np.nan, nrm, None, 0, 0, R1, R2, W, s), "points"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, len(pts), 0, R1, R2, W, s), "i:"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, s.num_angles, R1, R2, W, s), "k:"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0.5, R1, R2, W, s), "k:"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, W, {"eps": 1}), "search"),
        (lambda: ref.evaluate_candidate(pts, nrm, None, 0, 0, R1, R2, W, s, centre="x"), "centre"),
        (lambda: ref.evaluate((pts, nrm), (R1, R2, W), s, [0, len(pts)]), "indices"),
        (lambda: ref.evaluate((pts, nrm), (R1, R2, W), s, np.array([0.5])), "indices"),
        (lambda: ref.evaluate(pts, (R1, R2, W), s), "cloud"),
        (lambda: ref.evaluate((pts, nrm), 0.04, s), "gripper"),
    ]
    for fn, field in cases:
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            fn()


def test_objectcloud_input_uses_real_points_only():
    pts, nrm = _strip()
    cloud = ObjectCloud.create(pts, nrm, np.array([[0.0, 0.0, 0.01]]))
    assert cloud.points.shape[0] > len(pts)  # padded
    C = ref.evaluate(cloud, (R1, R2, W), Search(corridor=False), np.array([0]))
    assert C.n_grasped[0, 0, 0] == len(pts)
    assert C.z_c[0, 0, 0] == pytest.approx(0.01 - R1, abs=1e-6)

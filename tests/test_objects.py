"""Object library: primitives, meshes, user mesh files, scenes (numpy only)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from jaxgrasp.errors import InputError
from jaxgrasp.objects import (
    OBJECTS, PRIMITIVE_KINDS, Intrinsics, ViewConfig, get_object, make_scene, object_mesh,
    object_names, primitive_mesh, read_mesh, write_mesh,
)
from jaxgrasp.objects.library import convex_prism
from jaxgrasp.objects.mesh import box_mesh, capsule_mesh, ellipsoid_mesh, transform_points
from jaxgrasp.objects.base import Primitive
from jaxgrasp.objects.meshfile import load_mesh

PAPER = ["spray_bottle", "electric_drill", "table_tennis_racket", "toy_gun", "water_bottle"]


def _volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def _closed(f):
    """Every edge shared by exactly two faces, in opposite directions."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    fwd = {tuple(x) for x in e}
    return len(fwd) == len(e) and all((b, a) in fwd for a, b in fwd)


def test_objects_import_with_numpy_only():
    code = ("import sys, jaxgrasp.objects as o; o.get_object('toy_gun'); o.object_mesh(o.get_object('toy_gun'));"
            "bad=[m for m in sys.modules if m.split('.')[0] in ('open3d','mujoco','scipy')]; print(bad); "
            "sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_library_has_the_paper_objects():
    assert object_names() == PAPER and list(OBJECTS) == PAPER
    assert get_object("Spray Bottle").name == "spray_bottle"
    with pytest.raises(InputError, match="valid: spray_bottle"):
        get_object("teapot")


@pytest.mark.parametrize("name", PAPER)
def test_object_is_physical_and_realistic(name):
    obj = get_object(name)
    kinds = {p.kind for p in obj.parts}
    assert kinds <= set(PRIMITIVE_KINDS) and "cylinder" not in kinds
    for p in obj.parts:
        if p.kind == "mesh":
            assert len(p.vertices) <= 64  # small convex meshes for MJX
            assert _volume(p.vertices, p.faces) > 0 and _closed(p.faces)
    v, f = object_mesh(obj)
    lo, hi = v.min(0), v.max(0)
    size = hi - lo
    assert lo[2] == pytest.approx(0.0, abs=1e-9)  # rests on z = 0
    assert 0.015 <= size.min() and size.max() <= 0.30  # hand-held objects, metres
    assert 0.05 < obj.mass < 2.0
    assert abs((lo[0] + hi[0]) / 2) < 0.06 and abs((lo[1] + hi[1]) / 2) < 0.06


def test_primitive_meshes_are_closed_with_right_volume():
    cases = [
        (box_mesh((0.1, 0.2, 0.3)), 8 * 0.006),
        (ellipsoid_mesh((0.1, 0.2, 0.3), 48, 96), 4 / 3 * np.pi * 0.006),
        (capsule_mesh(0.1, 0.2, 48, 96), 4 / 3 * np.pi * 1e-3 + np.pi * 0.01 * 0.4),
    ]
    for (v, f), vol in cases:
        assert _closed(f)
        assert _volume(v, f) == pytest.approx(vol, rel=0.01)
    prism = convex_prism(0.05, 0.03, 0.0, 0.1, sides=64)
    assert _volume(prism.vertices, prism.faces) == pytest.approx(np.pi * 0.05 * 0.03 * 0.1, rel=0.01)


def test_primitive_pose_applied():
    part = Primitive("box", (0.01, 0.02, 0.03), pos=(1.0, 2.0, 3.0), quat=(np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)))
    v, _ = primitive_mesh(part)
    assert np.allclose(v.mean(0), [1, 2, 3])
    assert np.allclose(v.max(0) - v.min(0), [0.04, 0.02, 0.06])  # rotated 90 deg about z


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply"])
def test_mesh_file_round_trip(tmp_path, suffix):
    v, f = object_mesh(get_object("water_bottle"), resolution=12)
    path = write_mesh(tmp_path / f"bottle{suffix}", v * 1000.0, f)  # millimetres
    rv, rf = read_mesh(path)
    assert len(rf) == len(f)
    assert _volume(rv, rf) == pytest.approx(_volume(v * 1000.0, f), rel=1e-4)
    loaded = load_mesh(path, scale=0.001, density=1000.0, decompose="hull")  # one filled hull, on request
    obj = loaded.obj
    assert obj.name == "bottle" and loaded.decomposition.method == "hull"
    mv = obj.mesh_vertices
    assert mv[:, 2].min() == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(mv.max(0) - mv.min(0), v.max(0) - v.min(0), atol=1e-5)
    (hull,) = obj.parts
    assert hull.kind == "mesh" and 4 <= len(hull.vertices) <= 64 and _closed(hull.faces)
    hv = _volume(hull.vertices, hull.faces)
    # the bottle's primitives overlap (its mesh's volume exceeds its hull's): the mass comes from
    # the parts, here the one hull
    assert loaded.decomposition.convexity > 1.0 and loaded.volume_from == "parts"
    assert hv > 0 and obj.mass == pytest.approx(1000.0 * hv)
    # the hull encloses (nearly) the whole mesh: it is the physics proxy
    assert _volume(hull.vertices, hull.faces) >= 0.8 * _volume(mv, obj.mesh_faces)


def test_mesh_files_written_by_open3d(tmp_path):
    import open3d as o3d  # a dependency of the project (the tests may use it; jaxgrasp.objects does not)

    m = o3d.geometry.TriangleMesh.create_box(0.1, 0.2, 0.3)
    for suffix, ascii_ in ((".ply", True), (".ply", False), (".stl", False), (".obj", True)):
        path = tmp_path / f"box_{ascii_}{suffix}"
        if suffix == ".stl":
            m.compute_triangle_normals()
        o3d.io.write_triangle_mesh(str(path), m, write_ascii=ascii_)
        v, f = read_mesh(path)
        assert abs(_volume(v, f)) == pytest.approx(0.006, rel=1e-5)


def test_mesh_file_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_mesh(tmp_path / "none.obj")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00garbage" * 3)
    with pytest.raises(InputError, match="bad.stl: cannot be parsed"):
        read_mesh(bad)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(InputError, match="empty"):
        read_mesh(empty)
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match="non-finite"):
        read_mesh(nan)
    other = tmp_path / "x.3ds"
    other.write_text("x")
    with pytest.raises(InputError, match="unknown mesh format"):
        read_mesh(other)


def test_scene_camera_looks_at_object():
    obj = get_object("electric_drill")
    intr = Intrinsics().scaled(0.5)
    sc = make_scene(obj, ViewConfig(distance=0.7, elevation_deg=50.0, azimuth_deg=30.0), intr)
    T = sc.camera_pose
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert R[:, 1] @ [0, 0, 1] < 0  # image y points down in the world
    v, _ = object_mesh(obj)
    centre_w = transform_points(sc.object_pose, (v.min(0) + v.max(0))[None] / 2)
    c = transform_points(np.linalg.inv(T), centre_w)[0]
    assert c[2] == pytest.approx(0.7)
    u, w = intr.fx * c[0] / c[2] + intr.cx, intr.fy * c[1] / c[2] + intr.cy
    assert abs(u - intr.cx) < 1 and abs(w - intr.cy) < 1
    with pytest.raises(InputError, match="ViewConfig.distance"):
        ViewConfig(distance=-1.0)

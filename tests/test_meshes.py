"""A user's mesh simulated as itself: the convex decomposition of a non-convex mesh (a mug), its
cache, and the placement conventions."""

from __future__ import annotations

import time

import numpy as np
import pytest

from jaxgrasp.errors import InputError
from jaxgrasp.objects import meshfile
from jaxgrasp.objects.meshfile import convex_hull_mesh, load_mesh, object_from_mesh, write_mesh

R, H, WALL, BOTTOM = 0.04, 0.10, 0.006, 0.008  # mug: outer radius, height, wall, bottom [m]


def mug_mesh(sections: int = 32):
    """A mug: a revolved cup profile (open cavity of radius R - WALL down to BOTTOM) and a
    C-shaped handle of three boxes that reach into the wall, not into the cavity."""
    import trimesh

    profile = np.array([[0, 0], [R, 0], [R, H], [R - WALL, H], [R - WALL, BOTTOM], [0, BOTTOM]])
    body = trimesh.creation.revolve(profile, sections=sections)
    boxes = []
    for ext, pos in (((0.03, 0.012, 0.01), (R + 0.012, 0, 0.08)), ((0.03, 0.012, 0.01), (R + 0.012, 0, 0.02)),
                     ((0.01, 0.012, 0.07), (R + 0.022, 0, 0.05))):
        boxes.append(trimesh.creation.box(extents=ext, transform=trimesh.transformations.translation_matrix(pos)))
    m = trimesh.util.concatenate([body, *boxes])
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


@pytest.fixture(scope="module")
def mug(tmp_path_factory):
    """The mug as an OBJ in millimetres, loaded once with a fresh cache (first call: CoACD)."""
    folder = tmp_path_factory.mktemp("mug")
    v, f = mug_mesh()
    path = write_mesh(folder / "mug.obj", v * 1000.0, f)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(meshfile.CACHE_ENV, str(folder / "cache"))
        t0 = time.perf_counter()
        loaded = load_mesh(path, scale=0.001, density=1000.0)
        seconds = time.perf_counter() - t0
    print(f"mug: {len(loaded.decomposition.parts)} parts in {seconds:.2f} s "
          f"(vertices {[len(p[0]) for p in loaded.decomposition.parts]})")
    return path, folder / "cache", loaded


def _probe_contacts(parts, axis=(0.0, 0.0), probe_z=(0.03, 0.09), probe_radius=0.015):
    """Contacts of a vertical capsule on the mug's cavity axis ``axis`` (x, y) with static convex
    mesh geoms."""
    import mujoco

    spec = mujoco.MjSpec()
    for i, (v, f) in enumerate(parts):
        spec.add_mesh(name=f"m{i}", uservert=np.asarray(v, float).ravel().tolist(),
                      userface=np.asarray(f, int).ravel().tolist())
        spec.worldbody.add_geom(name=f"part{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{i}")
    body = spec.worldbody.add_body(name="probe", pos=[axis[0], axis[1], (probe_z[0] + probe_z[1]) / 2])
    body.add_freejoint()
    body.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                  size=[probe_radius, (probe_z[1] - probe_z[0]) / 2, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    probe = model.geom("probe").id
    return sum(1 for c in data.contact[: data.ncon] if probe in (c.geom1, c.geom2))


def test_mug_decomposed_keeps_its_cavity(mug):
    path, _, loaded = mug
    obj = loaded.obj
    dec = loaded.decomposition
    assert dec.method == "coacd" and not dec.cached and dec.convexity < 0.6
    assert 3 <= len(obj.parts) <= 16
    import trimesh

    for p in obj.parts:
        assert p.kind == "mesh" and 4 <= len(p.vertices) <= 64
        for facet in trimesh.Trimesh(p.vertices, p.faces, process=False).facets:  # MJX's polygons
            assert len(np.unique(p.faces[facet])) <= meshfile.MAX_FACE_VERTICES
    parts = [(p.vertices, p.faces) for p in obj.parts]
    hull = convex_hull_mesh(obj.mesh_vertices, 64)
    # the decomposition still covers the mug (no part lost): its extent is the mesh's
    allv = np.concatenate([p.vertices for p in obj.parts])
    assert np.allclose(allv.min(0), obj.mesh_vertices.min(0), atol=0.004)
    assert np.allclose(allv.max(0), obj.mesh_vertices.max(0), atol=0.004)
    # a probe inside the cavity: free in the decomposed mug, colliding with the filled hull
    axis = -loaded.offset[:2]  # the cup's axis in the footprint frame (the handle shifts the footprint)
    assert np.allclose(axis, [-0.0135, 0.0], atol=1e-3)
    assert _probe_contacts(parts, axis) == 0
    assert _probe_contacts([hull], axis) > 0
    # and a probe through the wall collides with the decomposed mug too
    assert _probe_contacts(parts, axis, probe_radius=0.045) > 0
    # mass from the closed mesh's volume (cup + handle boxes) at the density given
    assert loaded.volume_from == "mesh"
    assert obj.mass == pytest.approx(1000.0 * loaded.volume)
    cup = np.pi * (R ** 2 * H - (R - WALL) ** 2 * (H - BOTTOM))
    assert cup < loaded.volume < cup * 1.3


def test_mug_decomposition_is_cached(mug, monkeypatch):
    path, cache, first = mug
    import coacd

    def fail(*a, **k):
        raise AssertionError("coacd ran although the decomposition is cached")

    monkeypatch.setattr(coacd, "run_coacd", fail)
    monkeypatch.setenv(meshfile.CACHE_ENV, str(cache))
    t0 = time.perf_counter()
    again = load_mesh(path, scale=0.001, density=1000.0)
    print(f"cache hit: {time.perf_counter() - t0:.3f} s")
    assert again.decomposition.cached and again.decomposition.path.parent == cache / "convex"
    assert len(list((cache / "convex").iterdir())) == 1  # one entry, no temporary left
    assert len(again.obj.parts) == len(first.obj.parts)
    for a, b in zip(again.obj.parts, first.obj.parts):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    # other settings are another entry (here: would run coacd, which fails)
    with pytest.raises(AssertionError, match="coacd ran"):
        load_mesh(path, scale=0.001, threshold=0.2)


def test_placement_conventions_and_offset(mug, monkeypatch):
    path, cache, _ = mug
    monkeypatch.setenv(meshfile.CACHE_ENV, str(cache))
    v, f = mug_mesh()
    shifted = write_mesh(path.with_name("shifted.obj"), v + [0.1, -0.2, 0.3], f)
    foot = load_mesh(shifted, decompose="hull")
    file = load_mesh(shifted, decompose="hull", origin="file")
    assert np.allclose(foot.offset, [0.1 + 0.0135, -0.2, 0.3], atol=1e-9)  # footprint centre, table
    assert np.allclose(file.offset, 0.0)
    assert np.allclose(file.obj.mesh_vertices, v + [0.1, -0.2, 0.3])
    assert np.allclose(foot.obj.mesh_vertices + foot.offset, file.obj.mesh_vertices)
    assert foot.obj.mesh_vertices[:, 2].min() == pytest.approx(0.0)
    assert np.allclose(foot.obj.parts[0].vertices + foot.offset, file.obj.parts[0].vertices)
    assert len(foot.obj.parts) == 1  # the old filled proxy, on request


def test_convex_mesh_keeps_one_hull_and_bad_options(tmp_path, monkeypatch):
    import trimesh

    monkeypatch.setenv(meshfile.CACHE_ENV, str(tmp_path / "cache"))
    box = trimesh.creation.box(extents=(0.05, 0.08, 0.12))
    path = write_mesh(tmp_path / "box.stl", box.vertices, box.faces)
    got = load_mesh(path, mass=0.3)
    assert got.decomposition.method == "hull" and len(got.obj.parts) == 1
    assert got.decomposition.convexity == pytest.approx(1.0) and got.obj.mass == 0.3
    assert not (tmp_path / "cache").exists()  # a hull is not cached
    for kw, match in (({"decompose": "vhacd"}, "decompose: must be one of auto, coacd, hull"),
                      ({"origin": "centre"}, "origin: must be one of footprint, file"),
                      ({"mass": -1.0}, "mass: must be > 0"),
                      ({"threshold": 0.0}, r"threshold: .* in \(0, 1\]"),
                      ({"max_parts": 0}, "max_parts: must be >= 1")):
        with pytest.raises(InputError, match=match):
            object_from_mesh(path, **kw)


def test_mug_in_the_physics_scene(mug):
    """The decomposed mug becomes one convex mesh geom per part in the verification scene (and
    MJX takes the model), with the total mass as given."""
    import mujoco

    from jaxgrasp.sim import build_scene

    _, _, loaded = mug
    obj = loaded.obj
    scene = build_scene(obj=obj, object_pose=np.eye(4), gripper=(0.04, 0.06, 0.05))
    m = scene.model
    geoms = scene.groups["object"]
    assert len(geoms) == len(obj.parts)
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in geoms)
    assert m.body_mass[m.body("object").id] == pytest.approx(obj.mass, rel=1e-6)
    import warnings

    from mujoco import mjx

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. "a coplanar face with more than 20 vertices"
        mjx.put_model(m)

"""The object's true surface as a cloud: perfect perception, for diagnostics.

:func:`true_cloud` samples the whole outer surface of a scene's target object from its own
geometry (no camera, no noise, no occlusion) and returns it as an
:class:`~jaxgrasp.types.ObjectCloud` in the scene camera's frame, with the true table plane and
no unseen part (nothing is hidden). ``jaxgrasp bench --quality --true-surface`` plans on it, so
that the benchmark can tell what the perception of a single noisy view costs from what the
hand and the planner cannot do even on a perfect cloud.

The surface: every part's render mesh (:func:`jaxgrasp.objects.mesh.primitive_mesh`, or the
object's own mesh) sampled uniformly by area with its outward face normals; a sample that lies
inside another part (tested 1 mm out along its normal: parts overlap, e.g. a bottle's neck
inside its shoulder) is not on the outer surface and is dropped, as is the face the object
stands on (within :data:`ON_TABLE` of the table top, facing down); then the samples are
averaged per voxel of ``voxel`` [m] (points and normals), like the pipeline's voxel step.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["true_cloud", "surface_samples", "ON_TABLE"]

ON_TABLE = 0.0015
"""[m] samples lower than this above the table top whose normal points down are the face the
object stands on (hidden by the table, never a contact)."""

_OUTSIDE_TEST = 0.001  # [m] how far out along its normal a sample is tested for lying in another part


def _area_samples(v: np.ndarray, f: np.ndarray, spacing: float, rng) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area2 = np.linalg.norm(cross, axis=1)
    keep = area2 > 1e-18
    a, b, c, cross, area2 = a[keep], b[keep], c[keep], cross[keep], area2[keep]
    total = 0.5 * float(area2.sum())
    n = max(1, int(np.ceil(4.0 * total / spacing**2)))  # about 4 samples per voxel face
    tri = rng.choice(len(a), size=n, p=area2 / area2.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    p = (1 - s)[:, None] * a[tri] + (s * (1 - r2))[:, None] * b[tri] + (s * r2)[:, None] * c[tri]
    return p, cross[tri] / area2[tri, None]


def surface_samples(obj, object_pose, spacing: float, seed: int = 0, resolution: int = 32):
    """``(points, normals, part)``: area-uniform samples of the outer surface of ``obj`` (an
    :class:`~jaxgrasp.objects.base.ObjectModel`) placed by ``object_pose`` ``(4, 4)``
    (world-from-object), world frame [m], outward unit normals, and the index of the part each
    sample lies on (-1 for an object given by its own mesh). About four samples per
    ``spacing`` x ``spacing`` [m] of surface; samples inside another part are dropped."""
    import open3d as o3d

    from ..objects.mesh import primitive_mesh, transform_points

    T = np.asarray(object_pose, float)
    rng = np.random.default_rng(seed)
    if obj.mesh_vertices is not None and obj.mesh_faces is not None:
        meshes = [(np.asarray(obj.mesh_vertices, float), np.asarray(obj.mesh_faces, np.int64))]
    else:
        meshes = [primitive_mesh(p, resolution) for p in obj.parts]
    meshes = [(transform_points(T, v), f) for v, f in meshes]
    pts, nrm, part = [], [], []
    for i, (v, f) in enumerate(meshes):
        p, n = _area_samples(v, f, spacing, rng)
        pts.append(p)
        nrm.append(n)
        part.append(np.full(len(p), i if len(meshes) > 1 else -1))
    pts, nrm, part = np.concatenate(pts), np.concatenate(nrm), np.concatenate(part)
    if len(meshes) > 1:
        probe = o3d.core.Tensor((pts + _OUTSIDE_TEST * nrm).astype(np.float32))
        inside = np.zeros(len(pts), bool)
        for i, (v, f) in enumerate(meshes):
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
            occ = scene.compute_occupancy(probe).numpy() > 0.5
            inside |= occ & (part != i)
        pts, nrm, part = pts[~inside], nrm[~inside], part[~inside]
    return pts, nrm, part


def true_cloud(scene, voxel: float = 0.003, seed: int = 0, min_points: int = 3):
    """The target object of ``scene`` (a :class:`~jaxgrasp.objects.base.TableScene`) as a
    complete, noise-free :class:`~jaxgrasp.types.ObjectCloud`: its outer surface
    (:func:`surface_samples`) without the face it stands on, averaged per voxel of edge
    ``voxel`` [m] in ``(0, 0.05]``, in the camera frame of ``scene.camera_pose``, with the true
    table plane and no unseen points. Unpadded (``pad=False``)."""
    from ..types import ObjectCloud

    if not (isinstance(voxel, (int, float)) and 0.0 < float(voxel) <= 0.05):
        raise InputError(f"voxel: must lie in (0, 0.05] m, got {voxel!r}")
    pts, nrm, _ = surface_samples(scene.obj, scene.object_pose, float(voxel), seed)
    bottom = (pts[:, 2] < scene.table_z + ON_TABLE) & (nrm[:, 2] < -0.5)
    pts, nrm = pts[~bottom], nrm[~bottom]
    key = np.floor(pts / float(voxel)).astype(np.int64)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    P = np.zeros((len(count), 3))
    N = np.zeros((len(count), 3))
    np.add.at(P, inv, pts)
    np.add.at(N, inv, nrm)
    P /= count[:, None]
    length = np.linalg.norm(N, axis=1)
    ok = length > 1e-6  # opposite faces of a thin part in one voxel cancel: no normal there
    P, N = P[ok], N[ok] / length[ok, None]
    Tc = np.asarray(scene.camera_pose, float)  # world-from-camera
    R, t = Tc[:3, :3], Tc[:3, 3]
    P_cam = (P - t) @ R
    N_cam = N @ R
    up = np.array([0.0, 0.0, 1.0])
    plane = np.concatenate([R.T @ up, [float(up @ t - scene.table_z)]])
    return ObjectCloud.create(P_cam, N_cam, None, plane=plane, pad=False, orient=False, min_points=min_points)

"""The physics scene: table, object (and its neighbours), UR5 and generated hand, as one MJCF model.

World frame: z up, table top at ``table_z`` (a plane: MJX collides planes with every primitive).
The UR5 stands on the table at ``SimScene.base_pose``; by default ``SimConfig.base_distance``
from the object towards the camera (the robot works from the side the camera sees), its base -x
axis facing the object (the UR5's home pose reaches along its base -x).

Collision filtering (``contype``/``conaffinity`` bits): table 1, object 2, hand 4, arm 8, other
objects 16. Pairs that collide: object-table, hand-table, arm-table, hand-object. Arm-object,
arm-hand, arm-arm and hand-hand are off (few contacts; MJX evaluates every enabled pair at every
step).

Other objects (``TableScene.others``, clutter): each is a free body ``other{k}`` (free joint
``other{k}``, geoms ``other{k}_{i}``) with the target's geom conventions (density from its mass,
the object friction, torsion, priority and solref of the target, explicit ``<pair>`` per part with
the table). They collide with the table, the target, each other, the hand and the arm: unlike
the target, which the arm cannot reach before the hand, a neighbour can stand where the arm
passes (forearm and wrist over a tall neighbour), and that must count. With no others the model
is exactly the single-object one.

Fixed objects (``TableScene.fixed``: a wall behind the table): static bodies ``fixed{k}`` (no joint;
geoms ``fixed{k}_{i}``) with the table's collision bit and friction, so the hand and the arm collide
with them as with the table (the ``table`` role: a hand or arm touching a wall is a collision with
the surroundings, ``hit_table``), and so do the target and the other objects.

Contact parameters:

* hand-object: the object's (geom priority), ``SimConfig.object_friction`` (sliding) and
  ``object_torsion`` (torsional, condim 4: a two-finger grasp resists a turn about the line
  between its contacts only through it; MJX supports condim 4 with both cones);
* friction cone: elliptic (``SimConfig.cone``): Coulomb's law, the same limit in every tangent
  direction (the pyramidal cone allows 29 % less between its edges; tests/test_friction.py);
* friction impedance: ``impratio`` 10 (``SimConfig.impratio``): below the friction limit a contact
  holds instead of creeping as MuJoCo's soft constraints let it at 1; the limit is unchanged;
* object-table: explicit ``<pair>`` per object part, condim 3, ``table_friction`` (a plastic or
  cardboard object on a wooden or laminate table: about 0.4);
* robot-table: ``table_friction`` (condim 3; MJX has no frictionless contacts with the elliptic
  cone); with ``cone: pyramidal`` frictionless (condim 1: they only detect and stop a collision,
  and cost one constraint row instead of four).

Object mass: ``ObjectModel.mass`` (given per object), spread over the parts' volume; a cloud's
convex proxy (:func:`proxy_object`) takes a household density (``SimConfig.object_density``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from ..errors import InputError, SimulationError
from ..objects.base import ObjectModel, Primitive, TableScene
from ..settings import setting
from ..perception.unseen import depth_cap_mask
from .gripper import HandConfig, HandGeometry, gripper_mjcf
from .ur5 import arm_mjcf

__all__ = ["SimConfig", "SimScene", "build_scene", "cloud_proxy", "proxy_object", "proxy_points", "object_volume", "PROXY_SHAPES",
           "CONES"]

#: MuJoCo friction cones ``SimConfig.cone`` accepts (the first is the default).
CONES = ("elliptic", "pyramidal")

#: How a partly seen object's convex proxy is shaped (:func:`proxy_points`, ``sim.proxy_shape``).
PROXY_SHAPES = ("depth_capped", "seen_unseen")

TABLE_BITS = (1, 0)
OBJECT_BITS = (2, 0)  # object-table contacts come from explicit pairs (their own friction)
HAND_BITS = (4, 3)
ARM_BITS = (8, 1)
OTHER_BITS = (16, 2 | 4 | 8 | 16)  # other objects: with the target, the hand, the arm and each other


@dataclasses.dataclass(frozen=True)
class SimConfig(HandConfig):
    """Physics settings shared by both backends, and the generated hand's options (the fields
    of :class:`~jaxgrasp.sim.gripper.HandConfig`); the ``sim`` section of a configuration.

    Attributes:
      (the hand's options): see :class:`~jaxgrasp.sim.gripper.HandConfig`.
      timestep: physics step [s], in (0, 0.01].
      iterations: constraint-solver iterations (Newton), >= 1.
      ls_iterations: line-search iterations, >= 1.
      cone: MuJoCo's friction cone, ``"elliptic"`` (default: Coulomb's law, tangential force up
        to ``mu N`` in every direction) or ``"pyramidal"`` (four edges: ``mu N`` along the two
        tangent basis vectors, ``mu N / sqrt(2)`` between them; the models before 2026-12-17 used
        it, so a grasp slipped under loads the stated friction holds). ``tests/test_friction.py``
        measures both against the Coulomb limit.
      impratio: MuJoCo's ratio of frictional to normal constraint impedance (``<option
        impratio>``; elliptic cone), in [1, 100]. Default 10. MuJoCo's soft contacts let a
        contact loaded *below* its friction limit creep; the creep is a regulariser, not part of
        Coulomb's law. At MuJoCo's own default of 1, a 0.17 kg racket pinched by the fingertips
        slid 26 mm down the pads in 1.5 s of hold and tugs, and a block pushed at half its limit
        crept 0.13 mm/s. At 10 the racket slid 3 mm and the block 0.01 mm/s. The limit itself does
        not move: pushed at 1.03 and 1.1 of it, the block slides 61.6 and 192 mm in 1 s at both
        settings. ``tests/test_friction.py`` measures this. MJX honours the setting with both cones.
      base_distance: horizontal distance from the object to the UR5 base [m], in [0.2, 0.8].
      base_xy: explicit ``(x, y)`` world position of the base [m] (overrides ``base_distance``),
        or None.
      table_friction: sliding friction of object-table contacts, > 0 (and of robot-table contacts
        with the elliptic cone; with the pyramidal one those are frictionless).
      object_friction: sliding friction of the object against the fingers, > 0, or None for each
        :class:`ObjectModel`'s own ``friction``. Default 0.5: plastic, glass, cardboard or
        painted metal against a rubber-like pad span about 0.3-1; 0.5 is a mid, not a generous,
        value (the previous 0.8 held almost anything).
      object_torsion: torsional friction of the object's contacts [m] (MuJoCo's second friction
        value: the torque per newton of normal force), >= 0; 0 turns torsional friction off
        (condim 3). Default 0.002 m: a contact patch of about 5 mm radius at friction 0.5
        (``2/3 mu a``).
      object_density: density of a cloud's convex proxy [kg/m^3] (:func:`proxy_object`), > 0.
        Default 400: a household mix (a filled bottle's hull about 900, a mug's 400, a cereal
        box 150); library objects and meshes keep their stated mass.
      proxy_shape: which points a bare cloud's convex proxy is the hull of, one of
        :data:`PROXY_SHAPES` (:func:`proxy_points`). Default ``depth_capped``: its verdicts
        agreed with the true objects' in 79.9 % of 1562 episodes, ``seen_unseen``'s in 72.4 % of
        1564 (``jaxgrasp bench --quality --proxy-select 16``, with ``--set sim.proxy_shape=...``).
    """

    timestep: float = setting(0.002, "s", 0.0, 0.01, lo_open=True, help="physics step")
    iterations: int = setting(8, lo=1, kind=int, help="constraint-solver iterations (Newton)")
    ls_iterations: int = setting(8, lo=1, kind=int, help="line-search iterations")
    cone: str = setting(CONES[0], choices=CONES, kind=str,
                        help="friction cone: elliptic (Coulomb's) or pyramidal (up to 29 % below it)")
    impratio: float = setting(10.0, "", 1.0, 100.0,
                              help="MuJoCo's frictional-to-normal impedance ratio: above 1, no creep below the friction limit")
    base_distance: float = setting(0.45, "m", 0.2, 0.8, help="horizontal distance from the object to the UR5 base")
    base_xy: Optional[tuple] = setting(None, "m", -10.0, 10.0, kind=list, item=float, length=2, nullable=True,
                                       help="explicit (x, y) world position of the base (null: from base_distance)")
    table_friction: float = setting(0.4, "", 0.0, None, lo_open=True, help="sliding friction of object-table contacts")
    object_friction: Optional[float] = setting(0.5, "", 0.0, None, lo_open=True, nullable=True,
                                               help="object-finger sliding friction (null: each object's own)")
    object_torsion: float = setting(0.002, "m", 0.0, 0.1,
                                    help="torsional friction of the object's contacts (0: off, condim 3)")
    object_density: float = setting(400.0, "kg/m^3", 0.0, 20000.0, lo_open=True,
                                    help="density of a cloud's convex proxy")
    proxy_shape: str = setting("depth_capped", kind=str, choices=PROXY_SHAPES,
                               help="a cloud's convex proxy: depth_capped (the unseen part kept to the seen width "
                                    "behind the object's front) or seen_unseen (all of it)")

    def hand(self, gripper) -> HandGeometry:
        """The :class:`HandGeometry` of one gripper with these options."""
        return HandGeometry.from_gripper(gripper, self)


@dataclasses.dataclass(frozen=True)
class SimScene:
    """A compiled scene and the indices the controller and the judge need.

    Attributes:
      model: the ``mujoco.MjModel``.
      xml: its MJCF text.
      hand: the :class:`HandGeometry`.
      base_pose: ``(4, 4)`` world-from-base (DH frame 0) [m].
      table_z: table height [m].
      object_pose: ``(4, 4)`` initial world-from-object [m].
      approximate: True when the object is a convex proxy of a point cloud.
      arm_qadr, finger_qadr: qpos addresses of the 6 arm joints and the 4 finger joints.
      obj_qadr: qpos address of the object's free joint (7 values: position, quaternion w x y z).
      groups: geom ids per role: ``table``, ``object`` (the target), ``arm``, ``hand``, ``left``,
        ``right``, ``palm`` (``left``/``right``: the phalanx pads of each finger), ``others``
        (every geom of the other objects; empty without them).
      hand_site: site id of the hand frame.
      nu: number of actuators (6 arm position servos, then ``grip``).
      config: the :class:`SimConfig` it was built with.
      obj: the :class:`ObjectModel` simulated (the target).
      others: the other objects, ``(ObjectModel, pose (4, 4) world-from-object [m])`` pairs in
        the order of ``TableScene.others`` (empty for a single object).
      others_qadr: ``(K,)`` int qpos addresses of the other objects' free joints (7 values each:
        position [m], quaternion w x y z), in the order of ``others``.
      others_geoms: per other object, the ``(n_k,)`` int32 geom ids of its parts.
      fixtures: the fixed objects (``TableScene.fixed``), ``(ObjectModel, pose)`` pairs; their
        geoms are in ``groups["table"]``.
    """

    model: object
    xml: str
    hand: HandGeometry
    base_pose: np.ndarray
    table_z: float
    object_pose: np.ndarray
    approximate: bool
    arm_qadr: np.ndarray
    finger_qadr: np.ndarray
    obj_qadr: int
    groups: dict
    hand_site: int
    nu: int
    config: SimConfig
    obj: ObjectModel = None
    others: tuple = ()
    others_qadr: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    others_geoms: tuple = ()
    fixtures: tuple = ()

    @property
    def n_others(self) -> int:
        """Number of other objects (K)."""
        return len(self.others)

    def others_start(self) -> tuple[np.ndarray, np.ndarray]:
        """Initial poses of the other objects: positions ``(K, 3)`` [m] and quaternions ``(K, 4)``
        (w, x, y, z), world frame (the model's ``qpos0`` at :attr:`others_qadr`)."""
        q0 = np.asarray(self.model.qpos0, float)
        a = np.asarray(self.others_qadr, np.int64)
        return (q0[a[:, None] + np.arange(3)].reshape(-1, 3), q0[a[:, None] + 3 + np.arange(4)].reshape(-1, 4))

    def com_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """The centres of mass [m] of the target ``(3,)`` and of the other objects ``(K, 3)``,
        each in its own body frame (the model's ``body_ipos``)."""
        m = self.model
        body = {int(a): int(m.jnt_bodyid[j]) for j, a in enumerate(np.asarray(m.jnt_qposadr))}
        own = np.asarray(m.body_ipos[body[int(self.obj_qadr)]], float).copy()
        rest = [np.asarray(m.body_ipos[body[int(a)]], float) for a in np.asarray(self.others_qadr).reshape(-1)]
        return own, (np.stack(rest) if rest else np.zeros((0, 3)))

    def world_to_base(self, T_world: np.ndarray) -> np.ndarray:
        """Map ``(..., 4, 4)`` world poses into the arm base frame."""
        return np.linalg.inv(self.base_pose) @ np.asarray(T_world)


# ---------------------------------------------------------------------------------------------


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.ravel(v))


def _part_volume(p: Primitive) -> float:
    s = p.size
    if p.kind == "box":
        return 8 * s[0] * s[1] * s[2]
    if p.kind == "sphere":
        return 4 / 3 * math.pi * s[0] ** 3
    if p.kind == "capsule":
        return math.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * math.pi * s[0] ** 3
    if p.kind == "ellipsoid":
        return 4 / 3 * math.pi * s[0] * s[1] * s[2]
    from scipy.spatial import ConvexHull  # parts are convex meshes

    try:
        return float(ConvexHull(np.asarray(p.vertices, float)).volume)
    except Exception:  # noqa: BLE001 - degenerate (flat) mesh: no volume
        return 0.0


def object_volume(obj: ObjectModel) -> float:
    """Sum of the parts' volumes [m^3] (overlaps counted twice: only used to spread the mass)."""
    return float(sum(_part_volume(p) for p in obj.parts))


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    R = np.asarray(R, float)
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = math.copysign(x, R[2, 1] - R[1, 2])
    y = math.copysign(y, R[0, 2] - R[2, 0])
    z = math.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def proxy_points(seen, unseen, camera_position, shape: str = "depth_capped") -> np.ndarray:
    """The world points ``(n, 3)`` [m] whose convex hull (:func:`proxy_object`) stands for a
    partly seen object in physics.

    Args:
      seen: ``(n, 3)`` the object's seen points [m], world frame (z up).
      unseen: ``(u, 3)`` its unseen part [m], world frame: perception's rays from the silhouette
        away from the camera, ``unseen.depth`` long (:func:`jaxgrasp.perception.unseen_points`).
      camera_position: ``(3,)`` the camera centre [m], world frame.
      shape: ``"seen_unseen"``: every seen and unseen point (the whole unseen curtain: a can of
        6.7 cm seen from the side becomes a hull about 15 cm deep); ``"depth_capped"``: the
        unseen points kept only up to ``W`` behind the object's nearest seen point, along the
        horizontal viewing direction (from the camera to the seen points' mean), ``W`` the seen
        points' extent across that direction: an object about as deep as it is wide (the can's
        hull 7 cm deep).
    """
    if shape not in PROXY_SHAPES:
        raise InputError(f"shape: must be one of {', '.join(PROXY_SHAPES)}, got {shape!r}")
    seen = np.asarray(seen, float).reshape(-1, 3)
    unseen = np.asarray(unseen, float).reshape(-1, 3)
    cam = np.asarray(camera_position, float).reshape(3)
    if shape == "seen_unseen":
        return np.concatenate([seen, unseen])
    return np.concatenate([seen, unseen[depth_cap_mask(seen, unseen, cam, (0.0, 0.0, 1.0))]])


def cloud_proxy(seen, unseen, camera_pose, table_z: float = 0.0, config: "SimConfig" = None,
                name: str = "cloud_proxy"):
    """The convex proxy of one perceived object: ``(ObjectModel, world-from-object (4, 4))``.

    ``seen`` ``(n, 3)`` and ``unseen`` ``(u, 3)`` [m] in the CAMERA frame, ``camera_pose``
    ``(4, 4)`` world-from-camera; shaped by ``config.proxy_shape`` (:func:`proxy_points`), mass
    from ``config.object_density``, friction ``config.object_friction`` (0.5 when None)
    (:func:`proxy_object`). ``config`` default: :class:`SimConfig`."""
    config = SimConfig() if config is None else config
    pose = np.asarray(camera_pose, float)

    def world(p):
        return np.asarray(p, float).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]

    pts = proxy_points(world(seen), world(unseen), pose[:3, 3], config.proxy_shape)
    return proxy_object(pts, table_z=table_z, density=config.object_density,
                        friction=config.object_friction or 0.5, name=name)


def proxy_object(points, table_z: float = 0.0, mass: Optional[float] = None, friction: float = 0.5,
                 max_vertices: int = 64, name: str = "cloud_proxy", *, density: float = 400.0):
    """A convex-hull proxy of a bare point cloud: ``(ObjectModel, world-from-object (4, 4))``.

    ``mass`` [kg]: default ``density`` [kg/m^3] (a household density, see
    :attr:`SimConfig.object_density`) times the hull's volume, clipped to [0.02, 5] kg.

    ``points`` ``(n, 3)`` [m] in the world frame (z up); the hull is extended down to the table
    (every point is also projected onto ``z = table_z``) so that the proxy stands on it. At most
    ``max_vertices`` hull vertices are kept (farthest-point subsampling) so MJX stays fast. The
    result is an approximation of the unseen back of the object: outcomes say so.
    """
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4:
        raise InputError(f"points: expected (n >= 4, 3) world points [m], got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("points: all values must be finite")
    foot = pts.copy()
    foot[:, 2] = table_z
    allp = np.concatenate([pts[pts[:, 2] > table_z], foot])
    try:
        hull = ConvexHull(allp)
    except Exception as exc:  # noqa: BLE001 - qhull's errors are opaque
        raise SimulationError(f"points: cannot build a convex proxy ({exc})") from None
    v = allp[hull.vertices]
    if len(v) > max_vertices:
        keep = [int(np.argmax(v[:, 2]))]
        dist = np.linalg.norm(v - v[keep[0]], axis=1)
        while len(keep) < max_vertices:
            i = int(np.argmax(dist))
            keep.append(i)
            dist = np.minimum(dist, np.linalg.norm(v - v[i], axis=1))
        v = v[keep]
        hull = ConvexHull(v)
        v = v[hull.vertices]
    hull = ConvexHull(v)
    centre = np.array([v[:, 0].mean(), v[:, 1].mean(), table_z])
    local = v - centre
    faces = np.asarray(hull.simplices, int).copy()
    inside = local.mean(axis=0)
    a, b, c = local[faces[:, 0]], local[faces[:, 1]], local[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - inside) < 0
    faces[flip] = faces[flip][:, ::-1]  # outward winding
    part = Primitive("mesh", vertices=local, faces=faces)
    if mass is None:
        mass = float(np.clip(density * float(hull.volume), 0.02, 5.0))
    obj = ObjectModel(name=name, parts=(part,), mass=mass, friction=friction)
    T = np.eye(4)
    T[:3, 3] = centre
    return obj, T


def _parts_xml(obj: ObjectModel, geom: str, mesh: str, attrs: str) -> tuple[list, list]:
    """MJCF ``(mesh assets, geoms)`` of ``obj``'s parts: geoms ``{geom}{i}`` (part frames, relative
    to their body), mesh assets ``{mesh}{i}`` for mesh parts, each geom with ``attrs``."""
    assets, geoms = [], []
    for i, p in enumerate(obj.parts):
        common = f'name="{geom}{i}" pos="{_fmt(p.pos)}" quat="{_fmt(p.quat)}" {attrs}'
        if p.kind == "mesh":
            assets.append(
                f'<mesh name="{mesh}{i}" vertex="{_fmt(np.asarray(p.vertices))}" '
                f'face="{" ".join(str(int(k)) for k in np.ravel(p.faces))}"/>'
            )
            geoms.append(f'<geom type="mesh" mesh="{mesh}{i}" {common}/>')
        else:
            geoms.append(f'<geom type="{p.kind}" size="{_fmt(p.size)}" {common}/>')
    return assets, geoms


def _body_xml(name: str, pose: np.ndarray, geoms: list, free: bool) -> str:
    """MJCF body ``name`` at ``pose`` ``(4, 4)`` world-from-body [m] holding ``geoms``; with
    ``free`` a free joint of the same name, else static (welded to the world)."""
    pos = np.asarray(pose)[:3, 3]
    quat = _mat_to_quat(np.asarray(pose)[:3, :3])
    joint = f'  <freejoint name="{name}"/>\n' if free else ""
    return f'<body name="{name}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">\n{joint}  ' + "\n  ".join(geoms) + "\n</body>"


def _object_xml(obj: ObjectModel, pose: np.ndarray, config: "SimConfig" = None, *, body: str = "object",
                geom: str = "obj", mesh: str = "obj_mesh", bits: tuple = OBJECT_BITS,
                rgba: str = "0.85 0.45 0.2 1"):
    """MJCF ``(assets, body, pairs)`` of one free object: body and free joint ``body``, geoms
    ``{geom}{i}``, mesh assets ``{mesh}{i}``, collision bits ``bits`` (contype, conaffinity);
    the defaults are the target's."""
    config = SimConfig() if config is None else config
    vol = object_volume(obj)
    if vol <= 0:
        raise SimulationError(f"ObjectModel.parts: object {obj.name!r} has zero volume")
    density = obj.mass / vol
    mu = obj.friction if config.object_friction is None else config.object_friction
    torsion = config.object_torsion
    condim = 4 if torsion > 0 else 3
    ct, ca = bits
    assets, geoms = _parts_xml(obj, geom, mesh, (
        f'density="{density:.9g}" friction="{mu:.6g} {torsion:.6g} 0.0001" condim="{condim}" priority="2" '
        f'solref="0.005 1" contype="{ct}" conaffinity="{ca}" rgba="{rgba}"'))
    pairs = [f'<pair geom1="table" geom2="{geom}{i}" condim="3" solref="0.005 1" '
             f'friction="{config.table_friction:.6g} {config.table_friction:.6g} 0.005 0.0001 0.0001"/>'
             for i in range(len(obj.parts))]
    return "\n".join(assets), _body_xml(body, pose, geoms, free=True), "\n".join(pairs)


def _fixed_xml(obj: ObjectModel, pose: np.ndarray, config: "SimConfig", k: int):
    """MJCF ``(assets, body)`` of fixed object ``k``: a static body ``fixed{k}`` (no joint) at
    ``pose`` ``(4, 4)`` world-from-object [m], geoms ``fixed{k}_{i}`` with the table's collision
    bit, friction and priority; with ``conaffinity`` the target's and the other objects' bits, so
    they collide with it too (the hand and the arm do through their own ``conaffinity``)."""
    condim = 1 if config.cone == "pyramidal" else 3
    assets, geoms = _parts_xml(obj, f"fixed{k}_", f"fixed{k}_mesh", (
        f'contype="{TABLE_BITS[0]}" conaffinity="{OBJECT_BITS[0] | OTHER_BITS[0]}" condim="{condim}" priority="1" '
        f'friction="{config.table_friction:.6g} 0.005 0.0001" rgba="0.8 0.8 0.78 1"'))
    return "\n".join(assets), _body_xml(f"fixed{k}", pose, geoms, free=False)


def default_base_pose(object_pose: np.ndarray, camera_pose: Optional[np.ndarray], table_z: float,
                      config: SimConfig) -> np.ndarray:
    """World-from-base ``(4, 4)``: base on the table, its -x axis towards the object."""
    obj = np.asarray(object_pose)[:3, 3]
    if config.base_xy is not None:
        xy = np.asarray(config.base_xy, float)
    else:
        if camera_pose is not None:
            d = np.asarray(camera_pose)[:2, 3] - obj[:2]
        else:
            d = np.array([1.0, 0.0])
        if np.linalg.norm(d) < 1e-6:
            d = np.array([1.0, 0.0])
        d = d / np.linalg.norm(d)
        xy = obj[:2] + config.base_distance * d
    x = np.append(xy - obj[:2], 0.0)
    x = x / max(np.linalg.norm(x), 1e-9)  # base x points away from the object
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = [xy[0], xy[1], table_z]
    return T


def build_scene(scene: TableScene | None = None, gripper=None, config: SimConfig = SimConfig(), *,
                obj: Optional[ObjectModel] = None, object_pose=None, table_z: float = 0.0,
                camera_pose=None, approximate: bool = False, others=(), fixtures=()) -> SimScene:
    """Compile the physics scene for one object (the target), its neighbours and one gripper.

    Args:
      scene: a :class:`TableScene` (object, its pose, the other objects, the camera, the table
        height), or None and give ``obj``/``object_pose``/``table_z``/``camera_pose``/``others``
        directly (e.g. a :func:`proxy_object` of a bare cloud, with ``approximate=True``).
      gripper: a single :class:`jaxgrasp.Gripper` or ``(r1, r2, w)`` [m].
      config: :class:`SimConfig`.
      others: without ``scene``: other objects, ``(ObjectModel, pose (4, 4) world-from-object
        [m])`` pairs, each simulated as a free body (see the module's notes).
      fixtures: without ``scene``: immovable objects, the same pairs, static bodies (with a
        ``scene``: its ``others`` named in ``scene.fixed``).
    """
    import mujoco

    if scene is not None:
        obj, object_pose, table_z, camera_pose = scene.obj, scene.object_pose, scene.table_z, scene.camera_pose
        others = tuple(o for k, o in enumerate(scene.others) if k not in scene.fixed)
        fixtures = tuple(scene.others[k] for k in scene.fixed)
    if obj is None or object_pose is None:
        raise InputError("build_scene: give a TableScene, or obj and object_pose")
    if gripper is None:
        raise InputError("build_scene: gripper is required (a Gripper or (r1, r2, w) [m])")
    object_pose = np.asarray(object_pose, float)
    if object_pose.shape != (4, 4):
        raise InputError(f"object_pose: expected (4, 4), got {object_pose.shape}")
    if scene is None and (others or fixtures):  # validated as TableScene.others are
        others = TableScene(obj=obj, object_pose=object_pose, camera_pose=None, others=others).others
        fixtures = TableScene(obj=obj, object_pose=object_pose, camera_pose=None, others=fixtures).others
    hand = config.hand(gripper)
    base = default_base_pose(object_pose, camera_pose, table_z, config)
    arm_bodies, arm_acts = arm_mjcf(collide=ARM_BITS)
    hand_bodies, tendon, grip = gripper_mjcf(hand, collide=HAND_BITS)
    arm_bodies = arm_bodies.replace("{hand}", hand_bodies)
    assets, obj_body, pairs = _object_xml(obj, object_pose, config)
    others = tuple(others or ())
    for k, (o, T) in enumerate(others):
        a_k, b_k, p_k = _object_xml(o, T, config, body=f"other{k}", geom=f"other{k}_", mesh=f"other{k}_mesh",
                                    bits=OTHER_BITS, rgba="0.35 0.55 0.75 1")
        assets, obj_body, pairs = (
            "\n".join(x for x in (assets, a_k) if x), obj_body + "\n" + b_k, "\n".join(x for x in (pairs, p_k) if x))
    fixtures = tuple(fixtures or ())
    for k, (o, T) in enumerate(fixtures):
        a_k, b_k = _fixed_xml(o, T, config, k)
        assets, obj_body = "\n".join(x for x in (assets, a_k) if x), obj_body + "\n" + b_k
    bq = _mat_to_quat(base[:3, :3])
    tc, ta = TABLE_BITS
    xml = f"""<mujoco model="jaxgrasp_verify">
<compiler angle="radian" autolimits="true"/>
<option timestep="{config.timestep}" integrator="implicitfast" iterations="{config.iterations}"
        ls_iterations="{config.ls_iterations}" cone="{config.cone}" impratio="{config.impratio:.9g}" solver="Newton"/>
<visual><global offwidth="640" offheight="480"/></visual>
<asset>
<texture name="grid" type="2d" builtin="checker" rgb1="0.75 0.72 0.68" rgb2="0.68 0.65 0.6" width="256" height="256"/>
<material name="table" texture="grid" texrepeat="8 8"/>
{assets}
</asset>
<worldbody>
<light name="key" pos="{_fmt(object_pose[:3, 3] + [0.3, -0.5, 1.5])}" dir="-0.2 0.3 -1" diffuse="0.8 0.8 0.8"/>
<geom name="table" type="plane" pos="{_fmt(object_pose[:3, 3][:2])} {table_z:.9g}" size="1 1 0.05"
      material="table" contype="{tc}" conaffinity="{ta}" condim="{1 if config.cone == 'pyramidal' else 3}" priority="1" friction="{config.table_friction:.6g} 0.005 0.0001"/>
{obj_body}
<body name="ur5_mount" pos="{_fmt(base[:3, 3])}" quat="{_fmt(bq)}">
{arm_bodies}
</body>
</worldbody>
<contact>
{pairs}
</contact>
<tendon>{tendon}</tendon>
<actuator>
{arm_acts}
{grip}
</actuator>
</mujoco>"""
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except Exception as exc:  # noqa: BLE001 - the compiler's message is the useful part
        raise SimulationError(f"MJCF of the verification scene does not compile: {exc}") from None

    # exact total mass whatever MuJoCo's own volume of the parts: scale mass and inertia
    scaled = False
    for name, o in (("object", obj),) + tuple((f"other{k}", o) for k, (o, _) in enumerate(others)):
        ob = model.body(name).id
        if model.body_mass[ob] > 0:
            ratio = o.mass / model.body_mass[ob]
            model.body_mass[ob] *= ratio
            model.body_inertia[ob] *= ratio
            scaled = True
    if scaled:
        mujoco.mj_setConst(model, mujoco.MjData(model))

    def ids(prefix_test):
        return np.array(
            [g for g in range(model.ngeom) if prefix_test(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "")],
            dtype=np.int32,
        )

    groups = {
        "table": ids(lambda n: n == "table" or n.startswith("fixed")),
        "object": ids(lambda n: n.startswith("obj")),
        "arm": ids(lambda n: n.startswith("link") and n.endswith("_col")),
        "hand": ids(lambda n: n.startswith(("palm_pad", "L1_", "L2_", "R1_", "R2_")) or n == "mount"),
        "left": ids(lambda n: n.startswith(("L1_", "L2_"))),
        "right": ids(lambda n: n.startswith(("R1_", "R2_"))),
        "palm": ids(lambda n: n.startswith("palm_pad") or n == "mount"),
        "others": ids(lambda n: n.startswith("other")),
    }
    others_geoms = tuple(ids(lambda n, k=k: n.startswith(f"other{k}_")) for k in range(len(others)))
    jadr = lambda name: int(model.jnt_qposadr[model.joint(name).id])  # noqa: E731
    from .ur5 import JOINT_NAMES

    return SimScene(
        model=model,
        xml=xml,
        hand=hand,
        base_pose=base,
        table_z=float(table_z),
        object_pose=object_pose,
        approximate=bool(approximate),
        arm_qadr=np.array([jadr(n) for n in JOINT_NAMES]),
        finger_qadr=np.array([jadr(n) for n in ("L1", "L2", "R1", "R2")]),
        obj_qadr=jadr("object"),
        groups=groups,
        hand_site=int(model.site("hand").id),
        nu=int(model.nu),
        config=config,
        obj=obj,
        others=others,
        others_qadr=np.array([jadr(f"other{k}") for k in range(len(others))], dtype=np.int64),
        others_geoms=others_geoms,
        fixtures=fixtures,
    )

"""Batched grasp verification: the same scene and open-loop controller on two backends.

* ``cpu``: C MuJoCo. ``mujoco.rollout`` (native thread pool) runs the episodes, its control
  vector the actuators' ctrl and ``xfrc_applied`` (the tugs on the object); the records are
  taken from its state trajectories every ``tick`` steps (kinematics + collision of the stored
  state).
* ``mjx``: MuJoCo MJX (JAX): ``jit(vmap(episode))`` over ``mjx.Data``, a ``lax.scan`` over ticks
  of a ``lax.scan`` over steps, the record computed on device. The jitted function closes over
  the ``mjx.Model`` (passing it as an argument costs a large per-call overhead), and the batch is
  padded to a fixed size so a new set of grasps reuses the compiled program. The tugs (the same
  force profile for every episode of a scene) are a constant of the program, set as
  ``Data.xfrc_applied`` of the object body at each step.

:class:`Verifier` holds one compiled scene (object + gripper); :func:`verify` is the one-call
entry point from :class:`jaxgrasp.Grasp` values and a :class:`jaxgrasp.objects.base.TableScene`.
:func:`verify_many` verifies grasps of *different* grippers in one parallel physics batch (the
hand's topology is fixed, so every gripper's model has the same sizes): on the CPU one
``mujoco.rollout`` call with one ``MjModel`` per episode; on MJX one jitted ``vmap`` over
(model, data), the per-gripper ``mjx.Model`` leaves that differ stacked along a leading axis.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Optional, Sequence

import numpy as np

from ..errors import InputError, SimulationError
from .episode import (
    FLAG_NAMES, EpisodeConfig, Outcome, EpisodePlan, contact_flags, contact_roles, controls, disturbance, judge,
    plan_episodes,
    planned_sink,
)
from .scene import SimConfig, SimScene, build_scene

__all__ = ["Verifier", "verify", "verify_many", "BACKENDS"]

BACKENDS = ("cpu", "mjx")

#: record kinds, in the order the backends return them: per episode and tick the target's
#: position [m] and quaternion (w, x, y, z), the hand site's position [m] and rotation matrix, the
#: contact flags (:data:`~jaxgrasp.sim.episode.FLAG_NAMES`), and the other objects' positions
#: ``(K, 3)`` [m] and quaternions ``(K, 4)`` (K = 0 for a single object), all world frame.
RECORDS = ("obj_pos", "obj_quat", "hand_pos", "hand_mat", "flags", "others_pos", "others_quat")


def _empty_records(B: int, nt: int, k: int = 0) -> dict:
    """NaN / False records of ``B`` episodes of ``nt`` ticks with ``k`` other objects."""
    return {
        "obj_pos": np.full((B, nt, 3), np.nan),
        "obj_quat": np.full((B, nt, 4), np.nan),
        "hand_pos": np.full((B, nt, 3), np.nan),
        "hand_mat": np.full((B, nt, 3, 3), np.nan),
        "flags": np.zeros((B, nt, len(FLAG_NAMES)), bool),
        "others_pos": np.full((B, nt, k, 3), np.nan),
        "others_quat": np.full((B, nt, k, 4), np.nan),
    }


def _others_index(scene: SimScene) -> tuple[np.ndarray, np.ndarray]:
    """qpos indices ``(K, 3)`` of the other objects' positions and ``(K, 4)`` of their quaternions."""
    a = np.asarray(scene.others_qadr, np.int64).reshape(-1)
    return a[:, None] + np.arange(3), a[:, None] + 3 + np.arange(4)


def _object_body(scene: SimScene) -> int:
    return int(scene.model.body("object").id)


def _force_profile(scene: SimScene, phases, episode: EpisodeConfig) -> np.ndarray:
    """``(nstep, 3)`` tug force [N] on the object's centre of mass (its simulated mass)."""
    m = scene.model
    return disturbance(phases, episode, float(m.body_mass[_object_body(scene)]), float(-m.opt.gravity[2]))


def _cpu_controls(m, ctrl: np.ndarray, force: np.ndarray, body: int) -> np.ndarray:
    """rollout's control vectors ``(B, nstep, nu + 6 nbody)``: ctrl, then ``xfrc_applied``
    with ``force`` ``(nstep, 3)`` on ``body``."""
    B, n, nu = ctrl.shape
    out = np.zeros((B, n, nu + 6 * m.nbody))
    out[..., :nu] = ctrl
    out[..., nu + 6 * body:nu + 6 * body + 3] = force[None]
    return out


def _control_spec():
    import mujoco

    return int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)


def _lifts(grasps, lift, width, B: int):
    """``(lift, width)`` ``(B,)`` each [m], or None: as given (a scalar or one per grasp), else
    each :class:`jaxgrasp.Grasp`'s ``lift`` and ``width`` (None for bare poses or when no grasp
    was raised)."""
    if lift is None:
        if not (B and len(grasps) and hasattr(grasps[0], "pose")):
            return None
        lift = [float(getattr(g, "lift", 0.0)) for g in grasps]
        if width is None:
            width = [float(g.width) for g in grasps]
        if not any(lift):
            return None
    out = []
    for name, v in (("lift", lift), ("width", 0.0 if width is None else width)):
        v = np.asarray(v, float)
        if v.ndim > 1 or (v.ndim == 1 and v.shape[0] != B):
            raise InputError(f"{name}: expected a scalar or one value per grasp ({B}), got shape {v.shape}")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise InputError(f"{name}: must be finite and >= 0 [m], got {v}")
        out.append(np.broadcast_to(v, (B,)))
    return tuple(out)


def _volumes(grasps, volume, B: int) -> np.ndarray:
    """``(B,)`` the objects' estimated volumes [m^3] the grip force is commanded from: as given
    (a scalar or one per grasp), else each :class:`jaxgrasp.Grasp`'s ``volume`` (0 for bare
    poses: the hand's least force, ``grip_force``)."""
    if volume is None:
        volume = [float(getattr(g, "volume", 0.0)) for g in grasps] if B and hasattr(grasps[0], "pose") else 0.0
    v = np.asarray(volume, float)
    if v.ndim > 1 or (v.ndim == 1 and v.shape[0] != B):
        raise InputError(f"volume: expected a scalar or one value per grasp ({B}), got shape {v.shape}")
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise InputError(f"volume: must be finite and >= 0 [m^3], got {v}")
    return np.broadcast_to(v, (B,))


def _sink(hand, episode, lifts, idx=None):
    """The planned sinks of the episodes ``idx`` (:func:`jaxgrasp.sim.episode.planned_sink`)."""
    if lifts is None:
        return None
    lift, width = lifts if idx is None else (lifts[0][idx], lifts[1][idx])
    return planned_sink(hand, episode, lift, width)


def _grasp_poses(grasps) -> np.ndarray:
    if isinstance(grasps, np.ndarray) or hasattr(grasps, "shape"):
        T = np.asarray(grasps, float)
    else:
        T = np.stack([np.asarray(g.pose, float) for g in grasps]) if len(grasps) else np.zeros((0, 4, 4))
    T = T.reshape(-1, 4, 4) if T.size else np.zeros((0, 4, 4))
    if not np.isfinite(T).all():
        raise InputError("grasps: poses must be finite (4, 4) transforms")
    return T


def _mjx_episode(mx, qpos0, ctrl, roles, obj_qadr, hand_site, phases, nu, force=None, body=0, others=None):
    """Records of one MJX episode (:data:`RECORDS`): object position and orientation, hand site
    pose, contact flags and the other objects' poses at every tick. ``mx`` the (possibly
    per-episode) mjx.Model, ``qpos0 (nq,)``, ``ctrl (nstep, nu)``, ``force`` ``(nstep, 3)`` on
    body ``body`` (a constant: the same for every episode) or None, ``others`` the qpos indices
    ``((K, 3), (K, 4))`` of the other objects (:func:`_others_index`; None: K = 0); traced under
    ``jit(vmap(...))`` by the callers."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    a, site, ph = obj_qadr, hand_site, phases
    if others is None:
        others = (np.zeros((0, 3), np.int64), np.zeros((0, 4), np.int64))
    o_pos, o_quat = (np.asarray(i, np.int64) for i in others)

    def record(d):
        c = d._impl.contact if hasattr(d, "_impl") else d.contact
        fl = contact_flags(roles[c.geom], c.dist < 0, xp=jnp) if c.dist.shape[0] else jnp.zeros(
            len(FLAG_NAMES), bool)
        return (d.qpos[a:a + 3], d.qpos[a + 3:a + 7], d.site_xpos[site], d.site_xmat[site].reshape(3, 3), fl,
                d.qpos[o_pos], d.qpos[o_quat])

    d = mjx.make_data(mx).replace(qpos=qpos0, ctrl=ctrl[0])
    d = mjx.forward(mx, d)
    if force is None:
        f_all = jnp.zeros((ph.nstep, 3), ctrl.dtype)
    else:
        f_all = jnp.asarray(force, ctrl.dtype)

    def step(d, uf):
        u, f = uf
        xfrc = d.xfrc_applied.at[body, :3].set(f)
        return mjx.step(mx, d.replace(ctrl=u, xfrc_applied=xfrc)), None

    def tick(d, uf_tick):
        d, _ = jax.lax.scan(step, d, uf_tick)
        return d, record(d)

    xs = (ctrl.reshape(ph.nticks, ph.tick, nu), f_all.reshape(ph.nticks, ph.tick, 3))
    _, recs = jax.lax.scan(tick, d, xs)
    return recs


class Verifier:
    """Episodes for one scene (object + gripper) on one backend.

    Args:
      scene: the compiled :class:`SimScene`.
      episode: :class:`EpisodeConfig`.
      backend: ``"cpu"`` or ``"mjx"``.
      batch: MJX batch size (episodes per compiled call; the last call is padded). CPU: chunk
        size of one rollout call.
      nthread: CPU threads (default: the number of cores).

    Attributes after :meth:`run`: ``timings`` (dict: ``plan_s``, ``compile_s`` (MJX, first call
    only), ``sim_s``, ``episodes``, ``steps``).
    """

    def __init__(self, scene: SimScene, episode: EpisodeConfig = EpisodeConfig(), backend: str = "cpu",
                 batch: int = 64, nthread: Optional[int] = None):
        if backend not in BACKENDS:
            raise InputError(f"backend: must be one of {BACKENDS}, got {backend!r}")
        if not isinstance(batch, (int, np.integer)) or batch < 1:
            raise InputError(f"batch: must be an integer >= 1, got {batch!r}")
        self.scene = scene
        self.episode = episode
        self.backend = backend
        self.batch = int(batch)
        self.nthread = int(nthread or os.cpu_count() or 1)
        self.phases = episode.phases(scene.config.timestep)
        self.roles = contact_roles(scene)
        self.body = _object_body(scene)
        self.force = _force_profile(scene, self.phases, episode)
        self.others = _others_index(scene)
        self._mjx_fn = None
        self.timings: dict = {}

    # -- shared ---------------------------------------------------------------------------------

    def initial_qpos(self, plan: EpisodePlan) -> np.ndarray:
        """``(B, nq)`` initial positions: the model's qpos0 with the arm at the pre-grasp."""
        q = np.repeat(np.asarray(self.scene.model.qpos0)[None], plan.q0.shape[0], axis=0)
        q[:, self.scene.arm_qadr] = plan.q0
        return q

    def run(self, T_world, plan: Optional[EpisodePlan] = None, lift=None, width=None) -> list[Outcome]:
        """Verify grasp poses ``T_world`` ``(B, 4, 4)`` (world frame) and return ``B`` outcomes;
        ``lift``, ``width`` ``(B,)`` [m]: as :func:`verify` (the hand's sink while it closes)."""
        T_world = _grasp_poses(T_world)
        B = T_world.shape[0]
        t0 = time.perf_counter()
        if plan is None:
            plan = plan_episodes(T_world, self.scene, self.episode, sink=self.sink(B, lift, width))
        t1 = time.perf_counter()
        ok = np.flatnonzero(plan.ok)
        nt = self.phases.nticks
        rec = _empty_records(B, nt, self.scene.n_others)
        self.timings = {"plan_s": t1 - t0, "compile_s": 0.0, "sim_s": 0.0, "episodes": int(len(ok)),
                        "steps": int(len(ok)) * self.phases.nstep}
        if len(ok):
            sub = EpisodePlan(*(getattr(plan, f)[ok] if getattr(plan, f).shape[:1] == (B,) and f not in ("grip", "times")
                         else getattr(plan, f) for f in ("ok", "q0", "q_grasp", "knots", "grip", "times", "flip")))
            qpos0 = self.initial_qpos(sub)
            ctrl = controls(sub, self.phases, self.scene.hand.close_command)
            if self.backend == "cpu":
                r = self._run_cpu(qpos0, ctrl)
            else:
                r = self._run_mjx(qpos0, ctrl)
            for k in rec:
                rec[k][ok] = r[k]
        return judge(rec, plan, self.phases, self.episode, self.backend, self.scene.approximate,
                     others_start=self.scene.others_start(), com=self.scene.com_offsets())

    def sink(self, B: int, lift=None, width=None):
        """``(B,)`` the hand's sink while it closes [m] for plans raised by ``lift`` with grasped
        ``width`` (:func:`jaxgrasp.sim.episode.planned_sink`; None without ``lift``)."""
        return _sink(self.scene.hand, self.episode, _lifts([], lift, width, B))

    # -- CPU ------------------------------------------------------------------------------------

    def _records_from_data(self, m, d, mujoco) -> tuple:
        ncon = d.ncon
        if ncon:
            geom = np.asarray(d.contact.geom[:ncon])
            active = np.asarray(d.contact.dist[:ncon]) < 0
            fl = contact_flags(self.roles[geom], active)
        else:
            fl = np.zeros(len(FLAG_NAMES), bool)
        a, h = self.scene.obj_qadr, self.scene.hand_site
        op, oq = self.others
        return (d.qpos[a:a + 3].copy(), d.qpos[a + 3:a + 7].copy(), d.site_xpos[h].copy(),
                d.site_xmat[h].reshape(3, 3).copy(), fl, d.qpos[op].copy(), d.qpos[oq].copy())

    def _records_of_states(self, m, d, states: np.ndarray) -> list:
        """Per record kind, the ``(T, ...)`` stack over the full-physics ``states (T, nstate)``
        of one episode (object pose, hand site, contact flags), using ``d`` as scratch."""
        import mujoco

        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        rows = []
        for state in states:
            mujoco.mj_setState(m, d, state, spec)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            rows.append(self._records_from_data(m, d, mujoco))
        return [np.stack(v) for v in zip(*rows)]

    def _run_cpu(self, qpos0: np.ndarray, ctrl: np.ndarray) -> dict:
        import mujoco
        from mujoco import rollout

        m = self.scene.model
        B = qpos0.shape[0]
        ph = self.phases
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nstate = mujoco.mj_stateSize(m, spec)
        d = mujoco.MjData(m)
        init = np.zeros((B, nstate))
        for e in range(B):
            mujoco.mj_resetData(m, d)
            d.qpos[:] = qpos0[e]
            d.ctrl[:] = ctrl[e, 0]
            mujoco.mj_forward(m, d)
            mujoco.mj_getState(m, d, init[e], spec)
        out = {k: [] for k in RECORDS}
        t0 = time.perf_counter()
        ticks = np.arange(ph.nticks) * ph.tick + ph.tick - 1
        datas = [mujoco.MjData(m) for _ in range(self.nthread)]
        with rollout.Rollout(nthread=self.nthread) as ro:
            for s in range(0, B, self.batch):
                e = min(B, s + self.batch)
                u = _cpu_controls(m, ctrl[s:e], self.force, self.body)
                state, _ = ro.rollout(m, datas, init[s:e], u, control_spec=_control_spec())
                st = state[:, ticks]  # (b, T, nstate)
                for i in range(e - s):
                    for k, v in zip(out, self._records_of_states(m, d, st[i])):
                        out[k].append(v)
        self.timings["sim_s"] = time.perf_counter() - t0
        return {k: np.stack(v) for k, v in out.items()}

    # -- MJX ------------------------------------------------------------------------------------

    def _build_mjx(self):
        import jax
        import jax.numpy as jnp
        from mujoco import mjx

        m = self.scene.model
        mx = mjx.put_model(m)
        ph = self.phases
        roles = jnp.asarray(self.roles)
        a = self.scene.obj_qadr
        site = self.scene.hand_site
        nu = m.nu
        force, body, others = self.force, self.body, self.others

        def episode(qpos0, ctrl):
            return _mjx_episode(mx, qpos0, ctrl, roles, a, site, ph, nu, force, body, others)

        return jax.jit(jax.vmap(episode))

    def _run_mjx(self, qpos0: np.ndarray, ctrl: np.ndarray) -> dict:
        import jax
        import jax.numpy as jnp

        B = qpos0.shape[0]
        first = self._mjx_fn is None
        if first:
            self._mjx_fn = self._build_mjx()
        fn = self._mjx_fn
        dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
        out = {k: [] for k in RECORDS}
        sim = 0.0
        for s in range(0, B, self.batch):
            e = min(B, s + self.batch)
            idx = np.arange(s, s + self.batch).clip(max=e - 1)  # pad with the last episode
            q, u = jnp.asarray(qpos0[idx], dtype), jnp.asarray(ctrl[idx], dtype)
            if first:
                t0 = time.perf_counter()
                fn = fn.lower(q, u).compile()
                self._mjx_fn = fn
                self.timings["compile_s"] = time.perf_counter() - t0
                first = False
            t0 = time.perf_counter()
            r = jax.block_until_ready(fn(q, u))
            sim += time.perf_counter() - t0
            for k, v in zip(out, r):
                out[k].append(np.asarray(v)[: e - s])
        self.timings["sim_s"] = sim
        return {k: np.concatenate(v) for k, v in out.items()}


def verify(grasps, scene, gripper=None, *, backend: str = "cpu", episode: EpisodeConfig = EpisodeConfig(),
           config: SimConfig = SimConfig(), frame: str = "camera", batch: int = 64,
           nthread: Optional[int] = None, lift=None, width=None, volume=None) -> list[Outcome]:
    """Simulate each grasp on the UR5 and return one :class:`Outcome` per grasp.

    Args:
      grasps: a sequence of :class:`jaxgrasp.Grasp`, or poses ``(B, 4, 4)`` [m] (grasp frame
        convention of :class:`jaxgrasp.Grasp`).
      scene: a :class:`jaxgrasp.objects.base.TableScene` (object, its pose, camera, table) or a
        compiled :class:`SimScene`.
      gripper: the :class:`jaxgrasp.Gripper` (single) or ``(r1, r2, w)`` [m]; default: the
        gripper the first grasp was planned for.
      backend: ``"cpu"`` (C MuJoCo rollout) or ``"mjx"``.
      frame: ``"camera"`` (poses in the camera frame: mapped with ``scene.camera_to_world``) or
        ``"world"``.
      lift, width: ``(B,)`` (or scalars) [m]: how far the plan raised each hand above its first
        contact to clear the table (:attr:`jaxgrasp.Grasp.lift`) and the grasped width; with
        ``episode.sink == "follow"`` the hand sinks back by up to ``lift`` while its fingertips
        close (:func:`jaxgrasp.sim.episode.planned_sink`). Default each Grasp's own (none for
        bare poses: the hand stays at the pose).
      volume: ``(B,)`` (or a scalar) [m^3]: the estimated volume of the object each grasp holds,
        from which the hand's grip force is commanded (:meth:`SimConfig.grip_command`); default
        each Grasp's ``volume`` (0 for bare poses: ``config.grip_force``). Grasps commanded
        different forces are simulated by :func:`verify_many` (one hand per force). Ignored with
        a compiled :class:`SimScene`, whose hand is built.
    """
    if frame not in ("camera", "world"):
        raise InputError(f"frame: must be 'camera' or 'world', got {frame!r}")
    T = _grasp_poses(grasps)
    vols = _volumes(grasps, volume, T.shape[0])
    if not isinstance(scene, SimScene) and T.shape[0]:
        forces = np.unique(config.grip_command(vols))
        if forces.size > 1:
            return verify_many(grasps, scene, gripper, backend=backend, episode=episode, config=config, frame=frame,
                               nthread=nthread, lift=lift, width=width, volume=vols)
        config = dataclasses.replace(config, grip_force=float(forces[0]))
    lifts = _lifts(grasps, lift, width, T.shape[0]) or (None, None)
    if isinstance(scene, SimScene):
        sim = scene
        if frame == "camera":
            raise InputError("frame: a compiled SimScene has no camera; pass world poses with frame='world'")
    else:
        if gripper is None:
            if not len(grasps) or not hasattr(grasps[0], "gripper"):
                raise InputError("gripper: required when grasps are bare poses")
            gripper = tuple(grasps[0].gripper)
        sim = build_scene(scene, gripper, config)
        if frame == "camera":
            T = scene.camera_to_world(T)
    return Verifier(sim, episode, backend, batch=batch, nthread=nthread).run(T, lift=lifts[0], width=lifts[1])


# ---------------------------------------------------------------------------------------------
# many grippers, one batch


def _gripper_key(g) -> tuple:
    """``(r1, r2, w)`` [m] of a single :class:`jaxgrasp.Gripper` or a 3-sequence, rounded to 1 nm."""
    if hasattr(g, "r1"):
        vals = [np.asarray(getattr(g, k), float) for k in ("r1", "r2", "w")]
        if any(v.size != 1 for v in vals):
            raise InputError(f"grippers: each entry must be one gripper, got shape {np.shape(vals[0])}")
        vals = [float(v.reshape(())) for v in vals]
    else:
        try:
            vals = [float(v) for v in g]
        except TypeError:
            raise InputError(f"grippers: each entry must be a Gripper or (r1, r2, w) [m], got {g!r}") from None
        if len(vals) != 3:
            raise InputError(f"grippers: each entry must be (r1, r2, w) [m], got {g!r}")
    return tuple(round(v, 9) for v in vals)


def _subset_plan(plan: EpisodePlan, idx: np.ndarray) -> EpisodePlan:
    B = plan.ok.shape[0]
    return EpisodePlan(*(getattr(plan, f)[idx] if getattr(plan, f).shape[:1] == (B,) and f not in ("grip", "times")
                  else getattr(plan, f) for f in ("ok", "q0", "q_grasp", "knots", "grip", "times", "flip")))


def _check_same_topology(sims: Sequence[SimScene]) -> None:
    a = sims[0]
    for b in sims[1:]:
        sizes = ("nq", "nv", "nu", "na", "ngeom", "nbody", "njnt", "nsite", "ntendon", "nmesh", "nhfield")
        if any(getattr(a.model, k) != getattr(b.model, k) for k in sizes) or not (
            np.array_equal(a.arm_qadr, b.arm_qadr) and a.obj_qadr == b.obj_qadr and a.hand_site == b.hand_site
            and np.array_equal(a.others_qadr, b.others_qadr) and np.array_equal(contact_roles(a), contact_roles(b))
        ):
            raise SimulationError(
                "verify_many: the grippers' scenes differ in topology (same SimConfig.pads and object needed)"
            )


def _rollout_many(verifiers: Sequence[Verifier], gid: np.ndarray, qpos0: np.ndarray, ctrl: np.ndarray,
                  nthread: int) -> dict:
    """All episodes in ONE ``mujoco.rollout`` call, one ``MjModel`` per episode (``verifiers[gid[e]]``)."""
    import mujoco
    from mujoco import rollout

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    models = [verifiers[g].scene.model for g in gid]
    nstate = mujoco.mj_stateSize(models[0], spec)
    datas = [mujoco.MjData(v.scene.model) for v in verifiers]  # one scratch MjData per gripper
    B = len(gid)
    init = np.zeros((B, nstate))
    for e in range(B):
        m, d = models[e], datas[gid[e]]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos0[e]
        d.ctrl[:] = ctrl[e, 0]
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, init[e], spec)
    ph = verifiers[0].phases
    ticks = np.arange(ph.nticks) * ph.tick + ph.tick - 1
    # rollout's thread data only needs the common size signature
    tdatas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    v0 = verifiers[0]  # one object: the same tugs for every gripper
    u = _cpu_controls(models[0], ctrl, v0.force, v0.body)
    with rollout.Rollout(nthread=nthread) as ro:
        state, _ = ro.rollout(models, tdatas, init, u, control_spec=_control_spec())
    st = state[:, ticks]
    out = {k: [] for k in RECORDS}
    for e in range(B):
        v, m, d = verifiers[gid[e]], models[e], datas[gid[e]]
        for k, col in zip(out, v._records_of_states(m, d, st[e])):
            out[k].append(col)
    return {k: np.stack(v) for k, v in out.items()}


def _mjx_many(verifiers: Sequence[Verifier], gid: np.ndarray, qpos0: np.ndarray, ctrl: np.ndarray,
              timings: dict):
    """All episodes in one jitted ``vmap`` over (model, data). The per-gripper ``mjx.Model`` leaves
    that differ are stacked along a new leading axis and gathered per episode by its gripper index
    (the same as ``vmap`` with those leaves' ``in_axes=0``); equal leaves stay shared. Returns None
    when the models cannot be stacked (different tree structure or leaf shapes)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    sims = [v.scene for v in verifiers]
    mxs = [mjx.put_model(s.model) for s in sims]
    if any(s.model.nhfield for s in sims):
        return None
    # the only static (numpy) field that follows the hand's sizes is used for height fields only
    base_impl = mxs[0]._impl
    if hasattr(base_impl, "geom_rbound_hfield"):
        mxs = [mxs[0]] + [mx.replace(_impl=mx._impl.replace(geom_rbound_hfield=base_impl.geom_rbound_hfield))
                          for mx in mxs[1:]]
    flat = [jax.tree_util.tree_flatten(mx) for mx in mxs]
    treedef = flat[0][1]
    if any(f[1] != treedef for f in flat[1:]):
        return None
    cols = list(zip(*[f[0] for f in flat]))  # per leaf: one value per gripper
    if any(np.shape(c) != np.shape(col[0]) for col in cols for c in col):
        return None
    batched = [not all(np.array_equal(np.asarray(c), np.asarray(col[0])) for c in col[1:]) for col in cols]
    leaves = [jnp.stack(col) if b else col[0] for col, b in zip(cols, batched)]
    timings["mjx_batched_leaves"] = int(sum(batched))

    v0 = verifiers[0]
    ph = v0.phases
    roles = jnp.asarray(v0.roles)
    a = v0.scene.obj_qadr
    site = v0.scene.hand_site
    nu = v0.scene.model.nu
    force, body, others = v0.force, v0.body, v0.others

    def episode(qpos, u_all, g):
        mx = jax.tree_util.tree_unflatten(treedef, [l[g] if b else l for l, b in zip(leaves, batched)])
        return _mjx_episode(mx, qpos, u_all, roles, a, site, ph, nu, force, body, others)

    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    q, u, g = jnp.asarray(qpos0, dtype), jnp.asarray(ctrl, dtype), jnp.asarray(gid, jnp.int32)
    t0 = time.perf_counter()
    fn = jax.jit(jax.vmap(episode)).lower(q, u, g).compile()
    timings["compile_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = jax.block_until_ready(fn(q, u, g))
    timings["sim_s"] = time.perf_counter() - t0
    return {k: np.asarray(v) for k, v in zip(RECORDS, r)}


def verify_many(grasps, scene, grippers=None, *, backend: str = "cpu", episode: EpisodeConfig = EpisodeConfig(),
                config: SimConfig = SimConfig(), frame: str = "camera", nthread: Optional[int] = None,
                timings: Optional[dict] = None, lift=None, width=None, volume=None) -> list[Outcome]:
    """Simulate grasps of possibly different grippers in ONE parallel physics batch.

    One :class:`SimScene` is built per distinct gripper and commanded grip force (the hand's
    topology is fixed by
    ``config.pads``: only sizes and positions depend on (r1, r2, w), so every model has the same
    sizes); each grasp's episode is planned on its own gripper's scene, all reachable episodes
    are simulated together, and each is judged with its own scene.

    * ``cpu``: ONE ``mujoco.rollout`` call with a list of ``MjModel`` (one per episode) over the
      native thread pool.
    * ``mjx``: ONE jitted ``vmap`` over (model, data): the ``mjx.Model`` leaves that differ
      between grippers are stacked along a leading axis and each episode takes its gripper's row
      (equal leaves are shared). It compiles once per call (the stacked models are constants of
      the program; a new set of grippers is a new program). If the models cannot be stacked
      (a height field in the scene), it falls back to one MJX batch per gripper and sets
      ``timings["fallback"] = "per_gripper"``.

    Args:
      grasps: a sequence of :class:`jaxgrasp.Grasp`, or poses ``(B, 4, 4)`` [m] with ``grippers``.
      scene: a :class:`jaxgrasp.objects.base.TableScene` (each gripper needs its own compiled
        scene, so a :class:`SimScene` is not accepted).
      grippers: one gripper per grasp (:class:`jaxgrasp.Gripper` or ``(r1, r2, w)`` [m]), or a
        single gripper for all; default: each Grasp's ``.gripper``.
      backend, episode, config, frame, nthread, lift, width, volume: as :func:`verify`.
      timings: optional dict, filled with ``plan_s``, ``compile_s``, ``sim_s``, ``episodes``,
        ``steps``, ``grippers``, ``grip_forces`` (the distinct commanded forces [N]),
        ``physics_calls``.

    Returns one :class:`Outcome` per grasp, in input order (``Outcome.index`` = its position).
    """
    if backend not in BACKENDS:
        raise InputError(f"backend: must be one of {BACKENDS}, got {backend!r}")
    if frame not in ("camera", "world"):
        raise InputError(f"frame: must be 'camera' or 'world', got {frame!r}")
    if isinstance(scene, SimScene):
        raise InputError("scene: verify_many builds one scene per gripper: pass the TableScene, not a SimScene")
    T = _grasp_poses(grasps)
    B = T.shape[0]
    lifts = _lifts(grasps, lift, width, B)
    if grippers is None:
        if B and not all(hasattr(g, "gripper") for g in grasps):
            raise InputError("grippers: required when grasps are bare poses")
        keys = [_gripper_key(g.gripper) for g in grasps] if B else []
    elif hasattr(grippers, "r1") and np.size(grippers.r1) == 1 or (
            isinstance(grippers, (tuple, list)) and len(grippers) == 3 and all(np.ndim(v) == 0 for v in grippers)):
        keys = [_gripper_key(grippers)] * B
    else:
        grippers = list(grippers)
        if len(grippers) != B:
            raise InputError(f"grippers: expected one per grasp ({B}), got {len(grippers)}")
        keys = [_gripper_key(g) for g in grippers]
    forces = config.grip_command(_volumes(grasps, volume, B))
    keys = [(k, float(f)) for k, f in zip(keys, forces)]
    if frame == "camera" and B:
        T = scene.camera_to_world(T)
    stats = timings if timings is not None else {}
    stats.clear()
    stats.update({"plan_s": 0.0, "compile_s": 0.0, "sim_s": 0.0, "episodes": 0, "steps": 0, "physics_calls": 0})
    uniq = list(dict.fromkeys(keys))
    stats["grippers"] = len(dict.fromkeys(k for k, _ in uniq))
    stats["grip_forces"] = sorted({f for _, f in uniq})
    if not B:
        return []
    t0 = time.perf_counter()
    nthread = int(nthread or os.cpu_count() or 1)
    verifiers = [Verifier(build_scene(scene, k, dataclasses.replace(config, grip_force=f)), episode, backend,
                          nthread=nthread) for k, f in uniq]
    if len(verifiers) > 1:
        _check_same_topology([v.scene for v in verifiers])
    gkey = {k: i for i, k in enumerate(uniq)}
    groups = [np.array([i for i, k in enumerate(keys) if gkey[k] == g]) for g in range(len(uniq))]
    plans = [plan_episodes(T[idx], v.scene, episode, sink=_sink(v.scene.hand, episode, lifts, idx))
             for v, idx in zip(verifiers, groups)]
    gid, q0s, ctrls, oks = [], [], [], []
    for g, (v, plan) in enumerate(zip(verifiers, plans)):
        ok = np.flatnonzero(plan.ok)
        oks.append(ok)
        if len(ok):
            sub = _subset_plan(plan, ok)
            q0s.append(v.initial_qpos(sub))
            ctrls.append(controls(sub, v.phases, v.scene.hand.close_command))
            gid.append(np.full(len(ok), g))
    stats["plan_s"] = time.perf_counter() - t0
    ph = verifiers[0].phases
    nt = ph.nticks
    recs = [_empty_records(len(idx), nt, verifiers[0].scene.n_others) for idx in groups]
    if gid:
        gid, qpos0, ctrl = np.concatenate(gid), np.concatenate(q0s), np.concatenate(ctrls)
        stats["episodes"] = int(len(gid))
        stats["steps"] = int(len(gid)) * ph.nstep
        r = None
        if backend == "cpu":
            t1 = time.perf_counter()
            r = _rollout_many(verifiers, gid, qpos0, ctrl, nthread)
            stats["sim_s"] = time.perf_counter() - t1
            stats["physics_calls"] = 1
        else:
            r = _mjx_many(verifiers, gid, qpos0, ctrl, stats)
            if r is not None:
                stats["physics_calls"] = 1
        if r is None:  # MJX models not stackable: one batch per gripper
            stats["fallback"] = "per_gripper"
            r = {k: np.zeros((len(gid),) + recs[0][k].shape[1:], recs[0][k].dtype) for k in recs[0]}
            for g, v in enumerate(verifiers):
                sel = np.flatnonzero(gid == g)
                if len(sel):
                    rg = v._run_mjx(qpos0[sel], ctrl[sel])
                    stats["compile_s"] += v.timings.get("compile_s", 0.0)
                    stats["sim_s"] += v.timings.get("sim_s", 0.0)
                    stats["physics_calls"] += 1
                    for k in r:
                        r[k][sel] = rg[k]
        for g in range(len(verifiers)):
            sel = np.flatnonzero(gid == g)
            for k in recs[g]:
                recs[g][k][oks[g]] = r[k][sel]
    out: list = [None] * B
    for g, (v, plan, idx) in enumerate(zip(verifiers, plans, groups)):
        res = judge(recs[g], plan, v.phases, episode, backend, v.scene.approximate,
                    others_start=v.scene.others_start(), com=v.scene.com_offsets())
        for i, o in zip(idx, res):
            out[int(i)] = dataclasses.replace(o, index=int(i))
    return out

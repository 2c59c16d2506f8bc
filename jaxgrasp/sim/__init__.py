"""Physics verification of grasps: a UR5 with an under-actuated gripper, on MuJoCo (CPU) or MJX.

This sub-package is the only place in jaxgrasp that imports ``mujoco`` (lazily: importing
``jaxgrasp.sim`` itself loads only numpy and jax). Entry points:

* :func:`verify` -- grasps + a :class:`~jaxgrasp.objects.base.TableScene` -> list of
  :class:`Outcome`.
* :func:`verify_many` -- grasps of different grippers in one parallel physics batch.
* :class:`Verifier` -- a compiled scene on one backend, reused over batches (benchmarks, tests).
* :func:`build_scene`, :func:`cloud_proxy`, :func:`proxy_object`, :func:`proxy_points` -- the MJCF scene (and a convex proxy for a bare
  point cloud).
* Settings: :class:`EpisodeConfig` and :class:`VerifyConfig` (the ``verify`` section),
  :class:`SimConfig` with :class:`HandConfig` (the ``sim`` section).
* :mod:`~jaxgrasp.sim.kinematics` -- UR5 FK and the closed-form 8-branch IK in JAX.

The default episode (:mod:`~jaxgrasp.sim.episode`): approach along the planned axis, close with the
hand's limited force, lift 10 cm, hold 1 s, then five force tugs of one object weight (+x, -x,
+y, -y, -z); success = still touched by both fingers, moved <= 2 cm and turned <= 15 deg relative
to the hand. Every failure keeps its reason (:class:`OutcomeReason`).
"""

from .episode import EpisodeConfig, EpisodePlan, Outcome, OutcomeReason, VerifyConfig, plan_episodes
from .gripper import HandConfig, HandGeometry
from .scene import PROXY_SHAPES, SimConfig, SimScene, build_scene, cloud_proxy, proxy_object, proxy_points
from .verify import BACKENDS, Verifier, verify, verify_many

__all__ = [
    "BACKENDS", "EpisodeConfig", "EpisodePlan", "HandConfig", "HandGeometry", "Outcome", "OutcomeReason",
    "SimConfig", "SimScene", "Verifier", "VerifyConfig", "build_scene", "plan_episodes", "cloud_proxy", "proxy_object", "proxy_points", "PROXY_SHAPES",
    "verify", "verify_many",
]

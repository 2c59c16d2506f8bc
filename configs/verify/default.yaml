# Physics verification on the CPU backend (MuJoCo native rollout): settle, approach, close, lift,
# hold. Field names and meanings: jaxgrasp.sim.VerifyConfig (backend, top_k, threads) and
# jaxgrasp.sim.EpisodeConfig (the episode).
verify:
  backend: cpu            # cpu | mjx
  top_k: 8                # grasps verified per plan
  threads: 0              # 0: all cores
  settle: 0.08            # [s]
  approach_distance: 0.10 # [m] pre-grasp stand-off along the approach line
  approach_time: 0.5      # [s]
  close_time: 0.35        # [s]
  close_hold: 0.15        # [s]
  lift_height: 0.10       # [m]
  lift_time: 0.5          # [s]
  hold_time: 0.3          # [s]
  tugs: []                # world directions [x, y, z] of tugs while holding
  tug_distance: 0.03      # [m]
  tug_time: 0.3           # [s]
  waypoints: 5            # IK knots per straight segment
  tick: 10                # physics steps per record
  success_fraction: 0.8   # success: raised by >= 80 % of lift_height, touching both fingers
  knock_distance: 0.03    # [m] displacement before closing that counts as knocked over
  knock_tilt_deg: 20.0    # [deg]
  max_joint_jump: 0.6     # [rad] between IK knots
  contact_window: 0.06    # [s] a finger touches at a moment if it touched within this window

# Physics verification on the CPU backend (MuJoCo native rollout), the protocol of simulated grasp
# benchmarks: settle, approach, close (limited force), lift 10 cm, hold 1 s, then tugs on the
# object (1 x its weight in +x, -x, +y, -y, -z); success = still held by both fingers, raised,
# moved <= 2 cm and turned <= 15 deg relative to the hand. 1780 steps of 2 ms per episode.
# Field names and meanings: jaxgrasp.sim.VerifyConfig (backend, top_k, threads) and
# jaxgrasp.sim.EpisodeConfig (the episode).
verify:
  backend: cpu            # cpu | mjx
  top_k: 8                # grasps verified per plan
  threads: 0              # 0: all cores
  settle: 0.08            # [s]
  approach_distance: 0.10 # [m] pre-grasp stand-off along the approach line
  approach_time: 0.48     # [s]
  close_time: 0.36        # [s]
  close_hold: 0.16        # [s]
  lift_height: 0.10       # [m]
  lift_time: 0.48         # [s]
  hold_time: 1.0          # [s]
  tugs: [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, -1]]  # world directions of the force tugs
  tug_force: 1.0          # [weights] peak force of each tug, in multiples of the object's weight m g
  tug_time: 0.2           # [s] each tug (a sin^2 pulse)
  waypoints: 5            # IK knots per straight segment
  tick: 20                # physics steps per record (40 ms)
  success_fraction: 0.8   # success: raised by >= 80 % of lift_height, touching both fingers
  max_shift: 0.02         # [m] success: the grasp point moved at most this far in the hand
  max_rotation_deg: 15.0  # [deg] success: the object turned at most this much in the hand
  knock_distance: 0.03    # [m] displacement before closing that counts as knocked over
  knock_tilt_deg: 20.0    # [deg]
  max_joint_jump: 0.6     # [rad] between IK knots
  contact_window: 0.06    # [s] a finger touches at a moment if it touched within this window
  sink: follow            # follow | stay: a hand raised to clear the table sinks back with its fingertips while closing
  sink_past_contact: 0.005 # [m] with follow: how much further the hand follows its tips once they reach the grasped width, in [0, 0.05] (at most search.support_clearance)
  tip_drop: 0.003         # [m] with follow: how far below their open height a raised hand lowers its tips early in the close, in [0, 0.05] (2 mm less than search.support_clearance: just above the perceived plane)

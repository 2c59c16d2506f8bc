# jaxgrasp default configuration. Every preset in configs/ is merged over this file.
# Units: lengths in metres [m], angles in degrees [deg], times in seconds [s].
# Every field: `jaxgrasp config --fields` (units, valid ranges, defaults, meaning).
# Load: jaxgrasp.config.load_config("grippers/lacquey_fetch", overrides=["search.angle_step_deg=10"])
description: defaults (Lacquey Fetch-sized gripper, 10 deg axis increment)

gripper: lacquey_fetch          # configs/grippers/lacquey_fetch.yaml

search:
  angle_step_deg: 10.0          # [deg] axis increment da, in (0, 180]; K = ceil(180 / da) axes
  slice_step: 0.002             # [m] force-balance slice width ds, in (0, 0.1]
  eps: 1e-6                     # [m] contact tolerance, in [0, 0.001]
  unseen_in_centre: true        # unseen points take part in first contact
  corridor: true                # check the approach corridor (addition to the paper)
  score_all: false              # score only collision-free candidates
  max_slices: null              # static cap on slices (null: derived from w / ds)
  neighbour_capacity: null      # static cap on points per grasp point (null: derived, exact)
  memory_budget_mb: 256.0       # [MiB] kernel working memory per chunk
  num_normals: null             # grasp points searched (null: every point)
  # operability (jaxgrasp/ALGORITHM.md 6b-6c); the hand's finger thickness comes from sim
  support: lift                 # hand reaching the table plane: lift (raise it to clear), reject, off
  support_clearance: 0.005      # [m] gap the hand keeps to the table, in [0, 0.05]
  max_lift: 0.04                # [m] most the hand may be raised above first contact, in [0, 0.5]
  min_elevation_deg: -10.0      # [deg] flattest descent of the approach (negative: rising), in [-45, 89]
  hand_behind: 0.15             # [m] wrist column behind the fingers (adapter + last link), in [0, 1]
  wrist_radius: 0.038           # [m] its radius (UR5 wrist link), in [0, 0.2]
  neighbour_clearance: 0.005    # [m] gap the hand keeps to the other objects of a scene, in [0, 0.05]
  max_sigma_deg: 80.0           # [deg] largest sigma_s of a feasible grasp (above: unbalanced, a corner), in [0, 180] (180: no bound)
  reach_contacts: true          # grasped set: only points the closing fingers can reach
  rank: centred                 # centred (near-best sigma, nearest the object centre) or paper (smallest sigma)
  rank_sigma_tol_deg: 5.0       # [deg] sigma tolerance of the centred ranking's first tier
  rank_min_grasped: 0.25        # first tier: at least this share of the largest grasped count
  rank_oblique_deg: [15.0, 65.0] # [deg] approach elevations strictly between these go last
  rank_width_tol: 0.01          # [m] first tier: grasped width within this of the narrowest at the grasp point (1: off)
  rank_centre_step: 0.0         # [m] centre distances compared in steps of this size (0: exactly)
  rank_centre: columns          # object centre estimate: columns (centroid of the column solid over the table, carved by the view) or mean

camera:                         # virtual depth camera (jaxgrasp.perception.CameraConfig)
  distance: 0.6                 # [m] camera centre to the object's bounding-box centre
  elevation_deg: 45.0           # [deg] above the table plane, seen from the object, in (0, 90]
  azimuth_deg: -60.0            # [deg] around the world z axis
  object_yaw_deg: 0.0           # [deg] object's rotation about world z on the table
  table_z: 0.0                  # [m] world height of the table top
  table_half_extent: 0.4        # [m] half side of the square table top
  width: 320                    # [px]
  height: 240                   # [px]
  fx: 262.5                     # [px] (525 px at 640x480, halved)
  fy: 262.5                     # [px]
  cx: null                      # [px] null: image centre
  cy: null                      # [px]
  noise:                        # sensor model (jaxgrasp.perception.CameraNoise)
    sigma_a: 0.0                # [m] depth noise std, constant part
    sigma_b: 0.0                # [1/m] quadratic part: sigma = sigma_a + sigma_b z^2 (0: none)
    dropout_start_deg: 88.0     # [deg] returns start to drop at this incidence angle
    dropout_end_deg: 88.0       # [deg] and all drop beyond this one (equal: a hard threshold; 90: none)
    seed: 0
    direction: ray              # noise along the viewing rays (real sensors) or isotropic
    flying_fraction: 0.0        # probability of a flying (mixed-depth) pixel at a depth edge
    flying_edge: 0.02           # [m] depth span of a 3x3 neighbourhood that makes an edge
    hole_fraction: 0.0          # fraction of the image lost in holes
    hole_size: 8                # [px] typical hole diameter
    quantization: 0.0           # [1/m] depth step = quantization z^2 (disparity sensors; 0: off)

preprocess:                     # ALGORITHM.md section 1 (jaxgrasp.perception.PreprocessConfig)
  flying_neighbors: 2           # flying-pixel filter (image grid known): fewest neighbours at the same depth (0: off)
  flying_tolerance: 0.005       # [m] depth difference of a neighbour at the same depth
  voxel_size: 0.002             # [m] voxel down-sampling (0: off)
  d_min: 0.1                    # [m] distance filter: keep camera distances in [d_min, d_max]
  d_max: 1.5                    # [m] (the arm's reach)
  remove_table: true            # fit and remove the support plane
  plane_distance: 0.005         # [m] RANSAC table-plane inlier distance, and the narrowest table band
  plane_sigmas: 3.5             # table band in depth-noise sigmas estimated from the table (0: plane_distance)
  plane_distance_max: 0.02      # [m] widest table band
  max_depth_noise: 0.0045       # [m] a cloud noisier than this (along the rays) is refused
  plane_ransac_n: 3
  plane_iterations: 200
  plane_max_tilt_deg: 30.0      # [deg] plane normal vs world up, when the camera pose is known
  background: true              # recognise the background (a wall behind the table): not table noise, passed over for the object
  cluster_eps: 0.01             # [m] Euclidean clustering distance
  cluster_min_points: 10
  min_object_points: 30         # fewest points of a cluster kept as an object (smaller ones are dropped)
  outlier_neighbors: 20         # statistical outlier removal: neighbours (0: off)
  outlier_std: 2.5              # and threshold [std]
  max_table_fraction: 0.2       # a cluster with more of its points at table height, away from the object, is refused
  max_object_size: 0.6          # [m] a larger cluster (1-99 % box diagonal) is refused
  smooth_neighbors: 16          # surface smoothing (moving least squares): neighbours (0: off)
  smooth_radius: 0.008          # [m] and their radius
  smooth_above: 0.002           # [m] only when the depth noise estimated from the table exceeds this
  border_px: 2                  # [px] a cluster reaching the image border is refused (0: no check)
  max_border_fraction: 0.01     # share of the cluster allowed at the border
  normal_radius: 0.01           # [m] normal estimation radius
  normal_max_nn: 30
  min_points: 50                # fewest points a step may leave
  seed: 0

unseen:                         # ALGORITHM.md section 2 (jaxgrasp.perception.UnseenConfig)
  enabled: true                 # compute the unseen part
  boundary_radius: 0.01         # [m] boundary detection radius
  boundary_max_nn: 30
  boundary_angle_deg: 90.0      # [deg] angular gap of a boundary point
  step: 0.0                     # [m] spacing along a ray (0: the preprocessing voxel size)
  depth: 0.0                    # [m] unseen depth L (0: largest side of the seen bounding box)
  voxel_size: 0.004             # [m] down-sampling of the unseen points (0: the preprocessing voxel size)
  clip_to_plane: true           # stop unseen rays at the table
  depth_cap: true               # keep unseen points only within the seen width behind the object's front
  depth_mirror: true            # with depth_cap: and no deeper than the object mirrored about its centre
  mirror_margin: 0.015          # [m] added to the mirrored depth and profile, in [0, 0.05]
  mirror_profile: true          # with depth_mirror: no deeper than the mirrored front at each place across the view
  top_edges_deg: 22.0           # [deg] edges of faces looking up (normal this close to up) cast no unseen ray (0: off)
  min_boundary_points: 3        # fewer boundary points is an error

verify: default                 # configs/verify/default.yaml

sim:                            # physics and the generated hand (jaxgrasp.sim.SimConfig)
  mount_length: 0.04            # [m] flange-to-palm adapter
  pads: 3                       # capsules per phalanx (and palm) across the finger width
  finger_thickness: 0.5         # finger thickness as a fraction of r2 - r1
  proximal_share: 0.55          # proximal phalanx length / finger length
  tip_gap: 0.002                # [m] gap between the fingertips closed on nothing
  grip_force: 20.0              # [N] normal force of one finger pressing with a phalanx middle, the least commanded (Robotiq 2F-85: 20-235 N)
  max_grip_force: 70.0          # [N] the most commanded (Franka Hand: 70 N continuous), in (0, 500] (below grip_force: grip_force)
  grip_per_litre: 50.0          # [N/L] commanded force = grip_force + this x the object's estimated volume, up to max_grip_force (0: fixed)
  stiffness: 10.0               # [N m/rad] tendon servo gain, as proximal joint stiffness
  squeeze: 0.3                  # command above the closed length when grasping
  distal_ratio: 1.0             # distal/proximal tendon moment arm (1: equal pulleys, both phalanges rated at grip_force)
  palm: arc                     # arc: palm pads on the kernel's inner arc rho = r1 (a pocket) | flat: in the plane z = r1
  friction: 0.6                 # pad friction coefficient (the object's wins by geom priority)
  timestep: 0.002               # [s] physics step
  iterations: 8                 # constraint-solver iterations (Newton)
  ls_iterations: 8              # line-search iterations
  cone: elliptic                # friction cone: elliptic (Coulomb: mu N in every tangent direction) | pyramidal (mu N / sqrt 2 between its edges)
  impratio: 10.0                # friction-to-normal impedance (MuJoCo <option impratio>): no creep below the friction limit; the limit unchanged
  base_distance: 0.45           # [m] object to the UR5 base, horizontally
  base_xy: null                 # [m] explicit (x, y) of the base (null: from base_distance)
  table_friction: 0.4           # object-table sliding friction (robot-table too; frictionless with cone: pyramidal)
  object_friction: 0.5          # object-finger sliding friction (null: each object's own)
  object_torsion: 0.002         # [m] torsional friction of the object's contacts (0: off, condim 3)
  object_density: 400.0         # [kg/m^3] density of a cloud's convex proxy
  proxy_shape: depth_capped     # a cloud's convex proxy: depth_capped (unseen part kept to the seen width) or seen_unseen

sweep:
  layout: grid                  # grid: r1 x r2_minus_r1 x w; list: zipped
  r1: [0.03, 0.04, 0.05]        # [m]
  r2_minus_r1: [0.02]           # [m] finger thickness r2 - r1
  w: [0.03, 0.05]               # [m]
  angle_steps_deg: [10.0, 30.0] # [deg]
  verify: false

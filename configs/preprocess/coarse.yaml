# Coarser preprocessing for quick runs: 5 mm voxels, larger neighbourhoods.
preprocess:
  voxel_size: 0.005       # [m]
  cluster_eps: 0.015      # [m]
  normal_radius: 0.015    # [m]
unseen:
  boundary_radius: 0.015  # [m]

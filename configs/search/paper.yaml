# The paper's method as published (ALGORITHM.md): unseen points only in the collision check, no
# approach-corridor check (that check is an addition of jaxgrasp).
search:
  angle_step_deg: 10.0    # [deg]
  unseen_in_centre: false
  corridor: false
  max_sigma_deg: 180.0    # [deg] no bound on sigma_s (the paper ranks by it, rejects none)

# A small, noise-free virtual camera for tests and notebooks (few thousand object points).
camera:
  width: 160              # [px]
  height: 120             # [px]
  fx: 131.25              # [px]
  fy: 131.25              # [px]
  distance: 0.5           # [m]
  noise:
    sigma_b: 0.0          # [1/m]

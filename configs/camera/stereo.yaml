# An active stereo depth camera (RealSense D435 class), SENSOR_PROFILES["stereo"]: RMS error
# z^2 * subpixel / (focal * baseline) with 0.08 px subpixel accuracy, 50 mm baseline and about
# 640 px focal length, 2.5 mm at 1 m (Intel's depth-camera tuning guide; from memory, not
# re-checked here); holes in textureless regions; the matcher interpolates across depth edges.
camera:
  noise:
    sigma_a: 0.0   # [m]
    sigma_b: 0.0025   # [1/m]
    dropout_start_deg: 70.0   # [deg]
    dropout_end_deg: 85.0   # [deg]
    direction: ray
    flying_fraction: 0.5
    flying_edge: 0.02   # [m]
    hole_fraction: 0.03
    hole_size: 12   # [px]
    quantization: 0.001   # [1/m]

# A time-of-flight depth camera (Kinect v2 / Azure Kinect class), SENSOR_PROFILES["tof"]: a nearly
# constant random error of 1-2 mm at short range (Sarbolandi, Lefloch and Kolb, "Kinect range
# sensing: structured-light versus time-of-flight Kinect", CVIU 139, 2015; from memory, not
# re-checked here) and strong mixed (flying) pixels at depth edges.
camera:
  noise:
    sigma_a: 0.0015   # [m]
    sigma_b: 0.0   # [1/m]
    dropout_start_deg: 75.0   # [deg]
    dropout_end_deg: 88.0   # [deg]
    direction: ray
    flying_fraction: 0.8
    flying_edge: 0.02   # [m]
    hole_fraction: 0.005
    hole_size: 4   # [px]
    quantization: 0.0   # [1/m]

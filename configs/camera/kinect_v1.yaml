# A Kinect v1-like structured-light camera: 640x480, 525 px focal length. Depth noise grows with the
# square of the distance: about 1.5 mm std at 1 m, reaching about 4 cm at 5 m (Khoshelham and
# Elberink, "Accuracy and resolution of Kinect depth data", Sensors 12(2), 2012).
camera:
  width: 640              # [px]
  height: 480             # [px]
  fx: 525.0               # [px]
  fy: 525.0               # [px]
  distance: 0.7           # [m]
  elevation_deg: 45.0     # [deg]
  noise:
    sigma_b: 0.0015           # [1/m] 1.5 mm std at 1 m
    dropout_start_deg: 80.0   # [deg] a hard dropout threshold
    dropout_end_deg: 80.0     # [deg]

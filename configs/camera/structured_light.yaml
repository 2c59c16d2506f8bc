# A structured-light depth camera (Kinect v1 / PrimeSense class), the sensor model of
# jaxgrasp.perception.camera.SENSOR_PROFILES["structured_light"]: random depth error growing with
# the square of the distance (about 1.5 mm at 1 m, 4 cm at 5 m) and a depth resolution of about
# 2.9 mm at 1 m from the disparity quantisation (Khoshelham and Elberink, "Accuracy and resolution
# of Kinect depth data for indoor mapping applications", Sensors 12(2), 2012; figures from memory
# of the paper, not re-checked here); holes where the pattern is not seen, few mixed pixels.
camera:
  noise:
    sigma_a: 0.0   # [m]
    sigma_b: 0.0015   # [1/m]
    dropout_start_deg: 70.0   # [deg]
    dropout_end_deg: 85.0   # [deg]
    direction: ray
    flying_fraction: 0.1
    flying_edge: 0.02   # [m]
    hole_fraction: 0.01
    hole_size: 6   # [px]
    quantization: 0.0029   # [1/m]

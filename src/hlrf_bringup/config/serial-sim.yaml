# bringup --graph serial-sim: the real drivers against the sim's emulated devices on ptys.
# sim_node's mode, device_file and the drivers' ports are set by bringup at run time.
sim_node:
  ros__parameters:
    plate_tilt: 0.17453292519943295      # 10 deg
    plate_distance: 0.8
    noise: uniform
    noise_half_width: 0.010
    seed: 0
    wrist_lower_limit: 0.0
    wrist_upper_limit: 5.235987755982989  # 300 deg
urg_node:
  ros__parameters:
    laser_frame_id: laser
wrist_node:
  ros__parameters:
    lower_limit: 0.0
    upper_limit: 5.235987755982989
    speed: 2.0
plane_detector:
  ros__parameters:
    method: pca
    wrist_step: 0.5235987755982988        # 30 deg
    wrist_end: 5.235987755982989

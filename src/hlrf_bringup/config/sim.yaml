# The simulator graph (bringup --graph sim): sim_node in topic mode + plane_detector.
# Units: metres, radians, seconds (REP 103).
sim_node:
  ros__parameters:
    mode: topics
    realtime: true
    plate_tilt: 0.17453292519943295      # 10 deg
    plate_distance: 0.8
    noise: uniform
    noise_half_width: 0.010
    seed: 0
    scan_period: 0.025
    wrist_lower_limit: 0.0
    wrist_upper_limit: 5.235987755982989  # 300 deg, the paper's prototype
    em: 0.05235987755982989               # 3 deg
plane_detector:
  ros__parameters:
    method: pca
    scan_angle: 0.6981317007977318        # 40 deg
    wrist_start: 0.0
    wrist_end: 5.235987755982989          # 300 deg
    wrist_step: 0.5235987755982988        # 30 deg
    wrist_lower_limit: 0.0
    wrist_upper_limit: 5.235987755982989

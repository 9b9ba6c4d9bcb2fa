# The main job (make demo): the paper's Sec. 3.1 simulation through the real node graph.
# The simulated wrist turns a full circle (0..350 deg in 10 deg steps: 36 scans x 114 beams).
sim_node:
  ros__parameters:
    mode: topics
    realtime: true
    plate_distance: 0.8
    plate_size: [0.0, 0.0]                # unbounded, as in the paper's simulation
    noise: uniform
    noise_half_width: 0.010
    scan_period: 0.025
    wrist_max_velocity: 4.0
    wrist_max_acceleration: 20.0
    wrist_settle_time: 0.02
    wrist_lower_limit: 0.0
    wrist_upper_limit: 6.283185307179586
plane_detector:
  ros__parameters:
    method: pca
    scan_angle: 0.6981317007977318        # 40 deg
    wrist_lower_limit: 0.0
    wrist_upper_limit: 6.283185307179586
    scan_timeout: 5.0                     # generous: the demo may share a busy machine

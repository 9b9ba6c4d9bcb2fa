# The real cell (bringup --graph hardware). Adjust ports and the mounting to your cell.
urg_node:
  ros__parameters:
    serial_port: /dev/ttyACM0
    serial_baud: 115200
    laser_frame_id: laser
wrist_node:
  ros__parameters:
    port: /dev/ttyUSB0
    baud: 57600
    id: 1
plane_detector:
  ros__parameters:
    method: pca
    scan_angle: 0.6981317007977318        # 40 deg
    wrist_start: 0.0
    wrist_end: 5.235987755982989          # 300 deg
    wrist_step: 0.5235987755982988        # 30 deg
    mounting_translation: [0.0, 0.0687, 0.0]   # the paper's prototype: d = 68.7 mm
    mounting_rpy: [-1.5707963267948966, -1.5707963267948966, 0.0]

"""hlrf_geometry: the frames both the sim and perception use (pure numpy, no rclpy).

``geometry``: frames {B}, {W}, {S}, the Mounting (NOMINAL_MOUNTING, its one value), beam rays,
ray-plane ranges (the paper's Eq. 1-3); ``conversions``: poses and planes to and from messages;
``handeye_data``: a sweep at a known wrist pose and the calibration's errors; ``mounting_file``:
the mounting YAML format.
"""

"""Helpers for the graph tests: start the nodes, send goals, read the sim's truth, and the error
bounds taken from the measured spread of the sim's plane error.

Bounds: the angle between a fitted and the true normal is Rayleigh-like (two tangent
directions), so P(error > x) = exp(-x^2 / (2 s^2)) with s = mean / sqrt(pi / 2). ``bound(mean)``
is the x with P = 1e-6 (x = s sqrt(2 ln 1e6) = 5.26 s = 4.20 mean): a correct detector fails a
test once in a million runs. The means are measured with PCA on the sim's pure core
(uniform +-10 mm, 300 seeds per case; the command is in each constant's comment).
"""

from __future__ import annotations

import math

import numpy as np

from hlrf_geometry.geometry import angle_between_normals

# Mean angle between PCA's and the true normal (deg), the largest over theta_p = 0-30 deg, from
#   scripts/run.sh python bench/error_spread.py   (paper_sweep, 300 seeds):
MEAN_ERR_30DEG_300 = 0.082  # d = 115 mm, plate 800 mm, 11 stops 0..300 deg
MEAN_ERR_10DEG_FULL = 0.047  # 36 stops over the full turn
MEAN_ERR_PROTOTYPE_30DEG = 0.122  # d = 68.7 mm, plate 580 mm, 11 stops
MEAN_ERR_180DEG = 0.199  # 2 scans
MEAN_ERR_100DEG = 0.134  # 4 stops 0..300

# Mean seam errors over 100 seeds of each seam cell (hlrf_sim.joints.SEAM_CELLS): direction
# (deg), distance of the seam's point from the true line (mm); `make bench BENCH=seams`,
# 2026-12-24, docs/seams.json: cases.*.methods["ours (detect_seam)"].dir_mean, pos_mean.
SEAM_MEAN_ERR = {
    "fillet": (0.033, 0.15),
    "corner": (0.047, 0.26),
    "lap": (0.16, 0.46),
    "butt": (0.028, 0.071),
    "v_groove": (0.070, 0.54),
    "lug": (0.14, 0.50),
}

SIM_FAST = {"wrist_max_velocity": 6.0, "wrist_max_acceleration": 30.0, "wrist_settle_time": 0.02}
R = math.radians


def bound(mean_deg: float) -> float:
    """The error (deg) a correct fit exceeds with probability 1e-6 (see the module doc)."""
    s = mean_deg / math.sqrt(math.pi / 2.0)
    return s * math.sqrt(2.0 * math.log(1e6))


def normal_of(p) -> np.ndarray:
    return np.array([p.normal.x, p.normal.y, p.normal.z])


def error_deg(plane, truth) -> float:
    """Angle (deg) between a Plane message's normal and the truth's (a Plane message)."""
    return math.degrees(angle_between_normals(normal_of(plane), normal_of(truth)))


def start_graph(
    procs, ros, sim_params=None, detector_params=None, with_sim=True, detector_args=()
):
    names = {"plane_detector"}
    if with_sim:
        procs.node("hlrf_sim", "sim_node", params={**SIM_FAST, **(sim_params or {})})
        names.add("sim_node")
    procs.node("hlrf_perception", "plane_detector", *detector_args, params=detector_params or {})
    ros.wait_for_nodes(names, procs=procs)


def start_serial_sim(procs, tmp_path, timeout=30.0, **params) -> dict:
    """sim_node in serial mode (``params`` on top); returns the pty paths it wrote to its device
    file, {"lrf": ..., "wrist": ...}, once it wrote them."""
    import json
    import time
    from pathlib import Path

    dev = Path(tmp_path) / "devices.json"
    procs.node(
        "hlrf_sim", "sim_node", params={"mode": "serial", "device_file": str(dev), **params}
    )
    deadline = time.monotonic() + timeout
    while not dev.exists():
        if time.monotonic() > deadline:
            raise AssertionError(f"sim_node did not write its device file in {timeout} s")
        time.sleep(0.05)
    return json.loads(dev.read_text())


def start_serial_graph(procs, ros, tmp_path, seed, stamp_latency=0.0, **sim_params):
    """sim_node in serial mode (``sim_params`` on top) and the real drivers on its ptys
    (urg_node with calibrate_time), a wrist that turns at up to 4 rad/s, and plane_detector;
    returns once urg_node streams (it connects, probes and calibrates its clock first)."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    paths = start_serial_sim(
        procs,
        tmp_path,
        seed=seed,
        wrist_max_velocity=4.0,
        wrist_max_acceleration=20.0,
        scip_stamp_latency=stamp_latency,
        **sim_params,
    )
    procs.node(
        "hlrf_driver", "urg_node", params={"serial_port": paths["lrf"], "calibrate_time": True}
    )
    procs.node(
        "hlrf_driver",
        "wrist_node",
        params={"port": paths["wrist"], "speed": 4.0, "acceleration": 20.0},
    )
    procs.node("hlrf_perception", "plane_detector")
    ros.wait_for_nodes({"sim_node", "urg_node", "wrist_node", "plane_detector"}, procs=procs)
    scans = []
    sub = ros.node.create_subscription(LaserScan, "scan", scans.append, qos_profile_sensor_data)
    ros.wait_for(lambda: len(scans) > 5, 20.0, "/scan from urg_node")
    ros.node.destroy_subscription(sub)


def true_plane(ros, timeout=10.0):
    """The sim's latched /sim/plane."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from hlrf_interfaces.msg import Plane

    got = []
    qos = QoSProfile(
        depth=1,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        reliability=ReliabilityPolicy.RELIABLE,
    )
    sub = ros.node.create_subscription(Plane, "sim/plane", got.append, qos)
    ros.wait_for(lambda: got, timeout, "/sim/plane")
    ros.node.destroy_subscription(sub)
    return got[-1]


class Detect:
    """An action client for /detect_plane that records feedback."""

    def __init__(self, ros, timeout=20.0):
        from rclpy.action import ActionClient

        from hlrf_interfaces.action import DetectPlane

        self.DetectPlane = DetectPlane
        self.ros = ros
        self.client = ActionClient(ros.node, DetectPlane, "detect_plane")
        assert self.client.wait_for_server(timeout_sec=timeout), "/detect_plane not available"
        self.feedback = []

    def goal(
        self,
        step_deg=30.0,
        start_deg=0.0,
        end_deg=300.0,
        method="",
        mode="",
        velocity=0.0,
        passive_timeout=0.0,
        round_trip=False,
        **raw,
    ):
        """A goal in degrees (raw: fields given as they are, in rad, e.g. wrist_step=-1.0);
        ``passive_timeout`` is the goal's ``timeout`` field (``timeout`` of run() is the wait)."""
        g = self.DetectPlane.Goal()
        g.wrist_step, g.wrist_start, g.wrist_end = R(step_deg), R(start_deg), R(end_deg)
        g.method, g.mode, g.velocity, g.round_trip = method, mode, float(velocity), round_trip
        g.timeout = float(passive_timeout)
        for k, v in raw.items():
            setattr(g, k, v)
        return g

    def send(self, goal=None, **kw):
        goal = goal if goal is not None else self.goal(**kw)
        return self.ros.send_goal(
            self.client, goal, feedback_callback=lambda fb: self.feedback.append(fb.feedback)
        )

    def result(self, handle, timeout=90.0):
        return self.ros.result(handle, timeout)

    def run(self, goal=None, timeout=90.0, **kw):
        h = self.send(goal, **kw)
        assert h.accepted, "the goal was rejected"
        return self.result(h, timeout)

    def collected(self):
        """scans_collected of the feedback, without the heartbeat's repeats."""
        out = []
        for f in self.feedback:
            if not out or f.scans_collected != out[-1]:
                out.append(f.scans_collected)
        return out

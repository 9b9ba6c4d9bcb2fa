"""calibrate_mounting: hand-eye calibration of the LRF mounting {W}->{S} over the running graph.

It asks the cell controller (/move_tool; the sim serves it) to put the wrist at each pose of a
set that observes all six mounting parameters (hlrf_perception.handeye.propose_pose_set: the
current pose and four 40 deg tilts, at two stand-offs), takes a stop-and-go sweep at each pose
through plane_detector (/detect_plane with return_scans) while /wrist_pose reports where the
wrist really is, solves for the mounting and the plate jointly (handeye.calibrate_mounting),
and writes a mounting YAML that plane_detector and sim_node read (their mounting_file
parameter). A pose set that cannot observe the mounting is refused before the robot moves, with
the directions it would miss.

    calibrate_mounting --out mounting.yaml            # the proposed pose set
    calibrate_mounting --tilt 20 --standoffs 0.8      # a weaker set: refused, and why

Exit codes: 0 written; 1 a step failed (the message says which); 2 bad arguments or a pose set
that cannot observe the mounting.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np


class CalibrationFailed(RuntimeError):
    """A step of the calibration failed; the message says which."""


class _Cell:
    """The graph as this tool sees it: /wrist_pose, /move_tool, /detect_plane, the mounting
    the detector uses."""

    def __init__(self):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.action import ActionClient

        from hlrf_common.client import ExecutorThread
        from hlrf_interfaces.action import DetectPlane
        from hlrf_interfaces.srv import MoveTool

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("calibrate_mounting")
        self._lock = threading.Lock()
        self.pose = None  # (stamp_ns, PoseStamped)
        self.node.create_subscription(PoseStamped, "wrist_pose", self._on_pose, 10)
        self.detect = ActionClient(self.node, DetectPlane, "detect_plane")
        self.move = self.node.create_client(MoveTool, "move_tool")
        self.DetectPlane, self.MoveTool = DetectPlane, MoveTool
        self.ec = ExecutorThread(self.node)

    def _on_pose(self, msg):
        with self._lock:
            self.pose = (time.monotonic_ns(), msg)

    def wait_ready(self, timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.detect.server_is_ready() and self.move.service_is_ready() and self.pose:
                return
            time.sleep(0.1)
        missing = [
            n
            for n, ok in (
                ("/detect_plane", self.detect.server_is_ready()),
                ("/move_tool", self.move.service_is_ready()),
                ("/wrist_pose", self.pose is not None),
            )
            if not ok
        ]
        raise CalibrationFailed(f"{', '.join(missing)} not available within {timeout:g} s")

    def current_pose(self, after_ns: int = 0, timeout: float = 5.0) -> np.ndarray:
        from hlrf_geometry.conversions import pose_matrix

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                got = self.pose
            if got is not None and got[0] > after_ns:
                return pose_matrix(got[1].pose)
            time.sleep(0.02)
        raise CalibrationFailed(f"no new /wrist_pose within {timeout:g} s")

    def detector_mounting(self, timeout: float = 5.0):
        """The mounting plane_detector uses (latched on /plane_detector/mounting: a
        mounting_file wins over its mounting_* parameters there), as the nominal start."""
        from geometry_msgs.msg import PoseStamped
        from hlrf_geometry.conversions import pose_matrix
        from hlrf_geometry.geometry import GeometryError, Mounting
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        got = []
        qos = QoSProfile(
            depth=1,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=ReliabilityPolicy.RELIABLE,
        )
        sub = self.node.create_subscription(
            PoseStamped, "plane_detector/mounting", got.append, qos
        )
        try:
            deadline = time.monotonic() + timeout
            while not got and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            self.node.destroy_subscription(sub)
        if not got:
            raise CalibrationFailed(
                f"no /plane_detector/mounting within {timeout:g} s (is plane_detector running?)"
            )
        try:
            return Mounting.from_matrix(pose_matrix(got[-1].pose))
        except (GeometryError, ValueError) as e:
            raise CalibrationFailed(f"/plane_detector/mounting: {e}") from None

    def move_to(self, pose: np.ndarray, timeout: float) -> np.ndarray:
        from hlrf_geometry.conversions import pose_matrix, pose_msg

        t0 = time.monotonic_ns()
        # An absolute pose: asking twice moves once (idempotent).
        resp = self.ec.call(
            self.move, self.MoveTool.Request(pose=pose_msg(pose)), timeout, idempotent=True
        )
        if not resp.success:
            raise CalibrationFailed(f"/move_tool refused the pose: {resp.message}")
        reached = pose_matrix(resp.pose)
        # The pose the graph reports from then on (what the sweep is taken at).
        seen = self.current_pose(after_ns=t0)
        if np.abs(seen - reached).max() > 1e-6:
            seen = self.current_pose(after_ns=time.monotonic_ns())
        return seen

    def sweep(self, step: float, end: float, timeout: float):
        g = self.DetectPlane.Goal()
        g.wrist_step, g.wrist_start, g.wrist_end = step, 0.0, end
        g.mode, g.return_scans = "stop_and_go", True
        handle = self.ec.send_goal(self.detect, g)
        if not handle.accepted:
            raise CalibrationFailed("/detect_plane rejected the sweep (busy?)")
        r = self.ec.get_result(handle, timeout).result
        # An unsound plane is no reason to stop: the detector fits with the uncalibrated
        # mounting, which is what this tool corrects; the raw scans are what it needs.
        if not r.success and not (r.error == "unsound" and r.scans):
            raise CalibrationFailed(f"the sweep failed: {r.message}")
        return r

    def close(self):
        self.ec.close()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def handeye_sweep(result, pose, fan: float):
    """A HandEyeSweep from a DetectPlane result with return_scans (fan: kept around the axis)."""
    from hlrf_geometry.handeye_data import HandEyeSweep

    from hlrf_perception.conversions import scan_data
    from hlrf_perception.sweep import central_beams

    scans = [scan_data(m) for m in result.scans]
    if not scans:
        raise CalibrationFailed("the sweep returned no scans")
    s0 = scans[0]
    idx = central_beams(s0.ranges.size, s0.angle_min, s0.angle_increment, fan)
    ranges = np.vstack([s.ranges[idx] for s in scans])
    with np.errstate(invalid="ignore"):
        ranges = np.where((ranges >= s0.range_min) & (ranges <= s0.range_max), ranges, np.nan)
    beam_angles = s0.angle_min + s0.angle_increment * idx
    return HandEyeSweep(ranges, beam_angles, np.asarray(result.wrist_angles, dtype=float), pose)


def main(argv=None) -> int:
    from hlrf_perception import handeye

    ap = argparse.ArgumentParser(
        prog="calibrate_mounting",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--out", type=Path, help="mounting YAML to write (default: print only)")
    ap.add_argument(
        "--tilt",
        type=float,
        default=40.0,
        help="tool tilt of the pose set in degrees (default 40)",
    )
    ap.add_argument(
        "--standoffs",
        type=float,
        nargs="+",
        help="stand-offs in m along the wrist axis (default: now -+ 0.3 m)",
    )
    ap.add_argument(
        "--fan",
        type=float,
        default=120.0,
        help="degrees of each scan used, around the LRF axis (default 120)",
    )
    ap.add_argument(
        "--step", type=float, default=10.0, help="wrist step of each sweep in degrees (default 10)"
    )
    ap.add_argument(
        "--end", type=float, default=300.0, help="last wrist stop in degrees (default 300)"
    )
    ap.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="s to wait for each sweep and move (default 120)",
    )
    ap.add_argument(
        "--source",
        default="calibrate_mounting over the graph",
        help="the source written into the YAML",
    )
    ap.add_argument(
        "--allow-partial",
        action="store_true",
        help="write a result even when some direction stays unobservable",
    )
    args = ap.parse_args(argv)
    if not 0.0 < args.tilt < 80.0:
        ap.error(f"--tilt must be in (0, 80) degrees, got {args.tilt}")
    if not 1.0 <= args.fan <= 240.0:
        ap.error(f"--fan must be in [1, 240] degrees, got {args.fan}")
    if not 0.0 < args.step <= 180.0 or not 0.0 < args.end <= 360.0:
        ap.error("--step must be in (0, 180] and --end in (0, 360] degrees")
    if args.standoffs and any(not (0.05 < d < 5.0) for d in args.standoffs):
        ap.error("--standoffs must be in (0.05, 5) m")
    if args.out is not None and not args.out.parent.is_dir():
        ap.error(f"--out: the folder {args.out.parent} does not exist")

    cell = None
    try:
        cell = _Cell()
        cell.wait_ready(20.0)
        nominal = cell.detector_mounting()
        step, end, fan = math.radians(args.step), math.radians(args.end), math.radians(args.fan)
        home = cell.current_pose()
        print(
            f"calibrate_mounting: nominal mounting t = {list(nominal.translation)} m, rpy = "
            f"[{nominal.roll:.5f}, {nominal.pitch:.5f}, {nominal.yaw:.5f}] rad",
            flush=True,
        )
        first = cell.sweep(step, end, args.timeout)
        if not first.plane_base.header.frame_id:
            raise CalibrationFailed(
                f"no plane in base_link from the first sweep ({first.message})"
            )
        pb = first.plane_base
        plate = handeye.PlaneModel.from_point_normal(
            [pb.point.x, pb.point.y, pb.point.z], [pb.normal.x, pb.normal.y, pb.normal.z]
        )
        poses = handeye.propose_pose_set(
            home, plate, tilt=math.radians(args.tilt), standoffs=args.standoffs
        )
        stops = np.arange(0.0, end + 1e-9, step)
        s0 = handeye_sweep(first, home, fan)
        check = handeye.observability(
            poses, plate, nominal, beam_angles=s0.beam_angles, wrist_angles=stops
        )
        if not check.observable:
            print(
                f"calibrate_mounting: refused: this pose set ({len(poses)} poses, tilt "
                f"{args.tilt:g} deg) cannot observe the mounting: {check.reason}",
                file=sys.stderr,
            )
            return 2
        print(f"pose set: {len(poses)} poses; every mounting parameter observable", flush=True)
        sweeps = []
        for i, pose in enumerate(poses, 1):
            t0 = time.monotonic()
            seen = cell.move_to(pose, args.timeout)
            r = cell.sweep(step, end, args.timeout)
            sweeps.append(handeye_sweep(r, seen, fan))
            note = "" if r.success else " (the detector's plane unsound with the old mounting)"
            print(
                f"  pose {i}/{len(poses)}: {len(r.scans)} scans, θn "
                f"{math.degrees(r.plane.plane_angle):.2f} deg ({time.monotonic() - t0:.1f} s)"
                f"{note}",
                flush=True,
            )
        cell.move_to(home, args.timeout)
        res = handeye.calibrate_mounting(sweeps, nominal=nominal)
        m = res.mounting
        print(f"result: {res.message}")
        print(
            f"  translation [m]: {[round(float(v), 6) for v in m.translation]}  sd [mm]: "
            f"{[round(float(v) * 1000, 3) for v in res.std[:3]]}"
        )
        print(
            f"  rpy [rad]: [{m.roll:.6f}, {m.pitch:.6f}, {m.yaw:.6f}]  rotation sd [deg]: "
            f"{[round(math.degrees(float(v)), 4) for v in res.std[3:6]]}"
        )
        print(
            f"  rms residual {res.rms_residual * 1000:.2f} mm over {res.num_inliers} of "
            f"{res.num_beams} beams, {res.solve_time:.2f} s"
        )
        if not res.observable and not args.allow_partial:
            print(f"calibrate_mounting: not written: {res.observability.reason}", file=sys.stderr)
            return 1
        if args.out is not None:
            cal = handeye.MountingCalibration.from_result(
                res, source=args.source, allow_partial=args.allow_partial
            )
            handeye.write_mounting_file(args.out, cal)
            print(f"wrote {args.out}")
        return 0
    except CalibrationFailed as e:
        print(f"calibrate_mounting: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("calibrate_mounting: interrupted", file=sys.stderr)
        return 1
    finally:
        if cell is not None:
            cell.close()


if __name__ == "__main__":
    sys.exit(main())

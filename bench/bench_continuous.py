"""The continuous sweep through the graph (issue 10), beside stop-and-go on the same plates.

1. sim_node (topics; demo.yaml's wrist: 4 rad/s, 20 rad/s²) + plane_detector: for θp = 0, 10, 20,
   30° and N sweeps each (a new noise draw every sweep; HLRF_BENCH_SWEEPS, default 20):
   `continuous` 0..300° at 2 rad/s and `stop_and_go` every 10° (31 stops). Per mode: the sweep
   time (continuous against its motion time: 0..300° at 2 rad/s with the ramps, from the sim's
   own WristModel) and |Eθ| + σθ of the angle between fitted and true normal (θn − θp beside).
2. The serial-sim graph (real urg_node with calibrate_time and wrist_node against the emulated
   devices): the emulated sensor latches its timestamps L = 4 ms late; a round trip at 4 rad/s
   over a 30° plate estimates the latency (expected -L); HLRF_BENCH_RUNS graphs (default 8).

Targets: continuous within 1.2x its motion time; its |Eθ| + σθ no worse than stop-and-go's at
every θp; the serial-sim latency within 1 ms of -L in every run.

    make bench BENCH=continuous
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "test"))
from common import MET, NOT_MET, exit_status, print_table, target  # noqa: E402

BENCH = "bench_continuous"
SWEEPS = int(os.environ.get("HLRF_BENCH_SWEEPS", "20"))
RUNS = int(os.environ.get("HLRF_BENCH_RUNS", "8"))
R = math.radians
WRIST = {"wrist_max_velocity": 4.0, "wrist_max_acceleration": 20.0, "wrist_settle_time": 0.02}


def motion_time(vmax, amax, settle, start, end) -> float:
    from hlrf_sim.wrist import WristModel

    w = WristModel(vmax, amax, settle, -10.0, 10.0, start)
    w.command(end, 0.0)
    return w.motion_end


def graph_part():
    from rclpy.action import ActionClient

    from graph_helpers import normal_of, true_plane
    from harness import ProcessGroup, RosClient
    from hlrf_geometry.geometry import angle_between_normals
    from hlrf_interfaces.action import DetectPlane, MoveWrist

    t_motion = motion_time(2.0, WRIST["wrist_max_acceleration"], 0.0, 0.0, R(300.0))
    rows, ok_time, ok_acc = [], True, True
    worst_ratio = 0.0
    for tilt in (0.0, 10.0, 20.0, 30.0):
        procs = ProcessGroup(Path(tempfile.mkdtemp(prefix="hlrf-bench-cont-")))
        ros = RosClient("bench_continuous")
        try:
            procs.node(
                "hlrf_sim", "sim_node", params={**WRIST, "plate_tilt": R(tilt), "seed": int(tilt)}
            )
            procs.node("hlrf_perception", "plane_detector")
            ros.wait_for_nodes({"sim_node", "plane_detector"}, timeout=60.0, procs=procs)
            truth = true_plane(ros)
            ac = ActionClient(ros.node, DetectPlane, "detect_plane")
            assert ac.wait_for_server(timeout_sec=30.0)
            home = ActionClient(ros.node, MoveWrist, "move_wrist")
            assert home.wait_for_server(timeout_sec=30.0)
            stats = {}
            for mode in ("continuous", "stop_and_go"):
                errs, paper, times, scans = [], [], [], []
                for _ in range(SWEEPS):
                    # Every sweep starts with the wrist at 0 (the last one left it at 300°):
                    # the time compared is the sweep's, not the way back.
                    m = MoveWrist.Goal()
                    m.position = 0.0
                    ros.result(ros.send_goal(home, m), 30.0)
                    g = DetectPlane.Goal()
                    g.wrist_start, g.wrist_end, g.mode = 0.0, R(300.0), mode
                    g.wrist_step, g.velocity = R(10.0), 2.0
                    t0 = time.monotonic()
                    r = ros.result(ros.send_goal(ac, g), 120.0).result
                    dt = time.monotonic() - t0
                    if not r.success:
                        raise RuntimeError(f"{mode} at {tilt}°: {r.message}")
                    errs.append(
                        math.degrees(angle_between_normals(normal_of(r.plane), normal_of(truth)))
                    )
                    paper.append(math.degrees(r.plane.plane_angle) - tilt)
                    times.append(r.duration if r.duration > 0 else dt)
                    scans.append(r.scans_used)
                e, pp, t = np.array(errs), np.array(paper), np.array(times)
                stats[mode] = (
                    abs(e.mean()) + e.std(ddof=1),
                    abs(pp.mean()) + pp.std(ddof=1),
                    float(np.median(t)),
                    float(t.max()),
                    int(np.median(scans)),
                )
            c, s = stats["continuous"], stats["stop_and_go"]
            ratio = c[3] / t_motion
            worst_ratio = max(worst_ratio, ratio)
            ok_time &= ratio <= 1.2
            ok_acc &= c[0] <= s[0]
            rows.append(
                [
                    f"{tilt:.0f}",
                    f"{c[4]}",
                    f"{c[0]:.4f} ({c[1]:.4f})",
                    f"{c[2]:.2f}",
                    f"{c[3]:.2f}",
                    f"{ratio:.2f}",
                    f"{s[4]}",
                    f"{s[0]:.4f} ({s[1]:.4f})",
                    f"{s[2]:.2f}",
                ]
            )
        finally:
            ros.close()
            procs.close()
    print_table(
        f"continuous (2 rad/s, motion time {t_motion:.2f} s) vs stop_and_go (Δθw 10°, 31 "
        f"stops), {SWEEPS} sweeps per plate; error |Eθ|+σθ [deg] of the normal "
        "(θn − θp)",
        [
            "θp",
            "scans",
            "continuous error",
            "median s",
            "max s",
            "max/motion",
            "scans",
            "stop_and_go error",
            "median s",
        ],
        rows,
    )
    target(
        BENCH,
        f"continuous within 1.2x its motion time (worst {worst_ratio:.2f}x)",
        MET if ok_time else NOT_MET,
    )
    target(
        BENCH,
        "continuous |Eθ|+σθ no worse than stop_and_go at every θp",
        MET if ok_acc else NOT_MET,
    )


def serial_part():
    from rclpy.action import ActionClient
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    from graph_helpers import start_serial_sim
    from harness import ProcessGroup, RosClient
    from hlrf_interfaces.action import DetectPlane

    latency = 0.004
    errs = []
    for run in range(RUNS):
        tmp = Path(tempfile.mkdtemp(prefix="hlrf-bench-serial-"))
        procs = ProcessGroup(tmp)
        ros = RosClient("bench_serial")
        try:
            paths = start_serial_sim(
                procs,
                tmp,
                plate_tilt=R(30.0),
                seed=run,
                scip_stamp_latency=latency,
                **{k: v for k, v in WRIST.items() if k != "wrist_settle_time"},
            )
            procs.node(
                "hlrf_driver",
                "urg_node",
                params={"serial_port": paths["lrf"], "calibrate_time": True},
            )
            procs.node(
                "hlrf_driver",
                "wrist_node",
                params={"port": paths["wrist"], "speed": 4.0, "acceleration": 20.0},
            )
            procs.node("hlrf_perception", "plane_detector")
            ros.wait_for_nodes(
                {"sim_node", "urg_node", "wrist_node", "plane_detector"}, timeout=60.0, procs=procs
            )
            seen = []
            sub = ros.node.create_subscription(
                LaserScan, "scan", seen.append, qos_profile_sensor_data
            )
            ros.wait_for(lambda seen=seen: len(seen) > 5, 20.0, "/scan")
            ros.node.destroy_subscription(sub)
            ac = ActionClient(ros.node, DetectPlane, "detect_plane")
            assert ac.wait_for_server(timeout_sec=30.0)
            g = DetectPlane.Goal()
            g.mode, g.velocity, g.round_trip = "continuous", 4.0, True
            r = ros.result(ros.send_goal(ac, g), 120.0).result
            if r.success:
                errs.append((r.latency + latency) * 1000.0)
                print(
                    f"  run {run + 1}: latency {r.latency * 1000:.3f} ± {r.latency_sd * 1000:.3f}"
                    f" ms (error {errs[-1]:+.3f} ms)",
                    flush=True,
                )
            else:
                print(f"  run {run + 1}: failed: {r.message}", flush=True)
                errs.append(math.nan)
            # wrist_node logs every gap over 100 ms between its samples, with what filled it.
            for line in procs.logs().splitlines():
                if "gap between joint-state samples" in line:
                    print(f"    wrist_node: {line.split('samples: ', 1)[-1]}", flush=True)
        finally:
            ros.close()
            procs.close()
    e = np.array(errs)
    good = e[np.isfinite(e)]
    print_table(
        f"serial-sim round trips (L = {latency * 1000:g} ms injected, expected "
        f"-{latency * 1000:g} ms), {RUNS} graphs",
        ["runs ok", "mean error [ms]", "sd [ms]", "max |error| [ms]"],
        [
            [
                f"{good.size}/{e.size}",
                f"{good.mean():+.3f}",
                f"{good.std(ddof=1):.3f}",
                f"{np.abs(good).max():.3f}",
            ]
        ],
    )
    target(
        BENCH,
        f"serial-sim latency within 1 ms in every run (max {np.abs(good).max():.3f} "
        f"ms, {good.size}/{e.size} runs succeeded)",
        MET if good.size == e.size and np.abs(good).max() < 1.0 else NOT_MET,
    )


def main() -> int:
    from hlrf_fixtures import _claim_domain_id

    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())
    from hlrf_common import dds

    dds.apply("localhost")
    print(f"load average at start: {os.getloadavg()[0]:.2f}", flush=True)
    graph_part()
    serial_part()
    return exit_status(BENCH)


if __name__ == "__main__":
    sys.exit(main())

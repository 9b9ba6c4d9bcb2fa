"""The wrist servo path: the Dynamixel emulator alone, dynamixel-sdk transactions over a pty, and
wrist_node end to end (JointState rate, MoveWrist time against the motion profile's own time,
communication-loss detection, and the CPU an idle wrist_node uses while it polls the servo and
publishes JointState at publish_rate).

Run: make bench BENCH=wrist   (or scripts/run.sh python bench/bench_wrist.py)
HLRF_BENCH_IDLE=S sets the idle CPU window (default 30 s).
"""

from __future__ import annotations

import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "test"))
from common import median_time, print_table  # noqa: E402
from hlrf_sim.dynamixel_emulator import DynamixelEmulator, encode_instruction  # noqa: E402
from hlrf_sim.pty_device import PtyDevice  # noqa: E402


def _times(fn, n):
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    return ts


def bench_emulator(rows):
    emu = DynamixelEmulator(clock=time.monotonic)
    pkt = encode_instruction(1, 0x02, (122).to_bytes(2, "little") + (14).to_bytes(2, "little"))
    t = median_time(lambda: emu.handle(pkt, time.monotonic()), repeat=5000)
    rows.append(
        ["emulator handle(): READ 14 bytes at 122 (pure, no pty)", f"{t * 1e6:.1f} µs", "-"]
    )


def bench_sdk(rows, n=500):
    from dynamixel_sdk import PacketHandler, PortHandler

    emu = DynamixelEmulator()
    with PtyDevice(emu) as dev:
        port = PortHandler(dev.path)
        port.openPort()
        pk = PacketHandler(2.0)
        pk.write1ByteTxRx(port, 1, 64, 1)
        for name, fn in [
            ("ping", lambda: pk.ping(port, 1)),
            (
                "READ 14 bytes at 122 (the node's state read)",
                lambda: pk.readTxRx(port, 1, 122, 14),
            ),
            ("WRITE goal position (4 bytes)", lambda: pk.write4ByteTxRx(port, 1, 116, 1000)),
        ]:
            ts = _times(fn, n)
            rows.append(
                [
                    f"dynamixel-sdk over pty: {name}",
                    f"{np.median(ts) * 1e3:.2f} ms",
                    f"{np.percentile(ts, 99) * 1e3:.2f} ms",
                ]
            )
        t0 = time.perf_counter()
        res = pk.ping(port, 9)  # nobody: the SDK's own timeout
        rows.append(
            [
                "dynamixel-sdk: ping of an absent ID (timeout)",
                f"{(time.perf_counter() - t0) * 1e3:.1f} ms",
                pk.getTxRxResult(res[1]).replace("[TxRxResult] ", ""),
            ]
        )
        port.closePort()


# The floor: a bare rclpy node on a SingleThreadedExecutor whose only work is a no-op timer at
# the same rate (what waking a Python executor that often costs, whatever the node does).
BARE_NODE = """
import sys, rclpy
from rclpy.executors import SingleThreadedExecutor
rclpy.init()
node = rclpy.create_node("bench_bare_timer")
node.create_timer(1.0 / float(sys.argv[1]), lambda: None)
ex = SingleThreadedExecutor()
ex.add_node(node)
try:
    ex.spin()
except BaseException:
    pass
"""


def _cpu_percent(pids, seconds: float) -> list[float]:
    """CPU time (user + system) of each process over ``seconds`` of wall time, in % of one core."""
    import psutil

    procs = [psutil.Process(p) for p in pids]
    t0 = time.monotonic()
    before = [sum(p.cpu_times()[:2]) for p in procs]
    time.sleep(seconds)
    wall = time.monotonic() - t0
    return [
        100.0 * (sum(p.cpu_times()[:2]) - b) / wall for p, b in zip(procs, before, strict=True)
    ]


def bench_node(rows):
    import hlrf_fixtures
    from harness import ProcessGroup, RosClient

    os.environ.setdefault("ROS_DOMAIN_ID", str(hlrf_fixtures._claim_domain_id()))
    from hlrf_common import dds

    dds.apply("localhost")
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState

    from hlrf_interfaces.action import MoveWrist

    tmp = Path(tempfile.mkdtemp(prefix="bench_wrist_"))
    procs = ProcessGroup(tmp / "logs")
    ros = RosClient("bench_wrist_client")
    try:
        vmax, amax = 3.0, 20.0
        emu = procs.python(
            "-m",
            "hlrf_sim.dynamixel_emulator",
            "--device-file",
            tmp / "dev",
            "--max-velocity",
            str(vmax),
            "--max-acceleration",
            str(amax),
            "--settle-time",
            "0.05",
            name="dxl_emulator",
        )
        deadline = time.monotonic() + 20
        while (
            not ((tmp / "dev").exists() and (tmp / "dev").read_text().strip())
            and time.monotonic() < deadline
        ):
            time.sleep(0.05)
        speed, rate = 2.0, 50.0
        node = procs.node(
            "hlrf_driver",
            "wrist_node",
            params={
                "port": (tmp / "dev").read_text().strip(),
                "speed": speed,
                "acceleration": 0.0,
                "publish_rate": rate,
                "comm_timeout": 0.3,
            },
        )
        stamps = []
        ros.node.create_subscription(
            JointState, "joint_states", lambda m: stamps.append(time.monotonic()), 50
        )
        client = ActionClient(ros.node, MoveWrist, "move_wrist")
        ros.wait_for_nodes({"wrist_node"}, procs=procs)
        assert client.wait_for_server(timeout_sec=20.0)
        ros.wait_for(lambda: len(stamps) > 10, 20.0, "JointState")
        idle = float(os.environ.get("HLRF_BENCH_IDLE", "30"))
        bare = procs.python("-c", BARE_NODE, str(rate), name="bare_timer")
        time.sleep(2.0)  # its start-up is not idle
        node_cpu, emu_cpu, bare_cpu = _cpu_percent([node.pid, emu.pid, bare.pid], idle)
        bare.stop()
        rows.append(
            [
                f"wrist_node idle CPU over {idle:g} s (JointState at {rate:g} Hz, psutil)",
                f"{node_cpu:.1f} %",
                f"of one core; the emulator: {emu_cpu:.1f} %",
            ]
        )
        rows.append(
            [
                f"  floor, same time: a bare rclpy node with a no-op {rate:g} Hz timer",
                f"{bare_cpu:.1f} %",
                f"wrist_node / floor = {node_cpu / max(bare_cpu, 1e-9):.1f}",
            ]
        )
        n0, t0 = len(stamps), time.monotonic()
        time.sleep(3.0)
        hz = (len(stamps) - n0) / (time.monotonic() - t0)
        gaps = np.diff(stamps[n0:])
        rows.append(
            [
                f"wrist_node JointState rate (publish_rate {rate:g})",
                f"{hz:.1f} Hz",
                f"max gap {gaps.max() * 1e3:.0f} ms",
            ]
        )

        def move(target):
            fut = client.send_goal_async(MoveWrist.Goal(position=target))
            ros.wait_for(fut.done, 20.0, "goal response")
            res = fut.result().get_result_async()
            return res

        for dist in (0.5, 1.0, 3.0):
            cur = 0.0
            r = move(cur)
            ros.wait_for(r.done, 30.0, "result")
            t0 = time.monotonic()
            r = move(cur + dist)
            ros.wait_for(r.done, 30.0, "result")
            took = time.monotonic() - t0
            assert r.result().status == GoalStatus.STATUS_SUCCEEDED, r.result().result.message
            v, a = min(speed, vmax), amax
            profile = dist / v + v / a if dist >= v * v / a else 2 * math.sqrt(dist / a)
            rows.append(
                [
                    f"MoveWrist {dist:g} rad at {speed:g} rad/s (goal sent -> result)",
                    f"{took * 1e3:.0f} ms",
                    f"profile {profile * 1e3:.0f} ms + settle 50 ms",
                ]
            )
        fb = []
        fut = client.send_goal_async(
            MoveWrist.Goal(position=0.0), feedback_callback=lambda f: fb.append(1)
        )
        ros.wait_for(fut.done, 20.0, "goal response")
        ros.wait_for(lambda: fb, 20.0, "feedback")
        res = fut.result().get_result_async()
        t0 = time.monotonic()
        os.kill(emu.pid, signal.SIGUSR1)
        ros.wait_for(res.done, 20.0, "abort")
        rows.append(
            [
                "communication loss: servo silent -> MoveWrist aborted (comm_timeout 0.3 s)",
                f"{(time.monotonic() - t0) * 1e3:.0f} ms",
                res.result().result.message[:40] + "...",
            ]
        )
        t0 = time.monotonic()
        n = len(stamps)
        os.kill(emu.pid, signal.SIGUSR2)
        ros.wait_for(lambda: len(stamps) > n, 30.0, "JointState again")
        rows.append(
            [
                "reconnect: servo answers again -> first JointState",
                f"{(time.monotonic() - t0) * 1e3:.0f} ms",
                "backoff 0.25 s doubling to 5 s",
            ]
        )
        client.destroy()
    finally:
        ros.close()
        procs.close()


def main() -> int:
    rows = []
    bench_emulator(rows)
    bench_sdk(rows)
    bench_node(rows)
    print_table("Wrist servo path (median; p99 or note)", ["what", "time", "note"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())

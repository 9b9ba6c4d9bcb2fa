"""SCIP 2.0: decode time of one 682-step MD frame (vectorised hlrf_driver.scip vs a naive
per-character Python decoder, in the same run) and end-to-end scan latency (emulator write ->
LaserScan received, urg_node in another process).

Run: make bench BENCH=scip   (or scripts/run.sh python bench/bench_scip.py [--seconds 10])
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import median_time, print_table  # noqa: E402
from hlrf_driver import scip  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def md_frame(seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    values = rng.integers(0, 5601, 682)
    return scip.format_reply(
        b"MD0044072501000", "99", scip.format_scan_payload(123456, values, 3)
    ), values


def naive_decode(frame: bytes):
    """What a straightforward client does: split lines, check every sum and decode every value
    with Python loops over characters."""
    lines = frame.split(b"\n")
    status = lines[1]
    if (sum(status[:2]) & 0x3F) + 0x30 != status[2]:
        raise ValueError("status sum")
    body = [ln for ln in lines[2:] if ln]
    data = ""
    for ln in body:
        s = 0
        for c in ln[:-1]:
            s += c
        if (s & 0x3F) + 0x30 != ln[-1]:
            raise ValueError("sum")
        data += ln[:-1].decode("ascii")
    ts = 0
    for ch in data[:4]:
        ts = (ts << 6) | (ord(ch) - 0x30)
    out = []
    d = data[4:]
    for i in range(0, len(d), 3):
        v = 0
        for ch in d[i : i + 3]:
            v = (v << 6) | (ord(ch) - 0x30)
        out.append(v)
    return ts, out


def vector_decode(frame: bytes):
    p = scip.ResponseParser()
    p.feed(frame)
    return scip.decode_scan(p.pop())


def decode_bench():
    frame, values = md_frame()
    assert naive_decode(frame)[1] == values.tolist()
    assert (vector_decode(frame).values == values).all()
    data = b"".join(ln[:-1] for ln in frame.split(b"\n")[3:] if ln)  # the data chars of the blocks
    t_naive = median_time(lambda: naive_decode(frame), repeat=1000)
    t_full = median_time(lambda: vector_decode(frame), repeat=3000)
    t_arr = median_time(lambda: scip.decode_array(data, 3), repeat=3000)
    t_scalar = median_time(
        lambda: [scip.decode(data[i : i + 3]) for i in range(0, len(data), 3)], repeat=1000
    )
    rows = [
        ["naive Python (per-char sums + per-value decode)", f"{t_naive * 1e6:.0f}", "1x"],
        [
            "scip.decode per value (Python loop, values only)",
            f"{t_scalar * 1e6:.0f}",
            f"{t_naive / t_scalar:.1f}x",
        ],
        [
            "hlrf scip: parser + sums + decode_scan",
            f"{t_full * 1e6:.0f}",
            f"{t_naive / t_full:.1f}x",
        ],
        [
            "hlrf scip.decode_array (values only, numpy)",
            f"{t_arr * 1e6:.1f}",
            f"{t_naive / t_arr:.0f}x",
        ],
    ]
    print_table(
        f"Decode one 682-step MD frame ({len(frame)} bytes), median",
        ["decoder", "time [µs]", "speed-up"],
        rows,
    )
    return t_full, t_naive


class _StampedEmulator:
    """Wraps ScipEmulator.tick to record, per scan message, when it left the emulator and the
    true (scheduled) time of its step 0."""

    def __init__(self, emu):
        self.emu = emu
        self.sent: dict = {}  # sequence number -> (write time, step-0 time), monotonic clock
        self.seq = 0

    def handle(self, data, now):
        return self.emu.handle(data, now)

    def next_due(self, now):
        return self.emu.next_due(now)

    def tick(self, now):
        st = self.emu.stream
        t0 = st.scan_t0 if st is not None else None
        out = self.emu.tick(now)
        n = out.count(b"\n99b\n")
        if n:
            t = time.monotonic()
            for i in range(n):
                self.sent[self.seq] = (t, t0 + i * self.emu.period)
                self.seq += 1
        return out


def latency_run(seconds: float, calibrate: bool):
    import rclpy
    from sensor_msgs.msg import LaserScan

    from hlrf_sim.pty_device import PtyDevice
    from hlrf_sim.scip_emulator import ScipEmulator

    MARK = 400  # this step carries the scan's sequence number (1000 + k mod 4000 mm)
    counter = {"k": 0}

    def source(now):
        v = np.full(769, 1500, dtype=np.int64)
        v[MARK] = 1000 + counter["k"] % 4000
        counter["k"] += 1
        return v

    emu = _StampedEmulator(ScipEmulator(source))
    dev = PtyDevice(emu, tick_interval=0.002).start()
    exe = ROOT / "install" / "hlrf_driver" / "lib" / "hlrf_driver" / "urg_node"
    log = open("/tmp/bench_scip_urg_node.log", "wb")
    node_proc = subprocess.Popen(
        [
            str(exe),
            "--ros-args",
            "-p",
            f"serial_port:={dev.path}",
            "-p",
            f"calibrate_time:={'true' if calibrate else 'false'}",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    rclpy.init()
    node = rclpy.create_node("bench_scip")
    got = []  # (seq mod 4000, receive monotonic, stamp wall)
    lock = threading.Lock()

    def on_scan(m):
        t = time.monotonic()
        seq_mod = int(round(m.ranges[MARK - 44] * 1000)) - 1000
        with lock:
            got.append((seq_mod, t, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9))

    node.create_subscription(LaserScan, "scan", on_scan, 50)
    try:
        t_end = time.monotonic() + 30.0
        while not got and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not got:
            raise RuntimeError("no LaserScan from urg_node; see /tmp/bench_scip_urg_node.log")
        t_end = time.monotonic() + 2.0  # let the clock filter settle
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        with lock:
            got.clear()
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node_proc.send_signal(2)
        try:
            node_proc.wait(10)
        except subprocess.TimeoutExpired:
            node_proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()
        dev.close()
        log.close()
    wall_minus_mono = time.time() - time.monotonic()
    first_ray = 44 / 1024 * 0.025  # step 44 is measured this long after step 0
    lat, recv_err, stamp_err = [], [], []
    for seq_mod, t_recv, stamp in got:
        cands = [k for k, (tw, _) in emu.sent.items() if k % 4000 == seq_mod and tw <= t_recv]
        if not cands:
            continue
        tw, t0 = emu.sent[max(cands)]
        lat.append(t_recv - tw)
        recv_err.append(t_recv - (t0 + first_ray))
        stamp_err.append(stamp - wall_minus_mono - (t0 + first_ray))
    lat, recv_err, stamp_err = np.array(lat), np.array(recv_err), np.array(stamp_err)
    return [
        ("on" if calibrate else "off"),
        f"{len(lat)} / ~{int(seconds / 0.025)}",
        f"{np.median(lat) * 1e3:.2f}",
        f"{np.percentile(lat, 95) * 1e3:.2f}",
        f"{lat.max() * 1e3:.1f}",
        f"{recv_err.std() * 1e3:.2f}",
        f"{stamp_err.std() * 1e3:.2f}",
        f"{np.median(stamp_err) * 1e3:+.2f}",
    ]


def latency_bench(seconds: float):
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    from hlrf_common import dds

    dds.apply("localhost")
    rows = [latency_run(seconds, False), latency_run(seconds, True)]
    print_table(
        f"End-to-end, urg_node in another process, {seconds:.0f} s at 40 Hz per row: "
        "latency = emulator writes the MD message -> LaserScan received; "
        "σ and error against the first ray's true time",
        [
            "calibrate_time",
            "scans",
            "latency median [ms]",
            "p95 [ms]",
            "max [ms]",
            "reception σ [ms]",
            "stamp σ [ms]",
            "stamp error median [ms]",
        ],
        rows,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the latency run (s)")
    ap.add_argument("--no-latency", action="store_true", help="only the decode benchmark")
    a, _ = ap.parse_known_args(argv)  # (bench/run_all.py passes its own arguments)
    decode_bench()
    if not a.no_latency:
        latency_bench(a.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())

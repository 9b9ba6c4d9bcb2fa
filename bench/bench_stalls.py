"""Stalls, lost answers and discovery (issue 18), through fresh serial-sim graphs.

1. HLRF_BENCH_GRAPHS (default 10) fresh serial-sim graphs (sim_node's emulated devices, the real
   urg_node and wrist_node, plane_detector) x HLRF_BENCH_SWEEPS (default 20) continuous sweeps
   0..300 deg at 2 rad/s, each graph's first goal sent the moment /detect_plane appears (the
   wrist homed between sweeps); then the same with a CPU hog busy on one core. A recorder process
   of its own logs every /joint_states stamp and arrival. Per graph: aborted sweeps, the largest
   gap between consecutive stamps and between arrivals, the load average.
2. Discovery: a new participant (a fresh process) waits for every node of a running sim graph;
   20 tries, with rmw_fastrtps' own LOCALHOST set-up (no profile: shared memory, 3 s
   announcements) and with hlrf's profile (hlrf_common.dds).
3. Lost answers: HLRF_BENCH_PROBES (default 100) fresh servers each called the moment it is
   ready (test/fresh_services.py), in both set-ups.

Knobs, to measure one setting: HLRF_BENCH_VARIANT=NAME runs the "hlrf profile" set-up with the
installed profile changed in one place (VARIANTS below: announce_3s, service_wait_100ms,
heartbeat_100ms); HLRF_BENCH_PROFILE=FILE with any XML of yours; HLRF_BENCH_SETUP=legacy runs
part 1 with rmw's own LOCALHOST set-up.

Targets: 0 aborted sweeps, stamp gaps <= 50 ms (2.5 sample periods) and arrival gaps <= 100 ms in
every graph, idle and loaded; every node seen within 1 s in 20 of 20 tries (profile); no lost
response (profile).

    make bench BENCH=stalls
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "test"))
from common import MET, NOT_MET, exit_status, print_table, target  # noqa: E402

BENCH = "bench_stalls"
GRAPHS = int(os.environ.get("HLRF_BENCH_GRAPHS", "10"))
SWEEPS = int(os.environ.get("HLRF_BENCH_SWEEPS", "20"))
PROBES = int(os.environ.get("HLRF_BENCH_PROBES", "100"))
DISCOVERY_TRIES = 20
R = math.radians

RECORDER = """
import json, signal, sys, threading, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
node = rclpy.create_node("stall_recorder")
rows = []
node.create_subscription(
    JointState, "joint_states",
    lambda m: rows.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, time.time())),
    100)
stop = threading.Event()
signal.signal(signal.SIGINT, lambda *a: stop.set())
ex = SingleThreadedExecutor(); ex.add_node(node)
print("recording", flush=True)
while not stop.is_set():
    ex.spin_once(timeout_sec=0.1)
json.dump(rows, open(sys.argv[1], "w"))
"""

DISCOVERY_PROBE = """
import sys, time
import rclpy
want = set(sys.argv[1].split(","))
rclpy.init()
t0 = time.monotonic()
node = rclpy.create_node("discovery_probe")
while time.monotonic() - t0 < 10.0:
    if want <= set(node.get_node_names()):
        break
    time.sleep(0.005)
print(f"{time.monotonic() - t0:.4f}" if want <= set(node.get_node_names()) else "nan")
"""


def legacy_env() -> dict:
    """rmw_fastrtps' own localhost set-up, as before hlrf_common.dds: shared memory, 3 s
    announcements, 100 ms service wait."""
    env = dict(os.environ)
    for k in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE", "HLRF_DISCOVERY"):
        env.pop(k, None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def _announce_3s(root):  # Fast DDS's default announcement period
    for da in root.iter(NS + "discovery_config"):
        for la in da.findall(NS + "leaseAnnouncement"):
            da.remove(la)


def _service_wait_100ms(root):  # rmw's default wait for a new client's response reader
    for dw in root.findall(NS + "data_writer"):
        if dw.get("profile_name") == "service":
            root.remove(dw)


def _heartbeat_100ms(root):  # every writer heartbeats every 100 ms (Fast DDS: 3 s)
    import xml.etree.ElementTree as ET

    dw = ET.SubElement(root, NS + "data_writer", profile_name="hb", is_default_profile="true")
    hb = ET.SubElement(ET.SubElement(dw, NS + "times"), NS + "heartbeatPeriod")
    ET.SubElement(hb, NS + "sec").text = "0"
    ET.SubElement(hb, NS + "nanosec").text = "100000000"


VARIANTS = {
    "announce_3s": _announce_3s,
    "service_wait_100ms": _service_wait_100ms,
    "heartbeat_100ms": _heartbeat_100ms,
}


def _variant_file(path: str, name: str) -> str:
    """A copy of the profile at ``path`` with the variant ``name`` applied."""
    import xml.etree.ElementTree as ET

    if name not in VARIANTS:
        raise SystemExit(f"HLRF_BENCH_VARIANT={name!r}: one of {', '.join(VARIANTS)}")
    ET.register_namespace("", NS.strip("{}"))
    tree = ET.parse(path)
    VARIANTS[name](tree.getroot())
    out = Path(tempfile.mkdtemp(prefix="hlrf-dds-variant-")) / f"{name}.xml"
    tree.write(out, xml_declaration=True, encoding="UTF-8")
    return str(out)


def profile_env() -> dict:
    from hlrf_common import dds

    env = dict(os.environ)
    dds.apply("localhost", env)
    other = os.environ.get("HLRF_BENCH_PROFILE")
    variant = os.environ.get("HLRF_BENCH_VARIANT")
    if variant:
        other = _variant_file(other or env["FASTRTPS_DEFAULT_PROFILES_FILE"], variant)
    if other:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTDDS_DEFAULT_PROFILES_FILE"] = other
    return env


def _use(env: dict) -> None:
    """Make ``env`` this process's DDS set-up (read by rclpy.init of the next RosClient)."""
    for k in (
        "FASTRTPS_DEFAULT_PROFILES_FILE",
        "FASTDDS_DEFAULT_PROFILES_FILE",
        "HLRF_DISCOVERY",
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
    ):
        if k in env:
            os.environ[k] = env[k]
        else:
            os.environ.pop(k, None)


def one_graph(run: int, hog: bool) -> dict:
    from rclpy.action import ActionClient

    from graph_helpers import start_serial_sim
    from harness import ProcessGroup, RosClient
    from hlrf_interfaces.action import DetectPlane, MoveWrist

    tmp = Path(tempfile.mkdtemp(prefix="hlrf-bench-stalls-"))
    procs = ProcessGroup(tmp)
    ros = RosClient("bench_stalls")
    rec_file = tmp / "joint_states.json"
    out = {"aborted": 0, "sweeps": 0, "messages": [], "load": os.getloadavg()[0]}
    try:
        rec = procs.python("-c", RECORDER, str(rec_file), name="recorder")
        paths = start_serial_sim(procs, tmp, plate_tilt=R(20.0), seed=run)
        procs.node("hlrf_driver", "urg_node", params={"serial_port": paths["lrf"]})
        procs.node(
            "hlrf_driver",
            "wrist_node",
            params={"port": paths["wrist"], "speed": 4.0, "acceleration": 20.0},
        )
        procs.node("hlrf_perception", "plane_detector")
        ac = ActionClient(ros.node, DetectPlane, "detect_plane")
        home = ActionClient(ros.node, MoveWrist, "move_wrist")
        deadline = time.monotonic() + 60.0
        while not ac.server_is_ready():  # the first goal the moment /detect_plane appears
            if time.monotonic() > deadline:
                raise RuntimeError(f"/detect_plane did not appear\n{procs.logs()}")
            time.sleep(0.005)
        for s in range(SWEEPS):
            if s:
                m = MoveWrist.Goal()
                m.position = 0.0
                ros.result(ros.send_goal(home, m), 30.0)
            g = DetectPlane.Goal()
            g.mode, g.velocity, g.wrist_start, g.wrist_end = "continuous", 2.0, 0.0, R(300.0)
            r = ros.result(ros.send_goal(ac, g), 120.0).result
            out["sweeps"] += 1
            if not r.success:
                out["aborted"] += 1
                out["messages"].append(r.message[:200])
        out["load"] = max(out["load"], os.getloadavg()[0])
        os.kill(rec.pid, signal.SIGINT)
        rec.proc.wait(10.0)
    finally:
        ros.close()
        procs.close()
    rows = np.array(json.loads(rec_file.read_text())) if rec_file.exists() else np.zeros((0, 2))
    if len(rows) > 2:
        out["stamp_gap"] = float(np.diff(np.sort(rows[:, 0])).max())
        out["arrival_gap"] = float(np.diff(rows[:, 1]).max())
        out["samples"] = len(rows)
    else:
        out["stamp_gap"] = out["arrival_gap"] = math.inf
        out["samples"] = len(rows)
    out["gap_lines"] = [ln for ln in procs.logs().splitlines() if "gap between joint" in ln]
    return out


def stalls_part() -> None:
    from tqdm import tqdm

    rows, ok = [], {"aborted": True, "stamp": True, "arrival": True}
    worst = {"stamp": 0.0, "arrival": 0.0}
    for hog in (False, True):
        hog_proc = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if hog else None
        try:
            for run in tqdm(range(GRAPHS), desc=f"graphs{' + CPU hog' if hog else ''}"):
                g = one_graph(run, hog)
                ok["aborted"] &= g["aborted"] == 0
                ok["stamp"] &= g["stamp_gap"] <= 0.050
                ok["arrival"] &= g["arrival_gap"] <= 0.100
                worst["stamp"] = max(worst["stamp"], g["stamp_gap"])
                worst["arrival"] = max(worst["arrival"], g["arrival_gap"])
                rows.append(
                    [
                        "yes" if hog else "no",
                        f"{run + 1}",
                        f"{g['aborted']}/{g['sweeps']}",
                        f"{g['samples']}",
                        f"{g['stamp_gap'] * 1000:.0f}",
                        f"{g['arrival_gap'] * 1000:.0f}",
                        f"{g['load']:.2f}",
                    ]
                )
                for m in g["messages"] + g["gap_lines"]:
                    print(f"    graph {run + 1}: {m}", flush=True)
        finally:
            if hog_proc is not None:
                hog_proc.kill()
                hog_proc.wait()
    print_table(
        f"{GRAPHS} fresh serial-sim graphs x {SWEEPS} continuous sweeps (0..300° at 2 rad/s), "
        "first goal the moment /detect_plane appears; /joint_states recorded in a process of its "
        "own",
        [
            "CPU hog",
            "graph",
            "aborted",
            "samples",
            "max stamp gap [ms]",
            "max arrival gap [ms]",
            "load avg",
        ],
        rows,
    )
    target(BENCH, "no aborted sweep (idle and loaded)", MET if ok["aborted"] else NOT_MET)
    target(
        BENCH,
        f"/joint_states stamp gaps <= 50 ms in every graph (worst {worst['stamp'] * 1000:.0f} ms)",
        MET if ok["stamp"] else NOT_MET,
    )
    target(
        BENCH,
        "/joint_states arrival gaps <= 100 ms in every graph (worst "
        f"{worst['arrival'] * 1000:.0f} ms)",
        MET if ok["arrival"] else NOT_MET,
    )


def discovery_part() -> None:
    from harness import ProcessGroup

    nodes = ["sim_node", "plane_detector", "alignment_server"]
    results = {}
    for label, env in (("rmw LOCALHOST (before)", legacy_env()), ("hlrf profile", profile_env())):
        procs = ProcessGroup(Path(tempfile.mkdtemp(prefix="hlrf-bench-disc-")), env=env)
        try:
            procs.node("hlrf_sim", "sim_node")
            procs.node("hlrf_perception", "plane_detector")
            procs.node("hlrf_alignment", "alignment_server")
            time.sleep(5.0)  # a running graph
            times = []
            for _ in range(DISCOVERY_TRIES):
                r = subprocess.run(
                    [sys.executable, "-c", DISCOVERY_PROBE, ",".join(nodes)],
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=60,
                )
                times.append(float(r.stdout.strip() or "nan"))
            results[label] = np.array(times)
        finally:
            procs.close()
    rows = []
    for label, t in results.items():
        ok = np.isfinite(t)
        rows.append(
            [
                label,
                f"{int((t <= 1.0).sum())}/{t.size}",
                f"{np.nanmedian(t) * 1000:.0f}",
                f"{np.nanmax(t) * 1000:.0f}" if ok.any() else "-",
            ]
        )
    print_table(
        f"a new participant waiting for every node of a running sim graph ({', '.join(nodes)}), "
        f"{DISCOVERY_TRIES} tries",
        ["set-up", "within 1 s", "median [ms]", "max [ms]"],
        rows,
    )
    t = results["hlrf profile"]
    target(
        BENCH,
        f"every node seen within 1 s in {int((t <= 1.0).sum())} of {t.size} tries (hlrf profile)",
        MET if (t <= 1.0).all() else NOT_MET,
    )


def _probe_here(count: int) -> None:
    """In a process of its own (Fast DDS loads its XML profile once per process): ``count``
    probes with this process's set-up, the result as JSON on stdout."""
    from fresh_services import probe

    from harness import ProcessGroup, RosClient

    procs = ProcessGroup(Path(tempfile.mkdtemp(prefix="hlrf-bench-probe-")))
    ros = RosClient("bench_probe")
    try:
        r = probe(procs, ros, count)
    finally:
        ros.close()
        procs.close()
    r["served"] = sorted(r["served"])
    print(json.dumps(r))


def lost_answers_part() -> None:
    from fresh_services import summary

    rows, lost_profile = [], None
    for label, env in (("rmw LOCALHOST (before)", legacy_env()), ("hlrf profile", profile_env())):
        out = subprocess.run(
            [sys.executable, __file__, "--probe", str(PROBES)],
            env=env,
            capture_output=True,
            text=True,
            timeout=3600,
        )
        if out.returncode != 0:
            raise RuntimeError(f"the probe failed ({label}): {out.stderr[-2000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        r["served"] = set(r["served"])
        rows.append([label, summary(r)])
        if label == "hlrf profile":
            lost_profile = len(r["lost"])
    print_table(
        f"{PROBES} fresh servers (a new participant each), each called the moment it is ready",
        ["set-up", "result"],
        rows,
    )
    target(
        BENCH,
        f"no response lost ({lost_profile} of {PROBES}, hlrf profile)",
        MET if lost_profile == 0 else NOT_MET,
    )


def main() -> int:
    if sys.argv[1:2] == ["--probe"]:
        _probe_here(int(sys.argv[2]))
        return 0
    from hlrf_fixtures import _claim_domain_id

    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())
    legacy = os.environ.get("HLRF_BENCH_SETUP") == "legacy"
    _use(legacy_env() if legacy else profile_env())  # part 1's set-up (here and its graphs)
    print(
        f"load average at start: {os.getloadavg()[0]:.2f}; part 1 with "
        f"{'rmw LOCALHOST (before)' if legacy else os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']}",
        flush=True,
    )
    discovery_part()
    lost_answers_part()
    if GRAPHS and SWEEPS:
        stalls_part()
    return exit_status(BENCH)


if __name__ == "__main__":
    sys.exit(main())

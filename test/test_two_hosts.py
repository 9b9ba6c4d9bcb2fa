"""The graph split over two hosts, as a cell runs it (docs/graph.md, "Across machines"):
sim_node (the cell's computer, where the devices are) in one network namespace, plane_detector and
alignment_server (the processing computer) in another, joined by a veth pair as by a cell
network: DDS discovery over the subnet, data over UDPv4 only (hlrf's subnet profile,
hlrf_common.dds: shared memory would bypass the network on one host).
Each half is started with `bringup --only`. Needs root for `ip netns` (CI runs as root)."""

import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.graph

CLIENT = textwrap.dedent("""
    import json, math, sys, time
    import rclpy
    from rclpy.action import ActionClient
    from hlrf_common.client import ExecutorThread
    from hlrf_interfaces.action import DetectPlane
    rclpy.init()
    node = rclpy.create_node("remote_client")
    ec = ExecutorThread(node)
    ac = ActionClient(node, DetectPlane, "detect_plane")
    if not ac.wait_for_server(timeout_sec=60.0):
        print(json.dumps({"error": "no /detect_plane"})); sys.exit(1)
    g = DetectPlane.Goal(); g.wrist_step = math.radians(100.0)
    h = ec.send_goal(ac, g, timeout=30.0)
    r = ec.get_result(h, 120.0).result
    names = sorted(n for n, _ in node.get_node_names_and_namespaces())
    print(json.dumps({"success": r.success, "message": r.message, "nodes": names,
                      "theta_n": r.plane.plane_angle}))
    ec.close(); node.destroy_node(); rclpy.try_shutdown()
""")


def sh(*args):
    subprocess.run(list(args), check=True, capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    tag = f"{os.getpid() % 100000}"
    a, b = f"hlrfA{tag}", f"hlrfB{tag}"
    va, vb = f"vA{tag}", f"vB{tag}"
    net = f"10.{77 + os.getpid() % 100}.{os.getpid() % 250}"
    try:
        sh("ip", "netns", "add", a)
        sh("ip", "netns", "add", b)
    except (subprocess.CalledProcessError, FileNotFoundError) as e:
        pytest.fail(f"cannot create network namespaces here (need root and iproute2): {e}")
    try:
        sh("ip", "link", "add", va, "type", "veth", "peer", "name", vb)
        sh("ip", "link", "set", va, "netns", a)
        sh("ip", "link", "set", vb, "netns", b)
        for ns, dev, ip in ((a, va, f"{net}.1"), (b, vb, f"{net}.2")):
            sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev)
            sh("ip", "-n", ns, "link", "set", dev, "up", "multicast", "on")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        yield a, b
    finally:
        subprocess.run(["ip", "netns", "del", a], capture_output=True)
        subprocess.run(["ip", "netns", "del", b], capture_output=True)


def test_drivers_on_one_host_the_rest_on_another(procs, two_hosts):
    a, b = two_hosts
    from hlrf_common.dds import environment

    # Discovery over the subnet, data over UDPv4 (hlrf's subnet profile; docs/dds.md).
    env = environment("subnet")
    from harness import executable

    bringup = executable("hlrf_bringup", "bringup")
    cell = procs.start(["ip", "netns", "exec", a, bringup, "--only", "sim_node"], "cell", env=env)
    proc = procs.start(
        ["ip", "netns", "exec", b, bringup, "--only", "plane_detector", "alignment_server"],
        "processing",
        env=env,
    )
    client_env = {**procs.env, **env}
    r = subprocess.run(
        ["ip", "netns", "exec", b, sys.executable, "-c", CLIENT],
        capture_output=True,
        text=True,
        timeout=240,
        env=client_env,
    )
    assert r.returncode == 0, r.stdout + r.stderr + procs.logs()
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["success"], out["message"] + procs.logs()
    # Both halves seen from the processing host, the sim only across the veth link.
    assert {"sim_node", "plane_detector", "alignment_server"} <= set(out["nodes"])
    # The plate of sim.yaml: 10 deg.
    assert abs(out["theta_n"] - 0.17453292519943295) < 0.02
    for p in (proc, cell):
        p.proc.send_signal(2)
    t0 = time.monotonic()
    assert proc.proc.wait(15) == 0 and cell.proc.wait(15) == 0, procs.logs()
    assert time.monotonic() - t0 < 15

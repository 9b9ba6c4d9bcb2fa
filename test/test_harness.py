"""The harness itself: nodes in other processes are discovered over DDS, and nothing outlives
a test."""

import os
import sys
import textwrap
import time

import pytest

from harness import ProcessGroup

TALKER = textwrap.dedent(
    """
    import sys, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node(sys.argv[1])
    pub = node.create_publisher(String, "harness_chatter", 10)
    node.create_timer(0.05, lambda: pub.publish(String(data=sys.argv[1])))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    """
)


def _gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # A zombie still answers kill(0); check its state.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] == "Z"
    except FileNotFoundError:
        return True


@pytest.mark.graph
def test_nodes_in_other_processes_are_discovered_and_heard(procs, ros):
    from std_msgs.msg import String

    procs.python("-c", TALKER, "harness_talker_a", name="talker_a")
    procs.python("-c", TALKER, "harness_talker_b", name="talker_b")
    ros.wait_for_nodes({"harness_talker_a", "harness_talker_b"}, procs=procs)
    heard = set()
    ros.node.create_subscription(String, "harness_chatter", lambda m: heard.add(m.data), 10)
    ros.wait_for(lambda: heard == {"harness_talker_a", "harness_talker_b"}, 20.0, "both talkers")


def test_domain_id_is_set_for_this_run_and_children_inherit_it():
    d = int(os.environ["ROS_DOMAIN_ID"])
    assert 1 <= d <= 100
    # hlrf's localhost profile (hlrf_common.dds): rmw's own LOCALHOST would add shared memory
    assert os.environ["HLRF_DISCOVERY"] == "localhost"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"].endswith("fastdds_localhost.xml")


def test_close_stops_processes_and_their_children(tmp_path):
    group = ProcessGroup(tmp_path)
    # A parent that ignores SIGINT and SIGTERM and has a child of its own.
    stubborn = textwrap.dedent(
        """
        import signal, subprocess, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        print(child.pid, flush=True)
        time.sleep(600)
        """
    )
    p = group.python("-c", stubborn, name="stubborn")
    deadline = time.monotonic() + 20
    while not p.output().strip() and time.monotonic() < deadline:
        time.sleep(0.05)
    child_pid = int(p.output().split()[0])
    t0 = time.monotonic()
    group.close()
    assert time.monotonic() - t0 < 15
    assert _gone(p.pid), "the parent survived close()"
    deadline = time.monotonic() + 5
    while not _gone(child_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(child_pid), "the child survived close()"


def test_failed_test_still_tears_down(tmp_path):
    """Runs an inner pytest whose test fails after starting a node, then checks the node is
    gone."""
    import subprocess
    from pathlib import Path

    here = Path(__file__).resolve().parent
    inner = tmp_path / "test_inner.py"
    pidfile = tmp_path / "pid"
    inner.write_text(
        textwrap.dedent(
            f"""
        import sys, time
        def test_fails(procs):
            p = procs.python("-c", "import time; time.sleep(600)", name="sleeper")
            open({str(pidfile)!r}, "w").write(str(p.pid))
            assert False, "deliberate failure"
        """
        )
    )
    (tmp_path / "conftest.py").write_text(
        f"import sys\nsys.path.insert(0, {str(here)!r})\npytest_plugins = ['hlrf_fixtures']\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(inner)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1, r.stdout + r.stderr
    assert "deliberate failure" in r.stdout
    pid = int(pidfile.read_text())
    assert _gone(pid), f"process {pid} outlived its failed test"

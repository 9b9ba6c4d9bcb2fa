"""wrist_node against the emulated Dynamixel servo, in separate processes: the emulator runner on a
pty, the installed wrist_node, and this test as the MoveWrist client and JointState subscriber."""

import json
import math
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.graph

TICK = 2 * math.pi / 4096


class Wrist:
    """The emulator runner, wrist_node, and a client on the test's ROS node."""

    def __init__(self, procs, ros, tmp_path, emu_args=(), wait_data=True, **params):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState

        from hlrf_interfaces.action import MoveWrist

        self.procs, self.ros = procs, ros
        self.dev_file, self.status_file = tmp_path / "dxl.dev", tmp_path / "dxl.json"
        self.emu = procs.python(
            "-m",
            "hlrf_sim.dynamixel_emulator",
            "--device-file",
            self.dev_file,
            "--status-file",
            self.status_file,
            "--max-velocity",
            "3.0",
            "--max-acceleration",
            "20.0",
            *emu_args,
            name="dxl_emulator",
        )
        path = self._wait_file(self.dev_file)
        p = {
            "port": path,
            "speed": 2.0,
            "acceleration": 0.0,
            "publish_rate": 50.0,
            "stall_timeout": 0.5,
        }
        p.update(params)
        self.node = procs.node("hlrf_driver", "wrist_node", params=p)
        self.joint_states, self.diagnostics = [], []
        self._lock = threading.Lock()
        ros.node.create_subscription(JointState, "joint_states", self._on_joint_state, 100)
        ros.node.create_subscription(DiagnosticArray, "diagnostics", self.diagnostics.append, 10)
        self.MoveWrist = MoveWrist
        self.client = ActionClient(ros.node, MoveWrist, "move_wrist")
        ros.wait_for_nodes({"wrist_node"}, procs=procs)
        assert self.client.wait_for_server(timeout_sec=20.0), procs.logs()
        if wait_data:
            ros.wait_for(lambda: self.joint_states, 20.0, "a JointState from wrist_node")

    def _on_joint_state(self, msg):
        with self._lock:
            self.joint_states.append(msg)

    def _wait_file(self, path, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if path.exists() and path.read_text().strip():
                return path.read_text().strip()
            assert self.emu.alive(), self.procs.logs()
            time.sleep(0.05)
        raise AssertionError(f"{path} not written\n{self.procs.logs()}")

    def status(self) -> dict:
        return json.loads(self.status_file.read_text())

    def joint(self):
        with self._lock:
            return self.joint_states[-1]

    def send(self, position, feedback=None, max_velocity=0.0):
        goal = self.MoveWrist.Goal(position=float(position), max_velocity=float(max_velocity))
        fut = self.ros.in_executor(
            lambda: self.client.send_goal_async(
                goal,
                feedback_callback=(lambda f: feedback.append(f.feedback.position))
                if feedback is not None
                else None,
            )
        )
        self.ros.wait_for(fut.done, 20.0, "the goal response")
        return fut.result()

    def result(self, handle, timeout=30.0):
        fut = self.ros.in_executor(handle.get_result_async)
        self.ros.wait_for(fut.done, timeout, "the MoveWrist result")
        return fut.result().status, fut.result().result

    def move(self, position, feedback=None, timeout=30.0, max_velocity=0.0):
        handle = self.send(position, feedback, max_velocity)
        assert handle.accepted
        return self.result(handle, timeout)


def _status_names():
    from action_msgs.msg import GoalStatus

    return GoalStatus


def test_moves_to_commanded_angles_and_reports_them_in_joint_state(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, position_tolerance=0.005)
    assert w.joint().name == ["wrist_joint"]
    assert abs(w.joint().position[0]) < 0.005
    for target in (1.0, 2.5, math.radians(300.0), 0.3):
        feedback = []
        status, res = w.move(target, feedback)
        assert status == GoalStatus.STATUS_SUCCEEDED, res.message
        assert res.success and abs(res.position - target) <= 0.005, res
        assert feedback, "no feedback while moving"
        assert any(abs(f - target) > 0.05 for f in feedback), "feedback should show the way there"
        # JointState agrees (a fresh message, stamped after the result).
        n = len(w.joint_states)
        ros.wait_for(lambda n=n: len(w.joint_states) > n + 2, 10.0, "more JointStates")
        js = w.joint()
        assert abs(js.position[0] - target) <= 0.005 and abs(js.velocity[0]) < 0.05, js
        ros.wait_for(
            lambda target=target: abs(w.status()["present_position"] - round(target / TICK)) <= 3,
            5.0,
            "the emulated servo at the goal",
        )
    assert w.node.alive()


def test_velocity_is_reported_while_moving(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=1.0)
    n = len(w.joint_states)
    status, res = w.move(1.5)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    with w._lock:
        during = [m.velocity[0] for m in w.joint_states[n:]]
    assert max(during) > 0.5, "JointState velocity should approach the commanded 1 rad/s"
    assert max(during) < 1.2


def test_goals_outside_the_soft_limits_are_refused_with_a_reason(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, lower_limit=0.2, upper_limit=2.0)
    ros.wait_for(lambda: w.joint_states, 10.0, "JointState")
    for bad in (2.5, 0.1, -1.0, float("nan")):
        status, res = w.move(bad)
        assert status == GoalStatus.STATUS_ABORTED and not res.success
        assert "soft limits" in res.message or "finite" in res.message, res.message
    assert "[0.2000, 2.0000] rad" in w.move(2.5)[1].message
    assert (
        w.status()["goals"] == 1
    )  # only the hold written on connect: no refused goal reached the servo
    status, res = w.move(1.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message


def test_cancel_stops_the_servo_where_it_is(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=0.5)
    feedback = []
    handle = w.send(4.0, feedback)
    assert handle.accepted
    ros.wait_for(lambda: feedback and feedback[-1] > 0.3, 20.0, "the wrist under way")
    cancel = ros.in_executor(handle.cancel_goal_async)
    ros.wait_for(cancel.done, 10.0, "the cancel response")
    status, res = w.result(handle)
    assert status == GoalStatus.STATUS_CANCELED and not res.success, res.message
    ros.wait_for(lambda: w.status()["moving"] == 0, 10.0, "the servo to stop")
    stopped = w.status()["present_position"] * TICK
    assert 0.3 < stopped < 2.0, stopped  # far short of the 4.0 rad goal
    assert (
        abs(w.status()["goal_position"] * TICK - stopped) < 0.1
    )  # the goal was pulled back to it
    time.sleep(0.5)
    assert abs(w.status()["present_position"] * TICK - stopped) < 2 * TICK


def test_a_new_goal_preempts_the_running_one(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=0.5)
    feedback = []
    first = w.send(4.0, feedback)
    assert first.accepted
    ros.wait_for(lambda: feedback and feedback[-1] > 0.2, 20.0, "the wrist under way")
    status, res = w.move(0.1)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    status, res = w.result(first)
    assert status == GoalStatus.STATUS_ABORTED and "preempted" in res.message, res.message


def test_stall_aborts_with_a_stall_message(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, emu_args=("--stall-at", "0.5"), stall_timeout=0.5)
    status, res = w.move(1.0)
    assert status == GoalStatus.STATUS_ABORTED and not res.success
    assert "stalled" in res.message, res.message
    assert abs(res.position - 0.5) < 0.01, res.position
    assert w.node.alive()


def test_an_overload_aborts_with_the_hardware_error_and_is_reported(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(
        procs,
        ros,
        tmp_path,
        emu_args=("--stall-at", "0.5", "--overload-after", "0.3"),
        stall_timeout=10.0,
    )
    status, res = w.move(1.0)
    assert status == GoalStatus.STATUS_ABORTED and "hardware error: overload" in res.message, (
        res.message
    )
    ros.wait_for(
        lambda: (
            w.status()["torque_enabled"] is False and w.status()["hardware_error_status"] == 0x20
        ),
        5.0,
        "the emulator's torque off after the overload",
    )
    ros.wait_for(
        lambda: any(
            s.level == b"\x02" and "overload" in s.message
            for d in w.diagnostics[-3:]
            for s in d.status
        ),
        10.0,
        "an ERROR diagnostic naming the overload",
    )
    status, res = w.move(0.2)  # refused until the servo is rebooted
    assert status == GoalStatus.STATUS_ABORTED and "reboot" in res.message, res.message
    assert w.node.alive()


def test_move_timeout_aborts_with_a_timeout_message(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=0.3, move_timeout=0.5, stall_timeout=5.0)
    status, res = w.move(3.0)
    assert status == GoalStatus.STATUS_ABORTED and not res.success
    assert "timeout" in res.message, res.message
    assert 0.0 < res.position < 3.0


def test_communication_loss_aborts_the_move_and_the_node_recovers(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=0.5, comm_timeout=0.3)
    feedback = []
    handle = w.send(3.0, feedback)
    assert handle.accepted
    ros.wait_for(lambda: feedback and feedback[-1] > 0.2, 20.0, "the wrist under way")
    os.kill(w.emu.pid, signal.SIGUSR1)  # the servo stops answering
    status, res = w.result(handle)
    assert status == GoalStatus.STATUS_ABORTED and not res.success
    assert "communication lost" in res.message, res.message
    # The node stays up, says so on /diagnostics, and refuses moves while the servo is silent.
    ros.wait_for(
        lambda: any(
            s.level == b"\x02" and "communication lost" in s.message
            for d in w.diagnostics[-3:]
            for s in d.status
        ),
        10.0,
        "an ERROR diagnostic",
    )
    status, res = w.move(1.0)
    assert status == GoalStatus.STATUS_ABORTED and "communication lost" in res.message
    assert w.node.alive()
    os.kill(w.emu.pid, signal.SIGUSR2)  # answers again: the node reconnects by itself
    n = len(w.joint_states)
    ros.wait_for(lambda: len(w.joint_states) > n + 5, 20.0, "JointState after the servo came back")
    status, res = w.move(1.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    ros.wait_for(
        lambda: any(
            s.level == b"\x00"
            and any(kv.key == "reconnects" and kv.value == "1" for kv in s.values)
            for d in w.diagnostics[-3:]
            for s in d.status
        ),
        10.0,
        "an OK diagnostic counting 1 reconnect",
    )


def _diag_values(w) -> dict:
    for d in reversed(w.diagnostics):
        for s in d.status:
            if s.name.endswith("wrist servo"):
                return {kv.key: kv.value for kv in s.values}
    return {}


def _servo_process_pid(w) -> int:
    """The pid of wrist_node's servo I/O process, from /diagnostics."""
    w.ros.wait_for(lambda: "servo process" in _diag_values(w), 10.0, "wrist_node diagnostics")
    text = _diag_values(w)["servo process"]  # "pid N, running"
    assert text.endswith("running") and not text.endswith("not running"), text
    return int(text.split(",")[0].split()[1])


@pytest.mark.parametrize("stall", ["servo", "sampler"])
def test_a_gap_in_the_samples_is_reported_with_its_cause(procs, ros, tmp_path, stall):
    """0.4 s without samples, from a servo that stops answering (failed reads) or from the
    servo I/O process itself held up (SIGSTOP: late polls): /diagnostics counts the gap under
    its cause and the log says it, so a gap that aborts a continuous sweep can be traced."""
    w = Wrist(procs, ros, tmp_path, comm_timeout=5.0)
    key = "failed reads" if stall == "servo" else "late poll"
    pid = w.emu.pid if stall == "servo" else _servo_process_pid(w)
    stop, cont = (
        (signal.SIGUSR1, signal.SIGUSR2) if stall == "servo" else (signal.SIGSTOP, signal.SIGCONT)
    )
    os.kill(pid, stop)
    time.sleep(0.4)
    os.kill(pid, cont)
    ros.wait_for(
        lambda: _diag_values(w).get(f"sample gaps over 100 ms, {key}") == "1",
        10.0,
        f"a diagnostic counting one gap of {key}",
    )
    v = _diag_values(w)
    assert 350 <= int(v["longest sample gap (ms)"]) <= 1500, v
    assert v["last sample gap"].split(" ms: ")[1].startswith(key), v
    others = [k for k in ("failed reads", "late poll", "slow read") if k != key]
    assert all(v[f"sample gaps over 100 ms, {k}"] == "0" for k in others), v
    assert w.node.alive()


def _largest_stamp_gap(msgs) -> float:
    t = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]
    assert t == sorted(t), "joint state stamps out of order"
    return float(np.diff(t).max())


@pytest.mark.parametrize("how", ["sigstop", "blocked_publish"])
def test_a_held_up_node_leaves_no_gap_in_the_sampled_stamps(procs, ros, tmp_path, how):
    """The node process stopped for 0.5 s (SIGSTOP), or a joint-state publish that holds the
    GIL for 0.5 s (HLRF_FAULT_BLOCK_PUBLISH: what a blocked Fast DDS write does inside rclpy):
    the samples arrive late, but their stamps keep the servo's 20 ms rhythm, none is lost, and
    a move made meanwhile succeeds. (With the poll loop in the node, as before, either one left
    a 0.5 s gap.)"""
    GoalStatus = _status_names()
    env = {"HLRF_FAULT_BLOCK_PUBLISH": "joint_states=0.5@1.5"} if how == "blocked_publish" else {}
    procs.env.update(env)
    w = Wrist(procs, ros, tmp_path, speed=1.0)
    handle = w.send(2.5)
    assert handle.accepted
    if how == "sigstop":
        time.sleep(0.5)
        os.kill(w.node.pid, signal.SIGSTOP)
        time.sleep(0.5)
        os.kill(w.node.pid, signal.SIGCONT)
    status, res = w.result(handle, 30.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    time.sleep(3.0)  # past a blocked publish (one every 1.5 s) once more
    with w._lock:
        msgs = list(w.joint_states)
    assert len(msgs) > 150, len(msgs)
    gap = _largest_stamp_gap(msgs)
    assert gap <= 0.05, f"largest gap between joint state stamps {gap * 1000:.0f} ms"
    if how == "blocked_publish":
        # The fault was really there: the node counted its slow writes.
        v = _diag_values(w)
        assert int(v["joint state writes over 50 ms"]) >= 1, v


def test_torque_is_off_after_the_node_is_stopped(procs, ros, tmp_path):
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path)
    ros.wait_for(lambda: w.status()["torque_enabled"] is True, 5.0, "torque on in the emulator")
    status, res = w.move(1.2)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    assert w.node.stop() == 0  # SIGINT: a clean exit
    ros.wait_for(lambda: w.status()["torque_enabled"] is False, 10.0, "torque off in the emulator")
    assert abs(w.status()["position"] - 1.2) < 0.01  # and it did not move on the way out
    assert "torque off" in w.node.log_path.read_text()


def test_a_restarted_servo_process_still_turns_torque_off_at_exit(procs, ros, tmp_path):
    """The servo process killed: wrist_node starts a new one (from a timer, in its executor
    thread). At exit that one must still hold and release the servo. It once did not: the
    child's PR_SET_PDEATHSIG fires when the thread that started it ends, and the executor thread
    ends before close(), so the new child was killed first and the torque stayed on."""
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path)
    old = _servo_process_pid(w)
    os.kill(old, signal.SIGKILL)
    ros.wait_for(
        lambda: (
            _diag_values(w).get("servo process restarts") == "1"
            and _diag_values(w).get("servo process", "").endswith(", running")
            and _diag_values(w)["servo process"] != f"pid {old}, running"
        ),
        15.0,
        "a new servo process",
    )
    status, res = w.move(0.8)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    assert w.status()["torque_enabled"] is True
    assert w.node.stop() == 0
    ros.wait_for(lambda: w.status()["torque_enabled"] is False, 10.0, "torque off in the emulator")
    assert "torque off" in w.node.log_path.read_text()


def test_torque_goes_off_when_stopped_mid_move(procs, ros, tmp_path):
    w = Wrist(procs, ros, tmp_path, speed=0.5)
    feedback = []
    handle = w.send(4.0, feedback)
    assert handle.accepted
    ros.wait_for(lambda: feedback and feedback[-1] > 0.2, 20.0, "the wrist under way")
    assert w.node.stop() == 0
    ros.wait_for(lambda: w.status()["torque_enabled"] is False, 10.0, "torque off in the emulator")
    assert w.status()["moving"] == 0


def test_sigint_mid_move_aborts_the_goal_holds_the_servo_and_turns_torque_off(
    procs, ros, tmp_path
):
    """Ctrl-C while the wrist turns: the client gets an aborted result naming the shutdown and
    the node exits 0, both within 2 s; the servo was held where it was (goal pulled back, not
    left at the target) and its torque is off."""
    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=1.0)
    feedback = []
    handle = w.send(4.0, feedback)
    assert handle.accepted
    ros.wait_for(lambda: feedback and feedback[-1] > 0.5, 20.0, "the wrist under way")
    result = ros.in_executor(handle.get_result_async)
    t0 = time.monotonic()
    os.killpg(w.node.pid, signal.SIGINT)
    ros.wait_for(result.done, 2.0, "the MoveWrist result within 2 s of SIGINT")
    status, res = result.result().status, result.result().result
    assert status == GoalStatus.STATUS_ABORTED and not res.success, res.message
    assert "wrist_node is shutting down" in res.message, res.message
    try:
        w.node.proc.wait(max(0.0, t0 + 2.0 - time.monotonic()))
    except subprocess.TimeoutExpired:
        raise AssertionError(
            f"wrist_node still running 2 s after SIGINT\n{procs.logs()}"
        ) from None
    assert w.node.proc.returncode == 0, procs.logs()
    ros.wait_for(lambda: w.status()["torque_enabled"] is False, 5.0, "torque off in the emulator")
    st = w.status()
    stopped = st["present_position"] * TICK
    assert st["moving"] == 0, st
    assert 0.5 < stopped < 3.0, st  # stopped on the way, far short of the 4.0 rad goal
    assert abs(st["goal_position"] * TICK - stopped) < 0.1, st  # held: goal := where it was
    assert abs(res.position - stopped) < 0.1, (res.position, stopped)
    time.sleep(0.5)
    assert abs(w.status()["present_position"] * TICK - stopped) < 2 * TICK


def test_max_velocity_limits_one_move_and_a_too_fast_one_is_refused(procs, ros, tmp_path):
    """MoveWrist.max_velocity sets the profile velocity of that move (measured from JointState
    at cruise); above `speed`, negative or not finite it is refused with the field named, and
    nothing reaches the servo; the next move without it runs at `speed` again."""
    import numpy as np

    GoalStatus = _status_names()
    speed, asked = 2.0, 0.6
    w = Wrist(procs, ros, tmp_path, speed=speed)
    for bad in (2.5, -0.1, float("nan"), float("inf")):
        status, res = w.move(1.0, max_velocity=bad)
        assert status == GoalStatus.STATUS_ABORTED and not res.success, res.message
        assert "max_velocity" in res.message and "rejected" in res.message, res.message
    assert w.status()["goals"] == 1  # only the hold written on connect

    def cruise_velocity(target, max_velocity=0.0):
        n = len(w.joint_states)
        status, res = w.move(target, max_velocity=max_velocity)
        assert status == GoalStatus.STATUS_SUCCEEDED, res.message
        with w._lock:
            msgs = w.joint_states[n:]
        t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
        q = np.array([m.position[0] for m in msgs])
        sel = (q > 0.4) & (q < 2.1)  # away from the ramps (at most 0.1 rad long here)
        assert sel.sum() >= 10, q
        fitted = np.polyfit(t[sel], q[sel], 1)[0]
        reported = float(np.median([m.velocity[0] for m, s in zip(msgs, sel, strict=True) if s]))
        return fitted, reported

    fitted, reported = cruise_velocity(2.5, max_velocity=asked)
    assert abs(fitted - asked) <= 0.1 * asked, fitted
    assert abs(reported - asked) <= 0.1 * asked, reported
    fitted, reported = cruise_velocity(0.0)  # no max_velocity: `speed` again
    assert abs(fitted + speed) <= 0.1 * speed, fitted


@pytest.mark.parametrize(
    "params, words",
    [
        ({"baud": 12345}, "baud 12345"),
        ({"direction": 2}, "direction out of range"),
        ({"speed": "fast"}, "speed must be"),
        ({"speed": -1.0}, "speed must be"),
        ({"lower_limit": 2.0, "upper_limit": 1.0}, "lower_limit"),
        ({"id": 300}, "id out of range"),
    ],
)
def test_invalid_parameters_are_rejected_with_a_clear_message(procs, params, words):
    node = procs.node("hlrf_driver", "wrist_node", params={"port": "/nonexistent", **params})
    deadline = time.monotonic() + 20
    while node.alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not node.alive(), "wrist_node should refuse to start"
    assert node.proc.returncode == 2, node.output()
    out = node.output()
    assert "refusing to start" in out and words in out, out


def test_a_missing_port_is_retried_without_crashing(procs, ros, tmp_path):
    # (speed given as an integer: doubles take integers too)
    node = procs.node(
        "hlrf_driver", "wrist_node", params={"port": str(tmp_path / "nothing-here"), "speed": 1}
    )
    ros.wait_for_nodes({"wrist_node"}, procs=procs)
    ros.wait_for(lambda: "cannot open" in node.output(), 20.0, "the failed open in the log")
    assert node.alive(), node.output()
    assert node.stop() == 0


def test_a_vanished_port_is_reopened_and_moves_resume(procs, ros, tmp_path):
    """The servo's port disappears (emulator gone, like a pulled USB adapter) and comes back under
    the same name (a udev-style symlink): wrist_node reopens it by itself."""
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState

    from hlrf_interfaces.action import MoveWrist

    link = tmp_path / "dynamixel"

    def emulator(tag):
        dev = tmp_path / f"dev{tag}"
        p = procs.python(
            "-m",
            "hlrf_sim.dynamixel_emulator",
            "--device-file",
            dev,
            "--link",
            link,
            "--status-file",
            tmp_path / f"status{tag}.json",
            "--position",
            "0.7",
            name=f"dxl{tag}",
        )
        deadline = time.monotonic() + 20
        while not (dev.exists() and dev.read_text().strip()):
            assert p.alive() and time.monotonic() < deadline, p.output()
            time.sleep(0.05)
        return p

    first = emulator(1)
    node = procs.node("hlrf_driver", "wrist_node", params={"port": str(link), "speed": 2.0})
    states = []
    ros.node.create_subscription(JointState, "joint_states", states.append, 10)
    ros.wait_for(lambda: states, 20.0, "JointState")
    assert abs(states[-1].position[0] - 0.7) < 0.005
    assert first.stop() == 0  # the port vanishes
    ros.wait_for(lambda: "communication lost" in node.output(), 10.0, "wrist_node to notice")
    assert node.alive()
    emulator(2)
    n = len(states)
    ros.wait_for(lambda: len(states) > n + 5, 30.0, "JointState from the reopened port")
    client = ActionClient(ros.node, MoveWrist, "move_wrist")
    assert client.wait_for_server(timeout_sec=10.0)
    fut = ros.in_executor(lambda: client.send_goal_async(MoveWrist.Goal(position=1.5)))
    ros.wait_for(fut.done, 10.0, "goal response")
    res = ros.in_executor(fut.result().get_result_async)
    ros.wait_for(res.done, 30.0, "result")
    assert res.result().status == GoalStatus.STATUS_SUCCEEDED, res.result().result.message
    status = json.loads((tmp_path / "status2.json").read_text())
    assert (
        status["torque_enabled"] is True
        and abs(status["present_position"] - round(1.5 / TICK)) <= 3
    )


def test_the_servo_core_opens_pyserial_urls(tmp_path):
    """DynamixelServo (dynamixel-sdk underneath) on socket://: any pyserial URL, not only tty
    paths."""
    import socket

    from hlrf_driver.dynamixel_servo import DynamixelServo, ServoPacketError
    from hlrf_sim.dynamixel_emulator import DynamixelEmulator

    emu = DynamixelEmulator(dxl_id=4)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def serve():
        conn, _ = srv.accept()
        with conn:
            while True:
                data = conn.recv(4096)
                if not data:
                    return
                out = emu.handle(data, time.monotonic())
                if out:
                    conn.sendall(out)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    servo = DynamixelServo(
        f"socket://127.0.0.1:{srv.getsockname()[1]}", dxl_id=4, zero_offset=100, direction=-1
    )
    servo.open()
    try:
        ident = servo.ping()
        assert (ident.model_number, ident.model_name) == (1020, "XM430-W350")
        st = servo.read_state()
        assert (
            st.ticks == 0 and abs(st.position - 100 * TICK) < 1e-9
        )  # direction -1: ticks below the zero grow the angle
        assert servo.write_goal(-2000 * TICK) == 2100  # 100 + (-1) * (-2000)
        assert emu.get("goal_position") == 2100
        with pytest.raises(ServoPacketError) as e:
            servo.write_goal(
                -4000 * TICK
            )  # tick 4100: beyond the servo's Max Position Limit (3413)
        assert e.value.error == 4  # data range
    finally:
        servo.close()
        srv.close()


def test_a_lowered_speed_holds_for_the_next_move(procs, ros, tmp_path):
    """Issue 20: the wrist's speed is a safety limit that may only be lowered at run time; after
    lowering it, a move asking for more is refused naming max_velocity and the new speed, a move
    without max_velocity runs at the new speed (from JointState at cruise), and raising it back
    is refused."""
    import numpy as np
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    GoalStatus = _status_names()
    w = Wrist(procs, ros, tmp_path, speed=2.0)
    cli = ros.node.create_client(SetParameters, "/wrist_node/set_parameters")

    def set_speed(v):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
        req = SetParameters.Request(parameters=[Parameter(name="speed", value=pv)])
        return ros.call(cli, req).results[0]

    assert set_speed(0.8).successful
    status, res = w.move(1.0, max_velocity=1.5)
    assert status == GoalStatus.STATUS_ABORTED and "max_velocity" in res.message, res.message
    assert "0.8" in res.message, res.message
    n = len(w.joint_states)
    status, res = w.move(2.5)
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    with w._lock:
        msgs = w.joint_states[n:]
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    q = np.array([m.position[0] for m in msgs])
    sel = (q > 0.4) & (q < 2.1)
    assert sel.sum() >= 10, q
    assert abs(np.polyfit(t[sel], q[sel], 1)[0] - 0.8) <= 0.08  # the lowered speed
    r = set_speed(2.0)
    assert not r.successful and "only be lowered" in r.reason, r.reason

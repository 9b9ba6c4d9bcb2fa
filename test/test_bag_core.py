"""hlrf_bag's pure core without a ROS graph: the type definitions against rosidl's own hashes,
what the writer puts in a file (flushed chunks with CRCs), the sweep finding and offline detect
on recordings made on sim_node's timing model, the passive window shared with plane_detector,
replay QoS and timing, and the command line's one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_bag_support import (
    EPOCH,
    NS,
    continuous_recording,
    recording_messages,
    run_cli,
    stop_and_go_recording,
    write_bag,
)

from graph_helpers import MEAN_ERR_10DEG_FULL, MEAN_ERR_30DEG_300, bound

R = math.radians


# -- definitions ---------------------------------------------------------------------------


def test_hlrf_interface_hashes_equal_the_ones_rosidl_installed():
    """The RIHS01 hash the recorder writes for each of our types is the one ROS computes
    (rosidl installs it in share/hlrf_interfaces/*/NAME.json); a type registered from a wrongly
    parsed definition (e.g. an action's `Plane plane` resolved into the action namespace)
    would have another hash or none."""
    from hlrf_bag.types import base_store, interfaces_share

    share = interfaces_share()
    assert share is not None and (share / "msg" / "Plane.msg").is_file()
    store = base_store()
    checked = 0
    for f in sorted(share.glob("*/*.json")):
        for h in json.loads(f.read_text())["type_hashes"]:
            name = h["type_name"]
            if name.startswith("hlrf_interfaces/") and name in store.fielddefs:
                assert store.hash_rihs01(name) == h["hash_string"], name
                checked += 1
    # Plane, AlignMeasurement and 3 actions x (Goal, Result, Feedback, FeedbackMessage).
    assert checked >= 2 + 3 * 4


def test_action_feedback_definition_names_its_parts():
    from hlrf_bag.types import msgdef

    text, h = msgdef("hlrf_interfaces/action/DetectPlane_FeedbackMessage")
    assert text.startswith("unique_identifier_msgs/UUID goal_id\n")
    assert "MSG: hlrf_interfaces/DetectPlane_Feedback" in text and "uint32 scans_collected" in text
    assert h.startswith("RIHS01_")


# -- the writer ------------------------------------------------------------------------------


def _synthetic(tmp_path, name="b", **kw):
    s, rec = stop_and_go_recording(**kw)
    msgs = recording_messages(rec, s, 0.0)
    meta = write_bag(tmp_path / name, msgs, chunk_size=32 * 1024)
    return tmp_path / name, msgs, meta, s, rec


def test_written_messages_read_back_byte_for_byte_in_receive_order(tmp_path):
    from hlrf_bag.bag import Bag

    path, msgs, meta, _s, _r = _synthetic(tmp_path)
    bag = Bag(path)
    assert bag.complete and bag.lost == 0 and not bag.damage
    got = [(m.topic, m.log_time, bytes(m.data)) for m in bag.messages]
    assert got == [(t, lt, d) for t, lt, d in msgs]
    assert meta.message_count == len(msgs)
    assert {t.name: t.count for t in bag.topics.values()} == {
        t: sum(1 for m in msgs if m[0] == t) for t in {m[0] for m in msgs}
    }


def test_chunks_carry_crcs_that_the_mcap_library_validates(tmp_path):
    from mcap.reader import make_reader

    path, msgs, _m, _s, _r = _synthetic(tmp_path)
    (f,) = path.glob("*.mcap")
    with open(f, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        n = sum(1 for _ in reader.iter_messages())
        summary = reader.get_summary()
    assert n == len(msgs)
    assert len(summary.chunk_indexes) >= 3  # 32 KiB chunks of ~2.7 KiB scans
    from hlrf_bag.mcap_scan import scan_mcap

    scan = scan_mcap(f)
    crcs = []
    for c in scan.chunks:  # the uncompressed_crc field of each chunk record
        crcs.append(int.from_bytes(f.read_bytes()[c.offset + 33 : c.offset + 37], "little"))
    assert all(crcs) and len(crcs) == len(summary.chunk_indexes)


def test_each_closed_chunk_is_on_disk_before_the_bag_is_closed(tmp_path):
    """flush_chunk writes the open chunk out: a reader of the unfinished file sees it."""
    from test_bag_support import joint_cdr, store

    from hlrf_bag.bag import BagWriter
    from hlrf_bag.mcap_scan import scan_mcap

    w = BagWriter(tmp_path / "b", chunk_size=10**9)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    ts = store()
    for i in range(30):
        w.write("/joint_states", EPOCH * NS + i, joint_cdr(ts, EPOCH * NS + i, 0.1 * i, 0.0))
    (f,) = (tmp_path / "b").glob("*.mcap")
    assert len(scan_mcap(f).messages) == 0  # still in the open chunk
    assert w.flush_chunk()
    scan = scan_mcap(f)
    assert len(scan.messages) == 30 and not scan.closed and not scan.damage
    assert not w.flush_chunk()  # nothing open
    w.close()


# -- the passive window (shared with plane_detector) ------------------------------------------


def _samples(t, p, v=None):
    v = np.zeros_like(p) if v is None else v
    return [
        SimpleNamespace(stamp_ns=int(ti), position=float(pi), velocity=float(vi))
        for ti, pi, vi in zip(t, p, v, strict=True)
    ]


def test_passive_window_is_where_the_wrist_leaves_one_end_and_reaches_the_other():
    from hlrf_perception.continuous import passive_window

    t = np.arange(0, 200) * 20_000_000  # 50 Hz, ns
    p = np.clip((t * 1e-9 - 1.0) * 1.0, 0.0, 2.0)  # rest at 0, 1 rad/s, rest at 2 rad from 3 s
    tol = R(0.2)
    win = passive_window(_samples(t, p), 0.0, 2.0, tol)
    assert win is not None
    assert abs(win[0] * 1e-9 - (1.0 + tol)) < 1e-9 and abs(win[1] * 1e-9 - (3.0 - tol)) < 1e-9
    # The other way round, and not before the motion is complete.
    back = passive_window(_samples(t, 2.0 - p), 0.0, 2.0, tol)
    assert back is not None and abs(back[0] * 1e-9 - (1.0 + tol)) < 1e-9
    assert passive_window(_samples(t[:140], p[:140]), 0.0, 2.0, tol) is None
    # Times are taken relative to the first sample (not to a clock), results are absolute
    # ns: the same window, to the nanosecond, 1e18 ns later.
    shift = 10**18
    w2 = passive_window(_samples(t + shift, p), 0.0, 2.0, tol)
    assert w2 == (win[0] + shift, win[1] + shift)


def test_scans_in_window_keeps_scans_wholly_inside():
    from hlrf_perception.continuous import scans_in_window

    scans = [
        SimpleNamespace(stamp_ns=s, time_increment=0.001, ranges=np.zeros(11))
        for s in (0, 5_000_000, 10_000_000, 20_000_000)
    ]
    got = scans_in_window(scans, 5_000_000, 20_000_000)
    assert [s.stamp_ns for s in got] == [5_000_000, 10_000_000]  # the last ends at 30 ms


# -- detect -----------------------------------------------------------------------------------


def test_detect_finds_the_stop_and_go_sweep_and_uses_each_stops_scan(tmp_path):
    """The recording (record_stops) holds exactly one scan per stop, taken after the wrist
    settled: detect must find one stop-and-go sweep of 11 stops and assemble exactly those
    scans at the stop angles (the expected plane is those scans through the detector's
    assembler and PCA), within the measured spread of the truth."""
    from hlrf_bag.bag import Bag
    from hlrf_bag.detect import detect
    from hlrf_perception.estimators import fit_plane
    from hlrf_perception.sweep import SweepAssembler

    path, _msgs, _meta, s, rec = _synthetic(tmp_path, tilt_deg=20.0)
    rows, _inp = detect(Bag(path), ["pca", "msac"])
    assert [r.kind for r in rows] == ["stop_and_go", "stop_and_go"]
    r = rows[0]
    assert r.scans == 11 and r.sound, r.problems
    asm = SweepAssembler(mounting=s.config.mounting())
    for sc, a in zip(rec.scans, np.radians(np.arange(0, 301, 30)), strict=True):
        asm.add_scan(
            np.asarray(sc["ranges"], dtype=np.float64),
            np.float32(sc["angle_min"]).item(),
            np.float32(sc["angle_increment"]).item(),
            a,
            np.float32(sc["range_min"]).item(),
            np.float32(sc["range_max"]).item(),
        )
    want = fit_plane(asm.sweep(), "pca")
    assert r.points == len(asm.sweep())
    assert np.max(np.abs(np.array(r.normal) - want.normal)) < 1e-12
    assert r.error_deg < bound(MEAN_ERR_30DEG_300)
    assert r.truth is not None and abs(r.truth["plane_angle"] - R(20.0)) < 1e-12


def test_detect_finds_one_continuous_sweep_between_the_passive_crossings(tmp_path):
    """A motion 0 -> 300 deg at 1 rad/s: one continuous sweep; its scans are those wholly
    inside the time the wrist takes from 0.2 deg to 299.8 deg (computed here from the wrist
    model's analytic positions, not from the joint samples), within one scan at each end."""
    from hlrf_bag.bag import Bag
    from hlrf_bag.detect import detect

    s, rec = continuous_recording(tilt_deg=10.0)
    msgs = recording_messages(rec, s, 0.0)
    write_bag(tmp_path / "c", msgs)
    (r,) = detect(Bag(tmp_path / "c"), ["pca"])[0]
    assert r.kind == "continuous" and r.sound, r.problems
    assert r.wrist_start == 0.0 and abs(r.wrist_end - R(300.0)) < 1e-12
    tt = np.linspace(rec.t_start, rec.t_end, 200_001)
    pos = s.wrist.positions(tt)
    ta = tt[np.argmax(pos >= R(0.2))]
    tb = tt[np.argmax(pos >= R(300.0) - R(0.2))]
    span = (s.spec.num_beams - 1) * s.time_increment
    inside = [sc for sc in rec.scans if sc["stamp"] >= ta and sc["stamp"] + span <= tb]
    assert abs(r.scans - len(inside)) <= 2
    assert r.error_deg < bound(MEAN_ERR_10DEG_FULL)
    assert (
        abs(r.start_ns * 1e-9 - (EPOCH + ta)) < 0.01 and abs(r.end_ns * 1e-9 - (EPOCH + tb)) < 0.01
    )


def test_detect_matches_each_sweep_with_the_truth_of_its_time(tmp_path):
    """Two stop-and-go sweeps of two plates (the alignment case): each gets its own truth."""
    from hlrf_bag.bag import Bag
    from hlrf_bag.detect import detect

    s1, r1 = stop_and_go_recording(tilt_deg=20.0, t_start=10.0)
    s2, r2 = stop_and_go_recording(tilt_deg=5.0, seed=4, t_start=10.0)
    m1 = recording_messages(r1, s1, 0.0)
    m2 = recording_messages(r2, s2, -30.0)  # 30 s later
    write_bag(tmp_path / "two", m1 + m2)
    rows, _ = detect(Bag(tmp_path / "two"), ["pca"])
    sg = [r for r in rows if r.kind == "stop_and_go"]
    assert len(sg) == 2
    assert abs(sg[0].truth["plane_angle"] - R(20.0)) < 1e-12
    assert abs(sg[1].truth["plane_angle"] - R(5.0)) < 1e-12
    for r in sg:
        assert r.error_deg < bound(MEAN_ERR_30DEG_300)


def test_passive_mode_rebuilds_a_stop_and_go_recording_as_one_motion(tmp_path):
    from hlrf_bag.bag import Bag
    from hlrf_bag.detect import detect

    path, *_ = _synthetic(tmp_path, tilt_deg=30.0)
    (r,) = detect(Bag(path), ["pca"], mode="passive")[0]
    assert r.kind == "passive" and r.sound and r.scans >= 9
    assert r.error_deg < bound(MEAN_ERR_30DEG_300)


def test_detect_without_velocities_finds_the_rests_from_positions(tmp_path):
    from hlrf_bag.bag import Bag
    from hlrf_bag.detect import detect

    s, rec = stop_and_go_recording(tilt_deg=10.0)
    write_bag(tmp_path / "nv", recording_messages(rec, s, 0.0, velocities=False))
    rows, _ = detect(Bag(tmp_path / "nv"), ["pca"])
    assert [r.kind for r in rows] == ["stop_and_go"] and rows[0].scans == 11


def test_detect_is_configured_by_the_detectors_own_table():
    """One owner: detect's configuration is plane_detector's (the same table and resolution),
    not a copy of it."""
    from hlrf_bag.detect import detector_config
    from hlrf_perception.detector_config import TABLE

    assert detector_config().values == TABLE.defaults()


def test_params_file_overrides_the_detector_parameters(tmp_path):
    from hlrf_bag.detect import detector_config
    from hlrf_bag.errors import BagError

    f = tmp_path / "p.yaml"
    f.write_text(
        "plane_detector:\n  ros__parameters:\n    scan_angle: 0.5\n"
        "    mounting_translation: [0.0, 0.0687, 0.0]\n    method: msac\n"
    )
    cfg = detector_config(f)
    assert cfg.scan_angle == 0.5 and cfg.mounting.translation == (0.0, 0.0687, 0.0)
    f.write_text("sim_node:\n  ros__parameters: {seed: 1}\n")
    with pytest.raises(BagError, match="plane_detector"):
        detector_config(f)


def test_detect_params_honour_a_mounting_file_and_refuse_unknown_keys(tmp_path):
    """A cell that calibrated its mounting gets offline planes with that mounting (detect used
    to ignore mounting_file, and every key it did not know, silently)."""
    from test_bag_support import sim

    from hlrf_perception import handeye as he
    from hlrf_sim.recording import record_stops

    s = sim(20.0, 3, mounting_error_rpy=(0.0, math.radians(1.0), 0.0))
    rec = record_stops(s, np.radians(np.arange(0.0, 301.0, 30.0)), 10.0)
    write_bag(tmp_path / "b", recording_messages(rec, s, 0.0))
    cal = he.MountingCalibration(
        mounting=s.config.true_mounting(),
        covariance=np.eye(6) * 1e-10,
        date="2026-12-21",
        source="test",
        num_poses=5,
        rms_residual=0.001,
    )
    he.write_mounting_file(tmp_path / "m.yaml", cal)
    p = tmp_path / "p.yaml"
    m = tmp_path / "m.yaml"
    p.write_text(f"plane_detector:\n  ros__parameters:\n    mounting_file: {m}\n")
    code, nominal, err = run_cli("detect", tmp_path / "b", "--json")
    assert code == 0, err
    code, calibrated, err = run_cli("detect", tmp_path / "b", "--json", "--params", p)
    assert code == 0, err
    e_nom = json.loads(nominal.splitlines()[0])["error_deg"]
    e_cal = json.loads(calibrated.splitlines()[0])["error_deg"]
    assert e_cal < bound(MEAN_ERR_30DEG_300) < e_nom, (e_cal, e_nom)
    p.write_text("plane_detector:\n  ros__parameters:\n    scan_angel: 0.5\n")
    code, out, err = run_cli("detect", tmp_path / "b", "--params", p)
    assert code == 2 and "scan_angel" in err and not out, (code, out, err)


# -- replay -------------------------------------------------------------------------------


def test_replay_offers_the_recorded_reliability_and_durability():
    from hlrf_bag.metadata import QosProfile
    from hlrf_bag.playback import DEFAULT_OFFER, Schedule, playback_qos

    latched = QosProfile(history=3, depth=0, reliability=1, durability=1)
    q = playback_qos([latched, latched])
    assert (q.reliability, q.durability, q.history) == (1, 1, 1) and q.depth >= 1
    best_effort = QosProfile(reliability=2, durability=2)
    assert playback_qos([best_effort]).reliability == 2
    assert playback_qos([latched, best_effort]) == DEFAULT_OFFER  # mixed offers
    assert playback_qos([]) == DEFAULT_OFFER
    s = Schedule(10 * NS, 2.0)
    assert s.due(12 * NS) == 1.0 and s.bag_time(1.0) == 12 * NS
    assert Schedule(0, 0.0).due(5 * NS) == 0.0


# -- the command line -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, needle",
    [
        (["info", "/nonexistent/bag"], "no such file"),
        (["detect", "/nonexistent/bag"], "no such file"),
        (["play"], "required"),
        (["play", "x", "--rate", "-1"], "--rate"),
        (["detect", "x", "--mode", "fast"], "--mode"),
        (["frobnicate"], "invalid choice"),
        (["record"], "-o"),
        (["info", "x", "--ros-args", "-p", "a:=1"], "not a ROS node"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args, needle):
    code, out, err = run_cli(*args)
    assert code == 2, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


def test_unreadable_inputs_give_one_line_naming_the_file_and_exit_2(tmp_path):
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_bytes(b"this is not a bag" * 10)
    d = tmp_path / "dir"
    d.mkdir()
    (d / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    for target, needle in (
        (not_mcap, "not an MCAP file"),
        (d, "storage_identifier"),
        (empty, "not a rosbag2 bag"),
    ):
        for cmd in ("info", "detect", "play", "recover"):
            code, out, err = run_cli(cmd, target)
            lines = err.strip().splitlines()
            assert code == 2 and len(lines) == 1, (cmd, target, code, err)
            want = "bag directory" if cmd == "recover" and target == not_mcap else needle
            assert str(target) in lines[0] and want in lines[0], lines[0]


def test_info_json_and_text_report_the_same_counts(tmp_path):
    path, msgs, *_ = _synthetic(tmp_path)
    code, out, err = run_cli("info", path, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["message_count"] == len(msgs) and d["complete"] and d["lost"] == 0
    assert d["storage"] == "mcap" and d["metadata_version"] == 9
    counts = {t["name"]: t["count"] for t in d["topics"]}
    assert counts["/scan"] == 11 and sum(counts.values()) == len(msgs)
    code, out, _ = run_cli("info", path)
    assert code == 0
    assert f"Messages:          {len(msgs)}" in out
    assert (
        "Topic: /scan | Type: sensor_msgs/msg/LaserScan | Count: 11 | Serialization Format: cdr"
        in out
    )


def test_detect_json_lines_carry_every_field(tmp_path):
    path, *_ = _synthetic(tmp_path)
    code, out, err = run_cli("detect", path, "--json", "--method", "pca", "range_ml")
    assert code == 0, err
    rows = [json.loads(x) for x in out.splitlines()]
    assert [r["method"] for r in rows] == ["pca", "range_ml"]
    keys = {
        "sweep",
        "start",
        "end",
        "scans",
        "points",
        "method",
        "normal",
        "offset",
        "plane_angle",
        "rms",
        "truth",
    }
    for r in rows:
        assert keys <= set(r) and r["sweep"] == 1 and len(r["normal"]) == 3
        assert abs(math.degrees(r["plane_angle"]) - 20.0) < 1.0
    code, out, err = run_cli("detect", path, "--method", "nosuch")
    assert code == 2 and "nosuch" in err


def test_passive_selection_takes_the_scans_received_before_the_detector_moves_on():
    """plane_detector assembles once a joint sample stamped after the window's end has arrived:
    a scan inside the window that arrives after that sample is not in its sweep, nor in
    detect's rebuild of it."""
    from hlrf_bag.sweeps import JointRec, ScanRec, passive_selection
    from hlrf_perception.inputs import JointSample

    ms = 1_000_000
    t = np.arange(0, 150) * 20 * ms
    p = np.clip((t * 1e-9 - 0.5), 0.0, 1.0)  # rest, 1 rad/s from 0.5 s to 1.5 s, rest
    joints = [
        JointRec(JointSample(int(ti), float(pi), 0.0), int(ti) + ms, 0)
        for ti, pi in zip(t, p, strict=True)
    ]
    scans = []
    for k in range(120):
        st = k * 25 * ms
        sc = SimpleNamespace(stamp_ns=st, time_increment=0.001, ranges=np.zeros(11))
        scans.append((st + 11 * ms, sc))  # received 1 ms after its last beam
    events = [("j", j.log_ns, j) for j in joints] + [("s", lt, sc) for lt, sc in scans]
    events.sort(key=lambda e: e[1])
    order = {id(e[2]): i for i, e in enumerate(events)}
    joints = [JointRec(j.sample, j.log_ns, order[id(j)]) for j in joints]
    recs = [ScanRec(sc, lt, order[id(sc)]) for lt, sc in scans]
    sel = passive_selection(joints, recs, 0, 0.0, 1.0, R(0.2))
    assert sel is not None
    last = max(r.scan.stamp_ns for r in sel.scans)
    after = next(j for j in joints if j.sample.stamp_ns > sel.t_to_ns)
    # Make the last scan of the window arrive after that joint sample: it drops out.
    late = next(r for r in recs if r.scan.stamp_ns == last)
    recs2 = [ScanRec(r.scan, r.log_ns, after.order + 1 if r is late else r.order) for r in recs]
    sel2 = passive_selection(joints, recs2, 0, 0.0, 1.0, R(0.2))
    assert [r.scan.stamp_ns for r in sel2.scans] == [r.scan.stamp_ns for r in sel.scans][:-1]


def test_hlrf_bag_is_on_path_after_sourcing_env_and_in_the_ament_index():
    import subprocess

    from test_bag_support import ROOT

    r = subprocess.run(
        ["bash", "-c", "source scripts/env.sh && command -v hlrf_bag && hlrf_bag info --help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "HOME": "/tmp"},
    )
    assert r.returncode == 0, r.stderr
    first = r.stdout.splitlines()[0]
    assert first.endswith("install/hlrf_bag/lib/hlrf_bag/hlrf_bag"), first
    assert "usage: hlrf_bag info" in r.stdout
    # `ros2 run hlrf_bag hlrf_bag` finds lib/hlrf_bag/hlrf_bag through the ament index.
    from ament_index_python.packages import get_package_prefix

    prefix = Path(get_package_prefix("hlrf_bag"))
    assert (prefix / "lib" / "hlrf_bag" / "hlrf_bag").is_file()

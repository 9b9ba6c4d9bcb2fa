"""The emulated UBG-04LX-F01 on its pty, checked by a standalone SCIP client: pyserial only, every
sum and value checked with this file's own few lines of arithmetic and with worked examples from
shared/reference/scip2.md -- not with hlrf_driver.scip, which the emulator encodes with."""

import math
import os
import time

import numpy as np
import pytest
import serial

from hlrf_geometry.geometry import PlaneModel
from hlrf_sim.pty_device import PtyDevice
from hlrf_sim.scip_emulator import Faults, ScipEmulator, plate_scan_source

# -- the independent client ----------------------------------------------------------------------


def sum_char(b: bytes) -> bytes:
    """scip2.md: add the byte values, keep the low 6 bits, add 0x30."""
    return bytes(((sum(b) & 0x3F) + 0x30,))


def hand_decode(chars: bytes) -> int:
    v = 0
    for c in chars:
        assert 0x30 <= c <= 0x6F, f"character {c:#x} outside the encoding"
        v = (v << 6) | (c - 0x30)
    return v


def check_status(line: bytes, status: bytes) -> None:
    assert line == status + sum_char(status), f"status line {line!r}, want {status!r} + sum"


def check_info(line: bytes) -> tuple:
    assert line[-2:-1] == b";", line
    assert line[-1:] == sum_char(line[:-2]), (
        f"info line {line!r}: sum should be {sum_char(line[:-2])!r}"
    )
    k, v = line[:-2].decode().split(":", 1)
    return k, v


def check_data(line: bytes) -> bytes:
    assert line[-1:] == sum_char(line[:-1]), (
        f"data line {line!r}: sum should be {sum_char(line[:-1])!r}"
    )
    return line[:-1]


class Client:
    def __init__(self, path: str):
        self.s = serial.serial_for_url(path, baudrate=115200, timeout=0.05)
        self.buf = b""

    def reply(self, timeout: float = 5.0) -> list:
        """The lines of the next reply (up to the empty line), terminators removed."""
        deadline = time.monotonic() + timeout
        while b"\n\n" not in self.buf:
            assert time.monotonic() < deadline, f"no complete reply; have {self.buf[:200]!r}"
            self.buf += self.s.read(max(1, self.s.in_waiting))
        frame, self.buf = self.buf.split(b"\n\n", 1)
        return frame.split(b"\n")

    def ask(self, cmd: bytes) -> list:
        self.s.write(cmd + b"\n")
        lines = self.reply()
        assert lines[0] == cmd, f"echo {lines[0]!r} of {cmd!r}"
        return lines

    def status(self, cmd: bytes) -> bytes:
        lines = self.ask(cmd)
        assert len(lines[1]) == 3 and lines[1][2:] == sum_char(lines[1][:2]), lines
        return lines[1]

    def close(self):
        self.s.close()


PLATE = PlaneModel.paper(math.radians(10.0), 0.8)


@pytest.fixture
def emulator():
    made = []

    def make(**kw):
        kw.setdefault("scan_source", plate_scan_source(PLATE))
        emu = ScipEmulator(**kw)
        dev = PtyDevice(emu).start()
        cli = Client(dev.path)
        made.append((dev, cli))
        return emu, dev, cli

    yield make
    for dev, cli in made:
        cli.close()
        dev.close()


def _values_from_blocks(lines, nchars=3):
    blocks = [check_data(b) for b in lines]
    assert all(len(b) == 64 for b in blocks[:-1]) and 1 <= len(blocks[-1]) <= 64
    data = b"".join(blocks)
    assert len(data) % nchars == 0
    return [hand_decode(data[i : i + nchars]) for i in range(0, len(data), nchars)]


# -- tests ---------------------------------------------------------------------------------------


def test_hand_worked_examples_of_the_arithmetic_here():
    # the client's own helpers against scip2.md's examples, so the checks below mean something
    assert (
        hand_decode(b"CB") == 1234
        and hand_decode(b"1Dh") == 5432
        and hand_decode(b"m2@0") == 16_000_000
    )
    assert sum_char(b"00") == b"P" and sum_char(b"99") == b"b" and sum_char(b"02") == b"R"
    assert (
        sum_char(b"DMIN:20") == b"4"
        and sum_char(b"AMIN:44") == b"7"
        and sum_char(b"AFRT:384") == b"6"
    )


def test_vv_pp_ii_lines_and_sums(emulator):
    _, _, c = emulator()
    vv = c.ask(b"VV")
    check_status(vv[1], b"00")
    assert [check_info(ln)[0] for ln in vv[2:]] == ["VEND", "PROD", "FIRM", "PROT", "SERI"]
    assert dict(check_info(ln) for ln in vv[2:])["PROT"] == "SCIP 2.0"
    pp = c.ask(b"PP")
    check_status(pp[1], b"00")
    for ln in pp[2:]:
        check_info(ln)
    # exact lines: the spec's verified sums, and SCAN:2400 by hand
    # (S83 C67 A65 N78 :58 2 50 4 52 0 48 0 48 = 549; 549 & 63 = 37; 37 + 48 = 85 = 'U')
    assert pp[3:] == [
        b"DMIN:20;4",
        b"DMAX:5600;_",
        b"ARES:1024;\\",
        b"AMIN:44;7",
        b"AMAX:725;o",
        b"AFRT:384;6",
        b"SCAN:2400;U",
    ]
    assert pp[2].startswith(b"MODL:UBG-04LX-F01")
    ii = c.ask(b"II")
    check_status(ii[1], b"00")
    info = dict(check_info(ln) for ln in ii[2:])
    assert list(info) == ["MODL", "LASR", "SCSP", "MESM", "SBPS", "TIME", "STAT"]
    assert info["LASR"] == "OFF" and info["STAT"] == "Sensor works well."
    int(info["TIME"], 16)  # 6 hex digits, the same timer as the timestamps
    assert len(info["TIME"]) == 6


def test_status_codes_for_commands_modes_and_bad_parameters(emulator):
    _, _, c = emulator()
    expect = [
        (b"BM", b"00P"),
        (b"BM", b"02R"),
        (b"QT", b"00P"),
        (b"XX", b"0Dd"),
        (b"VVX", b"0Ff"),
        (b"VV;" + b"a" * 17, b"0Gg"),
        (b"VV;a*b", b"0Hh"),
        (b"GD0044072501", b"10Q"),  # laser off
        (b"MD0044080001000", b"04T"),
        (b"MD0725004401000", b"05U"),
        (b"MDxx44072501000", b"01Q"),
        (b"MD00440725x1000", b"03S"),
        (b"MD004407250100", b"0Cc"),
        (b"MD0044072501x00", b"06V"),
        (b"MD00440725010x0", b"07W"),
        (b"TM1", b"04T"),
        (b"TM0", b"00P"),
        (b"TM0", b"02R"),
        (b"VV", b"0Ee"),
        (b"QT", b"0Ee"),
        (b"TM5", b"01Q"),
        (b"TM2", b"00P"),
        (b"TM2", b"03S"),
        (b"SS115200", b"03S"),
        (b"SS057600", b"00P"),
        (b"SS123456", b"02R"),
        (b"SSabcdef", b"01Q"),
        (b"CR00", b"03S"),
        (b"HS1", b"00P"),
        (b"HS1", b"02R"),
        (b"HS7", b"01Q"),
        (b"RS", b"00P"),
        (b"ME0044072501000", b"0Dd"),  # the UBG has no intensity command
    ]
    got = [(cmd, c.status(cmd)) for cmd, _ in expect]
    assert got == expect
    # the tag is echoed on the echo line
    lines = c.ask(b"VV;hello 1")
    check_status(lines[1], b"00")


def test_tm1_returns_the_4_char_timer(emulator):
    _, _, c = emulator(timer_start=6968824)  # the LOG capture's II TIME value
    c.status(b"TM0")
    lines = c.ask(b"TM1")
    check_status(lines[1], b"00")
    t = check_data(lines[2])
    assert len(t) == 4 and hand_decode(t) >= 6968824
    assert c.status(b"TM2") == b"00P"


def test_gd_blocks_sums_and_values(emulator):
    emu, _, c = emulator(scan_source=plate_scan_source(PlaneModel.paper(0.0, 0.8)))
    assert c.status(b"BM") == b"00P"
    lines = c.ask(b"GD0044072501")
    check_status(lines[1], b"00")
    assert len(check_data(lines[2])) == 4
    # the LOG capture's layout for 682 3-char values: 31 lines of 64 + sum, one of 62 + sum
    assert [len(ln) for ln in lines[3:]] == [65] * 31 + [63]
    values = _values_from_blocks(lines[3:])
    assert len(values) == 682
    # step 384 looks straight down z_w at the plate 800 mm away: 800 = 0*4096 + 12*64 + 32 -> "0<P"
    data = b"".join(check_data(b) for b in lines[3:])
    i = (384 - 44) * 3
    assert data[i : i + 3] == b"0<P" and values[384 - 44] == 800
    expected = plate_scan_source(PlaneModel.paper(0.0, 0.8))(0.0)[44:726]
    assert values == expected.tolist()


def test_md_stream_counts_down_and_stops(emulator):
    emu, _, c = emulator()
    lines = c.ask(b"MD0044072501003")
    assert lines[1:] == [b"00P"]
    with emu._lock:  # the server thread stalls for four scans' time: it must catch up
        time.sleep(0.1)
    stamps = []
    for remaining in (b"02", b"01", b"00"):
        msg = c.reply()
        assert msg[0] == b"MD00440725010" + remaining
        check_status(msg[1], b"99")
        ts = check_data(msg[2])
        assert len(ts) == 4
        stamps.append(hand_decode(ts))
        values = _values_from_blocks(msg[3:])
        assert values == plate_scan_source(PLATE)(0.0)[44:726].tolist()
    # one scan per 25 ms motor turn (SCAN 2400): a stalled server thread sends the scans
    # measured meanwhile late, with their own timestamps; only a stall longer than the
    # emulator's backlog skips scans, and it counts them
    d = np.diff(stamps)
    assert (d % 25 == 0).all() and d.sum() == 25 * (d.size + emu.scans_skipped), d
    assert emu.scans_skipped == 0  # 0.1 s is well inside the 1 s backlog
    info = dict(check_info(ln) for ln in c.ask(b"II")[2:])
    assert info["LASR"] == "OFF"  # laser off after the last requested scan


def test_md_cluster_interval_and_ms_two_char(emulator):
    src = plate_scan_source(PLATE)(0.0)
    _, _, c = emulator()
    c.ask(b"MD0044072503102")
    stamps = []
    for remaining in (b"01", b"00"):
        msg = c.reply()
        assert msg[0] == b"MD00440725031" + remaining
        stamps.append(hand_decode(check_data(msg[2])))
        values = _values_from_blocks(msg[3:])
        seg = src[44:726]
        want = []
        for k in range(0, 682, 3):
            g = [v for v in seg[k : k + 3] if v >= 20]
            want.append(min(g) if g else min(seg[k : k + 3]))
        assert values == want and len(values) == 228
    assert stamps[1] - stamps[0] == 50  # interval 1: every second turn
    c.ask(b"MS0300039901001")
    msg = c.reply()
    values = _values_from_blocks(msg[3:], nchars=2)
    assert values == np.minimum(src[300:400], 4095).tolist()


def test_qt_stops_a_continuous_stream(emulator):
    _, _, c = emulator()
    c.ask(b"MD0044072501000")
    for _ in range(2):
        assert c.reply()[0] == b"MD0044072501000"  # remaining stays 00 when continuous
    c.s.write(b"QT\n")
    for _ in range(10):
        msg = c.reply()
        if msg[0] == b"QT":
            check_status(msg[1], b"00")
            break
    else:
        raise AssertionError("no QT reply")
    time.sleep(0.1)
    assert c.s.read(10000) == b""  # nothing after QT


def test_fault_injection_is_seen_by_the_independent_checks(emulator):
    _, _, c = emulator(faults=Faults(corrupt_checksum_every=2, error_status_every=5))
    c.ask(b"MD0044072501006")
    bad_sum, status = [], []
    for _ in range(6):
        msg = c.reply()
        status.append(msg[1])
        if msg[1] != b"99b":
            continue
        ok = all(ln[-1:] == sum_char(ln[:-1]) for ln in msg[2:])
        bad_sum.append(not ok)
    # scans 2, 4, 6 corrupted, 5 replaced by status 50
    # ('5' 53 + '0' 48 = 101; 101 & 63 = 37 -> 'U')
    assert status == [b"99b"] * 4 + [b"50U", b"99b"]
    assert bad_sum == [False, True, False, True, True]


def test_garbage_injection_precedes_scans(emulator):
    _, dev, c = emulator(faults=Faults(garbage_every=1, garbage_len=30))
    c.ask(b"MD0044072501001")
    raw = c.buf
    deadline = time.monotonic() + 5
    while raw.count(b"99b\n") < 1 and time.monotonic() < deadline:
        raw += c.s.read(max(1, c.s.in_waiting))
    assert b"MD0044072501000\n99b\n" in raw
    assert len(raw.split(b"MD0044072501000\n99b\n")[0]) >= 30  # the burst came first


def test_scip11_sensor_switches_and_scip10_does_not(emulator):
    _, _, c = emulator(protocol="1.1")
    assert c.ask(b"QT")[1:] == [b"E"]  # urg_library's SCIP 1.1 test
    assert c.ask(b"SCIP2.0")[1:] == [b"0"]  # switched: 1-char status, no sum
    check_status(c.ask(b"VV")[1], b"00")
    _, _, c10 = emulator(protocol="1.0")
    assert c10.ask(b"SCIP2.0")[1:] == [b"E"]
    assert c10.ask(b"VV")[1:] == [b"E"]


def test_hangup_and_reopen(tmp_path):
    link = tmp_path / "hokuyo"
    emu = ScipEmulator(plate_scan_source(PLATE))
    with PtyDevice(emu, link_path=str(link)) as dev:
        first = dev.path
        assert os.readlink(link) == first
        c = Client(str(link))
        c.ask(b"MD0044072501000")
        c.reply()
        dev.hangup()
        assert not link.exists()
        with pytest.raises(serial.SerialException):
            for _ in range(100):
                c.s.read(4096)
        c.close()
        new = dev.reopen()
        assert os.readlink(link) == new
        c = Client(str(link))
        check_status(c.ask(b"VV")[1], b"00")
        time.sleep(0.1)
        assert b"99b" not in c.s.read(10000)  # the re-plugged sensor is not streaming
        c.close()


def test_scan_schedule_and_timer_wrap_in_emulated_time():
    """Driven directly (no pty) with a synthetic clock: one scan per turn, 24-bit wrap."""
    emu = ScipEmulator(plate_scan_source(PLATE), timer_start=(1 << 24) - 60)
    emu.handle(b"MD0044072501000\n", 0.0)
    out = b"".join(emu.tick(k * 0.001) for k in range(1001))
    frames = [f for f in out.split(b"\n\n") if f.startswith(b"MD0044072501000\n99b")]
    # scan k starts at k*25 ms and is sent when step 725 is measured (k*25 + 726/1024*25 ms)
    assert (
        len(frames) == sum(1 for k in range(1, 60) if k * 0.025 + 0.025 * 726 / 1024 <= 1.0) == 39
    )
    ts = [hand_decode(check_data(f.split(b"\n")[2])) for f in frames]
    want = [((1 << 24) - 60 + 25 * k) % (1 << 24) for k in range(1, 40)]
    assert ts == want and ts[2] < ts[1]  # wrapped between the 2nd and 3rd scan


def test_link_delay_keeps_order_and_backlog_is_sent_or_counted():
    """Driven directly (no pty) with a synthetic clock: the link options."""
    emu = ScipEmulator(plate_scan_source(PLATE), transfer_delay=0.002, transfer_jitter=0.001)
    assert emu.handle(b"VV\nPP\n", 0.0) == b""  # on its way to the sensor (2..3 ms)
    assert emu.tick(0.0039) == b""  # the reply is on its way back (2..3 ms more)
    out = emu.tick(0.0061)
    assert out.startswith(b"VV\n00P\n") and b"\n\nPP\n00P\n" in out  # both, in order
    assert emu.next_due(0.0061) is None

    emu = ScipEmulator(plate_scan_source(PLATE), max_backlog=1.0)
    emu.handle(b"MD0044072501000\n", 0.0)
    first = emu.tick(0.5)  # a server stalled for 0.5 s: every scan measured meanwhile
    late = emu.tick(3.0)  # for 2.5 s more: the last second's scans; the others counted
    ts = [hand_decode(check_data(f.split(b"\n")[2])) for f in (first + late).split(b"\n\n")[:-1]]
    # scan k starts at 25k ms (k >= 1) and is sent when step 725 is measured, 17.7 ms later
    sent = [k for k in range(1, 200) if 0.025 * k + 0.025 * 726 / 1024 <= 0.5]
    assert ts[: len(sent)] == [25 * k for k in sent]
    rest = ts[len(sent) :]
    assert np.diff(rest).tolist() == [25] * (len(rest) - 1) and rest[-1] == 2975
    assert rest[0] - ts[len(sent) - 1] == 25 * (1 + emu.scans_skipped) and emu.scans_skipped > 0


def test_rs232_rate_mismatch_loses_commands_and_garbles_output():
    emu = ScipEmulator(plate_scan_source(PLATE), rs232=True, baud=19200)
    emu.set_line_rate(115200)
    assert emu.handle(b"VV\n", 0.0) == b"" and emu.commands == 0 and emu.line_errors == 3
    emu.set_line_rate(19200)
    assert emu.handle(b"SS057600\n", 0.0) == b"SS057600\n00P\n\n"  # at the old rate
    assert emu.baud == 57600 and not emu.line_ok
    emu.set_line_rate(57600)
    emu.handle(b"MD0044072501000\n", 0.0)
    assert b"99b" in emu.tick(0.05)
    emu.set_line_rate(115200)
    assert b"99b" not in emu.tick(0.5) and len(emu.tick(0.6)) > 0  # scans arrive as noise
    usb = ScipEmulator(plate_scan_source(PLATE), baud=19200)  # over USB the rate is irrelevant
    usb.set_line_rate(115200)
    assert usb.handle(b"VV\n", 0.0).startswith(b"VV\n00P\n")


# -- the driver core (hlrf_driver.urg) against the emulator, in this process ---------------------


def _run_driver(emu, link, until, timeout=20.0, **cfg):
    import threading

    from hlrf_driver.urg import UrgConfig, UrgDriver

    outs = []
    drv = UrgDriver(UrgConfig(port=str(link), **cfg))
    stop = threading.Event()
    th = threading.Thread(target=drv.run, args=(stop, outs.append), daemon=True)
    th.start()
    try:
        deadline = time.monotonic() + timeout
        while not until(drv, outs):
            assert time.monotonic() < deadline, f"driver stats: {drv.stats}"
            time.sleep(0.02)
    finally:
        stop.set()
        th.join(5.0)
        drv.close()
    return drv, outs


def test_driver_streams_intensities_when_the_sensor_has_me(tmp_path):
    inten = np.arange(769) % 4000
    emu = ScipEmulator(
        plate_scan_source(PLATE), supports_me=True, intensity_source=lambda now: inten
    )
    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv, outs = _run_driver(emu, tmp_path / "urg", lambda d, o: len(o) >= 3, intensity=True)
    assert drv.stats.intensity and any(c.startswith(b"ME0044072501000") for c in emu.log)
    o = outs[-1]
    assert o.intensities is not None and o.intensities.tolist() == inten[44:726].tolist()
    want = plate_scan_source(PLATE)(0.0)[44:726] / 1000.0
    hit = want >= 0.02
    np.testing.assert_allclose(o.ranges[hit], want[hit], rtol=1e-6)


def test_driver_without_me_publishes_ranges_only(tmp_path):
    emu = ScipEmulator(plate_scan_source(PLATE))
    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv, outs = _run_driver(emu, tmp_path / "urg", lambda d, o: len(o) >= 3, intensity=True)
    assert not drv.stats.intensity and outs[-1].intensities is None


def test_driver_reconnects_when_the_stream_stops(tmp_path):
    emu = ScipEmulator(plate_scan_source(PLATE))
    with PtyDevice(emu, link_path=str(tmp_path / "urg")):

        def stall_once(d, o):
            if len(o) == 5 and emu.stream is not None and d.stats.connects == 1:
                emu.stream = None  # the sensor silently stops sending
            return d.stats.reconnects >= 1 and len(o) >= 10

        drv, outs = _run_driver(emu, tmp_path / "urg", stall_once, stream_timeout=0.3)
    assert drv.stats.stream_timeouts >= 1 and drv.stats.disconnects >= 1


def test_driver_calibrated_stamps_follow_the_sensor_clock(tmp_path):
    emu = ScipEmulator(plate_scan_source(PLATE))

    def until(d, o):
        if len(o) == 30:
            with emu._lock:  # the sensor's server thread stalls for 0.3 s (12 scans)
                time.sleep(0.3)
        return len(o) >= 60

    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv, outs = _run_driver(emu, tmp_path / "urg", until, calibrate_time=True, time_offset=0.5)
    assert math.isfinite(drv.stats.clock_offset) and any(c == b"TM1" for c in emu.log)
    # stamps follow the sensor's timestamps (25 ms apart), not the arrival times: between changes
    # of the filter's least-delayed sample they step by exactly 25 ms. Scans that a stall made
    # late keep their timestamps; a lost scan must be one the emulator skipped or the driver
    # dropped, and counted.
    last = outs[-40:]
    ts = np.diff([o.sensor_time for o in last])
    d = np.diff([o.stamp for o in last])
    assert (ts % 25 == 0).all() and (ts > 0).all(), ts
    assert (ts // 25 - 1).sum() <= emu.scans_skipped + drv.stats.dropped, ts
    assert (d > 0).all()
    assert np.median(d - ts / 1000.0) == pytest.approx(0.0, abs=1e-6)
    assert all(
        o.stamp - 0.5 < o.receive_time for o in outs[-40:]
    )  # time_offset added; never after reception


class _TcpDevice:
    """The emulator behind a TCP socket (a serial-to-Ethernet bridge), for socket:// URLs."""

    def __init__(self, emu):
        import socket
        import threading

        self.emu = emu
        self.srv = socket.socket()
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.srv.settimeout(0.1)
        self.port = self.srv.getsockname()[1]
        self.stop = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        import select
        import socket

        conn = None
        while not self.stop.is_set() and conn is None:
            try:
                conn, _ = self.srv.accept()
            except socket.timeout:
                pass
        if conn is None:
            return
        conn.settimeout(1.0)
        with conn:
            while not self.stop.is_set():
                r, _, _ = select.select([conn], [], [], 0.002)
                now = time.monotonic()
                out = b""
                if r:
                    data = conn.recv(4096)
                    if not data:
                        return
                    out += self.emu.handle(data, now)
                out += self.emu.tick(now)
                if out:
                    conn.sendall(out)

    def close(self):
        self.stop.set()
        self.th.join(2.0)
        self.srv.close()


def test_driver_over_a_socket_url():
    emu = ScipEmulator(plate_scan_source(PLATE))
    tcp = _TcpDevice(emu)
    io = {}

    def until(d, o):
        if d.client is not None:
            io.update(reads=d.client.reads, bytes=d.client.bytes_in)
        return len(o) >= 20

    try:
        drv, outs = _run_driver(emu, f"socket://127.0.0.1:{tcp.port}", until)
    finally:
        tcp.close()
    # whole chunks per read, not byte by byte (pyserial's socket in_waiting is only 0 or 1)
    assert io["bytes"] / io["reads"] > 200, io
    want = plate_scan_source(PLATE)(0.0)[44:726] / 1000.0
    hit = want >= 0.02
    np.testing.assert_allclose(outs[-1].ranges[hit], want[hit], rtol=1e-6)
    assert drv.stats.dropped == 0


class _NoiseDevice:
    """A device at the wrong baud rate: line noise in reply to everything, and on its own."""

    def __init__(self):
        self.rng = np.random.default_rng(5)

    def handle(self, data, now):
        return self.rng.integers(0, 256, 3 * len(data), dtype=np.uint8).tobytes()

    def tick(self, now):
        return self.rng.integers(0, 256, 8, dtype=np.uint8).tobytes()


def test_driver_reports_a_noisy_device_and_keeps_retrying(tmp_path):
    with PtyDevice(_NoiseDevice(), link_path=str(tmp_path / "urg")):
        drv, outs = _run_driver(
            None,
            tmp_path / "urg",
            lambda d, o: d.stats.connect_failures >= 2,
            probe_bauds=False,
            backoff_max=0.25,
        )
    assert not outs and not drv.stats.connected
    assert "NotScip2Error" in drv.stats.last_error

"""The driver core (hlrf_driver.urg.UrgDriver) against the emulated UBG-04LX-F01 on a pty, in this
process: finding a sensor at another RS-232C bit rate, bringing back a sensor left in time-adjust
mode ("0E"), and the accuracy of the stamps against the true time of each scan's first ray, with
a known sensor clock offset, skew and link delay, also through a stalled driver thread and a
step of the host clock."""

import logging
import math
import threading
import time

import numpy as np
import pytest
import serial

from hlrf_driver import scip
from hlrf_driver.urg import BAUD_RATES, UrgConfig, UrgDriver, open_port
from hlrf_geometry.geometry import PlaneModel
from hlrf_sim.pty_device import PtyDevice
from hlrf_sim.scip_emulator import ScipEmulator, plate_scan_source

PLATE = PlaneModel.paper(math.radians(10.0), 0.8)
SOURCE = plate_scan_source(PLATE)


def run_driver(
    link, until, timeout=30.0, clock=time.monotonic, publish=None, opener=open_port, **cfg
):
    """Runs UrgDriver(UrgConfig(port=link, **cfg)) in its own thread until ``until(drv, outs)``;
    the driver's clock is the pty server's (time.monotonic), so stamps compare with the
    emulator's true times."""
    outs = []
    drv = UrgDriver(UrgConfig(port=str(link), **cfg), opener=opener, clock=clock)

    def pub(o):
        outs.append(o)
        if publish is not None:
            publish(drv, o, outs)

    stop = threading.Event()
    th = threading.Thread(target=drv.run, args=(stop, pub), daemon=True)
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


def plate_ranges_match(out):
    want = SOURCE(0.0)[44:726] / 1000.0
    hit = want >= 0.02
    np.testing.assert_allclose(out.ranges[hit], want[hit], rtol=1e-6)


# -- the bit rate --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "sensor_baud, streaming",
    [(19200, True), (750000, False)],
    ids=["19200-left-streaming", "750000-last-of-the-list"],
)
def test_a_sensor_at_another_rs232_rate_is_found_by_probing(
    tmp_path, caplog, sensor_baud, streaming
):
    emu = ScipEmulator(SOURCE, rs232=True, baud=sensor_baud)
    if streaming:  # a previous session left MD running: garbage at the configured rate
        emu.handle(b"MD0044072501000\n", time.monotonic())
    seen = {}

    def until(d, o):
        if d.port is not None:
            seen["baud"] = d.port.baudrate
        return len(o) >= 5

    with PtyDevice(emu, link_path=str(tmp_path / "urg")), caplog.at_level(logging.WARNING):
        drv, outs = run_driver(tmp_path / "urg", until, baud=115200)
    assert seen["baud"] == sensor_baud and drv.stats.connects == 1
    assert emu.line_errors > 0  # the configured rate was tried first, and lost
    assert f"answered at {sensor_baud} bps, not the configured 115200" in caplog.text
    plate_ranges_match(outs[-1])


def test_without_probing_the_wrong_rate_fails_with_a_clear_error(tmp_path):
    emu = ScipEmulator(SOURCE, rs232=True, baud=19200)
    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv = UrgDriver(UrgConfig(port=str(tmp_path / "urg"), baud=115200, probe_bauds=False))
        with pytest.raises(scip.NotScip2Error) as e:
            drv.connect()
        drv.close()
    msg = str(e.value)
    assert str(tmp_path / "urg") in msg and "115200 bps" in msg and "probing is off" in msg
    assert emu.commands == 0 and emu.line_errors > 0  # nothing reached the sensor


def test_a_silent_device_names_every_rate_tried(tmp_path):
    with PtyDevice(_Silent(), link_path=str(tmp_path / "urg")):
        drv = UrgDriver(UrgConfig(port=str(tmp_path / "urg"), baud=57600, reply_timeout=0.2))
        with pytest.raises(scip.NotScip2Error) as e:
            drv.connect()
        drv.close()
    msg = str(e.value)
    for b in BAUD_RATES:
        assert f"{b}" in msg, (b, msg)


class _Silent:
    def handle(self, data, now):
        return b""

    def tick(self, now):
        return b""


class _RefusesRates:
    """A serial port (adapter) that cannot be set to some rates."""

    def __init__(self, port, refused):
        object.__setattr__(self, "_port", port)
        object.__setattr__(self, "_refused", refused)

    def __getattr__(self, name):
        return getattr(self._port, name)

    def __setattr__(self, name, value):
        if name == "baudrate" and value in self._refused:
            raise serial.SerialException(f"the adapter cannot do {value} bps")
        setattr(self._port, name, value)


def test_a_rate_the_port_refuses_is_skipped_not_the_end_of_probing(tmp_path):
    emu = ScipEmulator(SOURCE, rs232=True, baud=500000)

    def opener(url, baud, timeout):
        return _RefusesRates(open_port(url, baud, timeout), {250000})

    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv, outs = run_driver(tmp_path / "urg", lambda d, o: len(o) >= 3, opener=opener)
    assert drv.stats.connects == 1
    plate_ranges_match(outs[-1])


# -- "0E": left in time-adjust mode --------------------------------------------------------------


@pytest.mark.parametrize("calibrate_time", [False, True])
def test_a_sensor_left_in_time_adjust_mode_is_brought_back(tmp_path, calibrate_time):
    # A session that died between TM0 and TM2 (during calibrate_time) leaves the sensor in
    # time-adjust mode: it refuses everything but TM with "0E". The driver's QT gets 0E, it
    # sends TM2 (as urg_library does) and connects at the first attempt.
    emu = ScipEmulator(SOURCE)
    assert emu.handle(b"TM0\n", time.monotonic()) == b"TM0\n00P\n\n" and emu.tm_mode
    with PtyDevice(emu, link_path=str(tmp_path / "urg")):
        drv, outs = run_driver(
            tmp_path / "urg", lambda d, o: len(o) >= 3, calibrate_time=calibrate_time
        )
    log = list(emu.log)
    assert log[1:3] == [b"QT", b"TM2"], log[:6]
    assert drv.stats.connects == 1 and drv.stats.connect_failures == 0
    assert not emu.tm_mode
    if calibrate_time:
        assert math.isfinite(drv.stats.clock_offset)
    plate_ranges_match(outs[-1])


# -- stamps against true time --------------------------------------------------------------------

SKEW_PPM = 150.0  # the sensor's crystal runs fast
DELAY = 0.001  # s, each way (USB frames)
JITTER = 0.001  # s, + uniform(0, JITTER) each way
HOST = 0.0005  # s: the host's own scheduling of the least delayed scans (measured ~0.1 ms)
TIMER_START = (1 << 24) - 2000  # the 24-bit timer wraps 2 s into the run
LATENCY_SCANS = 40  # UrgDriver fixes the calibrated latency over the first 40 scans
SETTLE = 20  # scans after a (re)start of the filter before its envelope is laid


class StampRun:
    """The driver (calibrate_time or not) against an emulator with a known clock offset
    (TIMER_START), skew and link delay, for ``n`` scans; per scan: the stamp, the true time of
    its first ray (the emulator's record of step 0 + the first range's step), and the filter's
    state (fitted skew, restarts) when the stamp was made."""

    def __init__(self, tmp_path, n, calibrate_time, publish=None, clock=time.monotonic):
        emu = ScipEmulator(
            SOURCE,
            timer_start=TIMER_START,
            clock_skew_ppm=SKEW_PPM,
            transfer_delay=DELAY,
            transfer_jitter=JITTER,
            seed=7,
        )
        state = []

        def pub(drv, o, outs):
            state.append((drv.filter.skew, drv.filter.resets))  # as _stamp just used them
            if publish is not None:
                publish(o, outs)

        with PtyDevice(emu, link_path=str(tmp_path / "urg")):
            # angle_min 0: the first ray is step 384, 9.4 ms after step 0
            drv, outs = run_driver(
                tmp_path / "urg",
                lambda d, o: len(o) >= n,
                calibrate_time=calibrate_time,
                angle_min=0.0,
                cluster=2,
                publish=pub,
                clock=clock,
            )
        g = drv.geometry
        assert g.first_step == 384 and drv.stats.dropped == 0 and drv.stats.reconnects == 0
        self.drv, self.emu, self.outs, self.calibrated = drv, emu, outs, calibrate_time
        true_step0 = dict(emu.sent_scans)  # sensor timestamp -> true time of step 0
        self.step0 = np.array([true_step0[o.sensor_time] for o in outs])
        ray = (g.first_step + (g.cluster - 1) / 2) * emu.period / emu.params.ares
        self.first_ray = self.step0 + ray
        self.readout = (g.last_step + 1) * emu.period / emu.params.ares - ray
        self.stamps = np.array([o.stamp for o in outs])
        self.receive = np.array([o.receive_time for o in outs])
        n = len(outs)
        self.skew = np.array([k for k, _ in state[:n]])
        self.resets = np.array([r for _, r in state[:n]])

    def bound(self):
        """The stated bound of |stamp - true time of the first ray| per scan (minus the
        expected bias when not calibrated), from the filter's design and the injected link:

        * tm (calibrated): the TM1 reading happened between the send and the reception of its
          reply, so the round trip's midpoint is within rtt/2 of it (the driver takes the
          fastest of 10 round trips: stats.clock_rtt).
        * ms: TM1's reading and every scan timestamp are whole, truncated milliseconds.
        * jitter: the latency (calibrated) or the stamp (not) lies on the least delayed scan:
          of the first 40 scans for the latency, of the window for the stamp; both are within
          the injected jitter and the host's scheduling (HOST) of the link's floor.
        * skew: the offset is laid through the window's least delayed scan with the fitted
          slope (0 until 3 s of buckets), so the slope's error times that scan's age (at most
          the time since the filter started) is not corrected; when calibrated, also the true
          skew over the 40 scans that fixed the latency (slope 0 then).
        """
        k = SKEW_PPM * 1e-6
        start = np.array([self.step0[np.argmax(self.resets == r)] for r in self.resets])
        terms = {
            "tm": self.drv.stats.clock_rtt / 2 if self.calibrated else 0.0,
            "ms": 1e-3,
            "jitter": JITTER + HOST,
            "skew": np.abs(self.skew + k) * (self.step0 - start)
            + (k * LATENCY_SCANS * self.emu.period if self.calibrated else 0.0),
        }
        return sum(terms.values()), terms

    def report(self, label, err, bound, terms, checked):
        late = self.receive - self.first_ray
        print(
            f"{label}: |stamp error| max {np.abs(err[checked]).max() * 1e3:.3f} ms, median "
            f"{np.median(err[checked]) * 1e3:+.3f} ms over {np.size(err[checked])} scans; "
            f"bound {np.min(bound) * 1e3:.3f}..{np.max(bound) * 1e3:.3f} ms = "
            + " + ".join(f"{k} {np.max(v) * 1e3:.3f}" for k, v in terms.items())
            + f"; reception - first ray: median {np.median(late) * 1e3:.3f} ms, "
            f"max {np.max(late) * 1e3:.3f} ms"
        )


def test_calibrated_stamps_are_within_the_bound_of_the_true_first_ray_time(tmp_path):
    r = StampRun(tmp_path, 240, True)
    bound, terms = r.bound()
    err = r.stamps - r.first_ray
    every = np.arange(err.size)
    r.report("calibrate_time", err, bound, terms, every)
    assert (np.abs(err) <= bound).all()
    assert (r.resets == r.resets[0]).all()  # the timer wrap did not restart the filter
    assert np.std(err) < np.std(r.receive - r.first_ray) / 2  # de-jittered
    assert (np.diff(r.stamps) > 0).all()


def test_uncalibrated_stamps_are_late_by_the_read_out_and_the_link_delay(tmp_path):
    # docs/driver_urg.md: without calibrate_time the stamp is the filtered reception time,
    # later than the first ray by the sensor's read-out (known from PP) and the link's delay.
    # The envelope is the least delayed of the scans so far: the first SETTLE scans after the
    # start carry the delay of the few seen, and are only checked to be no later than their
    # reception.
    r = StampRun(tmp_path, 120, False)
    bound, terms = r.bound()
    err = r.stamps - r.first_ray - (r.readout + DELAY)
    settled = np.arange(SETTLE, err.size)
    r.report(
        f"uncalibrated, minus read-out {r.readout * 1e3:.3f} ms + delay",
        err,
        bound,
        terms,
        settled,
    )
    assert (np.abs(err[settled]) <= bound[settled]).all()
    assert (r.stamps <= r.receive).all()


def test_stamps_stay_on_the_envelope_through_a_stalled_driver_thread(tmp_path):
    # The driver's thread stalls for 0.8 s (a slow publish, a starved GIL): the scans measured
    # meanwhile are read in a burst, late by up to 0.8 s. Their stamps must stay within the
    # bound of their true times (not become the late reception times) and keep increasing.
    def publish(o, outs):
        if len(outs) == 80:
            time.sleep(0.8)

    r = StampRun(tmp_path, 200, True, publish)
    assert (r.receive - r.first_ray).max() > 0.7  # the stall happened
    bound, terms = r.bound()
    err = r.stamps - r.first_ray
    r.report("calibrate_time, 0.8 s stall", err, bound, terms, np.arange(err.size))
    assert (np.abs(err) <= bound).all()
    assert (np.diff(r.stamps) > 0).all()
    assert (r.resets == r.resets[0]).all()  # a stall is no clock jump


def test_calibrated_stamps_follow_a_step_back_of_the_host_clock(tmp_path):
    # The host clock (ROS time is wall time) steps back 5 s after 50 scans (NTP; before the
    # sensor timer's wrap at 2 s): stamps must follow the new clock. The calibrated offset no
    # longer holds; the latency, a duration of the link, does. The filter restarts after three
    # scans that came earlier than any delay allows; those and the next SETTLE (a new
    # envelope) are checked only to be no later than their reception.
    shift = [0.0]

    def clock():
        return time.monotonic() + shift[0]

    def publish(o, outs):
        if len(outs) == 50:
            shift[0] = -5.0

    r = StampRun(tmp_path, 200, True, publish, clock)
    r.first_ray[50:] -= 5.0  # in the host's clock
    bound, terms = r.bound()
    err = r.stamps - r.first_ray
    settled = np.r_[0:50, 53 + SETTLE : err.size]
    r.report("calibrate_time, host clock -5 s", err, bound, terms, settled)
    assert r.resets[-1] == r.resets[0] + 1 and (r.resets[53:] == r.resets[-1]).all()
    assert (np.abs(err[settled]) <= bound[settled]).all()
    assert (r.stamps <= r.receive).all()

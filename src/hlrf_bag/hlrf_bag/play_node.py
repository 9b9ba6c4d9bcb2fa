"""``hlrf_bag play``: a node that publishes a bag's messages as raw CDR at their recorded timing
(thin: timing and QoS are hlrf_bag.playback).

One publisher per topic with the recorded QoS; ``/clock`` (rosgraph_msgs/Clock) with
``clock_rate`` > 0. The replay runs in a thread of its own that only sleeps and publishes
(``Publisher.publish`` of ``bytes``; rclpy's publish is thread-safe, and the node has no
callbacks of its own for the executor to serve). When the bag is done (and not looping) the
node stops itself through the life cycle's own SIGINT path, so it exits 0 like on Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from hlrf_common.node_main import HlrfNode

from .errors import UnknownTypeError
from .playback import Schedule, playback_qos
from .record_node import message_class

PUBLISHER_DEPTH = 1000
# At the end of a play, how long the reliable publishers may wait for every subscriber to
# acknowledge what was sent (s): the process exits next, and samples still in flight (the tail of
# a --rate 0 replay) would be lost with it (rosbag2's --wait-for-all-acked does the same).
ACK_WAIT = 5.0


def qos_to_rclpy(q) -> QoSProfile:
    def dur(ns):
        return Duration(nanoseconds=ns) if ns < 2**63 - 1 else Duration(nanoseconds=0)

    out = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(int(q.depth), 1),
        reliability=ReliabilityPolicy(q.reliability),
        durability=DurabilityPolicy(q.durability),
    )
    # Infinite deadlines/lifespans stay at rclpy's default (0 = unset, i.e. infinite).
    if q.deadline_ns < 2**63 - 1:
        out.deadline = dur(q.deadline_ns)
    if q.lifespan_ns < 2**63 - 1:
        out.lifespan = dur(q.lifespan_ns)
    return out


class Player(HlrfNode):
    def __init__(
        self,
        bag,
        messages,
        t0_ns: int,
        rate: float = 1.0,
        loop: bool = False,
        clock_rate: float = 0.0,
        delay: float = 0.0,
        node_name: str = "hlrf_bag_play",
        rename=None,
    ):
        """``rename(topic) -> topic``: the name each recorded topic is played on (hlrf_bag play
        --namespace), default the recorded one."""
        super().__init__(node_name)
        log = self.get_logger()
        self.bag = bag
        self.schedule = Schedule(t0_ns, float(rate))
        self.loop, self.delay, self.clock_rate = loop, float(delay), float(clock_rate)
        self._pubs = {}
        for name in sorted({m.topic for m in messages}):
            info = bag.topics[name]
            try:
                cls = message_class(info.type)
            except UnknownTypeError as e:
                log.warning(f"not playing {name}: {e}")
                continue
            qos = qos_to_rclpy(playback_qos(info.offered_qos_profiles))
            # A deep history: a reliable subscriber that falls behind a fast replay (--rate 0)
            # catches up instead of losing what the keep-last history overwrote.
            if qos.durability == DurabilityPolicy.VOLATILE:
                qos.depth = max(qos.depth, PUBLISHER_DEPTH)
                if float(rate) == 0.0 and qos.reliability == ReliabilityPolicy.RELIABLE:
                    # As fast as the subscribers take it: with the whole history kept, a
                    # publish waits for acknowledgements instead of overwriting samples a
                    # reliable subscriber has not received yet.
                    qos.history = HistoryPolicy.KEEP_ALL
            out = rename(name) if rename is not None else name
            self._pubs[name] = self.create_publisher(cls, out, qos)
        self.messages = [m for m in messages if m.topic in self._pubs]
        self._clock = (
            self.create_publisher(
                Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
            )
            if self.clock_rate > 0
            else None
        )
        self._stop = threading.Event()
        self.played = 0
        self.played_bytes = 0
        self.elapsed = 0.0
        self.error = None
        self._thread = threading.Thread(target=self._run, name="hlrf_bag-play", daemon=True)
        self._thread.start()
        log.info(
            f"playing {len(self.messages)} messages on {len(self._pubs)} topics of {bag.path} "
            f"at rate {rate:g}" + (f", /clock at {clock_rate:g} Hz" if self._clock else "")
        )

    def _publish_clock(self, ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(ns), 1_000_000_000)
        self._clock.publish(msg)

    def _wait(self, until: float, bag_ns_at) -> bool:
        """Sleeps until monotonic ``until``, publishing /clock meanwhile; False if stopped."""
        period = 1.0 / self.clock_rate if self._clock else None
        while True:
            now = time.monotonic()
            if self._stop.is_set():
                return False
            if now >= until:
                return True
            step = until - now
            if period is not None:
                self._publish_clock(bag_ns_at(now))
                step = min(step, period)
            self._stop.wait(step)

    def _run(self):
        try:
            while not self._stop.is_set():
                self._play_once()
                if not self.loop or not self.messages:
                    break
        except Exception as e:  # noqa: BLE001 - reported, and the node stops
            self.error = f"{type(e).__name__}: {e}"
        if not self._stop.is_set():
            self._wait_for_acks()
            os.kill(os.getpid(), signal.SIGINT)  # done: the life cycle's own clean stop

    def _wait_for_acks(self) -> None:
        deadline = time.monotonic() + ACK_WAIT
        for name, pub in self._pubs.items():
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(seconds=left)):
                self.get_logger().warning(
                    f"{name}: not every subscriber acknowledged the last messages within "
                    f"{ACK_WAIT:g} s (a slow or gone reliable subscriber)"
                )

    def _play_once(self):
        sched = self.schedule
        t_start = time.monotonic()
        if self.delay > 0 and not self._wait(t_start + self.delay, lambda _now: sched.t0_ns):
            return
        t0 = time.monotonic()
        last_clock = None
        pubs = self._pubs
        clock = self._clock
        min_clock_step = int(1e9 / self.clock_rate) if clock else 0
        try:  # (an interrupted play counts its time too)
            for m in self.messages:
                if sched.rate > 0:
                    due = t0 + sched.due(m.log_time)
                    if due > time.monotonic() and not self._wait(
                        due, lambda now: sched.bag_time(now - t0)
                    ):
                        return
                elif self._stop.is_set():
                    return
                if clock is not None and (
                    last_clock is None or m.log_time - last_clock >= min_clock_step
                ):
                    self._publish_clock(m.log_time)
                    last_clock = m.log_time
                data = bytes(m.data)
                pubs[m.topic].publish(data)
                self.played += 1
                self.played_bytes += len(data)
        finally:
            self.elapsed += time.monotonic() - t0

    def on_stop(self):
        self._stop.set()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        mb = self.played_bytes / 1e6
        rates = (
            f" ({self.played / self.elapsed:.0f} msg/s, {mb / self.elapsed:.2f} MB/s)"
            if self.elapsed > 0 and self.played
            else ""
        )
        print(
            f"[hlrf_bag play] played {self.played} messages ({mb:.3f} MB) of {self.bag.path} "
            f"in {self.elapsed:.3f} s{rates}",
            file=sys.stderr,
            flush=True,
        )
        if self.error:
            print(f"[hlrf_bag play] stopped: {self.error}", file=sys.stderr, flush=True)

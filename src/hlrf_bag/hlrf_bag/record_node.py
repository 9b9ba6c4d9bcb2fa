"""``hlrf_bag record``: a node that records topics as raw CDR into a rosbag2 MCAP bag (thin: the
bag is hlrf_bag.bag.BagWriter).

Every ``discovery_period`` s it looks at the graph; a wanted topic with at least one publisher
is subscribed (raw: the CDR bytes are written as they arrive, never deserialized) with a QoS
that matches all its publishers (reliable if they all are, transient-local if they all are, so
a latched /sim/plane is received), and the QoS each publisher offered is recorded. A topic that
appears later is picked up at the next look. The open chunk is written out every
``chunk_interval`` s (and at ``chunk_size`` bytes), so a recorder that is killed loses at most
that much. SIGINT/SIGTERM (hlrf_common's life cycle) close the bag: last chunk, MCAP summary,
metadata.yaml. The receive time on the node's clock is each message's log time.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hlrf_common.node_main import HlrfNode

from .bag import BagWriter
from .errors import BagError, UnknownTypeError
from .metadata import QosProfile
from .types import base_store

SUBSCRIPTION_DEPTH = 200  # keep-last depth of the recorder's subscriptions


def message_class(typename: str):
    """The Python class of a ROS type name (``pkg/msg/Name``, ``pkg/action/Name_Part``)."""
    try:
        pkg, kind, name = typename.split("/")
    except ValueError:
        raise UnknownTypeError(f"{typename!r} is not a ROS 2 type name (pkg/msg/Name)") from None
    try:
        mod = importlib.import_module(f"{pkg}.{kind}")
    except ImportError:
        raise UnknownTypeError(f"{typename}: its Python package {pkg} is not installed") from None
    if hasattr(mod, name):
        return getattr(mod, name)
    base, _, part = name.partition("_")
    cls = getattr(mod, base, None)
    if cls is not None and part:
        for holder in (cls, getattr(cls, "Impl", None)):
            if holder is not None and hasattr(holder, part):
                return getattr(holder, part)
    raise UnknownTypeError(f"{typename}: no such class in {pkg}.{kind}")


def qos_from_rclpy(q) -> QosProfile:
    return QosProfile(
        history=int(q.history),
        depth=int(q.depth),
        reliability=int(q.reliability),
        durability=int(q.durability),
        deadline_ns=int(q.deadline.nanoseconds),
        lifespan_ns=int(q.lifespan.nanoseconds),
        liveliness=int(q.liveliness),
        liveliness_lease_duration_ns=int(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def request_qos(offered) -> QoSProfile:
    """A subscription QoS every offer in ``offered`` (rclpy QoS profiles) is compatible with."""
    reliable = all(int(q.reliability) == int(ReliabilityPolicy.RELIABLE) for q in offered)
    latched = all(int(q.durability) == int(DurabilityPolicy.TRANSIENT_LOCAL) for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class Recorder(HlrfNode):
    def __init__(
        self,
        out_dir,
        topics=None,
        chunk_size: int = 256 * 1024,
        chunk_interval: float = 1.0,
        compression: str = "zstd",
        duration: float = 0.0,
        discovery_period: float = 0.5,
        node_name: str = "hlrf_bag_record",
    ):
        super().__init__(node_name)
        self.wanted = None if topics is None else set(topics)
        self.writer = BagWriter(out_dir, chunk_size=chunk_size, compression=compression)
        self.out_dir = out_dir
        self.chunk_interval = float(chunk_interval)
        self._subs = {}
        self._refused = set()
        self._closed = False
        self._stopping = False
        self._discover()
        self.create_timer(discovery_period, self._discover)
        self.create_timer(max(min(self.chunk_interval, 1.0) / 4.0, 0.02), self._flush)
        if duration > 0:
            self._stop_timer = self.create_timer(duration, self._finish)
        self.get_logger().info(
            f"recording to {out_dir}: "
            + ("every topic" if self.wanted is None else ", ".join(sorted(self.wanted)))
        )

    def _finish(self):
        self.destroy_timer(self._stop_timer)
        os.kill(os.getpid(), signal.SIGINT)  # the life cycle's own clean stop

    def _discover(self):
        if self._closed or self._stopping:  # (on_stop dropped the subscriptions)
            return
        log = self.get_logger()
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._refused:
                continue
            if self.wanted is not None and name not in self.wanted:
                continue
            if self.wanted is None and name in ("/rosout", "/parameter_events"):
                continue
            infos = self.get_publishers_info_by_topic(name)
            infos = [i for i in infos if i.node_name != self.get_name()]
            if not infos:
                continue
            typename = types[0]
            if len(types) > 1:
                log.warning(f"{name} has several types {types}: recording {typename}")
            try:
                cls = message_class(typename)
                if typename not in base_store().fielddefs:
                    raise UnknownTypeError(f"no definition of {typename} to write into the bag")
                offered = [qos_from_rclpy(i.qos_profile) for i in infos]
                self.writer.add_topic(name, typename, offered)
            except (UnknownTypeError, BagError) as e:
                log.warning(f"not recording {name}: {e}")
                self._refused.add(name)
                continue
            self._subs[name] = self.create_subscription(
                cls,
                name,
                lambda data, topic=name: self._on_message(topic, data),
                request_qos([i.qos_profile for i in infos]),
                raw=True,
            )
            log.info(f"subscribed to {name} ({typename}, {len(infos)} publisher(s))")

    def _on_message(self, topic, data):
        if self._closed:
            return
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def _flush(self):
        if not self._closed:
            self.writer.flush_chunk(older_than=self.chunk_interval)

    def on_stop(self):
        self._stopping = True
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs = {}

    def close(self):
        if self._closed:
            return
        self._closed = True
        meta = self.writer.close()
        per = ", ".join(f"{t.name} {t.message_count}" for t in meta.topics)
        print(
            f"[hlrf_bag record] closed {self.out_dir}: {meta.message_count} messages "
            f"({per or 'no topics'})",
            file=sys.stderr,
            flush=True,
        )

"""rosbag2's ``metadata.yaml``: written in version 9 (what rosbag2 Jazzy writes and reads), read in
any version 1-9. Pure Python (PyYAML), no rclpy.

Version 9 as rosbag2 Jazzy's ``rosbag2_storage/yaml.hpp`` and ``qos.cpp`` encode and decode it::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration: {nanoseconds: N}
      starting_time: {nanoseconds_since_epoch: N}
      message_count: N
      topics_with_message_count:
        - topic_metadata:
            name: /scan
            type: sensor_msgs/msg/LaserScan
            serialization_format: cdr
            offered_qos_profiles:        # v9: a YAML sequence (v4-v8: one string of YAML)
              - history: unknown         # v9: names (keep_last, ...), v8: the rmw integers
                depth: 0
                reliability: reliable
                durability: volatile
                deadline: {sec: 9223372036, nsec: 854775807}
                lifespan: {sec: 9223372036, nsec: 854775807}
                liveliness: automatic
                liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
                avoid_ros_namespace_conventions: false
            type_description_hash: RIHS01_...
          message_count: N
      compression_format: ""
      compression_mode: ""
      relative_file_paths: [NAME.mcap]
      files:
        - {path: NAME.mcap, starting_time: {nanoseconds_since_epoch: N},
           duration: {nanoseconds: N}, message_count: N}
      custom_data: {...}
      ros_distro: jazzy

The QoS each topic's publishers offered (as the graph reported them when recording started) is
a :class:`QosProfile`; :meth:`QosProfile.to_rosbags` gives the rosbags object the writer wants.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .errors import MetadataError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when available


def _load(text: str):
    """Untrusted YAML (libyaml's safe parser): anchors and aliases refused (alias bombs)."""
    from hlrf_common.safe_yaml import has_aliases

    if has_aliases(text):
        raise yaml.YAMLError("YAML anchors and aliases are not allowed here")
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader


VERSION = 9
NS = 1_000_000_000
INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE: {sec: 9223372036, nsec: 854775807}

# rmw enum values (rclpy's QoS policies and rosbags' Qos enums use the same numbers) and the
# names rosbag2 Jazzy writes for them (rmw_qos_*_policy_to_str, "unknown" for UNKNOWN).
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {
    0: "system_default",
    1: "reliable",
    2: "best_effort",
    3: "unknown",
    4: "best_available",
}
DURABILITY = {
    0: "system_default",
    1: "transient_local",
    2: "volatile",
    3: "unknown",
    4: "best_available",
}
LIVELINESS = {
    0: "system_default",
    1: "automatic",
    2: "manual_by_node",
    3: "manual_by_topic",
    4: "unknown",
    5: "best_available",
}


def _time(ns: int) -> dict:
    ns = int(ns)
    return {"sec": ns // NS, "nsec": ns % NS}


def _ns(d, where: str) -> int:
    try:
        return int(d["sec"]) * NS + int(d["nsec"])
    except (KeyError, TypeError, ValueError):
        raise MetadataError(f"{where} must be {{sec, nsec}}, got {d!r}") from None


def _policy(value, names: dict, where: str) -> int:
    if isinstance(value, bool):
        raise MetadataError(f"{where}: {value!r} is not a QoS policy")
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        for k, v in names.items():
            if v == value.lower():
                return k
    raise MetadataError(f"{where}: unknown QoS policy value {value!r}")


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile (rmw enum values, durations in ns)."""

    history: int = 3
    depth: int = 0
    reliability: int = 1
    durability: int = 2
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: int = 1
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_v9(self) -> dict:
        return {
            "history": HISTORY.get(self.history, "unknown"),
            "depth": int(self.depth),
            "reliability": RELIABILITY.get(self.reliability, "unknown"),
            "durability": DURABILITY.get(self.durability, "unknown"),
            "deadline": _time(self.deadline_ns),
            "lifespan": _time(self.lifespan_ns),
            "liveliness": LIVELINESS.get(self.liveliness, "unknown"),
            "liveliness_lease_duration": _time(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, d, where: str = "offered_qos_profiles") -> "QosProfile":
        if not isinstance(d, dict):
            raise MetadataError(f"{where}: a QoS profile must be a mapping, got {d!r}")
        try:
            return cls(
                history=_policy(d["history"], HISTORY, f"{where}.history"),
                depth=int(d["depth"]),
                reliability=_policy(d["reliability"], RELIABILITY, f"{where}.reliability"),
                durability=_policy(d["durability"], DURABILITY, f"{where}.durability"),
                deadline_ns=_ns(d["deadline"], f"{where}.deadline"),
                lifespan_ns=_ns(d["lifespan"], f"{where}.lifespan"),
                liveliness=_policy(d["liveliness"], LIVELINESS, f"{where}.liveliness"),
                liveliness_lease_duration_ns=_ns(
                    d["liveliness_lease_duration"], f"{where}.liveliness_lease_duration"
                ),
                avoid_ros_namespace_conventions=bool(d["avoid_ros_namespace_conventions"]),
            )
        except KeyError as e:
            raise MetadataError(f"{where}: a QoS profile needs {e.args[0]!r}") from None
        except (TypeError, ValueError) as e:
            raise MetadataError(f"{where}: {e}") from None

    def to_rosbags(self):
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        def t(ns):
            d = _time(ns)
            return QosTime(d["sec"], d["nsec"])

        return Qos(
            QosHistory(self.history),
            int(self.depth),
            QosReliability(self.reliability),
            QosDurability(self.durability),
            t(self.deadline_ns),
            t(self.lifespan_ns),
            QosLiveliness(self.liveliness),
            t(self.liveliness_lease_duration_ns),
            bool(self.avoid_ros_namespace_conventions),
        )


def parse_qos_profiles(value, where: str = "offered_qos_profiles") -> list[QosProfile]:
    """v9's sequence, v4-v8's YAML string (possibly empty), or nothing."""
    if value is None or value == "" or value == []:
        return []
    if isinstance(value, str):
        try:
            value = _load(value)
        except yaml.YAMLError as e:
            raise MetadataError(f"{where}: not YAML: {str(e)[:120]}") from None
        if value is None:
            return []
    if not isinstance(value, list):
        raise MetadataError(
            f"{where}: expected a list of QoS profiles, got {type(value).__name__}"
        )
    return [QosProfile.from_dict(d, f"{where}[{i}]") for i, d in enumerate(value)]


def dump_qos_profiles(profiles) -> str:
    """The YAML string of a profile list (MCAP channel metadata, rosbag2's ``offered_qos_profiles``
    user data), v9 names."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_v9() for p in profiles], sort_keys=False).strip()


@dataclass
class TopicMeta:
    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list = field(default_factory=list)  # QosProfile
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class BagMetadata:
    version: int
    storage_identifier: str
    duration_ns: int
    starting_time_ns: int
    message_count: int
    topics: list  # TopicMeta
    relative_file_paths: list
    files: list = field(default_factory=list)  # dicts: path, starting_time_ns, duration_ns, ...
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: dict = field(default_factory=dict)
    ros_distro: str = ""

    def topic(self, name: str) -> TopicMeta | None:
        return next((t for t in self.topics if t.name == name), None)


def to_yaml_dict(meta: BagMetadata) -> dict:
    """The version-9 document (the key order rosbag2 Jazzy writes)."""
    return {
        "rosbag2_bagfile_information": {
            "version": VERSION,
            "storage_identifier": meta.storage_identifier,
            "duration": {"nanoseconds": int(meta.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(meta.starting_time_ns)},
            "message_count": int(meta.message_count),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": [q.to_v9() for q in t.offered_qos_profiles],
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": int(t.message_count),
                }
                for t in meta.topics
            ],
            "compression_format": meta.compression_format,
            "compression_mode": meta.compression_mode,
            "relative_file_paths": list(meta.relative_file_paths),
            "files": [
                {
                    "path": f["path"],
                    "starting_time": {"nanoseconds_since_epoch": int(f["starting_time_ns"])},
                    "duration": {"nanoseconds": int(f["duration_ns"])},
                    "message_count": int(f["message_count"]),
                }
                for f in meta.files
            ],
            "custom_data": dict(meta.custom_data),
            "ros_distro": meta.ros_distro or os.environ.get("ROS_DISTRO", "") or "jazzy",
        }
    }


def dump(meta: BagMetadata) -> str:
    return yaml.safe_dump(to_yaml_dict(meta), sort_keys=False, default_flow_style=False)


def write(bag_dir, meta: BagMetadata) -> Path:
    """Writes ``bag_dir/metadata.yaml`` atomically (a temporary file renamed over it)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(dump(meta), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _get(d: dict, key: str, where: str, kind=None):
    if not isinstance(d, dict) or key not in d:
        raise MetadataError(f"{where} has no {key!r}")
    v = d[key]
    if kind is not None and not isinstance(v, kind):
        raise MetadataError(f"{where}.{key} must be {kind.__name__}, got {v!r}")
    return v


def _int(v, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise MetadataError(f"{where} must be an integer, got {v!r}")
    return v


MAX_METADATA_BYTES = 16 << 20  # a metadata.yaml of thousands of topics is well under 1 MiB


def parse(text: str, where: str = "metadata.yaml") -> BagMetadata:
    """A metadata document of any version 1-9, normalized; MetadataError names the bad field.
    Untrusted: anchors and aliases are refused (an alias bomb made ``info`` print 722 MB)."""
    from hlrf_common.safe_yaml import short

    try:
        doc = _load(text)
    except yaml.YAMLError as e:
        raise MetadataError(f"{where}: not YAML: {short(e, 120)}") from None
    info = _get(doc, "rosbag2_bagfile_information", where, dict)
    w = f"{where}: rosbag2_bagfile_information"
    version = _int(_get(info, "version", w), f"{w}.version")
    if not 1 <= version <= VERSION:
        raise MetadataError(f"{w}.version {version} is not one this tool reads (1..{VERSION})")
    storage = _get(info, "storage_identifier", w, str)
    duration = _int(_get(_get(info, "duration", w, dict), "nanoseconds", w + ".duration"), w)
    st = _get(info, "starting_time", w, dict)
    start = _int(_get(st, "nanoseconds_since_epoch", w + ".starting_time"), w)
    count = _int(_get(info, "message_count", w), f"{w}.message_count")
    topics = []
    for i, t in enumerate(_get(info, "topics_with_message_count", w, list) or []):
        tw = f"{w}.topics_with_message_count[{i}]"
        tm = _get(t, "topic_metadata", tw, dict)
        tmw = tw + ".topic_metadata"
        qos = []
        if version >= 4:
            qos = parse_qos_profiles(tm.get("offered_qos_profiles"), tmw + ".offered_qos_profiles")
        topics.append(
            TopicMeta(
                name=_get(tm, "name", tmw, str),
                type=_get(tm, "type", tmw, str),
                serialization_format=_get(tm, "serialization_format", tmw, str),
                offered_qos_profiles=qos,
                type_description_hash=str(tm.get("type_description_hash") or ""),
                message_count=_int(_get(t, "message_count", tw), tw + ".message_count"),
            )
        )
    paths = _get(info, "relative_file_paths", w, list)
    for rp in paths:
        _inside_bag(str(rp), f"{w}.relative_file_paths")
    files = []
    for i, f in enumerate(info.get("files") or []):
        fw = f"{w}.files[{i}]"
        files.append(
            {
                "path": _inside_bag(_get(f, "path", fw, str), fw + ".path"),
                "starting_time_ns": _int(
                    _get(_get(f, "starting_time", fw, dict), "nanoseconds_since_epoch", fw), fw
                ),
                "duration_ns": _int(_get(_get(f, "duration", fw, dict), "nanoseconds", fw), fw),
                "message_count": _int(_get(f, "message_count", fw), fw + ".message_count"),
            }
        )
    return BagMetadata(
        version=version,
        storage_identifier=storage,
        duration_ns=duration,
        starting_time_ns=start,
        message_count=count,
        topics=topics,
        relative_file_paths=[str(p) for p in paths],
        files=files,
        compression_format=str(info.get("compression_format") or ""),
        compression_mode=str(info.get("compression_mode") or ""),
        custom_data=dict(info.get("custom_data") or {}),
        ros_distro=str(info.get("ros_distro") or ""),
    )


def _inside_bag(rel: str, where: str) -> str:
    """A storage file's path as metadata names it: relative, inside the bag directory (no
    "..", no absolute path). ``recover --force`` once rewrote ../victim_dir/precious.mcap."""
    p = Path(rel)
    if not rel or p.is_absolute() or ".." in p.parts:
        raise MetadataError(
            f"{where}: {rel!r} is not a file inside the bag directory (a relative path without "
            "'..')"
        )
    return rel


def read(bag_dir) -> BagMetadata | None:
    """``bag_dir/metadata.yaml`` parsed (at most MAX_METADATA_BYTES), or None when there is
    none."""
    from hlrf_common.safe_yaml import YamlInputError, read_bounded

    path = Path(bag_dir) / "metadata.yaml"
    if not path.exists():
        return None
    try:
        text = read_bounded(path, MAX_METADATA_BYTES)
    except YamlInputError as e:
        raise MetadataError(f"cannot read {e}") from None
    return parse(text, str(path))


def embedded_distro(serialized: str) -> str:
    """ros_distro of the metadata rosbag2 embeds in an MCAP file ("" if it says none)."""
    try:
        doc = _load(serialized)
    except yaml.YAMLError:
        return ""
    return str(doc.get("ros_distro") or "") if isinstance(doc, dict) else ""

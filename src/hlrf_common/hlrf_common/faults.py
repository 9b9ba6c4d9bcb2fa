"""Fault injection for tests, off unless its environment variable is set.

``HLRF_FAULT_BLOCK_PUBLISH="TOPIC=SECONDS@EVERY[,TOPIC=...]"``: one publish on TOPIC (the name
a node passes to :func:`publish_blocker`) every EVERY s holds the GIL for SECONDS s, as a Fast
DDS write that blocks inside rclpy's ``publish`` does (rclpy keeps the GIL there): every Python
thread of the process stops. ``ctypes.PyDLL`` calls keep the GIL, so ``usleep`` through it
stops the process the way the real fault did (docs/dds.md).

    block = publish_blocker("joint_states")   # None when the variable does not name it
    if block: block()                         # before publisher.publish(msg)
"""

from __future__ import annotations

import os
import time
from typing import Callable, Optional

ENV = "HLRF_FAULT_BLOCK_PUBLISH"


def _parse(text: str) -> dict[str, tuple[float, float]]:
    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        try:
            topic, spec = item.split("=", 1)
            seconds, every = spec.split("@", 1)
            out[topic.strip()] = (float(seconds), float(every))
        except ValueError:
            raise ValueError(f"{ENV}: {item!r} is not TOPIC=SECONDS@EVERY") from None
    return out


def publish_blocker(topic: str, environ=None) -> Optional[Callable[[], None]]:
    """A callable that holds the GIL for the configured time on one call every EVERY s (None
    when ``HLRF_FAULT_BLOCK_PUBLISH`` does not name ``topic``)."""
    spec = _parse((environ if environ is not None else os.environ).get(ENV, "")).get(topic)
    if spec is None:
        return None
    import ctypes

    usleep = ctypes.PyDLL(None).usleep  # PyDLL: the call keeps the GIL
    seconds, every = spec
    state = {"next": time.monotonic() + every}

    def block() -> None:
        now = time.monotonic()
        if now >= state["next"]:
            state["next"] = now + every
            usleep(int(seconds * 1e6))

    return block

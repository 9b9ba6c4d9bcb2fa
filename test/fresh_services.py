"""Calls to services the moment they are discovered, each on a fresh participant: what a cell
controller does right after a driver (re)starts, and where rmw_fastrtps used to drop responses
("client will not receive response", ros2/ros2#1253). Used by test_dds.py and bench_stalls.py.

A server process (plain rclpy) creates a new context (a new DDS participant) with a node serving
std_srvs/Trigger ``probe_N``, answers one call, then makes the next (keeping the last five
alive, so no response is cut off by a destroyed writer). The client creates a new client for
each, waits until it is ready, calls at once and waits ``timeout`` s for the response.
"""

from __future__ import annotations

import statistics
import time

SERVER = """
import threading, rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
live, nxt = [], threading.Event()
def make(n):
    ctx = Context(); rclpy.init(context=ctx)
    node = rclpy.create_node(f"probe_server_{n}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx); ex.add_node(node)
    def cb(req, resp):
        resp.success, resp.message = True, str(n)
        print(f"served {n}", flush=True)
        nxt.set()
        return resp
    node.create_service(Trigger, f"probe_{n}", cb)
    threading.Thread(target=ex.spin, daemon=True).start()
    live.append((ctx, node, ex))
    if len(live) > 5:
        c, nd, e = live.pop(0); e.shutdown(); nd.destroy_node(); c.try_shutdown()
n = 0
while True:
    make(n); n += 1
    nxt.wait(); nxt.clear()
"""


def probe(procs, ros, count: int, timeout: float = 3.0, progress=None) -> dict:
    """``count`` calls; returns {"lost": [N, ...], "waits": [s, ...], "served": {N, ...}}."""
    from std_srvs.srv import Trigger

    from hlrf_common.client import ClientTimeout

    server = procs.python("-c", SERVER, name="probe_server")
    lost, waits = [], []
    for i in range(count):
        cli = ros.in_executor(lambda i=i: ros.node.create_client(Trigger, f"probe_{i}"))
        t0 = time.monotonic()
        try:
            ros.ec.wait_ready(cli, 30.0, f"probe_{i}")
            waits.append(time.monotonic() - t0)
            r = ros.call(cli, Trigger.Request(), timeout=timeout)
            assert r.message == str(i), (r.message, i)
        except ClientTimeout:
            lost.append(i)
        finally:
            ros.in_executor(lambda cli=cli: ros.node.destroy_client(cli))
        assert server.alive(), procs.logs()
        if progress is not None:
            progress(i, lost)
    served = {int(ln.split()[1]) for ln in server.output().splitlines() if ln.startswith("served")}
    return {"lost": lost, "waits": waits, "served": served}


def summary(r: dict) -> str:
    w, lost = r["waits"], r["lost"]
    text = f"{len(lost)} lost of {len(w)}"  # every probe that became ready has a wait
    if lost:
        text += f" ({[i for i in lost if i in r['served']]} served: responses lost)"
    if w:
        med, top = statistics.median(w) * 1000, max(w) * 1000
        text += f"; ready after median {med:.0f} ms, max {top:.0f} ms"
    return text

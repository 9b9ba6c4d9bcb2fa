"""A node used from plain code (a command-line tool, the demo, a test), spun by hlrf_common's
executor in a background thread.

Every call that touches the node's clients is made *in the executor thread*: rclpy 7.1.6's
``ActionClient.send_goal_async`` / ``get_result_async`` / ``cancel_goal_async`` record the request
only after sending it, so a response taken by an executor running in another thread can arrive
first and is dropped ("Ignoring unexpected goal response"), leaving a future that never completes
(ros2/rclpy#1123; fixed upstream by #1308/#1519, not in the Jazzy 7.1.6 wheels). The nodes
themselves never race: their goals run as coroutines in their executor's one thread.

    ec = ExecutorThread(node)
    handle = ec.send_goal(action_client, goal, feedback_callback=fb.append)
    response = ec.get_result(handle, timeout=60)      # GetResult response: .status, .result
    ec.close()

No lost answers (docs/dds.md): every request waits until its server is discovered and matched
(``server_is_ready`` / ``service_is_ready``) before it is sent, within its timeout; a service
request marked ``idempotent`` (reading or setting parameters, moving to an absolute pose) whose
response does not come within ``resend_after`` s is sent once more, and the warning says so.
A goal request is never sent twice (a second goal would run twice). The server side waits up to
1 s for a new client's response reader (the Fast DDS profile's ``service`` writer).
"""

from __future__ import annotations

import sys
import threading
import time

from .node_main import destroy_waitables, make_executor

RESEND_AFTER = 2.0  # s without a response before an idempotent request is sent once more


class ClientTimeout(TimeoutError):
    """No answer within the timeout; the message says to what."""


class ExecutorThread:
    def __init__(self, node, context=None):
        self.node = node
        self.executor = make_executor(context=context)
        self.executor.add_node(node)
        self._running = True
        self._thread = threading.Thread(
            target=self._spin, name="hlrf-client-executor", daemon=True
        )
        self._thread.start()

    def _spin(self):
        while self._running:
            try:
                self.executor.spin_once(timeout_sec=0.2)
            except Exception:  # noqa: BLE001 - the context went down, or a callback raised
                if not self._running:
                    break

    def run(self, fn, timeout: float = 10.0):
        """``fn()`` in the executor thread; its value (or exception) here."""
        done, out = threading.Event(), {}

        def task():
            try:
                out["value"] = fn()
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                out["error"] = e
            done.set()

        self.executor.create_task(task)
        if not done.wait(timeout):
            raise ClientTimeout(f"the executor did not run {fn!r} within {timeout} s")
        if "error" in out:
            raise out["error"]
        return out.get("value")

    def wait_future(self, fut, timeout: float, what: str = "the future"):
        done = threading.Event()
        self.run(lambda: fut.add_done_callback(lambda _f: done.set()))
        if not done.wait(timeout):
            raise ClientTimeout(f"no answer from {what} within {timeout} s")
        return fut.result()

    def wait_ready(self, entity, timeout: float, what: str) -> float:
        """Waits until ``entity`` (an ActionClient or a Client) has its server discovered and
        matched; the time left of ``timeout``. ClientTimeout when it is not."""
        ready = entity.server_is_ready if hasattr(entity, "server_is_ready") else None
        ready = ready or entity.service_is_ready
        deadline = time.monotonic() + timeout
        while not self.run(ready):
            if time.monotonic() >= deadline:
                raise ClientTimeout(f"{what} is not available (no server within {timeout:g} s)")
            time.sleep(0.01)
        return max(0.0, deadline - time.monotonic())

    def send_goal(self, action_client, goal, feedback_callback=None, timeout: float = 20.0):
        """The ClientGoalHandle (accepted or not) of a goal sent in the executor thread, once
        the action server is ready."""
        what = f"/{action_client._action_name}"
        left = self.wait_ready(action_client, timeout, what)
        fut = self.run(
            lambda: action_client.send_goal_async(goal, feedback_callback=feedback_callback)
        )
        return self.wait_future(fut, left, f"{what} (goal response)")

    def get_result(self, handle, timeout: float):
        fut = self.run(handle.get_result_async)
        return self.wait_future(fut, timeout, "the action server (result)")

    def cancel(self, handle, timeout: float = 10.0):
        fut = self.run(handle.cancel_goal_async)
        return self.wait_future(fut, timeout, "the action server (cancel)")

    def call(
        self,
        client,
        request,
        timeout: float,
        idempotent: bool = False,
        resend_after: float = RESEND_AFTER,
    ):
        """The response of ``request``, sent once the service is ready. ``idempotent``: a
        request whose response has not come within ``resend_after`` s is sent once more (a
        warning on stderr says so); the first response to either is taken."""
        what = client.srv_name
        left = self.wait_ready(client, timeout, what)
        fut = self.run(lambda: client.call_async(request))
        if not idempotent or left <= resend_after:
            return self.wait_future(fut, left, what)
        try:
            return self.wait_future(fut, resend_after, what)
        except ClientTimeout:
            pass
        print(
            f"[hlrf client] no response from {what} within {resend_after:g} s: sending the "
            "same (idempotent) request once more",
            file=sys.stderr,
            flush=True,
        )
        again = self.run(lambda: client.call_async(request))
        done = {"f": None}
        both = threading.Event()

        def first(f):
            if done["f"] is None:
                done["f"] = f
            both.set()

        self.run(lambda: (fut.add_done_callback(first), again.add_done_callback(first)))
        if not both.wait(left - resend_after):
            raise ClientTimeout(f"no answer from {what} within {left:g} s (sent twice)")
        return done["f"].result()

    def close(self):
        """Destroy the node's action clients in the executor thread (see
        :func:`hlrf_common.node_main.destroy_waitables`), then stop it."""
        if self._running and self._thread.is_alive():
            try:
                self.run(lambda: destroy_waitables(self.node), timeout=5.0)
            except Exception:  # noqa: BLE001 - the context is already down: nothing to free
                pass
        self._running = False
        self.executor.wake()
        self._thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)

"""Device I/O in a child process of its own, so that no DDS call of the node can stop it.

rclpy keeps the GIL in ``publish``, ``take`` and every service or action send (it releases it
only in ``rcl_wait``): one DDS write that blocks stops every Python thread of its process. A
driver that samples its device in the node's process then leaves a gap in the sampled stamps
whenever a write blocks (docs/dds.md has the stacks). Here the device loop runs in a child
process (plain Python, no rclpy): it stamps every sample at its read and emits it; the node
receives the events in order, late at worst, never with a gap.

Pure: no rclpy import. The parent side, :class:`DeviceProcess`:

    dev = DeviceProcess("hlrf_driver.servo_process:serve", (config,), on_events, "wrist")
    dev.start()
    dev.call("write_goal", 1.0, timeout=0.5)   # runs in the child, returns its value or raises
    dev.close()

``on_events(events)`` runs in a reader thread with every event that arrived since its last call,
in order; :meth:`DeviceProcess.deliver_to` hands them to a node's executor thread instead
(through a guard condition), which is what nodes want.

The child side is ``target(link, *args)``, given a :class:`DeviceLink`: ``link.emit(event)``
never blocks (a feeder thread writes to the pipe), ``link.next_command(timeout)`` waits for a
command, ``link.reply(...)`` answers it. The child ignores SIGINT and SIGTERM (its parent
stops it, after holding the device where it is) and ends when its parent's pipe closes (and,
as a last resort, by PR_SET_PDEATHSIG when the parent dies).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import queue
import signal
import threading
import time
from collections import deque
from typing import Any, Callable

_CTX = mp.get_context("spawn")  # a fresh interpreter: no DDS threads inherited by fork


class _Spawner:
    """One thread, alive as long as the process, that starts every child. PR_SET_PDEATHSIG
    fires when the *thread* that forked the child ends, not the process (prctl(2)): a child
    started from an executor thread (a lifecycle configure, a restart timer) was killed when
    that thread stopped at shutdown, before the node's close() could send QT or turn the torque
    off."""

    def __init__(self):
        self._lock = threading.Lock()
        self._jobs: queue.Queue = queue.Queue()
        self._thread = None

    def start(self, proc) -> None:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="hlrf-spawner", daemon=True)
                self._thread.start()
        done, out = threading.Event(), {}
        self._jobs.put((proc, done, out))
        done.wait()
        if "error" in out:
            raise out["error"]

    def _run(self) -> None:
        while True:
            proc, done, out = self._jobs.get()
            try:
                proc.start()
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                out["error"] = e
            done.set()


_SPAWNER = _Spawner()
_STOP = ("__stop__",)


class DeviceProcessError(RuntimeError):
    """The child is not running, did not answer in time, or died."""


class RemoteError(Exception):
    """A command failed in the child with an exception that could not be sent as it was."""


class DeviceLink:
    """The child's end: events out, commands in."""

    def __init__(self, events, commands):
        self._events = events
        self._commands = commands

    def emit(self, event) -> None:
        """Queue ``event`` for the parent; never blocks (mp.Queue's feeder thread writes)."""
        self._events.put(event)

    def next_command(self, timeout: float):
        """``(name, args, kwargs)`` of the next command, or None after ``timeout`` s. Raises
        EOFError when the parent is gone."""
        if not self._commands.poll(max(0.0, timeout)):
            return None
        return self._commands.recv()

    def reply(self, value=None, error: BaseException | None = None) -> None:
        if error is None:
            self._commands.send(("ok", value))
            return
        try:
            self._commands.send(("err", error))
        except Exception:  # noqa: BLE001 - an exception that does not pickle: send its text
            self._commands.send(("err", RemoteError(f"{type(error).__name__}: {error}")))

    def serve(self, handlers: dict, timeout: float) -> bool:
        """Waits up to ``timeout`` s for one command and runs ``handlers[name](*args)``,
        replying with its value or exception. False when the parent asked to stop (or left)."""
        try:
            cmd = self.next_command(timeout)
        except (EOFError, OSError):
            return False
        if cmd is None:
            return True
        if cmd == _STOP:
            return False
        name, args, kwargs = cmd
        fn = handlers.get(name)
        if fn is None:
            self.reply(error=RemoteError(f"unknown device command {name!r}"))
            return True
        try:
            value = fn(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 - the command's error goes to the caller
            self.reply(error=e)
        else:
            self.reply(value)
        return True


def _child_main(target: str, args: tuple, events, commands) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass
    module, _, fn = target.partition(":")
    func = getattr(importlib.import_module(module), fn)
    link = DeviceLink(events, commands)
    try:
        func(link, *args)
    finally:
        events.put(("__exit__",))
        events.close()
        events.join_thread()  # every event out before the process ends


class DeviceProcess:
    """The parent's end (see the module doc)."""

    def __init__(
        self,
        target: str,
        args: tuple,
        on_events: Callable[[list], None],
        name: str = "device",
    ):
        self.target, self.args, self.name = target, args, name
        self._on_events = on_events
        self._proc = None
        self._events = None
        self._commands = None
        self._reader = None
        self._call_lock = threading.Lock()
        self._closing = False
        self.exited = threading.Event()  # the child said it ends (or its pipe closed)

    # -- life -------------------------------------------------------------------------------

    def start(self) -> "DeviceProcess":
        self._events = _CTX.Queue()
        parent, child = _CTX.Pipe(duplex=True)
        self._commands = parent
        self._proc = _CTX.Process(
            target=_child_main,
            args=(self.target, self.args, self._events, child),
            name=f"hlrf-{self.name}",
            daemon=True,
        )
        _SPAWNER.start(self._proc)  # (not from this thread: see _Spawner)
        child.close()
        self.exited.clear()
        self._reader = threading.Thread(target=self._read, name=f"{self.name}-events", daemon=True)
        self._reader.start()
        return self

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive() and not self.exited.is_set()

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def close(self, timeout: float = 2.0) -> None:
        """Asks the child to stop (it releases its device), waits, then kills it."""
        self._closing = True
        if self._proc is None:
            return
        try:
            with self._call_lock:
                self._commands.send(_STOP)
        except (OSError, ValueError):
            pass
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(1.0)
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        try:
            self._commands.close()
        except OSError:
            pass

    # -- commands ---------------------------------------------------------------------------

    def call(self, name: str, *args, timeout: float = 1.0, **kwargs) -> Any:
        """Runs ``name`` in the child; its value, or its exception raised here."""
        if not self.alive:
            raise DeviceProcessError(f"the {self.name} process is not running")
        with self._call_lock:
            try:
                self._commands.send((name, args, kwargs))
                if not self._commands.poll(timeout):
                    raise DeviceProcessError(
                        f"the {self.name} process did not answer {name!r} within {timeout:g} s"
                    )
                status, value = self._commands.recv()
            except (EOFError, OSError, BrokenPipeError) as e:
                raise DeviceProcessError(f"the {self.name} process is gone ({e})") from None
        if status == "err":
            raise value
        return value

    # -- events -----------------------------------------------------------------------------

    def _read(self) -> None:
        q = self._events
        while True:
            try:
                first = q.get(timeout=0.5)
            except queue.Empty:
                if self._proc is not None and not self._proc.is_alive():
                    break
                continue
            except (EOFError, OSError, ValueError):
                break
            batch = [first]
            while True:
                try:
                    batch.append(q.get_nowait())
                except (queue.Empty, EOFError, OSError, ValueError):
                    break
            ended = any(e == ("__exit__",) for e in batch)
            batch = [e for e in batch if e != ("__exit__",)]
            if batch:
                try:
                    self._on_events(batch)
                except Exception:  # noqa: BLE001 - a consumer bug must not end the reader
                    pass
            if ended:
                break
        self.exited.set()
        try:
            self._on_events([("__exited__", self._proc.exitcode if self._proc else None)])
        except Exception:  # noqa: BLE001
            pass

    @staticmethod
    def deliver_to(node, handle: Callable[[list], None]) -> Callable[[list], None]:
        """An ``on_events`` that hands each batch to ``handle`` in ``node``'s executor thread
        (a guard condition wakes the executor; waits and goal state live there)."""
        pending: deque = deque()
        lock = threading.Lock()

        def drain():
            with lock:
                batch = list(pending)
                pending.clear()
            if batch:
                handle(batch)  # (the handler must not raise: an event it drops is lost)

        guard = node.create_guard_condition(drain)

        def on_events(batch):
            with lock:
                pending.extend(batch)
            try:
                guard.trigger()
            except Exception:  # noqa: BLE001 - the node is being destroyed
                pass

        on_events.guard = guard  # for the owner to destroy with the process (a re-configure)
        return on_events


def wall_ns_of(monotonic_stamp: float) -> int:
    """The system time (ns; the ROS time of a node without sim time) at the monotonic time
    ``monotonic_stamp``, taken now: a sample's stamp, computed where it was read."""
    return time.time_ns() - int(round((time.monotonic() - monotonic_stamp) * 1e9))


__all__ = [
    "DeviceLink",
    "DeviceProcess",
    "DeviceProcessError",
    "RemoteError",
    "wall_ns_of",
]

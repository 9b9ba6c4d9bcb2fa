"""Starts the hlrf node graph as separate processes (there is no `launch` package on PyPI).

Each node is the installed console script `lib/PKG/EXE` (what `ros2 run PKG EXE` runs), started
with `--ros-args --params-file FILE`. Ctrl-C (SIGINT) or SIGTERM stops every node cleanly; if a
node dies the others are stopped too and the exit code says so.

    bringup                     # the simulator graph (sim_node in topic mode, plane_detector, alignment_server)
    bringup --graph hardware    # urg_node, wrist_node, plane_detector, alignment_server on the real cell
    bringup --params my.yaml    # your parameter file instead of the package's
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class NodeSpec:
    package: str
    executable: str
    extra_args: tuple = ()


GRAPHS = {
    "sim": (NodeSpec("hlrf_sim", "sim_node"), NodeSpec("hlrf_perception", "plane_detector"),
            NodeSpec("hlrf_alignment", "alignment_server")),
    "hardware": (NodeSpec("hlrf_driver", "urg_node"), NodeSpec("hlrf_driver", "wrist_node"),
                 NodeSpec("hlrf_perception", "plane_detector"), NodeSpec("hlrf_alignment", "alignment_server")),
}


def package_share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


def default_params(graph: str) -> Path:
    return package_share("hlrf_bringup") / "config" / f"{graph}.yaml"


def executable_path(package: str, exe: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise SystemExit(f"bringup: package {package} is not installed (run `make setup`)") from None
    path = prefix / "lib" / package / exe
    if not os.access(path, os.X_OK):
        raise SystemExit(f"bringup: {package}/{exe} not found at {path} (run `make setup`)")
    return path


class Graph:
    """The running processes of one graph."""

    def __init__(self, specs, params_file: Path | None, extra_ros_args=(), log=sys.stderr, env=None, output=None):
        """``output``: a file the nodes' stdout and stderr go to (default: this process's)."""
        self.specs = list(specs)
        self.params_file = params_file
        self.extra_ros_args = list(extra_ros_args)
        self.log = log
        self.env = env
        self.output = output
        self.procs: list[tuple[NodeSpec, subprocess.Popen]] = []

    def start(self) -> None:
        for spec in self.specs:
            argv = [str(executable_path(spec.package, spec.executable)), *spec.extra_args, "--ros-args"]
            if self.params_file is not None:
                argv += ["--params-file", str(self.params_file)]
            argv += self.extra_ros_args
            out = {} if self.output is None else {"stdout": self.output, "stderr": subprocess.STDOUT}
            proc = subprocess.Popen(argv, start_new_session=True, env=self.env, stdin=subprocess.DEVNULL, **out)
            self.procs.append((spec, proc))
            print(f"[bringup] started {spec.package}/{spec.executable} (pid {proc.pid})", file=self.log, flush=True)

    def dead(self):
        return [(s, p) for s, p in self.procs if p.poll() is not None]

    def stop(self, timeout: float = 8.0) -> None:
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            live = [p for _s, p in self.procs if p.poll() is None]
            if not live:
                break
            for p in live:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for p in live:
                try:
                    p.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for s, p in self.procs:
            print(f"[bringup] {s.executable} exited with {p.returncode}", file=self.log, flush=True)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bringup", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--graph", choices=sorted(GRAPHS), default="sim", help="which graph to start (default: sim)")
    ap.add_argument("--params", type=Path, help="ROS 2 parameter file (default: hlrf_bringup/config/GRAPH.yaml)")
    args, ros_args = ap.parse_known_args(argv)
    params = args.params or default_params(args.graph)
    if not params.is_file():
        ap.error(f"parameter file {params} does not exist")
    stop = {"sig": None}

    def on_signal(signum, _frame):
        stop["sig"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    graph = Graph(GRAPHS[args.graph], params, ros_args)
    graph.start()
    code = 0
    try:
        while stop["sig"] is None:
            dead = graph.dead()
            if dead:
                spec, proc = dead[0]
                print(f"[bringup] {spec.package}/{spec.executable} exited with {proc.returncode}; stopping the graph",
                      file=sys.stderr, flush=True)
                code = 1
                break
            time.sleep(0.2)
    finally:
        graph.stop()
    return code


if __name__ == "__main__":
    sys.exit(main())

"""sim_node's serial mode in a child process of its own (hlrf_common.device_process): the
emulated SCIP 2.0 sensor and Dynamixel servo, each on a pseudo-terminal, driven by this
process's own :class:`hlrf_sim.sim.Simulation` (the same configuration and seed as the node's).
rclpy keeps the GIL in every publish: with the emulators inside sim_node, a DDS write that
blocked (/wrist_pose, 0.3 s) silenced the emulated servo, and the real wrist_node saw a gap in
its samples. Pure: no rclpy.

Events: ``("paths", {"lrf": ..., "wrist": ...})`` once the ptys are open. Commands:
``set_plate(plate)``: the plate as the node's manipulator left it (after /align_tool or
/move_tool), which the emulated sensor then sees.
"""

from __future__ import annotations

from .serial_devices import open_devices
from .sim import SimConfig, Simulation


def serve(link, config: SimConfig, scip_stamp_latency: float) -> None:
    sim = Simulation(config)
    devices, paths = open_devices(sim, scip_stamp_latency=scip_stamp_latency)
    try:
        link.emit(("paths", paths))

        handlers = {"set_plate": sim.set_plate}
        while link.serve(handlers, 1.0):
            pass
    finally:
        for d in devices:
            try:
                d.close()
            except Exception:  # noqa: BLE001 - closing down: the other device still closes
                pass

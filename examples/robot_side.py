"""EXAMPLE: the robot side of a cell, what a cell integrator writes once per robot brand.

The graph asks the robot for three things (docs/hardware.md):

* ``/wrist_pose`` (geometry_msgs/PoseStamped in base_link): where the wrist flange {W} is;
* ``/align_tool`` (hlrf_interfaces/AlignTool): turn the tool so that z_w is parallel to a plate
  normal given in {W}, keeping the stand-off;
* ``/move_tool`` (hlrf_interfaces/MoveTool): move {W} to a pose in base_link (the hand-eye
  calibration's pose set).

This node serves them on top of a robot driver's interface. Here that interface is two ROS
names, as many robot drivers offer: a pose topic (``robot_driver/pose``) and a "move the flange
to this pose" service (``robot_driver/move_to_pose``, of type MoveTool). Replace
:class:`RobotInterface` with your driver's calls (a vendor SDK, RSI, EGM, a ros2_control
controller). AlignTool is computed here: the rotation that takes z_w onto the normal, about the
point on z_w at the stand-off (the torch tip stays on the plate), checked against
``max_rotation``, then sent to the driver as one absolute pose.

Run against the sim, whose own services are moved out of the way so that this node is the one
the graph talks to (test/test_examples.py does exactly this):

    sim_node --ros-args -r align_tool:=sim_align_tool -r move_tool:=robot_driver/move_to_pose \\
             -r wrist_pose:=robot_driver/pose
    python examples/robot_side.py [--standoff 0.8] [--max-rotation-deg 35]

It is an example: no motion planning, no collision checks, no speed limits. A real cell adds
them in the driver.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from hlrf_geometry.conversions import pose_matrix, pose_msg
from hlrf_geometry.geometry import rotation_between
from hlrf_interfaces.srv import AlignTool, MoveTool


class RobotInterface:
    """The robot driver as this node uses it. Replace the two methods with your driver's."""

    def __init__(self, node: Node):
        self.node = node
        self.pose = None  # the last B_W T (4x4) the driver reported
        node.create_subscription(PoseStamped, "robot_driver/pose", self._on_pose, 10)
        # A callback group of its own: the service callback that awaits this client holds the
        # default (mutually exclusive) group until it returns, so a response handled in that
        # group would never be taken (a deadlock, not a timeout).
        self._move = node.create_client(
            MoveTool, "robot_driver/move_to_pose", callback_group=MutuallyExclusiveCallbackGroup()
        )

    def _on_pose(self, msg: PoseStamped) -> None:
        self.pose = pose_matrix(msg.pose)
        self.node.on_driver_pose(msg)

    async def move_to(self, base_from_wrist: np.ndarray) -> tuple[bool, str, np.ndarray]:
        """Move the flange to the absolute pose B_W T; (ok, message, the pose reached)."""
        if not self._move.service_is_ready():
            return False, "the robot driver's move service is not available", base_from_wrist
        res = await self._move.call_async(MoveTool.Request(pose=pose_msg(base_from_wrist)))
        return res.success, res.message, pose_matrix(res.pose)


def align_target(base_from_wrist, normal, standoff: float):
    """The flange pose that makes z_w parallel to ``normal`` (in {W}, toward the sensor),
    turning about the point on z_w at ``standoff``; and the rotation angle (rad)."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    want = n if n[2] >= 0 else -n  # z_w points from the sensor toward the plate
    r = rotation_between([0.0, 0.0, 1.0], want)
    angle = math.atan2(float(np.linalg.norm(np.cross([0.0, 0.0, 1.0], want))), float(want[2]))
    pivot = np.array([0.0, 0.0, standoff])
    turn = np.eye(4)
    turn[:3, :3] = r
    turn[:3, 3] = pivot - r @ pivot  # about the pivot: x -> R (x - p) + p
    return np.asarray(base_from_wrist) @ turn, angle


class RobotSide(Node):
    def __init__(self, standoff: float, max_rotation: float):
        super().__init__("robot_side")
        self.standoff, self.max_rotation = standoff, max_rotation
        self.robot = RobotInterface(self)
        self._pose_pub = self.create_publisher(PoseStamped, "wrist_pose", 10)
        self.create_service(AlignTool, "align_tool", self.on_align)
        self.create_service(MoveTool, "move_tool", self.on_move)
        self.get_logger().info(
            f"robot_side (EXAMPLE): /align_tool about the point {standoff} m along z_w, at most "
            f"{math.degrees(max_rotation):.1f} deg; /move_tool and /wrist_pose from the driver"
        )

    def on_driver_pose(self, msg: PoseStamped) -> None:
        self._pose_pub.publish(msg)  # (already in base_link: the driver's frame)

    async def on_align(self, req, resp):
        n = [req.normal.x, req.normal.y, req.normal.z]
        if not all(math.isfinite(v) for v in n) or not any(n):
            resp.success, resp.message = False, f"normal must be a finite non-zero vector: {n}"
            return resp
        if self.robot.pose is None:
            resp.success, resp.message = False, "no pose from the robot driver yet"
            return resp
        target, angle = align_target(self.robot.pose, n, self.standoff)
        resp.rotation = angle
        if angle > self.max_rotation:
            resp.success = False
            resp.message = (
                f"refused: the rotation {math.degrees(angle):.3f} deg exceeds "
                f"{math.degrees(self.max_rotation):.3f} deg"
            )
            return resp
        ok, text, _reached = await self.robot.move_to(target)
        resp.success = ok
        resp.message = f"turned {math.degrees(angle):.3f} deg" if ok else f"driver: {text}"
        self.get_logger().info(f"align_tool: {resp.message}")
        return resp

    async def on_move(self, req, resp):
        ok, text, reached = await self.robot.move_to(pose_matrix(req.pose))
        resp.success, resp.message, resp.pose = ok, text, pose_msg(reached)
        self.get_logger().info(f"move_tool: {'moved' if ok else 'refused'}: {text}")
        return resp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="robot_side", description=__doc__.split("\n\n")[0])
    ap.add_argument("--standoff", type=float, default=0.8, help="m from {W} to the plate on z_w")
    ap.add_argument("--max-rotation-deg", type=float, default=35.0, help="largest AlignTool turn")
    args, ros_args = ap.parse_known_args(argv)
    if not 0.0 < args.standoff < 5.0:
        ap.error("--standoff must be in (0, 5) m")
    if not 0.0 < args.max_rotation_deg <= 90.0:
        ap.error("--max-rotation-deg must be in (0, 90]")
    rclpy.init(args=["robot_side", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = RobotSide(args.standoff, math.radians(args.max_rotation_deg))
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

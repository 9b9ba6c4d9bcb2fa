"""Node plumbing shared by every hlrf node (no domain logic):

* :mod:`hlrf_common.params`: parameter tables and their validation (pure Python, no rclpy);
* :mod:`hlrf_common.ros_params`: declaring a table on a node, checking changes, applying them;
* :mod:`hlrf_common.waits`: awaiting futures and conditions with timeouts and interruption,
  for ``async`` callbacks on a single-threaded executor;
* :mod:`hlrf_common.goals`: a one-goal-at-a-time action server whose every goal ends with a
  result the client receives;
* :mod:`hlrf_common.node_main`: ``main()`` for a node: init, spin, signals, exit codes.
"""

"""A tf2 buffer for one robot of a fleet: fed from ``/tf`` only with the transforms it can use.

Every node of every robot listens to the one ``/tf`` topic, where every robot's odometry,
``map -> odom`` and wheel transforms arrive: with ``tf2_ros.TransformListener`` each message is
deserialised and inserted into each listener's buffer, so the fleet's tf work grows with N².
:class:`RobotTransformListener` is a drop-in for ``tf2_ros.TransformListener`` (same topics,
same buffer, same time-jump reset) for a node that needs only its own robot's frames and the
frames they hang from: a message whose bytes do not name the robot's prefix (``turtle_3/``) is
dropped before deserialisation, and of the rest only transforms whose child frame starts with the
prefix enter the buffer. ``map -> turtle_3/odom`` is kept (its child is the robot's), as is
every static transform of the robot's own URDF.

Nodes that need other robots' frames (the dispatcher, rviz) keep the full listener.
"""
from __future__ import annotations

import threading

import rospy
import tf2_ros
from tf2_msgs.msg import TFMessage


def robot_prefix(frame: str) -> str:
    """The tf prefix of a robot frame (``turtle_3/base_footprint`` -> ``turtle_3/``); ``""`` if it has none."""
    frame = frame.lstrip("/")
    return frame.rsplit("/", 1)[0] + "/" if "/" in frame else ""


class RobotTransformListener:
    """``tf2_ros.TransformListener`` that keeps only the transforms of frames under ``prefix``.

    An empty ``prefix`` (a robot without one) keeps everything, as the full listener does.
    ``received`` and ``kept`` count messages, for logs and benchmarks.
    """

    def __init__(self, buffer: tf2_ros.Buffer, prefix: str) -> None:
        self.buffer = buffer
        self.prefix = prefix.lstrip("/")
        self._needle = self.prefix.encode()
        self.received = 0
        self.kept = 0
        self._last_update = rospy.Time.now()
        self._lock = threading.Lock()
        # AnyMsg: the raw bytes first, so a message about other robots costs a substring search
        self._subs = [rospy.Subscriber(topic, rospy.AnyMsg, self._callback, callback_args=static,
                                       queue_size=None)
                      for topic, static in (("/tf", False), ("/tf_static", True))]

    def unregister(self) -> None:
        """Stop listening (as ``TransformListener.unregister``)."""
        for sub in self._subs:
            sub.unregister()

    def _check_for_reset(self) -> None:
        # as tf2_ros: a clock that jumps back (a restarted simulator or bag) empties the buffer
        with self._lock:
            now = rospy.Time.now()
            if now < self._last_update:
                rospy.logwarn("Detected jump back in time of %fs. Clearing TF buffer.",
                              (self._last_update - now).to_sec())
                self.buffer.clear()
            self._last_update = now

    def _callback(self, raw: rospy.AnyMsg, static: bool) -> None:
        self.received += 1
        data = raw._buff
        if self._needle not in data:
            return
        msg = TFMessage()
        try:
            msg.deserialize(data)
        except Exception as exc:  # noqa: BLE001 - genpy raises several kinds; one bad message must not stop tf
            rospy.logwarn_throttle(10.0, "tf: dropped a malformed message on %s: %s",
                                   "/tf_static" if static else "/tf", exc)
            return
        self.kept += 1
        self._check_for_reset()
        who = raw._connection_header.get("callerid", "default_authority")
        insert = self.buffer.set_transform_static if static else self.buffer.set_transform
        prefix = self.prefix
        for transform in msg.transforms:
            if transform.child_frame_id.lstrip("/").startswith(prefix):
                insert(transform, who)


def listener_for(buffer: tf2_ros.Buffer, robot_frame: str) -> object:
    """A :class:`RobotTransformListener` for ``robot_frame``'s prefix, or the full listener without one."""
    prefix = robot_prefix(robot_frame)
    if not prefix:
        return tf2_ros.TransformListener(buffer)
    return RobotTransformListener(buffer, prefix)

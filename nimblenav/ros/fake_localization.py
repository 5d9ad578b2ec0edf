"""NimbleNav's fake_localization: the same interface as navigation/fake_localization, in Python.

Run one per robot, inside its namespace (all names are relative, as the real node's are):

Subscribes:
    ``base_pose_ground_truth`` (nav_msgs/Odometry): the pose is used, its frame id is ignored
        (the real node overwrites it with ``~odom_frame_id``). Each message waits (up to 100
        queued, as the real tf2 MessageFilter) until tf has ``odom_frame_id -> base_frame_id``
        at its stamp.
    ``initialpose`` (geometry_msgs/PoseWithCovarianceStamped): resets the offset so that the
        estimate jumps to the given pose (a warning if its frame is not the global frame).
    ``odom`` (nav_msgs/Odometry), only with ``~use_odom_topic``: see below.
Publishes:
    ``amcl_pose`` (PoseWithCovarianceStamped, latched; global frame, ground-truth stamp, zero
    covariance), ``particlecloud`` (PoseArray with one pose, latched), and tf
    ``global_frame_id -> odom_frame_id`` stamped ground-truth stamp + ``~transform_tolerance``.
Parameters (defaults as the real node): ``~odom_frame_id`` (odom), ``~base_frame_id``
    (base_link), ``~global_frame_id`` (map), ``~delta_x``, ``~delta_y``, ``~delta_yaw`` (0),
    ``~transform_tolerance`` (0.1 s). Frame ids are used verbatim, as the real node does.
    NimbleNav's own: ``~use_odom_topic`` (false): take ``odom_frame_id -> base_frame_id`` from the
    ``odom`` topic instead of ``/tf``. A simulator (Stage, NimbleNav's) sends the same pose with
    the same stamp on both; the topic is this robot's alone, while ``/tf`` carries every robot's
    ``map -> odom`` and odometry, which each fake_localization would otherwise receive (issue 18:
    the fleet's tf cost grows with N squared). The real node has no such parameter and ignores
    it. An odometry message naming other frames (a driver whose tf comes from a filter, say)
    switches the node back to ``/tf`` for good, with a warning.

The algebra lives in :mod:`nimblenav.localization`.
"""
from __future__ import annotations

import collections
import threading
import time
import warnings
from dataclasses import dataclass
from typing import Deque, Optional

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from nimblenav.localization import FakeLocalizer, translation_quaternion
from nimblenav.ros.msg_conv import matrix_to_pose, pose_to_matrix, transform_to_matrix
from nimblenav.ros.robot_tf import listener_for
from nimblenav.validators import as_bool, as_float

#: The real node's tf2 MessageFilter queue for ground truth.
GROUND_TRUTH_QUEUE = 100


@dataclass(frozen=True)
class FakeLocalizationConfig:
    """The node's parameters, read once (defaults as the real node's)."""

    odom_frame_id: str = "odom"
    base_frame_id: str = "base_link"
    global_frame_id: str = "map"
    delta_x: float = 0.0
    delta_y: float = 0.0
    delta_yaw: float = 0.0
    transform_tolerance: float = 0.1
    use_odom_topic: bool = False


def load_config() -> FakeLocalizationConfig:
    """Read the private parameters; ValueError naming one that is not a number."""
    d = FakeLocalizationConfig()
    return FakeLocalizationConfig(
        odom_frame_id=str(rospy.get_param("~odom_frame_id", d.odom_frame_id)),
        base_frame_id=str(rospy.get_param("~base_frame_id", d.base_frame_id)),
        global_frame_id=str(rospy.get_param("~global_frame_id", d.global_frame_id)),
        **{key: as_float(rospy.get_param(f"~{key}", getattr(d, key)), f"~{key}", finite=False)
           for key in ("delta_x", "delta_y", "delta_yaw", "transform_tolerance")},
        use_odom_topic=as_bool(rospy.get_param("~use_odom_topic", d.use_odom_topic), "~use_odom_topic"))


class FakeLocalizationNode:
    """Ground truth in, ``map -> odom`` and the estimate out; see the module docstring."""

    def __init__(self, config: FakeLocalizationConfig) -> None:
        self.odom_frame = config.odom_frame_id
        self.base_frame = config.base_frame_id
        self.global_frame = config.global_frame_id
        self.tolerance = rospy.Duration.from_sec(config.transform_tolerance)
        self.localizer = FakeLocalizer(config.delta_x, config.delta_y, config.delta_yaw)
        self._lock = threading.Lock()
        self._drain_lock = threading.Lock()
        self._pending: Deque[Odometry] = collections.deque(maxlen=GROUND_TRUTH_QUEUE)
        self._last_estimate: Optional[np.ndarray] = None
        self._tf_missing_since: Optional[float] = None
        self.buffer = tf2_ros.Buffer()
        self.listener: Optional[object] = None
        self._timer: Optional[rospy.Timer] = None
        self._odom_sub: Optional[rospy.Subscriber] = None
        if config.use_odom_topic:
            self._odom_sub = rospy.Subscriber("odom", Odometry, self._odom, queue_size=10)
        else:
            self._listen_to_tf()
        # tf2_ros.TransformBroadcaster's publisher, but synchronous (queue_size=None): a queued
        # publisher hands every message to one thread per subscriber, and on /tf every node of
        # every robot subscribes, so each map -> odom woke ~2 threads per robot in this process.
        # A tf message is ~100 bytes on local sockets, so writing it inline does not block.
        with warnings.catch_warnings():  # rospy warns about queue_size=None: synchronous is the point here
            warnings.simplefilter("ignore")
            self.tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=None)
        self._tf_batch = TFMessage()
        self.pose_pub = rospy.Publisher("amcl_pose", PoseWithCovarianceStamped, queue_size=1, latch=True)
        self.cloud_pub = rospy.Publisher("particlecloud", PoseArray, queue_size=1, latch=True)
        self._tf = TransformStamped()
        self._tf.header.frame_id = self.global_frame
        self._tf.child_frame_id = self.odom_frame
        rospy.Subscriber("base_pose_ground_truth", Odometry, self._ground_truth, queue_size=GROUND_TRUTH_QUEUE)
        rospy.Subscriber("initialpose", PoseWithCovarianceStamped, self._initial_pose, queue_size=1)

    def _listen_to_tf(self) -> None:
        self.listener = listener_for(self.buffer, self.base_frame)  # this robot's frames only (robot_tf)
        # Retry queued ground truth when tf catches up without a new message arriving (on the
        # odom topic, each odometry message retries instead).
        self._timer = rospy.Timer(rospy.Duration(0.05), lambda _evt: self._drain())

    def _odom(self, msg: Odometry) -> None:
        """``~use_odom_topic``: the odometry pose as the ``odom -> base`` transform, at its stamp."""
        if self._odom_sub is None:
            return  # switched to /tf; a message already in flight
        frames = (msg.header.frame_id.lstrip("/"), msg.child_frame_id.lstrip("/"))
        if frames != (self.odom_frame.lstrip("/"), self.base_frame.lstrip("/")):
            rospy.logwarn("fake_localization: odom names frames %s -> %s, not %s -> %s: taking odometry "
                          "from /tf instead (~use_odom_topic)", frames[0] or "''", frames[1] or "''",
                          self.odom_frame, self.base_frame)
            self._odom_sub.unregister()
            self._odom_sub = None
            self._listen_to_tf()
            return
        t = TransformStamped()
        t.header.stamp = msg.header.stamp
        t.header.frame_id, t.child_frame_id = self.odom_frame, self.base_frame
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = p.x, p.y, p.z
        t.transform.rotation = q
        try:
            self.buffer.set_transform(t, "odom")
        except Exception as exc:  # noqa: BLE001 - tf2 rejects a NaN or unnormalised pose; one bad message only
            rospy.logwarn_throttle(5.0, "fake_localization: ignoring odometry: %s", exc)
            return
        self._drain()

    def _ground_truth(self, msg: Odometry) -> None:
        with self._lock:
            self._pending.append(msg)
        self._drain()

    def _drain(self) -> None:
        """Process queued ground truth, oldest first, while tf can place it.

        One thread at a time (the subscriber's or the retry timer's): two draining at once
        would publish the same stamp twice (tf2's TF_REPEATED_DATA).
        """
        if not self._drain_lock.acquire(blocking=False):
            return  # the other thread is draining and will reach the new message
        try:
            self._drain_locked()
        finally:
            self._drain_lock.release()

    def _drain_locked(self) -> None:
        while True:
            with self._lock:
                if not self._pending:
                    return
                msg, newest = self._pending[0], self._pending[-1]
            try:
                odom_to_base = self.buffer.lookup_transform(self.odom_frame, self.base_frame, msg.header.stamp)
            except tf2_ros.ExtrapolationException:
                if (newest.header.stamp - msg.header.stamp).to_sec() <= 1.0:
                    return  # tf has not caught up with this stamp yet: keep it queued
                with self._lock:  # newer poses have come and tf still cannot place this one
                    if self._pending and self._pending[0] is msg:
                        self._pending.popleft()
                continue
            except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                    tf2_ros.InvalidArgumentException) as exc:
                # At start-up ground truth often comes before the first odom tf: say so only
                # when it lasts.
                now = time.monotonic()
                self._tf_missing_since = self._tf_missing_since or now
                if now - self._tf_missing_since > 2.0:
                    rospy.logwarn_throttle(5.0, "fake_localization: no tf %s -> %s: %s",
                                           self.odom_frame, self.base_frame, exc)
                return
            self._tf_missing_since = None
            with self._lock:
                if self._pending and self._pending[0] is msg:
                    self._pending.popleft()
            try:
                self._update(msg, transform_to_matrix(odom_to_base))
            except rospy.ROSException:
                if rospy.is_shutdown():
                    return  # publishers close during shutdown: nothing left to tell anyone
                raise

    def _update(self, msg: Odometry, odom_to_base: np.ndarray) -> None:
        try:
            ground_truth = pose_to_matrix(msg.pose.pose)
        except ValueError as exc:
            rospy.logwarn_throttle(5.0, "fake_localization: ignoring ground truth: %s", exc)
            return
        with self._lock:
            estimate = self.localizer.estimate(ground_truth)
            map_to_odom = self.localizer.map_to_odom(ground_truth, odom_to_base)
            self._last_estimate = estimate
        (tx, ty, tz), (qx, qy, qz, qw) = translation_quaternion(map_to_odom)
        tf_msg = self._tf
        tf_msg.header.stamp = msg.header.stamp + self.tolerance
        tf_msg.transform.translation.x, tf_msg.transform.translation.y = tx, ty
        tf_msg.transform.translation.z = tz
        rot = tf_msg.transform.rotation
        rot.x, rot.y, rot.z, rot.w = qx, qy, qz, qw
        self._tf_batch.transforms = [tf_msg]
        self.tf_pub.publish(self._tf_batch)
        if self.listener is None:  # not listening to /tf: initialpose looks map -> base up here
            self.buffer.set_transform(tf_msg, "fake_localization")
        pose_msg = PoseWithCovarianceStamped()
        pose_msg.header.stamp = msg.header.stamp
        pose_msg.header.frame_id = self.global_frame
        pose_msg.pose.pose = matrix_to_pose(estimate)
        self.pose_pub.publish(pose_msg)
        cloud = PoseArray()
        cloud.header = pose_msg.header
        cloud.poses = [pose_msg.pose.pose]
        self.cloud_pub.publish(cloud)

    def _initial_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id != self.global_frame:
            rospy.logwarn('Frame ID of "initialpose" (%s) is different from the global frame %s',
                          msg.header.frame_id, self.global_frame)
        try:
            pose = pose_to_matrix(msg.pose.pose)
        except ValueError as exc:
            rospy.logwarn("fake_localization: ignoring initialpose: %s", exc)
            return
        try:  # the latest map -> base, as the real node looks up base_T_map at time 0
            map_to_base = transform_to_matrix(
                self.buffer.lookup_transform(self.global_frame, self.base_frame, rospy.Time(0)))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException,
                tf2_ros.InvalidArgumentException):
            with self._lock:
                map_to_base = self._last_estimate
            if map_to_base is None:
                rospy.logwarn("Failed to lookup transform!")
                return
            # Deviation from the real node, which gives up here: our own last estimate is the
            # same quantity tf would have returned, so use it.
        with self._lock:
            self.localizer.set_initial_pose(pose, map_to_base)
        rospy.loginfo("fake_localization: initial pose set to (%.3f, %.3f)", msg.pose.pose.position.x,
                      msg.pose.pose.position.y)


def main() -> None:
    """Entry point of ``scripts/fake_localization``."""
    rospy.init_node("fake_localization")
    try:
        FakeLocalizationNode(load_config())
    except ValueError as exc:  # bad ~delta_* parameters
        rospy.logfatal("fake_localization: %s", exc)
        raise SystemExit(1) from exc
    rospy.spin()

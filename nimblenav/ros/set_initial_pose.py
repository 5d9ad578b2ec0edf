"""``set_initial_pose``: what rviz's "2D Pose Estimate" tool does, from the shell.

rviz 1.14's SetInitialPose tool publishes one ``geometry_msgs/PoseWithCovarianceStamped`` on its
topic: frame = the Fixed Frame (``map`` here), stamp now, z 0, yaw only, covariance
[0] = 0.5², [7] = 0.5², [35] = (π/12)². This command publishes exactly that on
``<ns>/initialpose`` so that headless runs and tests localise robots the way the paper does
(fake_localization then shifts ``map → <ns>/odom`` so its estimate jumps to the pose).

Usage::

    rosrun nimblenav set_initial_pose turtle_0 1.5 2.0 0.78 [--confirm]

``--confirm`` waits until ``<ns>/amcl_pose`` reports the pose, and exits 1 if it does not.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from typing import List, Optional, Sequence

import rospy
from geometry_msgs.msg import PoseWithCovarianceStamped

from nimblenav.nav.geometry import shortest_angular_distance
from nimblenav.ros.msg_conv import pose_to_pose2d, set_pose2d
from nimblenav.validators import as_float

#: rviz's SetInitialPose defaults: "X std deviation"/"Y std deviation" 0.5 m, "Theta" π/12.
RVIZ_XY_STD = 0.5
RVIZ_YAW_STD = math.pi / 12.0


def rviz_covariance(xy_std: float = RVIZ_XY_STD, yaw_std: float = RVIZ_YAW_STD) -> List[float]:
    """The 6x6 row-major covariance rviz fills: variances on x, y and yaw, zeros elsewhere."""
    cov = [0.0] * 36
    cov[0] = xy_std * xy_std
    cov[7] = xy_std * xy_std
    cov[35] = yaw_std * yaw_std
    return cov


def initial_pose_msg(x: float, y: float, yaw: float, frame_id: str = "map",
                     stamp: Optional[rospy.Time] = None, xy_std: float = RVIZ_XY_STD,
                     yaw_std: float = RVIZ_YAW_STD) -> PoseWithCovarianceStamped:
    """The message rviz's 2D Pose Estimate would publish for a click at (x, y) dragged to ``yaw``."""
    for label, value in (("x", x), ("y", y), ("yaw", yaw), ("xy_std", xy_std), ("yaw_std", yaw_std)):
        if not math.isfinite(value):
            raise ValueError(f"set_initial_pose: {label} must be a finite number, got {value!r}")
    if not frame_id or frame_id.startswith("/"):
        # tf2 rejects frame ids with a leading slash ("Invalid argument"); so would fake_localization.
        raise ValueError("set_initial_pose: frame_id must be a tf2 frame without a leading slash, "
                         f"got {frame_id!r}")
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp if stamp is not None else rospy.Time(0)
    set_pose2d(msg.pose.pose, x, y, yaw)  # rviz's 2D tools only ever make a rotation about z
    msg.pose.covariance = rviz_covariance(xy_std, yaw_std)
    return msg


def initialpose_topic(namespace: str) -> str:
    """``<ns>/initialpose`` as an absolute name (``turtle_0`` -> ``/turtle_0/initialpose``)."""
    ns = namespace.strip("/")
    return f"/{ns}/initialpose" if ns else "/initialpose"


def pose_matches(msg: PoseWithCovarianceStamped, x: float, y: float, yaw: float,
                 xy_tol: float, yaw_tol: float) -> bool:
    """True if ``msg``'s pose is within the tolerances of (x, y, yaw)."""
    px, py, pyaw = pose_to_pose2d(msg.pose.pose)
    return math.hypot(px - x, py - y) <= xy_tol and abs(shortest_angular_distance(yaw, pyaw)) <= yaw_tol


@dataclass(frozen=True)
class SetInitialPoseConfig:
    """The command line, read once and checked (defaults: rviz's tool's)."""

    namespace: str
    x: float
    y: float
    yaw: float = 0.0
    frame: str = "map"
    xy_std: float = RVIZ_XY_STD
    yaw_std: float = RVIZ_YAW_STD
    timeout: float = 10.0
    confirm: bool = False
    xy_tol: float = 0.05
    yaw_tol: float = 0.05

    @property
    def topic(self) -> str:
        """``<ns>/initialpose``, absolute."""
        return initialpose_topic(self.namespace)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Command-line interface (ROS remapping arguments already stripped)."""
    d = SetInitialPoseConfig("", 0.0, 0.0)
    parser = argparse.ArgumentParser(
        prog="set_initial_pose",
        description="Publish a 2D pose estimate on <ns>/initialpose exactly as rviz's tool does.")
    parser.add_argument("namespace", help="robot namespace, e.g. turtle_0 ('' or / for the root)")
    parser.add_argument("x", type=float, help="metres, in --frame")
    parser.add_argument("y", type=float, help="metres, in --frame")
    parser.add_argument("yaw", type=float, nargs="?", default=d.yaw, help=f"radians (default {d.yaw:g})")
    parser.add_argument("--frame", default=d.frame, help=f"rviz's Fixed Frame (default: {d.frame})")
    parser.add_argument("--xy-std", type=float, default=d.xy_std, help=f"default {d.xy_std:g} m, as rviz")
    parser.add_argument("--yaw-std", type=float, default=d.yaw_std, help="default pi/12, as rviz")
    parser.add_argument("--timeout", type=float, default=d.timeout,
                        help=f"seconds to wait for a subscriber (and for --confirm); default {d.timeout:g}")
    parser.add_argument("--confirm", action="store_true",
                        help="wait until <ns>/amcl_pose reports the pose; exit 1 if it does not")
    parser.add_argument("--xy-tol", type=float, default=d.xy_tol, help="--confirm tolerance, m")
    parser.add_argument("--yaw-tol", type=float, default=d.yaw_tol, help="--confirm tolerance, rad")
    return parser.parse_args(list(argv))


def load_config(argv: Sequence[str]) -> SetInitialPoseConfig:
    """The command line (ROS remapping arguments stripped) as a checked config; ValueError naming a bad value."""
    args = parse_args(argv)
    numbers = {key: as_float(getattr(args, key), label) for key, label in (("x", "x"), ("y", "y"), ("yaw", "yaw"))}
    numbers.update({key: as_float(getattr(args, key), "--" + key.replace("_", "-"), minimum=0)
                    for key in ("xy_std", "yaw_std", "timeout", "xy_tol", "yaw_tol")})
    return SetInitialPoseConfig(namespace=args.namespace, frame=args.frame, confirm=bool(args.confirm), **numbers)


def _wait(condition, timeout: float) -> bool:
    """Poll ``condition`` on the wall clock (sim time may not run yet) until it holds or times out."""
    deadline = time.monotonic() + timeout
    while not rospy.is_shutdown() and time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return bool(condition())


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of ``scripts/set_initial_pose``; exits 0 on success, 1 on a timeout or bad input."""
    raw = list(sys.argv if argv is None else argv)
    try:
        config = load_config(rospy.myargv(raw)[1:])
    except ValueError as exc:
        print(f"set_initial_pose: {exc}", file=sys.stderr)
        sys.exit(1)
    topic = config.topic
    rospy.init_node("set_initial_pose", anonymous=True, disable_signals=True)

    confirmed: List[PoseWithCovarianceStamped] = []
    if config.confirm:
        amcl_topic = topic.rsplit("/", 1)[0] + "/amcl_pose"

        def on_estimate(msg: PoseWithCovarianceStamped) -> None:
            if pose_matches(msg, config.x, config.y, config.yaw, config.xy_tol, config.yaw_tol):
                confirmed.append(msg)

        rospy.Subscriber(amcl_topic, PoseWithCovarianceStamped, on_estimate, queue_size=10)

    pub = rospy.Publisher(topic, PoseWithCovarianceStamped, queue_size=1, latch=False)
    # rviz publishes into a live graph; a one-shot command must first find its subscriber, or the
    # message is dropped before the connection is made.
    if not _wait(lambda: pub.get_num_connections() > 0, config.timeout):
        rospy.logerr("set_initial_pose: nothing subscribes to %s after %.1f s (is fake_localization "
                     "running in that namespace?)", topic, config.timeout)
        sys.exit(1)
    # Under /use_sim_time, "now" is 0 until /clock ticks; rviz stamps with a running clock.
    _wait(lambda: not rospy.get_rostime().is_zero(), config.timeout)
    try:
        msg = initial_pose_msg(config.x, config.y, config.yaw, config.frame, rospy.Time.now(),
                               config.xy_std, config.yaw_std)
    except ValueError as exc:
        rospy.logerr("%s", exc)
        sys.exit(1)
    confirmed.clear()  # only estimates that follow this pose count
    pub.publish(msg)
    rospy.loginfo("set_initial_pose: %s <- (%.3f, %.3f, %.3f) in %s", topic, config.x, config.y,
                  config.yaw, config.frame)
    if config.confirm:
        if not _wait(lambda: bool(confirmed), config.timeout):
            rospy.logerr("set_initial_pose: %s/amcl_pose did not reach the pose within %.1f s",
                         topic.rsplit("/", 1)[0], config.timeout)
            sys.exit(1)
        rospy.loginfo("set_initial_pose: estimate confirmed on amcl_pose")
    else:
        time.sleep(0.3)  # let the queued message leave before the node shuts down
    rospy.signal_shutdown("done")

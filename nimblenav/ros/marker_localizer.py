"""marker_localizer: the robots' poses from the UAV's picture, sent as each robot's ``initialpose``.

What rviz's 2D Pose Estimate does by hand in the paper, from the picture the map is made of: the
TurtleBots' markers give each robot's position and, where the marker has a nose dot, its heading
(:mod:`nimblenav.mapping.robot_markers`). The node takes the same overhead image as
``map_generator`` (its ``~image_topic``) and the same scale and placement parameters, and rebuilds
the generator's own pixel -> map transform for that image (``robot_markers.map_scaling``), so the
poses are exact on the map the generator makes of it. Point ``~generator_ns`` at the generator
node (e.g. ``/map_generator``) to read its parameters instead of repeating them.

ROS Parameters (private):
    ~robots (list or {robots: list}): the fleet, as ``nimblenav.fleet.parse_robots`` reads it
        (name and rough ``pose: [x, y, yaw]`` in the map frame, the robot's colour by order).
    ~match (str, "nearest"): nearest (rough poses) | colour (plate colour = fleet colour).
    ~max_match_distance (float, 0.5): nearest rule: most metres between a rough pose and its marker.
    ~hue_tolerance (float, 15.0): colour rule: most degrees of hue between a plate and its robot.
    ~publish (bool, true): publish ``<robot>/initialpose``; false = only show the markers.
    ~once (bool, false): send initial poses from the first good picture only; later pictures (a
        new capture while the robots drive) only update the markers and the status, since a
        driving robot's localisation owns its pose (and a re-sent initial pose would reset it).
    ~image_topic (str, "image"), ~image_file (str, ""): the picture, as map_generator takes it.
    ~gsd_topic (str, ""): as map_generator's: a capture's m/px (std_msgs/Float64) replaces ~scale.
    ~generator_ns (str, ""): read the generator parameters below from this namespace (the map
        generator's private one) instead of this node's.
    ~scale, ~robot_size, ~resolution, ~canvas_width, ~canvas_height, ~fit, ~yaw, ~origin,
        ~work_px_per_cell: map_generator's parameters, same names and defaults.
    ~frame_id (str, "map"): frame of the poses.
    ~xy_std (float, 0.05), ~yaw_std (float, 0.05): covariance sent with a pose; a heading without
        nose cue gets rviz's pi/12.

Subscribers:
    <image_topic> (sensor_msgs/Image), <image_topic>/compressed (sensor_msgs/CompressedImage).
    <gsd_topic> (std_msgs/Float64) where set.

Publishers:
    /<robot>/initialpose (geometry_msgs/PoseWithCovarianceStamped): each robot's pose (~publish).
    ~markers (visualization_msgs/MarkerArray, latched): an arrow per robot in its colour with its
        name (grey, unnamed markers when matching failed), so rviz shows the poses.
    ~status (std_msgs/String, latched): "waiting: ...", "ok: <robot> (x, y, yaw) ...", "error: ...".

A bad frame, a scale that cannot be derived or markers that do not match the fleet log an error
and set the status; nothing is published to the robots and the node keeps running.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Tuple

import rospy
from geometry_msgs.msg import Point, PoseWithCovarianceStamped
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import ColorRGBA, Float64, String
from visualization_msgs.msg import Marker, MarkerArray

from nimblenav.fleet.robot import FleetError, Robot, robot_rgb
from nimblenav.fleet.robots_file import parse_robots
from nimblenav.mapping.generator import GeneratorConfig, load_image
from nimblenav.mapping.robot_markers import (
    DEFAULT_HUE_TOLERANCE_DEG,
    DEFAULT_MAX_DISTANCE_M,
    MATCH_RULES,
    LocalisedRobot,
    MarkerMatchError,
    MarkerPose,
    detect_robot_markers,
    map_scaling,
    marker_poses,
    match_markers,
)
from nimblenav.ros.map_generator import placement_params
from nimblenav.ros.msg_conv import image_from_compressed_msg, image_from_msg, set_pose2d
from nimblenav.ros.set_initial_pose import RVIZ_YAW_STD, initial_pose_msg, initialpose_topic
from nimblenav.validators import as_bool

NODE = "marker_localizer"


@dataclass(frozen=True)
class NodeConfig:
    """The node's parameters, read once and validated."""

    robots: List[Robot]
    generator: GeneratorConfig
    match: str = "nearest"
    max_distance: float = DEFAULT_MAX_DISTANCE_M
    hue_tolerance: float = DEFAULT_HUE_TOLERANCE_DEG
    publish: bool = True
    once: bool = False
    image_topic: str = "image"
    image_file: str = ""
    gsd_topic: str = ""
    frame_id: str = "map"
    xy_std: float = 0.05
    yaw_std: float = 0.05

    def __post_init__(self) -> None:
        if self.match not in MATCH_RULES:
            raise ValueError(f"~match must be one of {', '.join(MATCH_RULES)}, got {self.match!r}")
        for name in ("max_distance", "hue_tolerance", "xy_std", "yaw_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def generator_config(ns: str = "~") -> GeneratorConfig:
    """map_generator's scale and placement parameters (same names, same defaults) under ``ns``."""
    return GeneratorConfig(method="mask",  # no segmentation here: only the transform is used
                           **placement_params(ns))


def load_config() -> NodeConfig:
    """Read every ``~`` parameter (see the module docstring); ValueError / FleetError if one is bad."""
    p = rospy.get_param
    if not rospy.has_param("~robots"):
        raise FleetError("~robots is not set: give the fleet's robots (name and rough pose), "
                         "as in config/robots/*.yaml")
    robots = parse_robots(p("~robots"), "~robots")
    generator_ns = str(p("~generator_ns", "")).strip()
    return NodeConfig(
        robots=robots, generator=generator_config(generator_ns or "~"), match=str(p("~match", "nearest")),
        max_distance=float(p("~max_match_distance", DEFAULT_MAX_DISTANCE_M)),
        hue_tolerance=float(p("~hue_tolerance", DEFAULT_HUE_TOLERANCE_DEG)),
        publish=bool(p("~publish", True)), once=as_bool(p("~once", False), "~once"),
        image_topic=str(p("~image_topic", "image")),
        image_file=str(p("~image_file", "")), gsd_topic=str(p("~gsd_topic", "")),
        frame_id=str(p("~frame_id", "map")), xy_std=float(p("~xy_std", 0.05)), yaw_std=float(p("~yaw_std", 0.05)))


def _colour(rgb: Tuple[int, int, int], alpha: float = 1.0) -> ColorRGBA:
    return ColorRGBA(rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0, alpha)


def marker_array(located: Sequence[Tuple[str, float, float, float, Tuple[int, int, int]]], frame_id: str,
                 stamp: rospy.Time) -> MarkerArray:
    """A DELETEALL, then per entry ``(label, x, y, yaw, rgb)`` an arrow and its label above it."""
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)  # the previous picture's poses go
    clear.header.frame_id = frame_id
    out.markers.append(clear)
    for i, (label, x, y, yaw, rgb) in enumerate(located):
        arrow = Marker(type=Marker.ARROW, action=Marker.ADD, ns="robots", id=i)
        arrow.header.frame_id, arrow.header.stamp = frame_id, stamp
        set_pose2d(arrow.pose, x, y, yaw)
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.25, 0.05, 0.05
        arrow.color = _colour(rgb)
        text = Marker(type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, ns="labels", id=i, text=label)
        text.header.frame_id, text.header.stamp = frame_id, stamp
        text.pose.position = Point(x, y, 0.3)
        text.pose.orientation.w = 1.0
        text.scale.z = 0.15
        text.color = _colour(rgb)
        out.markers += [arrow, text]
    return out


class LatestFrame:
    """A one-slot queue: a newer frame replaces one not yet started; ``get`` blocks until one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: Optional[Tuple[str, Callable[[], Any], Optional[str]]] = None

    def put(self, label: str, decode: Callable[[], Any], scale: Optional[str]) -> None:
        with self._cond:
            self._item = (label, decode, scale)
            self._cond.notify()

    def get(self, timeout: float = 0.5) -> Optional[Tuple[str, Callable[[], Any], Optional[str]]]:
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


class MarkerLocalizerNode:
    """Publishers and subscribers; every picture goes through :meth:`process` on a worker thread."""

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        self.status_pub = rospy.Publisher("~status", String, queue_size=1, latch=True)
        self.markers_pub = rospy.Publisher("~markers", MarkerArray, queue_size=1, latch=True)
        self.pose_pubs = {r.name: rospy.Publisher(initialpose_topic(r.name), PoseWithCovarianceStamped, queue_size=1)
                          for r in config.robots} if config.publish else {}
        self.gsd: Optional[float] = None
        self.sent = False  # initial poses went out (~once: no more)
        self.slot = LatestFrame()
        if config.gsd_topic:
            rospy.Subscriber(config.gsd_topic, Float64, self._on_gsd, queue_size=1)
        if config.image_file:
            self.slot.put(f"file {config.image_file}", lambda: load_image(config.image_file), None)
        rospy.Subscriber(config.image_topic, Image, self._on_image, queue_size=1, buff_size=2 ** 24)
        rospy.Subscriber(config.image_topic + "/compressed", CompressedImage, self._on_compressed,
                         queue_size=1, buff_size=2 ** 24)
        topic = rospy.resolve_name(config.image_topic)
        self._status(f"waiting: no picture yet on {topic} (sensor_msgs/Image) or {topic}/compressed")
        self.worker = threading.Thread(target=self._work, name=NODE, daemon=True)
        self.worker.start()

    def _on_gsd(self, msg: Float64) -> None:
        self.gsd = float(msg.data)

    def _scale(self) -> Optional[str]:
        # As map_generator: the capture's GSD, published just before its image, replaces ~scale.
        if not self.config.gsd_topic or self.gsd is None:
            return None
        return f"mpp:{self.gsd!r}"

    def _on_image(self, msg: Image) -> None:
        self.slot.put(f"Image {msg.width}x{msg.height} {msg.encoding}", lambda: image_from_msg(msg), self._scale())

    def _on_compressed(self, msg: CompressedImage) -> None:
        self.slot.put(f"CompressedImage {msg.format or '?'}", lambda: image_from_compressed_msg(msg), self._scale())

    def _work(self) -> None:
        while not rospy.is_shutdown():
            item = self.slot.get()
            if item is not None:
                self.process(*item)

    def _status(self, text: str) -> None:
        self.status_pub.publish(String(data=text))

    def process(self, label: str, decode: Callable[[], Any],
                scale: Optional[str] = None) -> Optional[List[LocalisedRobot]]:
        """Decode, detect, convert, match, show and send; on any error log it, set the status, carry on."""
        cfg = self.config
        markers: List[MarkerPose] = []
        try:
            if cfg.gsd_topic and scale is None:
                raise ValueError(f"no ground sample distance received on {rospy.resolve_name(cfg.gsd_topic)} "
                                 "(std_msgs/Float64, m/px), so the frame cannot be scaled as the map generator does")
            generator = cfg.generator if scale is None else dataclasses.replace(cfg.generator, scale=scale)
            image = decode()
            scaled, _ = map_scaling(image, generator)
            markers = marker_poses(detect_robot_markers(image), scaled)
            located = match_markers(markers, cfg.robots, cfg.match, max_distance=cfg.max_distance,
                                    hue_tolerance_deg=cfg.hue_tolerance)
        except Exception as exc:  # noqa: BLE001 - one bad picture must not kill the node
            rospy.logerr("%s: %s: %s; no pose sent", NODE, label, exc)
            kind = "mismatch" if isinstance(exc, MarkerMatchError) else "error"
            self._status(f"error: {label}: {kind}: {exc}")
            # What was seen is still shown, unnamed and grey, so the user can see what went wrong.
            self.markers_pub.publish(marker_array(
                [(f"#{i}?", m.x, m.y, m.axis_yaw if m.yaw is None else m.yaw, (160, 160, 160))
                 for i, m in enumerate(markers)], cfg.frame_id, rospy.Time.now()))
            return None
        index = {r.name: i for i, r in enumerate(cfg.robots)}
        stamp = rospy.Time.now()
        self.markers_pub.publish(marker_array(
            [(r.name if r.heading_known else f"{r.name} (front?)", r.x, r.y, r.yaw, robot_rgb(index[r.name]))
             for r in located], cfg.frame_id, stamp))
        send = cfg.publish and not (cfg.once and self.sent)
        for r in located:
            if r.note:
                rospy.logwarn("%s: %s", NODE, r.note)
            if send:
                self.pose_pubs[r.name].publish(initial_pose_msg(
                    r.x, r.y, r.yaw, cfg.frame_id, stamp, cfg.xy_std, cfg.yaw_std if r.heading_known else RVIZ_YAW_STD))
        self.sent = self.sent or send
        poses = " ".join(f"{r.name} ({r.x:.3f}, {r.y:.3f}, {r.yaw:.3f}{'' if r.heading_known else '?'})"
                         for r in located)
        sent = ("sent" if send else "shown only (~publish false)" if not cfg.publish
                else "shown only (~once: the initial poses were sent from an earlier picture)")
        rospy.loginfo("%s: %s: %s %s", NODE, label, sent, poses)
        self._status(f"ok: {label}: {sent}: {poses}")
        return located


def main() -> int:
    """Entry point of ``scripts/marker_localizer``: 1 on bad parameters, else spin until shutdown."""
    rospy.init_node(NODE)
    try:
        config = load_config()
    except (ValueError, TypeError) as exc:  # FleetError is a ValueError
        rospy.logfatal("%s: bad parameters: %s", NODE, exc)
        rospy.Publisher("~status", String, queue_size=1, latch=True).publish(String(data=f"error: parameters: {exc}"))
        rospy.sleep(0.5)  # let the latched status leave
        return 1
    MarkerLocalizerNode(config)
    rospy.spin()
    return 0

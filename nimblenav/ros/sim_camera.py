"""sim_camera: a simulated downward camera on the UAV, over a generated arena (:mod:`nimblenav.uav.sim_camera`).

It renders what a nadir camera on the vehicle sees, from the vehicle's local pose as
``uav_bridge`` publishes it, so ``uav_bridge ~camera_source:=topic:/sim_camera/image`` captures a
picture whose ground sample distance is the real geometry (altitude / focal length), not a given
scale. The scene is a generated arena (its ground size per pixel is exact) or an image file with
its metres per pixel.

ROS Parameters (private):
    ~scene_image (str, ""): a top-down BGR image file (north up); "" = a generated arena scene.
    ~scene_m_per_px (float, 0): its metres per pixel (required with ~scene_image).
    ~scene_seed (int, 0), ~arena_size_m (float, 4.0), ~maze_cells (int, 5): the generated scene.
    ~robots (list or {robots: list}, none): robots (``nimblenav.fleet.parse_robots``'s format) whose
        markers are painted at their poses, in their fleet colours with a nose dot: with the
        scene's centre at the map origin and the camera nose north, the map frame is the scene's
        ENU frame, so these poses are where the simulated robots really are.
    ~scene_origin ([east, north], [0, 0]): where the scene's centre lies in the vehicle's local
        ENU frame (m).
    ~focal_px (float, 1100.0), ~image_width (int, 1280), ~image_height (int, 960): the camera; give
        uav_bridge the same values.
    ~pose_topic (str, "/uav_bridge/pose"): geometry_msgs/PoseStamped, the vehicle in local ENU.
    ~rate (float, 5.0): frames per second.

Subscribers:
    <pose_topic> (geometry_msgs/PoseStamped); ~obstacle (geometry_msgs/PointStamped): paint a dark
    ``~obstacle_size`` m box at (x, y) of the local ENU frame into the scene, for every later
    frame (a new obstacle on the ground, for the next capture).

Publishers:
    ~image (sensor_msgs/Image, bgr8): what the camera sees, while the vehicle is above 0.5 m.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
import rospy
from geometry_msgs.msg import PointStamped, PoseStamped
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from nimblenav.fleet import Robot, parse_robots
from nimblenav.fleet.robot import robot_rgb
from nimblenav.ros.msg_conv import image_to_msg, quaternion_to_yaw
from nimblenav.uav.capture import CameraModel
from nimblenav.uav.sim_camera import GroundScene, render
from nimblenav.validators import as_float, as_int

#: Below this height (m) the camera sees nothing useful (the vehicle is on the ground).
MIN_ALTITUDE_M = 0.5


@dataclass(frozen=True)
class SimCameraConfig:
    """The node's parameters, read once (see the module docstring)."""

    scene_image: str = ""
    scene_m_per_px: float = 0.0
    scene_seed: int = 0
    arena_size_m: float = 4.0
    maze_cells: int = 5
    robots: Tuple[Robot, ...] = ()
    scene_origin: Tuple[float, float] = (0.0, 0.0)
    focal_px: float = 1100.0
    image_width: int = 1280
    image_height: int = 960
    pose_topic: str = "/uav_bridge/pose"
    rate: float = 5.0
    obstacle_size: float = 0.3


def load_config() -> SimCameraConfig:
    """The private parameters, checked (ValueError naming the one that is wrong)."""
    d = SimCameraConfig()
    p = rospy.get_param
    origin = p("~scene_origin", list(d.scene_origin))
    if not isinstance(origin, (list, tuple)) or len(origin) != 2:
        raise ValueError(f"~scene_origin must be [east, north] in metres, got {origin!r}")
    return SimCameraConfig(
        scene_image=str(p("~scene_image", d.scene_image)),
        scene_m_per_px=as_float(p("~scene_m_per_px", d.scene_m_per_px), "~scene_m_per_px", minimum=0.0),
        scene_seed=as_int(p("~scene_seed", d.scene_seed), "~scene_seed"),
        arena_size_m=as_float(p("~arena_size_m", d.arena_size_m), "~arena_size_m", minimum=1.0),
        maze_cells=as_int(p("~maze_cells", d.maze_cells), "~maze_cells", minimum=1),
        robots=tuple(parse_robots(p("~robots"), "~robots")) if rospy.has_param("~robots") else (),
        scene_origin=(as_float(origin[0], "~scene_origin east"), as_float(origin[1], "~scene_origin north")),
        focal_px=as_float(p("~focal_px", d.focal_px), "~focal_px", minimum=0.0, exclusive_minimum=True),
        image_width=as_int(p("~image_width", d.image_width), "~image_width", minimum=16),
        image_height=as_int(p("~image_height", d.image_height), "~image_height", minimum=16),
        pose_topic=str(p("~pose_topic", d.pose_topic)),
        rate=as_float(p("~rate", d.rate), "~rate", minimum=0.0, exclusive_minimum=True),
        obstacle_size=as_float(p("~obstacle_size", d.obstacle_size), "~obstacle_size", minimum=0.0,
                               exclusive_minimum=True))


def load_scene(cfg: SimCameraConfig) -> GroundScene:
    """The ground under the vehicle: the image file, or a generated arena with its exact scale."""
    if cfg.scene_image:
        import cv2

        image = cv2.imread(cfg.scene_image, cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError(f"~scene_image {cfg.scene_image}: cannot be read as an image")
        if not cfg.scene_m_per_px > 0:
            raise ValueError("~scene_m_per_px must be > 0 with ~scene_image (the file's metres per pixel)")
        return GroundScene(image, cfg.scene_m_per_px, cfg.scene_origin)
    from nimblenav.scenes.arena import RobotMarkerSpec, make_arena_scene

    # the arena's scale first (the same seed and size give the same frame), then the markers at it
    plain = make_arena_scene(seed=cfg.scene_seed, shadow=True, marker=True, arena_size_m=cfg.arena_size_m,
                             maze_cells=cfg.maze_cells)
    if not cfg.robots:
        return GroundScene(plain.image, plain.metres_per_pixel, cfg.scene_origin)
    mpp, (h, w) = plain.metres_per_pixel, plain.image.shape[:2]
    specs = [RobotMarkerSpec(pose=(w / 2 + (r.x - cfg.scene_origin[0]) / mpp, h / 2 - (r.y - cfg.scene_origin[1]) / mpp,
                                   r.yaw), colour=robot_rgb(i), nose=True) for i, r in enumerate(cfg.robots)]
    scene = make_arena_scene(seed=cfg.scene_seed, shadow=True, arena_size_m=cfg.arena_size_m,
                             maze_cells=cfg.maze_cells, robots=specs)
    return GroundScene(scene.image, scene.metres_per_pixel, cfg.scene_origin)


class SimCameraNode:
    """Renders a frame per tick from the latest vehicle pose."""

    def __init__(self, cfg: SimCameraConfig) -> None:
        self.cfg = cfg
        self.scene = load_scene(cfg)
        self.camera = CameraModel(cfg.focal_px, cfg.image_width, cfg.image_height)
        self.lock = threading.Lock()
        self.pose: Optional[Tuple[float, float, float, float]] = None  # east, north, up, yaw
        self.pub = rospy.Publisher("~image", Image, queue_size=1)
        rospy.Subscriber(cfg.pose_topic, PoseStamped, self._on_pose, queue_size=1)
        rospy.Subscriber("~obstacle", PointStamped, self._on_obstacle, queue_size=10)
        rospy.loginfo("sim_camera: %dx%d px scene at %.4f m/px, centre at (%.2f, %.2f) ENU; f = %.0f px",
                      self.scene.image.shape[1], self.scene.image.shape[0], self.scene.m_per_px,
                      *cfg.scene_origin, cfg.focal_px)

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        with self.lock:
            self.pose = (float(p.x), float(p.y), float(p.z), quaternion_to_yaw(msg.pose.orientation))

    def _on_obstacle(self, msg: PointStamped) -> None:
        """Paint a dark box on the ground at (x, y) ENU; later frames show it."""
        s = self.scene
        half = max(1, int(round(self.cfg.obstacle_size / s.m_per_px / 2)))
        col = int(round(s.image.shape[1] / 2 + (msg.point.x - s.origin_en[0]) / s.m_per_px))
        row = int(round(s.image.shape[0] / 2 - (msg.point.y - s.origin_en[1]) / s.m_per_px))
        with self.lock:
            image = s.image.copy()
            image[max(0, row - half):row + half, max(0, col - half):col + half] = (30, 30, 30)
            self.scene = GroundScene(image, s.m_per_px, s.origin_en, s.background)
        rospy.loginfo("sim_camera: obstacle %.2f m wide painted at (%.2f, %.2f)", self.cfg.obstacle_size,
                      msg.point.x, msg.point.y)

    def tick(self) -> None:
        with self.lock:
            pose, scene = self.pose, self.scene
        if pose is None or pose[2] < MIN_ALTITUDE_M:
            return
        try:
            frame = render(scene, self.camera, pose[0], pose[1], pose[2], pose[3])
        except ValueError as exc:  # one bad pose must not stop the camera
            rospy.logwarn_throttle(10.0, "sim_camera: %s", exc)
            return
        header = Header(stamp=rospy.Time.now(), frame_id="uav/camera")
        self.pub.publish(image_to_msg(np.ascontiguousarray(frame), header))


def main() -> None:
    """Entry point of ``scripts/sim_camera``."""
    rospy.init_node("sim_camera")
    try:
        node = SimCameraNode(load_config())
    except ValueError as exc:
        rospy.logfatal("sim_camera: %s", exc)
        raise SystemExit(1) from exc
    rate = rospy.Rate(node.cfg.rate)
    while not rospy.is_shutdown():
        node.tick()
        try:
            rate.sleep()
        except rospy.ROSInterruptException:
            break

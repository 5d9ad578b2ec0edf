"""map_generator: the UAV's overhead picture becomes the fleet's map (files + a served map).

A thin adapter around :func:`nimblenav.mapping.generator.generate_map`: read the parameters
once, take a picture from a file or the camera topic, write ``<output>.pgm`` / ``<output>.yaml``
(each atomically) and serve the map with map_server's interface (latched ``map`` and
``map_metadata``, the ``static_map`` service: :class:`nimblenav.ros.map_server.MapServer`), so the
robots use it directly. Each new capture replaces the served map for every subscriber: the
costmaps' static layers, the simulator and the goal dispatcher take it while the robots drive.

ROS Parameters (private):
    ~method (str, "controlled"): controlled | unet | mask (see the generator).
    ~checkpoint (str, ""): U-Net weights (method unet).
    ~fast (bool, false): the controlled pipeline's fast path.
    ~map_rule (str, "refined"): refined | paper (the paper's literal Otsu map); method controlled.
    ~sigma_rule (str, "opencv"): opencv (σ 8.6 for 55, what the paper's code ran) | paper (7.8).
    ~sigma, ~roi_mode, ~roi_point ([x, y] or "x,y"), ~relative_threshold, ~fill_holes_px,
        ~roi_hull, ~dilate_ksize, ~blur_ksize, ~second_blur_ksize: the other ControlledParams of
        nimblenav.segmentation.controlled under their own names (unset = the pipeline's default;
        set with another method = a bad parameter). The map YAML records them under nimblenav:.
    ~scale (str, "auto"): auto | roi:X,Y,W,H | gsd:ALT_M,FOCAL_PX | gsd:ALT_M,FOCAL_MM,SENSOR_MM | mpp:V.
    ~robot_size (float, 0.178): the robot's longest side (m) for roi/auto scales.
    ~resolution (float, 0.05): m/cell.
    ~canvas_width, ~canvas_height (int, 384): map size in cells.
    ~fit (str, "error"): error | crop | grow when the picture exceeds the canvas.
    ~yaw (float, 0.0): rotation applied to the picture, rad counter-clockwise.
    ~origin (str or [x, y], "centre"): centre | lower-left | [x, y] of the lower-left corner.
    ~free_fraction (float, 0.9): share of a cell that must be free for it to be free.
    ~clear_robot (bool, true): mark the robot's rectangle free when the scale came from it.
    ~clear_markers (bool, false): mark every robot marker in the picture free (a fleet seen from
        the UAV: the robots must start on free cells).
    ~image_format (str, "pgm"): pgm | png.
    ~output (str, ""): output path without extension; empty = publish only, write no files.
    ~debug_dir (str, ""): also write debug PNGs there.
    ~image_file (str, ""): generate once from this file at start-up instead of (before) the topic.
    ~image_topic (str, "image"): sensor_msgs/Image topic; ``<image_topic>/compressed`` is
        subscribed as sensor_msgs/CompressedImage too.
    ~once (bool, false): stop listening to the topic after the first map made.
    ~serve_map (bool, true): serve with map_server's interface (``map``, ``map_metadata``,
        ``static_map``, relative to the node's namespace and remappable, as map_server's); false
        when a map_server serves the written files instead.
    ~map_topic (str, "~map"): a second latched copy of the grid (skipped when it resolves to the
        served ``map``).
    ~gsd_topic (str, ""): e.g. "/uav_bridge/gsd" (std_msgs/Float64, m/px, latched by uav_bridge
        with each ~image): every topic frame is scaled ``mpp:<gsd>`` with the GSD of its capture,
        instead of ~scale; a frame arriving with no GSD yet, or one that is not a positive number,
        is refused (status "refused: ..."), the previous map stays. Empty = ~scale for every frame.
    ~frame_id (str, "map"): the grid's header frame.
    ~work_px_per_cell (float, 10.0): frames finer than this many pixels per map cell are reduced
        (an integer box mean) before segmentation; 0 = always full resolution.
    ~max_pixels (int, 60000000): a frame with more pixels is refused (before decoding where the
        size is known: Image fields, PNG/JPEG header); status "refused: ..."; 0 = no limit.
    ~timeout (float, 60.0): seconds one frame may take; generation runs in a child process that
        is killed at the deadline (status "error: ... stopped after ..."); 0 = no limit, in-process.

Subscribers:
    <image_topic> (sensor_msgs/Image): bgr8, rgb8, bgra8, rgba8 or mono8; others are refused.
    <image_topic>/compressed (sensor_msgs/CompressedImage): anything OpenCV decodes.
    <gsd_topic> (std_msgs/Float64): the capture's ground sample distance, when ~gsd_topic is set.

Publishers:
    map (nav_msgs/OccupancyGrid, latched), map_metadata (nav_msgs/MapMetaData, latched): the
        last map made (with ~serve_map); nothing before the first.
    <map_topic> (nav_msgs/OccupancyGrid, latched): the last map made.
    ~status (std_msgs/String, latched): "waiting: ...", "ok: <summary>", "refused: <reason>" (over
        ~max_pixels, no GSD) or "error: <reason>" (bad frame, timeout).

Services:
    static_map (nav_msgs/GetMap): the last map made (with ~serve_map), advertised once there is one.

Pictures are processed on a worker thread through a one-slot queue (a newer picture replaces
one not yet started), so callbacks never block; a bad picture logs an error, sets the status
and the node keeps running. A refused or timed-out frame leaves the previous map (files, the
latched grids and static_map's answer) as it was (:mod:`nimblenav.mapping.budget`).
"""
from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Tuple

import rospy
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Float64, String

from nimblenav.mapping.budget import (
    DEFAULT_MAX_PIXELS,
    DEFAULT_TIMEOUT_S,
    FrameBudget,
    FrameRefusedError,
    encoded_size,
    run_bounded,
)
from nimblenav.mapping.generator import (
    CONTROLLED_OPTIONS,
    GeneratedMap,
    GeneratorConfig,
    controlled_params,
    load_image,
)
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.ros.map_server import MapServer
from nimblenav.ros.msg_conv import image_from_compressed_msg, image_from_msg, occupancy_map_to_msg
from nimblenav.validators import as_bool

#: What :meth:`MapGeneratorNode._capture_scale` returns for a frame it refused.
_REFUSED = "refused"


@dataclass(frozen=True)
class NodeConfig:
    """The node's parameters, read once and validated."""

    generator: GeneratorConfig
    output: str
    debug_dir: str
    image_file: str
    image_topic: str
    once: bool
    map_topic: str
    frame_id: str
    budget: FrameBudget = FrameBudget()
    serve_map: bool = True
    gsd_topic: str = ""


def _origin_param(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(float(v) for v in value)
    return str(value)


def placement_params(ns: str = "~") -> Dict[str, Any]:
    """The scale and placement parameters under ``ns`` (this node's names, GeneratorConfig's
    defaults) as GeneratorConfig keyword arguments: read one way by the map generator and by
    whoever must place image points on its map (``marker_localizer ~generator_ns``)."""
    prefix = ns if ns.endswith(("/", "~")) else ns + "/"
    d = {f.name: f.default for f in dataclasses.fields(GeneratorConfig)}

    def p(name: str, default: Any) -> Any:
        return rospy.get_param(prefix + name, default)

    height, width = d["canvas_cells"]
    return {"scale": str(p("scale", d["scale"])), "robot_size_m": float(p("robot_size", d["robot_size_m"])),
            "resolution": float(p("resolution", d["resolution"])),
            "canvas_cells": (int(p("canvas_height", height)), int(p("canvas_width", width))),
            "fit": str(p("fit", d["fit"])), "yaw": float(p("yaw", d["yaw"])),
            "origin": _origin_param(p("origin", d["origin"])),
            "work_px_per_cell": float(p("work_px_per_cell", d["work_px_per_cell"]))}


def load_config() -> NodeConfig:
    """Read every ``~`` parameter (see the module docstring); raises ValueError if one is bad."""
    p = rospy.get_param
    generator = GeneratorConfig(
        method=str(p("~method", "controlled")),
        checkpoint=str(p("~checkpoint", "")) or None,
        **placement_params("~"),
        free_fraction=float(p("~free_fraction", 0.9)),
        clear_robot=bool(p("~clear_robot", True)),
        clear_markers=as_bool(p("~clear_markers", False), "~clear_markers"),
        fast=bool(p("~fast", False)),
        image_format=str(p("~image_format", "pgm")),
        # Only the parameters that are set: the rest keep ControlledParams' defaults.
        controlled=controlled_params({name: p("~" + name) for name in CONTROLLED_OPTIONS
                                      if rospy.has_param("~" + name)}),
    )
    budget = FrameBudget(max_pixels=int(p("~max_pixels", DEFAULT_MAX_PIXELS)),
                         timeout_s=float(p("~timeout", DEFAULT_TIMEOUT_S)))
    return NodeConfig(generator=generator, output=str(p("~output", "")), debug_dir=str(p("~debug_dir", "")),
                      image_file=str(p("~image_file", "")), image_topic=str(p("~image_topic", "image")),
                      once=bool(p("~once", False)), map_topic=str(p("~map_topic", "~map")),
                      frame_id=str(p("~frame_id", "map")), budget=budget,
                      serve_map=bool(p("~serve_map", True)), gsd_topic=str(p("~gsd_topic", "")))


class LatestSlot:
    """A one-item queue: ``put`` replaces what is waiting; ``get`` blocks until an item or stop."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: Optional[Tuple[str, Callable[[], Any], Optional[str]]] = None
        self._stopped = False

    def put(self, label: str, decode: Callable[[], Any], scale: Optional[str] = None) -> None:
        """Queue a frame (``scale``: the frame's own scale source, e.g. ``mpp:<gsd>``; None = ~scale)."""
        with self._cond:
            self._item = (label, decode, scale)
            self._cond.notify()

    def get(self) -> Optional[Tuple[str, Callable[[], Any], Optional[str]]]:
        with self._cond:
            while self._item is None and not self._stopped:
                self._cond.wait(0.5)
            item, self._item = self._item, None
            return item

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()


class MapGeneratorNode:
    """Publishers and subscribers; every picture goes through :meth:`process`."""

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        # map_server's interface (latched map, map_metadata, static_map), shared with map_server
        self.server = MapServer(None, config.frame_id, change_map=False) if config.serve_map else None
        self.map_pub: Optional[rospy.Publisher] = None
        if not (self.server is not None and rospy.resolve_name(config.map_topic) == rospy.resolve_name("map")):
            self.map_pub = rospy.Publisher(config.map_topic, OccupancyGrid, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher("~status", String, queue_size=1, latch=True)
        self.gsd: Optional[float] = None  # the latest capture's m/px from ~gsd_topic
        if config.gsd_topic:
            rospy.Subscriber(config.gsd_topic, Float64, self._on_gsd, queue_size=1)
        self.slot = LatestSlot()
        self.maps_made = 0
        self.subscribers = []
        if config.image_file:
            self.slot.put(f"file {config.image_file}", lambda: load_image(config.image_file))
        self.subscribers = [
            rospy.Subscriber(config.image_topic, Image, self._on_image, queue_size=1, buff_size=2 ** 24),
            rospy.Subscriber(config.image_topic + "/compressed", CompressedImage, self._on_compressed,
                             queue_size=1, buff_size=2 ** 24),
        ]
        topic = rospy.resolve_name(config.image_topic)
        self._status(f"waiting: reading {config.image_file}" if config.image_file else
                     f"waiting: no picture yet on {topic} (sensor_msgs/Image) or {topic}/compressed")
        self.worker = threading.Thread(target=self._work, name="map_generator", daemon=True)
        self.worker.start()

    def _on_image(self, msg: Image) -> None:
        # Decoding happens on the worker, so a bad frame is reported like any other failure;
        # an oversized one is refused here, before its pixels are touched.
        label = f"Image {msg.width}x{msg.height} {msg.encoding}"
        scale = self._capture_scale(label)
        if scale != _REFUSED and self._admit(label, (msg.width, msg.height)):
            self.slot.put(label, lambda: image_from_msg(msg), scale)

    def _on_compressed(self, msg: CompressedImage) -> None:
        label = f"CompressedImage {msg.format or '?'} {len(msg.data)} bytes"
        scale = self._capture_scale(label)
        if scale != _REFUSED and self._admit(label, encoded_size(msg.data)):
            self.slot.put(label, lambda: image_from_compressed_msg(msg), scale)

    def _on_gsd(self, msg: Float64) -> None:
        self.gsd = float(msg.data)

    def _capture_scale(self, label: str) -> Optional[str]:
        """The frame's scale from ~gsd_topic (``mpp:<gsd>``), None without one, or _REFUSED.

        uav_bridge publishes a capture's GSD just before its image, both latched, so the GSD at
        hand when the frame arrives is the one that came with it. A frame without a usable GSD is
        refused (status set, the previous map stays): ~scale was not meant for it.
        """
        topic = self.config.gsd_topic
        if not topic:
            return None
        gsd = self.gsd
        if gsd is None:
            problem = f"no ground sample distance received on {rospy.resolve_name(topic)} (std_msgs/Float64, m/px)"
        elif not (math.isfinite(gsd) and gsd > 0):
            problem = f"the ground sample distance {gsd!r} m/px from {rospy.resolve_name(topic)} is not positive"
        else:
            return f"mpp:{gsd!r}"
        self._refused(label, ValueError(problem + ", so the frame cannot be scaled"))
        return _REFUSED

    def _admit(self, label: str, size: Optional[Tuple[int, int]]) -> bool:
        """False (logged, status set) when the frame's known size is over ``~max_pixels``."""
        if size is None:
            return True  # checked again after decoding
        try:
            self.config.budget.check_size(*size)
        except FrameRefusedError as exc:
            self._refused(label, exc)
            return False
        return True

    def _refused(self, label: str, exc: Exception) -> None:
        rospy.logwarn("map_generator: %s: %s; the previous map stays", label, exc)
        self._status(f"refused: {label}: {exc}")

    def _work(self) -> None:
        while not rospy.is_shutdown():
            item = self.slot.get()
            if item is None:
                return
            self.process(*item)

    def process(self, label: str, decode: Callable[[], Any], scale: Optional[str] = None) -> Optional[GeneratedMap]:
        """Decode, generate, write and serve; on any error log it, set the status, carry on.

        ``scale`` replaces ``~scale`` for this frame (its own GSD). The files are written (each
        atomically) before the map is served, so a reader of the new /map finds the new files.
        """
        cfg = self.config
        generator = cfg.generator if scale is None else dataclasses.replace(cfg.generator, scale=scale)
        try:
            image = decode()
            result = run_bounded(image, generator, cfg.output or None, debug_dir=cfg.debug_dir or None,
                                 budget=cfg.budget)
        except FrameRefusedError as exc:
            self._refused(label, exc)
            return None
        except Exception as exc:  # noqa: BLE001 - one bad picture must not kill the node
            rospy.logerr("map_generator: %s: %s", label, exc)
            self._status(f"error: {label}: {exc}")
            return None
        scaled = result.scaled
        occ = OccupancyMap(data=scaled.grid, resolution=scaled.resolution, origin=scaled.origin)
        if self.server is not None:
            msg = self.server.publish(occ)  # replaces the last map for every subscriber
        else:
            msg = occupancy_map_to_msg(occ, cfg.frame_id)
        if self.map_pub is not None:
            self.map_pub.publish(msg)
        self.maps_made += 1
        if not cfg.output:
            rospy.logwarn_once("map_generator: ~output is empty, so no map files are written")
        rospy.loginfo("map_generator: %s: %s (%.0f ms)", label, result.summary(), result.timings_ms["total"])
        self._status(f"ok: {result.summary()}")
        if cfg.once:
            for sub in self.subscribers:
                sub.unregister()
            self.subscribers = []
        return result

    def _status(self, text: str) -> None:
        self.status_pub.publish(String(data=text))

    def shutdown(self) -> None:
        self.slot.stop()


def main() -> None:
    """Start the node (see the module docstring for its interface)."""
    rospy.init_node("map_generator")
    try:
        config = load_config()
    except (ValueError, TypeError) as exc:
        rospy.logfatal("map_generator: bad parameter: %s", exc)
        raise SystemExit(2) from None
    node = MapGeneratorNode(config)
    rospy.on_shutdown(node.shutdown)
    rospy.spin()

"""uav_bridge: the UAV over MAVLink 2 as ROS topics and services (telemetry, capture, take-off, land).

A thin adapter around :mod:`nimblenav.uav`: a :class:`~nimblenav.uav.link.MavlinkLink` reads the
vehicle, a timer publishes its latest telemetry, and services fly it and take the overhead picture
that the map generator scales by ground sample distance. The node never exits on link loss: the
link reconnects by itself, ``~link_up`` says when, and services answer ``success: false`` meanwhile.

ROS Parameters (private):
    ~connection (str, "udpin:0.0.0.0:14550"): pymavlink connection string: udpin:/udpout:/tcp:/tcpin:
        HOST:PORT or a serial device (``/dev/ttyACM0`` for a PixHawk's USB, ``/dev/ttyUSB0`` + ~baud).
    ~baud (int, 115200): serial baud rate (57600 for SiK radios, 921600 for a TELEM companion link).
    ~source_system (int, 255), ~source_component (int, 190): our MAVLink ids.
    ~target_system (int, 0): vehicle system id; 0 = the first vehicle heard.
    ~signing_key_file (str, ""): MAVLink 2 signing key file (passphrase or 64 hex digits); "" = unsigned.
    ~require_signing (bool, true): with a key, drop (and count) unsigned messages.
    ~connect_timeout (float, 10.0): wait for the first heartbeat before warning (the link keeps trying).
    ~link_timeout (float, 5.0): silence after which the link is down and reopened.
    ~reconnect_interval (float, 2.0): how often a down link is reopened.
    ~stream_rate (float, 10.0): telemetry rate asked of the vehicle (Hz); 0 = leave its rates alone.
    ~publish_rate (float, 10.0): telemetry publishing rate (Hz).
    ~frame_id (str, "uav/base_link"): NavSatFix frame; ~local_frame_id (str, "uav/odom"): ENU frame of
        ~pose; ~camera_frame_id (str, "uav/camera"): frame of the captured image and camera info.
    ~camera_source (str, ""): "" (no camera), a device index ("0"), an image/video/device path, or
        ``topic:<name>`` for a sensor_msgs/Image topic (bgr8, rgb8, bgra8, rgba8, mono8).
    ~frame_timeout (float, 2.0), ~frame_max_age (float, 0.5): topic source: wait for a frame at most
        frame_timeout; one received up to frame_max_age before the trigger counts as taken at it.
    ~trigger (str, "digicam"): digicam | image_start_capture | none.
    ~require_feedback (bool, true): a capture fails without the vehicle's camera report.
    ~focal_px (float, 0): focal length in pixels at ~image_width; or ~focal_mm + ~sensor_width_mm.
    ~focal_mm (float, 3.04), ~sensor_width_mm (float, 3.68): datasheet figures (Pi Camera v2 defaults).
    ~image_width (int, 3280), ~image_height (int, 2464): the resolution focal_px belongs to.
    ~ack_timeout (float, 3.0), ~feedback_timeout (float, 3.0): command ACK and camera report waits.
    ~capture_link_wait (float, 10.0): a capture whose link is lost midway waits this long for the vehicle,
        then is taken again once; 0 = refuse it at once ("UAV link lost during capture; ...").
    ~takeoff_altitude (float, 20.0): altitude above home for ~takeoff (m).
    ~auto_capture_altitude (float, 0.0): > 0: capture once, when hovering there (m above ground).
    ~auto_capture_tolerance (float, 0.5), ~auto_capture_steady (float, 2.0): hover definition.

Publishers (all private):
    ~fix (sensor_msgs/NavSatFix): global position (altitude MSL as MAVLink gives it).
    ~altitude (std_msgs/Float64): height above ground (fresh rangefinder, else above home), m.
    ~pose (geometry_msgs/PoseStamped): local position and attitude, ENU / FLU (REP 103), ~local_frame_id.
    ~mode (std_msgs/String), ~armed (std_msgs/Bool): from the heartbeat.
    ~link_up (std_msgs/Bool, latched): vehicle heard within ~link_timeout.
    ~status (std_msgs/String, latched, 1 Hz): JSON of link state and counters (signing rejections...,
        captures_retried and captures_refused_link_lost).
    ~image (sensor_msgs/Image, bgr8, latched), ~camera_info (sensor_msgs/CameraInfo, latched, same
        header), ~gsd (std_msgs/Float64, latched, m/px), ~capture_altitude (std_msgs/Float64,
        latched, m), ~capture_fix (sensor_msgs/NavSatFix, latched, same header), ~capture_pose
        (geometry_msgs/PoseStamped, latched, same header): the last capture and its instant.

Services (std_srvs/Trigger):
    ~capture: trigger the camera, take the frame, publish it with its telemetry and GSD.
    ~takeoff: GUIDED, arm, take off to ~takeoff_altitude (returns on the take-off ACK).
    ~land: land where the vehicle is.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image, NavSatFix, NavSatStatus
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger, TriggerResponse

from nimblenav.ros.msg_conv import camera_info_msg, image_from_msg, image_to_msg, pose3d_stamped
from nimblenav.uav import capture as cap
from nimblenav.uav import commands
from nimblenav.uav import telemetry as tm
from nimblenav.uav.link import ConnectionStringError, LinkError, MavlinkLink, SigningConfig, SigningKeyError


@dataclass(frozen=True)
class BridgeConfig:
    """The node's parameters, read once and validated (see the module docstring)."""

    connection: str
    baud: int
    source_system: int
    source_component: int
    target_system: int
    signing_key_file: str
    require_signing: bool
    connect_timeout: float
    link_timeout: float
    reconnect_interval: float
    stream_rate: float
    publish_rate: float
    frame_id: str
    local_frame_id: str
    camera_frame_id: str
    camera_source: str
    frame_timeout: float
    frame_max_age: float
    trigger: str
    require_feedback: bool
    camera: cap.CameraModel
    ack_timeout: float
    feedback_timeout: float
    capture_link_wait: float
    takeoff_altitude: float
    auto_capture_altitude: float
    auto_capture_tolerance: float
    auto_capture_steady: float

    def __post_init__(self) -> None:
        for name in ("connect_timeout", "link_timeout", "reconnect_interval", "publish_rate", "frame_timeout",
                     "ack_timeout", "feedback_timeout", "takeoff_altitude"):
            if not getattr(self, name) > 0:
                raise ValueError(f"~{name} must be positive, got {getattr(self, name)}")
        if self.capture_link_wait < 0:
            raise ValueError(f"~capture_link_wait must be >= 0, got {self.capture_link_wait}")
        if self.trigger not in cap.TRIGGERS:
            raise ValueError(f"~trigger must be one of {', '.join(cap.TRIGGERS)}, got {self.trigger!r}")


def load_config() -> BridgeConfig:
    """Read every ``~`` parameter once; raises ValueError naming a bad one."""
    p = rospy.get_param
    width, height = int(p("~image_width", 3280)), int(p("~image_height", 2464))
    focal_px = float(p("~focal_px", 0.0))
    if focal_px > 0:
        camera = cap.CameraModel(focal_px, width, height)
    else:
        camera = cap.CameraModel.from_sensor(float(p("~focal_mm", 3.04)), float(p("~sensor_width_mm", 3.68)),
                                             width, height)
    return BridgeConfig(
        connection=str(p("~connection", "udpin:0.0.0.0:14550")),
        baud=int(p("~baud", 115200)),
        source_system=int(p("~source_system", 255)),
        source_component=int(p("~source_component", 190)),
        target_system=int(p("~target_system", 0)),
        signing_key_file=str(p("~signing_key_file", "")),
        require_signing=bool(p("~require_signing", True)),
        connect_timeout=float(p("~connect_timeout", 10.0)),
        link_timeout=float(p("~link_timeout", 5.0)),
        reconnect_interval=float(p("~reconnect_interval", 2.0)),
        stream_rate=float(p("~stream_rate", 10.0)),
        publish_rate=float(p("~publish_rate", 10.0)),
        frame_id=str(p("~frame_id", "uav/base_link")),
        local_frame_id=str(p("~local_frame_id", "uav/odom")),
        camera_frame_id=str(p("~camera_frame_id", "uav/camera")),
        camera_source=str(p("~camera_source", "")),
        frame_timeout=float(p("~frame_timeout", 2.0)),
        frame_max_age=float(p("~frame_max_age", 0.5)),
        trigger=str(p("~trigger", "digicam")),
        require_feedback=bool(p("~require_feedback", True)),
        camera=camera,
        ack_timeout=float(p("~ack_timeout", 3.0)),
        feedback_timeout=float(p("~feedback_timeout", 3.0)),
        capture_link_wait=float(p("~capture_link_wait", 10.0)),
        takeoff_altitude=float(p("~takeoff_altitude", 20.0)),
        auto_capture_altitude=float(p("~auto_capture_altitude", 0.0)),
        auto_capture_tolerance=float(p("~auto_capture_tolerance", 0.5)),
        auto_capture_steady=float(p("~auto_capture_steady", 2.0)),
    )


class TopicFrameSource:
    """A frame source fed by a sensor_msgs/Image topic: the callback only stores the latest message."""

    def __init__(self, topic: str, timeout_s: float, max_age_s: float) -> None:
        self.topic = topic
        self.timeout_s = timeout_s
        self.max_age_s = max_age_s
        self._cond = threading.Condition()
        self._msg: Optional[Image] = None
        self._received = 0.0
        self._sub = rospy.Subscriber(topic, Image, self._on_image, queue_size=1, buff_size=2 ** 24)

    def _on_image(self, msg: Image) -> None:
        with self._cond:
            self._msg, self._received = msg, time.monotonic()
            self._cond.notify_all()

    def __call__(self) -> np.ndarray:
        asked = time.monotonic()
        with self._cond:
            fresh = self._cond.wait_for(lambda: self._msg is not None and self._received >= asked - self.max_age_s,
                                        self.timeout_s)
            msg = self._msg
        if not fresh or msg is None:
            raise cap.CaptureError(f"no image on {self.topic} within {self.timeout_s:g} s of the trigger")
        try:
            return image_from_msg(msg)
        except ValueError as exc:
            raise cap.CaptureError(f"image on {self.topic}: {exc}") from exc


def _no_camera() -> np.ndarray:
    raise cap.CaptureError("no camera source configured: set ~camera_source (device, file or topic:<name>)")


def navsatfix_msg(lat: float, lon: float, alt: float, header: Any) -> NavSatFix:
    """A NavSatFix with a fix and unknown covariance."""
    fix = NavSatFix()
    fix.header = header
    fix.status.status = NavSatStatus.STATUS_FIX
    fix.status.service = NavSatStatus.SERVICE_GPS
    fix.latitude, fix.longitude, fix.altitude = lat, lon, alt
    fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return fix


def pose_msg(snapshot: tm.Telemetry, header: Any) -> PoseStamped:
    """PoseStamped of the local position and attitude in ENU / FLU."""
    return pose3d_stamped(*tm.enu_pose(snapshot.local, snapshot.attitude), header)


class UavBridgeNode:
    """Publishers, services and the link; see the module docstring."""

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        signing = None
        if config.signing_key_file:
            signing = SigningConfig.from_file(config.signing_key_file, require=config.require_signing)
        self.link = MavlinkLink(
            config.connection, baud=config.baud, source_system=config.source_system,
            source_component=config.source_component, target_system=config.target_system or None,
            signing=signing, link_timeout_s=config.link_timeout, reconnect_interval_s=config.reconnect_interval,
            stream_rate_hz=config.stream_rate, on_link_change=self._on_link_change,
        )
        self.fix_pub = rospy.Publisher("~fix", NavSatFix, queue_size=5)
        self.alt_pub = rospy.Publisher("~altitude", Float64, queue_size=5)
        self.pose_pub = rospy.Publisher("~pose", PoseStamped, queue_size=5)
        self.mode_pub = rospy.Publisher("~mode", String, queue_size=5)
        self.armed_pub = rospy.Publisher("~armed", Bool, queue_size=5)
        self.link_pub = rospy.Publisher("~link_up", Bool, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher("~status", String, queue_size=1, latch=True)
        self.image_pub = rospy.Publisher("~image", Image, queue_size=1, latch=True)
        self.info_pub = rospy.Publisher("~camera_info", CameraInfo, queue_size=1, latch=True)
        self.gsd_pub = rospy.Publisher("~gsd", Float64, queue_size=1, latch=True)
        self.capture_alt_pub = rospy.Publisher("~capture_altitude", Float64, queue_size=1, latch=True)
        self.capture_fix_pub = rospy.Publisher("~capture_fix", NavSatFix, queue_size=1, latch=True)
        self.capture_pose_pub = rospy.Publisher("~capture_pose", PoseStamped, queue_size=1, latch=True)
        self.capturer = cap.Capturer(
            self.link, self._frame_source(), config.camera, trigger=config.trigger,
            ack_timeout_s=config.ack_timeout, feedback_timeout_s=config.feedback_timeout,
            require_feedback=config.require_feedback, link_wait_s=config.capture_link_wait,
        )
        self.captures_retried = 0
        self.captures_refused_link_lost = 0
        self._published = {"position": 0.0, "attitude": 0.0, "local": 0.0, "state": 0.0}
        self._opened = False
        self._started = time.monotonic()
        self._warned_no_vehicle = False
        self.link_pub.publish(Bool(data=False))
        self._services = [
            rospy.Service("~capture", Trigger, self._guard(self._capture)),
            rospy.Service("~takeoff", Trigger, self._guard(self._takeoff)),
            rospy.Service("~land", Trigger, self._guard(self._land)),
        ]
        self._try_open()
        self._timers = [
            rospy.Timer(rospy.Duration.from_sec(1.0 / config.publish_rate), self._publish_telemetry),
            rospy.Timer(rospy.Duration.from_sec(1.0), self._publish_status),
        ]
        if config.auto_capture_altitude > 0:
            threading.Thread(target=self._auto_capture, name="auto-capture", daemon=True).start()
        rospy.on_shutdown(self.link.close)

    # ------------------------------------------------------------------ set-up
    def _frame_source(self) -> Callable[[], np.ndarray]:
        source = self.config.camera_source.strip()
        if not source:
            return _no_camera
        if source.startswith("topic:"):
            return TopicFrameSource(source[len("topic:"):], self.config.frame_timeout, self.config.frame_max_age)
        return cap.open_camera_source(source)

    def _try_open(self, _event: Any = None) -> None:
        """Open the endpoint; retried every ~reconnect_interval until it exists (a PixHawk plugged in later)."""
        if self._opened or rospy.is_shutdown():
            return
        try:
            self.link.open()
            self._opened = True
            rospy.loginfo("uav_bridge: listening on %s", self.config.connection)
        except LinkError as exc:
            rospy.logwarn_throttle(30.0, f"uav_bridge: {exc}; retrying every {self.config.reconnect_interval:.1f} s")
            rospy.Timer(rospy.Duration.from_sec(self.config.reconnect_interval), self._try_open, oneshot=True)

    def _on_link_change(self, up: bool) -> None:
        (rospy.loginfo if up else rospy.logwarn)("uav_bridge: link %s on %s", "up" if up else "DOWN",
                                                 self.config.connection)
        self.link_pub.publish(Bool(data=up))

    # ------------------------------------------------------------------ publishing
    def _header(self, host_stamp: float, frame_id: str) -> Any:
        """A header stamped with ROS time of a host ``time.time()`` instant (sim time safe)."""
        msg = rospy.Header()
        msg.frame_id = frame_id
        age = max(0.0, time.time() - host_stamp)
        msg.stamp = rospy.Time.now() - rospy.Duration.from_sec(age)
        return msg

    def _publish_telemetry(self, _event: Any = None) -> None:
        snap = self.link.telemetry()
        try:
            if snap.position is not None and snap.position.stamp > self._published["position"]:
                self._published["position"] = snap.position.stamp
                header = self._header(snap.position.stamp, self.config.frame_id)
                pos = snap.position
                self.fix_pub.publish(navsatfix_msg(pos.lat_deg, pos.lon_deg, pos.alt_msl_m, header))
                agl = snap.altitude_agl_m()
                if agl is not None:
                    self.alt_pub.publish(Float64(data=agl))
            newest = max(s.stamp for s in (snap.local, snap.attitude) if s is not None) if (
                snap.local or snap.attitude) else 0.0
            if newest > max(self._published["local"], self._published["attitude"]):
                self._published["local"] = self._published["attitude"] = newest
                self.pose_pub.publish(pose_msg(snap, self._header(newest, self.config.local_frame_id)))
            if snap.state is not None and snap.state.stamp > self._published["state"]:
                self._published["state"] = snap.state.stamp
                self.mode_pub.publish(String(data=snap.state.mode))
                self.armed_pub.publish(Bool(data=snap.state.armed))
        except Exception as exc:  # one bad sample must not stop the timer
            rospy.logwarn_throttle(10.0, f"uav_bridge: telemetry not published: {exc}")

    def _publish_status(self, _event: Any = None) -> None:
        stats = self.link.stats
        if (not self.link.link_up and not self._warned_no_vehicle
                and time.monotonic() - self._started > self.config.connect_timeout and stats.reconnects == 0
                and stats.link_losses == 0):
            self._warned_no_vehicle = True
            rospy.logwarn("uav_bridge: no vehicle heartbeat on %s after %.0f s (unsigned dropped: %d, bad "
                          "signatures: %d); still listening", self.config.connection, self.config.connect_timeout,
                          stats.unsigned_rejected, stats.bad_signature)
        status = {"link_up": self.link.link_up, "connection": self.config.connection,
                  "target_system": self.link.target_system, "captures_retried": self.captures_retried,
                  "captures_refused_link_lost": self.captures_refused_link_lost, **vars(stats)}
        self.status_pub.publish(String(data=json.dumps(status, sort_keys=True)))

    def publish_capture(self, shot: cap.Capture) -> None:
        """Publish a capture: image, camera info, GSD, and the telemetry of its instant, one header."""
        header = self._header(shot.stamp, self.config.camera_frame_id)
        height, width = shot.image.shape[:2]
        fix_header = self._header(shot.stamp, self.config.frame_id)
        fix_header.stamp = header.stamp
        source = shot.feedback if shot.feedback is not None else shot.telemetry.position
        if source is not None:
            lat = source.lat_deg
            lon = source.lon_deg
            alt = source.alt_msl_m
            self.capture_fix_pub.publish(navsatfix_msg(lat, lon, alt, fix_header))
        pose_header = self._header(shot.stamp, self.config.local_frame_id)
        pose_header.stamp = header.stamp
        self.capture_pose_pub.publish(pose_msg(shot.telemetry, pose_header))
        self.capture_alt_pub.publish(Float64(data=shot.altitude_m))
        self.gsd_pub.publish(Float64(data=shot.gsd_m_per_px))
        self.info_pub.publish(camera_info_msg(self.config.camera.camera_matrix(width, height), width, height, header))
        self.image_pub.publish(image_to_msg(shot.image, header))

    # ------------------------------------------------------------------ services
    def _guard(self, handler: Callable[[], str]) -> Callable[[Any], TriggerResponse]:
        """Wrap a handler: its text on success, the error's on failure; never raise into rospy."""

        def serve(_request: Any) -> TriggerResponse:
            try:
                return TriggerResponse(success=True, message=handler())
            except (LinkError, ValueError) as exc:
                rospy.logwarn("uav_bridge: %s", exc)
                return TriggerResponse(success=False, message=str(exc))
            except Exception as exc:  # anything else is a bug, but the node stays up
                rospy.logerr("uav_bridge: unexpected %s: %s", type(exc).__name__, exc)
                return TriggerResponse(success=False, message=f"{type(exc).__name__}: {exc}")

        return serve

    def _require_link(self) -> None:
        if not self.link.link_up:
            raise LinkError(f"no vehicle on {self.config.connection} (link down); try again when ~link_up is true")

    def _capture(self) -> str:
        self._require_link()
        try:
            shot = self.capturer.capture()
        except cap.CaptureLinkLostError:
            self.captures_refused_link_lost += 1
            raise
        # only a complete capture is published: a refused one leaves the last capture's topics alone
        self.publish_capture(shot)
        height, width = shot.image.shape[:2]
        retried = ""
        if shot.attempts > 1:
            self.captures_retried += 1
            retried = "retried after the UAV link was lost and came back: "
        return (f"{retried}{width}x{height} image at {shot.altitude_m:.2f} m ({shot.altitude_source}), "
                f"gsd {shot.gsd_m_per_px:.5f} m/px, footprint {shot.footprint_m[0]:.1f} x {shot.footprint_m[1]:.1f} m")

    def _takeoff(self) -> str:
        self._require_link()
        timeout = self.config.ack_timeout
        commands.set_mode(self.link, "GUIDED", timeout)
        commands.arm(self.link, timeout)
        commands.takeoff(self.link, self.config.takeoff_altitude, timeout)
        return f"taking off to {self.config.takeoff_altitude:g} m above home"

    def _land(self) -> str:
        self._require_link()
        commands.land(self.link, self.config.ack_timeout)
        return "landing"

    def _auto_capture(self) -> None:
        """Capture once when hovering at ~auto_capture_altitude; keeps trying across link losses."""
        cfg = self.config
        while not rospy.is_shutdown():
            try:
                shot = self.capturer.capture_when_hovering(cfg.auto_capture_altitude, cfg.auto_capture_tolerance,
                                                           cfg.auto_capture_steady, timeout_s=60.0)
                self.publish_capture(shot)
                rospy.loginfo("uav_bridge: auto capture at %.2f m, gsd %.5f m/px", shot.altitude_m,
                              shot.gsd_m_per_px)
                return
            except LinkError as exc:
                rospy.logdebug("uav_bridge: auto capture not yet: %s", exc)
                time.sleep(0.5)


def main() -> None:
    """Run the node (parameters in the module docstring)."""
    rospy.init_node("uav_bridge")
    handler = logging.StreamHandler()  # the library logs through `logging`; show it on the node's stderr
    handler.setFormatter(logging.Formatter("[%(levelname)s] [%(name)s]: %(message)s"))
    logging.getLogger("nimblenav.uav").addHandler(handler)
    try:
        node = UavBridgeNode(load_config())
    except (ConnectionStringError, SigningKeyError, ValueError, cap.CaptureError) as exc:
        rospy.logfatal("uav_bridge: %s", exc)
        return
    rospy.spin()
    node.link.close()

"""NimbleNav's map_server: the same interface as navigation/map_server, in Python.

Usage, as the real one: ``map_server <map.yaml>`` or the deprecated ``map_server <image> <res>``
(then ``~negate``, ``~occupied_thresh`` and ``~free_thresh`` are read, origin 0, trinary).
Publishes latched ``map`` and ``map_metadata``; serves ``static_map`` (nav_msgs/GetMap) and
``change_map`` (nav_msgs/LoadMap); ``~frame_id`` (default ``map``). Under ``/use_sim_time`` it
publishes nothing until ``/clock`` ticks, as the real node does.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import List, Optional

import rospy
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap, GetMapResponse, LoadMap, LoadMapResponse

from nimblenav.mapping.map_files import (
    FREE_THRESH,
    OCCUPIED_THRESH,
    MapFileError,
    OccupancyMap,
    read_legacy_map,
    read_map,
)
from nimblenav.ros.msg_conv import occupancy_map_to_msg

USAGE = ("Usage: map_server <map.yaml>\n"
         "       map_server <map> <resolution>   (deprecated: origin 0, trinary mode)")


@dataclass(frozen=True)
class MapServerConfig:
    """The node's parameters, read once (defaults as the real node's)."""

    frame_id: str = "map"
    # Only the deprecated ``map_server <image> <resolution>`` form reads these three.
    negate: bool = False
    occupied_thresh: float = OCCUPIED_THRESH
    free_thresh: float = FREE_THRESH


def load_config() -> MapServerConfig:
    """Read the private parameters."""
    d = MapServerConfig()
    return MapServerConfig(frame_id=str(rospy.get_param("~frame_id", d.frame_id)),
                           negate=bool(rospy.get_param("~negate", d.negate)),
                           occupied_thresh=float(rospy.get_param("~occupied_thresh", d.occupied_thresh)),
                           free_thresh=float(rospy.get_param("~free_thresh", d.free_thresh)))


def load_from_args(args: List[str], config: MapServerConfig) -> OccupancyMap:
    """The map named on the command line, in either of map_server's two forms."""
    if len(args) == 1:
        return read_map(args[0])
    if len(args) == 2:
        try:
            resolution = float(args[1])
        except ValueError:
            raise MapFileError(f"resolution '{args[1]}' is not a number\n{USAGE}") from None
        rospy.logwarn("Using deprecated map server interface. Please switch to new interface")
        return read_legacy_map(args[0], resolution, config.negate, config.occupied_thresh, config.free_thresh)
    raise MapFileError(USAGE)


class MapServer:
    """map_server's interface for one map that may be replaced: reusable by any map source.

    Publishes latched ``map`` and ``map_metadata`` and serves ``static_map`` (nav_msgs/GetMap),
    all relative to the node's namespace as the real node's; ``change_map`` (nav_msgs/LoadMap)
    when ``change_map`` is true. :meth:`publish` may be called again with a new map: the latched
    messages and the service answer are replaced together, so every subscriber (costmaps, the
    simulator, the dispatcher) gets the new map and a late one gets only the newest. Without a
    first map nothing is published and ``static_map`` is advertised only once one is, as the real
    node offers it only after loading (callers such as amcl wait for the service).
    """

    def __init__(self, occ: Optional[OccupancyMap], frame_id: str, change_map: bool = True) -> None:
        self.frame_id = frame_id
        self.map_pub = rospy.Publisher("map", OccupancyGrid, queue_size=1, latch=True)
        self.meta_pub = rospy.Publisher("map_metadata", MapMetaData, queue_size=1, latch=True)
        self.msg: Optional[OccupancyGrid] = None
        self._service: Optional[rospy.Service] = None
        if occ is not None:
            self.publish(occ)
        if change_map:
            rospy.Service("change_map", LoadMap, self._change_map)

    def publish(self, occ: OccupancyMap, stamp: Optional[rospy.Time] = None) -> OccupancyGrid:
        """Serve ``occ`` from now on (replacing any earlier map); returns the message sent."""
        msg = occupancy_map_to_msg(occ, self.frame_id, stamp)
        self.msg = msg  # one reference swap: static_map answers the old or the new map, whole
        rospy.loginfo("Read a %d X %d map @ %.3f m/cell", occ.width, occ.height, occ.resolution)
        self.meta_pub.publish(msg.info)
        self.map_pub.publish(msg)
        if self._service is None:
            self._service = rospy.Service("static_map", GetMap, self._static_map)
        return msg

    def _static_map(self, _req) -> GetMapResponse:
        rospy.loginfo("Sending map")
        return GetMapResponse(map=self.msg)

    def _change_map(self, req) -> LoadMapResponse:
        rospy.loginfo("Loading map from yaml file %s", req.map_url)
        try:
            occ = read_map(req.map_url)
        except MapFileError as exc:
            rospy.logerr("Could not load the map: %s", exc)
            return LoadMapResponse(result=LoadMapResponse.RESULT_UNDEFINED_FAILURE)
        return LoadMapResponse(map=self.publish(occ), result=LoadMapResponse.RESULT_SUCCESS)


def wait_for_valid_time() -> None:
    """ros::Time::waitForValid(): under sim time, block until /clock has ticked."""
    while not rospy.is_shutdown() and rospy.Time.now().is_zero():
        rospy.rostime.wallsleep(0.01)


def main(argv: Optional[List[str]] = None) -> None:
    args = rospy.myargv(argv if argv is not None else sys.argv)[1:]
    rospy.init_node("map_server", anonymous=True)
    config = load_config()
    try:
        occ = load_from_args(args, config)
    except MapFileError as exc:
        rospy.logfatal("map_server could not load the map: %s", exc)
        sys.exit(255)  # the real node exits with -1
    wait_for_valid_time()
    if rospy.is_shutdown():
        return
    MapServer(occ, config.frame_id)
    rospy.spin()

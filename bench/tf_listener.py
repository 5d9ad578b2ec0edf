"""Benchmark: what one robot's tf listener costs as the fleet grows, full listener against robot_tf's.

A private ROS master, one publisher process sending a fleet's tf traffic as the stand-in stack
sends it (the simulator's odometry of all N robots in one message at 30 Hz, each robot's
``map -> odom`` from fake_localization at the ground-truth rate, each robot's wheel transforms
from robot_state_publisher at its publish rate, and each robot's static URDF frames on
``/tf_static``), and two listener processes for ``turtle_0`` running side by side on the same
traffic: ``tf2_ros.TransformListener`` and ``nimblenav.ros.robot_tf.RobotTransformListener``.
Each listener looks up ``map -> turtle_0/base_scan`` at 10 Hz (what a costmap does) and counts
failures; the figure is each listener's CPU (% of one core, from /proc) over ``--duration``.
A fleet has 2 such listeners per robot (move_base, fake_localization), so
``2 N x cpu`` is the fleet's tf cost.

    python bench/tf_listener.py [--robots 2 8 16 32] [--duration 10]

Last line: ``tf_listener: full_pct_16=... robot_pct_16=... ratio_16=...`` (largest N given).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Dict, List

from procs import cpu_description, cpu_seconds, free_port  # bench/procs.py

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def publisher(n: int, gt_rate: float, wheel_rate: float) -> None:
    import rospy
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    rospy.init_node("fleet_tf")
    pub = rospy.Publisher("/tf", TFMessage, queue_size=None)
    static = rospy.Publisher("/tf_static", TFMessage, queue_size=10, latch=True)

    def tf(parent: str, child: str, x: float = 0.0) -> TransformStamped:
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x = x
        t.transform.rotation.w = 1.0
        return t

    names = [f"turtle_{i}" for i in range(n)]
    static.publish(TFMessage([tf(f"{r}/base_footprint", f"{r}/base_link") for r in names]
                             + [tf(f"{r}/base_link", f"{r}/base_scan", -0.032) for r in names]))
    odom = [tf(f"{r}/odom", f"{r}/base_footprint") for r in names]
    loc = [tf("map", f"{r}/odom") for r in names]
    wheels = [[tf(f"{r}/base_link", f"{r}/wheel_left_link"), tf(f"{r}/base_link", f"{r}/wheel_right_link")]
              for r in names]
    step, rate = 0, rospy.Rate(30)
    while not rospy.is_shutdown():
        now = rospy.Time.now()
        for t in odom:
            t.header.stamp = now
        pub.publish(TFMessage(odom))
        if step % max(1, round(30 / gt_rate)) == 0:
            for t in loc:
                t.header.stamp = now + rospy.Duration(0.1)  # fake_localization's transform_tolerance
                pub.publish(TFMessage([t]))
        if step % max(1, round(30 / wheel_rate)) == 0:
            for pair in wheels:
                for t in pair:
                    t.header.stamp = now
                pub.publish(TFMessage(pair))
        step += 1
        rate.sleep()


def listener(kind: str, duration: float) -> None:
    import rospy
    import tf2_ros

    from nimblenav.ros.robot_tf import RobotTransformListener

    rospy.init_node(f"listener_{kind}")
    buf = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
    keep = tf2_ros.TransformListener(buf) if kind == "full" else RobotTransformListener(buf, "turtle_0/")
    ok = failed = 0
    end = time.monotonic() + duration
    while time.monotonic() < end and not rospy.is_shutdown():
        try:
            buf.lookup_transform("map", "turtle_0/base_scan", rospy.Time(0))
            ok += 1
        except tf2_ros.TransformException:
            failed += 1
        time.sleep(0.1)
    del keep
    print(f"lookups ok={ok} failed={failed}", flush=True)


def measure(n: int, duration: float, gt_rate: float, wheel_rate: float) -> Dict[str, float]:
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://localhost:{port}", PYTHONPATH=ROOT + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    procs: List[subprocess.Popen] = [subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    me = [sys.executable, os.path.abspath(__file__)]
    try:
        time.sleep(1.5)
        procs.append(subprocess.Popen([*me, "--role", "publisher", "--robots", str(n), "--gt-rate", str(gt_rate),
                                       "--wheel-rate", str(wheel_rate)], env=env))
        time.sleep(1.0)
        listeners = {kind: subprocess.Popen([*me, "--role", kind, "--duration", str(duration + 2.0)], env=env,
                                            stdout=subprocess.PIPE, text=True)
                     for kind in ("full", "robot")}
        time.sleep(2.0)  # connected; start counting
        before = {k: cpu_seconds([p.pid], "--role") for k, p in listeners.items()}
        time.sleep(duration)
        after = {k: cpu_seconds([p.pid], "--role") for k, p in listeners.items()}
        out: Dict[str, float] = {}
        for kind, proc in listeners.items():
            text, _ = proc.communicate(timeout=30)
            out[kind] = 100.0 * (after[kind] - before[kind]) / duration
            print(f"  N={n:2d} {kind:5s} listener: {out[kind]:5.1f} % of a core; {text.strip()}")
        return out
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 8, 16, 32])
    ap.add_argument("--duration", type=float, default=10.0, help="wall seconds measured per fleet size")
    ap.add_argument("--gt-rate", type=float, default=10.0, help="map -> odom per robot, Hz (Stage's 10)")
    ap.add_argument("--wheel-rate", type=float, default=10.0,
                    help="robot_state_publisher's wheel transforms per robot, Hz")
    ap.add_argument("--role", choices=("publisher", "full", "robot"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "publisher":
        publisher(args.robots[0], args.gt_rate, args.wheel_rate)
        return
    if args.role:
        listener(args.role, args.duration)
        return
    print(cpu_description())
    print(f"tf traffic per robot: odometry 30 Hz (one message for all), map -> odom {args.gt_rate:g} Hz, "
          f"wheels {args.wheel_rate:g} Hz")
    results = {n: measure(n, args.duration, args.gt_rate, args.wheel_rate) for n in args.robots}
    for n, r in results.items():
        print(f"N={n:2d}: full {r['full']:5.1f} %, robot_tf {r['robot']:5.1f} % of a core per listener; "
              f"fleet (2 N listeners): {2 * n * r['full'] / 100:.2f} vs {2 * n * r['robot'] / 100:.2f} cores")
    n = max(results)
    r = results[n]
    print(f"tf_listener: full_pct_{n}={r['full']:.1f} robot_pct_{n}={r['robot']:.1f} "
          f"ratio_{n}={r['full'] / max(r['robot'], 1e-3):.1f}")


if __name__ == "__main__":
    main()

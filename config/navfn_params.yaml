# navfn/NavfnROS global planner (navfn_ros.cpp defaults; TurtleBot3 uses these too).
# http://wiki.ros.org/navfn
NavfnROS:
  allow_unknown: true
  default_tolerance: 0.0
  visualize_potential: false
  planner_window_x: 0.0
  planner_window_y: 0.0

cmake_minimum_required(VERSION 3.0.2)
project(nimblenav)

find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# Every file in scripts/ is a one-line entry point into nimblenav.ros.<node>.main().
file(GLOB NIMBLENAV_SCRIPTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scripts/*)
catkin_install_python(PROGRAMS ${NIMBLENAV_SCRIPTS}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

foreach(dir launch config maps urdf rviz)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${dir})
    install(DIRECTORY ${dir} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  endif()
endforeach()

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # Every integration suite under test/rostest is registered; adding a .test file is enough.
  file(GLOB NIMBLENAV_ROSTESTS CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}
    ${PROJECT_SOURCE_DIR}/test/rostest/*.test)
  list(REMOVE_ITEM NIMBLENAV_ROSTESTS test/rostest/stage_real_time.test)  # needs stage_ros: below
  foreach(rostest_file ${NIMBLENAV_ROSTESTS})
    add_rostest(${rostest_file})
  endforeach()

  # The suites that drive robots run again on the paper's stack (real move_base, map_server and
  # fake_localization on Stage) where it is installed: Noetic's apt packages, or on Debian 12
  # ./setup.sh --upstream. Their results are named <suite>__nav_ros__sim_stage.xml etc.
  find_package(move_base QUIET)
  find_package(map_server QUIET)
  find_package(fake_localization QUIET)
  find_package(stage_ros QUIET)
  if(move_base_FOUND AND map_server_FOUND AND fake_localization_FOUND AND stage_ros_FOUND)
    message(STATUS "nimblenav: the real navigation stack and stage_ros are installed: "
                   "robot-driving suites run on both stacks")
    foreach(suite multi_turtle dispatcher_own_goals dispatcher_pool dispatcher_obstacle_stack
                  dispatcher_agent_lost_stack dispatcher_refused_stack map_update)
      add_rostest(test/rostest/${suite}.test ARGS nav:=ros sim:=stage)
    endforeach()
    # The demo end to end on the paper's stack, in an arena without maze walls: in the default
    # 5x5 maze (0.8 m corridors) the real TrajectoryPlannerROS gets stuck at wall ends and
    # reaches only some goals (README, "Two stacks"; bench/nav_compare.py measures it).
    add_rostest(test/rostest/demo_end_to_end.test ARGS nav:=ros sim:=stage maze_cells:=1)
    # each stack with the other's simulator, once
    add_rostest(test/rostest/dispatcher_own_goals.test ARGS nav:=ros sim:=lite)
    add_rostest(test/rostest/dispatcher_own_goals.test ARGS nav:=lite sim:=stage)
    add_rostest(test/rostest/stage_real_time.test ARGS nav:=ros)
  else()
    message(STATUS "nimblenav: real navigation stack or stage_ros not installed: "
                   "suites run on the stand-ins only (./setup.sh --upstream builds them)")
  endif()
endif()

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
  foreach(rostest_file ${NIMBLENAV_ROSTESTS})
    add_rostest(${rostest_file})
  endforeach()
endif()

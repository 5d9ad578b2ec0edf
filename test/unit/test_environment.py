"""The virtual environment sees Debian's (or Noetic's) ROS modules and the pinned libraries together."""
from __future__ import annotations

import io
import os
import sys

import pytest


def test_ros_and_ml_libraries_import_together():
    import actionlib  # noqa: F401
    import cv2
    import numpy
    import pymavlink  # noqa: F401
    import rospy  # noqa: F401
    import tf2_ros  # noqa: F401
    import torch
    from move_base_msgs.msg import MoveBaseAction  # noqa: F401

    assert cv2.__version__ and torch.__version__
    assert tuple(int(p) for p in numpy.__version__.split(".")[:2]) < (2, 3), \
        "numpy >= 2.3 breaks genpy's numpy_msg (ndarray.tostring)"


def test_interpreter_is_the_venv_made_from_the_system_python():
    assert sys.prefix != sys.base_prefix, "tests must run inside NimbleNav's virtual environment"
    assert os.path.realpath(sys.base_prefix).startswith(("/usr", "/opt/ros")), sys.base_prefix


def test_pinned_numpy_serialises_numpy_msg():
    import numpy
    from rospy.numpy_msg import numpy_msg
    from sensor_msgs.msg import LaserScan

    msg = numpy_msg(LaserScan)()
    msg.ranges = numpy.arange(360, dtype=numpy.float32)
    msg.intensities = numpy.zeros(360, dtype=numpy.float32)
    buf = io.BytesIO()
    msg.serialize_numpy(buf, numpy)
    back = numpy_msg(LaserScan)().deserialize_numpy(buf.getvalue(), numpy)
    numpy.testing.assert_array_equal(back.ranges, msg.ranges)


@pytest.mark.parametrize("module", ["nimblenav.mapping.map_files", "nimblenav.scenes.grids"])
def test_library_modules_import_without_rospy(module):
    import importlib
    import subprocess

    code = (f"import sys, importlib; importlib.import_module({module!r}); "
            "sys.exit(1 if 'rospy' in sys.modules else 0)")
    assert importlib.util.find_spec(module) is not None
    assert subprocess.call([sys.executable, "-c", code]) == 0, f"{module} imports rospy"

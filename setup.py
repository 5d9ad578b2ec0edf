"""Python package of NimbleNav, installed by catkin_python_setup()."""
from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import find_packages, setup

setup(**generate_distutils_setup(
    packages=find_packages(include=["nimblenav", "nimblenav.*"]),
    package_dir={"": "."},
    # the shipped U-Net checkpoint (nimblenav.segmentation.unet.SHIPPED_CHECKPOINT): installed
    # with the package, so `catkin_make install` and pip installs find it as the devel space does
    package_data={"nimblenav.segmentation.unet": ["weights/*.pt"]},
))

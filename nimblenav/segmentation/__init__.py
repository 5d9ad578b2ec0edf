"""Overhead image -> binary free-space mask: the controlled OpenCV pipeline and the U-Net."""

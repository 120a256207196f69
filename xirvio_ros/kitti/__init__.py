"""Typed readers for the KITTI odometry and raw layouts, OXTS packets, calibration and IMU files.

Every reader validates its input and raises :class:`xirvio_ros.errors.XirvioError` naming the
file, the line and what was expected. Times are integer nanoseconds (``t_ns``), UTC.
"""

"""xirvio_ros: XIRVIO visual-inertial odometry as a ROS 2 Jazzy package.

The package is split by concern (see ``DESIGN.md`` of the project): ``geometry`` and ``kitti``
are pure libraries, ``synth`` writes synthetic KITTI-format data, and only ``node`` imports rclpy.
"""

__version__ = "0.1.0"

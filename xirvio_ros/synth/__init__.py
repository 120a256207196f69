"""The synthetic KITTI world.

Trajectories, a ray-cast renderer, IMU simulation, degradations and writers for the KITTI
odometry and raw layouts, so every later stage has data without the KITTI download.
"""

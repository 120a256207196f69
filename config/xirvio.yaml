# Parameters of vio_node (node name xirvio). Every one is declared with a description and range;
# iterations, mc_samples, adaptive_*, publish_tf and max_imu_gap can be changed at run time with
# `ros2 param set`; the others are read once at start-up.
xirvio:
  ros__parameters:
    model_path: ""          # exported .ts (xirvio export); "": the shipped models/xirvio_synth.ts
    device: auto            # auto (CUDA when available), cpu or cuda
    native_iterations: true # on a CPU, G_T's iterations by the compiled kernel (needs cc)
    rest_detection: true    # hold the pose at rest, learn the gyro bias there (false: model only)
    iterations: 0           # refinement iterations per frame, 0..64; 0: as trained
    mc_samples: 1           # Monte-Carlo noise samples per frame, 1..64 (covariance: their spread)
    adaptive_iterations: false  # stop once the critic has converged (iterations: the cap)
    adaptive_threshold: 1.0 # a critic-score rise above this counts as an improvement, 0..1e6
    adaptive_patience: 5    # iterations without an improvement before it stops, 1..64
    seed: -1                # noise seed; -1: random each run (xirvio replay --seed N to compare)
    odom_frame: odom
    base_frame: base_link
    publish_tf: true        # broadcast odom -> base_link (needs tf2_ros)
    max_imu_gap: 0.05       # seconds, 0.001..1; a longer IMU gap marks the step degraded
    extrinsic: [0.0]        # [0.0]: camera pose in base_link from TF (needs tf2_ros; no estimate
                            # until it resolves); or [x, y, z, qx, qy, qz, qw] (kitti2bag prints it)
    imu_extrinsic: [0.0]    # [0.0]: IMU pose in base_link from TF (without tf2_ros: the samples as
                            # they are, one WARN); or [x, y, z, qx, qy, qz, qw] (rotation used)
    camera_k: [0.0]         # [0.0]: intrinsics from camera_info (the image topic's sibling); or
                            # [fx, fy, cx, cy] in pixels of the images, for a camera without one

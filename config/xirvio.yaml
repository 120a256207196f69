# Parameters of vio_node (node name xirvio). Every one is declared with a description and range;
# iterations and mc_samples can be changed at run time with `ros2 param set`.
xirvio:
  ros__parameters:
    model_path: ""          # exported .ts (xirvio export); "": the shipped models/xirvio_synth.ts
    device: auto            # auto (CUDA when available), cpu or cuda
    iterations: 0           # refinement iterations per frame; 0: as trained (16)
    mc_samples: 1           # Monte-Carlo noise samples per frame (covariance from their spread)
    seed: -1                # noise seed; -1: random each run (xirvio replay --seed N to compare)
    odom_frame: odom
    base_frame: base_link
    publish_tf: true        # broadcast odom -> base_link (needs tf2_ros)
    max_imu_gap: 0.05       # seconds; a longer IMU gap marks the step degraded
    extrinsic: [0.0]        # [0.0]: camera pose in base_link from TF (needs tf2_ros; no estimate
                            # until it resolves); or [x, y, z, qx, qy, qz, qw] (kitti2bag prints it)

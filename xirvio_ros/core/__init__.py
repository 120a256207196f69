# Copyright 2026 xirvio_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The lowest layer, which imports nothing of the project.

Errors, names, geometry, IMU maths, frame selection, cameras, metrics, uncertainty, option
ranges, the adaptive stop rule, DIS flow and the compute device. No model, no file output, no ROS.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'adaptive': (
        'ADAPTIVE_CHUNK',
        'adaptive_chunk_size',
        'adaptive_scan',
    ),
    'camera': (
        'CameraWarp',
        'canonical_camera',
        'CANONICAL_SOURCE',
        'COVERAGE_WARN',
        'DISTORTION_MODELS',
        'EQUIDISTANT',
        'fisheye_image',
        'fisheye_radius',
        'Intrinsics',
        'kitti_camera',
        'MAX_FOCAL_PX',
        'MIN_FOCAL_PX',
        'parse_camera',
        'pinhole',
        'pinhole_k',
        'plausible_focal',
    ),
    'device': ('pick_device',),
    'dis_flow': (
        'DisFlow',
        'PRESETS',
        'to_gray',
    ),
    'frames': (
        'CAMERA_INTERVALS',
        'FrameSelector',
        'select_stamps',
    ),
    'errors': (
        'at_line',
        'listed',
        'XirvioError',
    ),
    'geometry': (
        'accumulate_relative',
        'euler_zyx_from_matrix',
        'kitti_row_from_matrix',
        'make_pose',
        'matrix_from_euler_zyx',
        'matrix_from_kitti_row',
        'matrix_from_pose6',
        'matrix_from_quat_xyzw',
        'MAX_TRANSLATION_M',
        'pose6_from_matrix',
        'pose6_from_vsvio6',
        'pose_from_xyz_quat_xyzw',
        'QUAT_NORM_TOLERANCE',
        'quat_xyzw_from_matrix',
        'relative_poses',
        'rigid_pose',
        'se3_compose',
        'se3_exp',
        'se3_interpolate',
        'se3_inverse',
        'se3_log',
        'skew',
        'so3_exp',
        'so3_log',
        'vsvio6_from_pose6',
    ),
    'imu': (
        'DEFAULT_MAX_IMU_GAP_NS',
        'GRAVITY_MPS2',
        'GRAVITY_W',
        'gyro_rotation',
        'gyro_step_mean',
        'gyro_step_mean_np',
        'integrated_gyro',
        'resample_step',
        'resample_steps',
        'strapdown',
    ),
    'iterations': (
        'as_trained',
        'at_least_one',
    ),
    'metrics': (
        'evaluate',
        'LENGTHS_M',
        'Metrics',
        'path_length_m',
        'pooled',
        'relative_rmse',
        'score_trajectory',
        'segment_errors',
        'trajectory_distances',
        'TruthLookup',
    ),
    'names': (
        'ADAPTIVE_METHOD',
        'BASE_FRAME',
        'camera_info_topic',
        'CLOCK_TOPIC',
        'DIAGNOSTICS_TOPIC',
        'EXPORTED_METHODS',
        'IMU_FRAME',
        'INFER_METHODS',
        'kitti_camera_frame',
        'kitti_camera_topics',
        'KITTI_IMU_TOPIC',
        'KITTI_TRUTH_TOPIC',
        'MODALITIES',
        'NODE_NAME',
        'ODOM_FRAME',
        'ODOM_TOPIC',
        'SPLIT_METHODS',
        'TF_STATIC_TOPIC',
        'TF_TOPIC',
        'WEIGHTS_TOPIC',
    ),
    'options': (
        'Adaptive',
        'ADAPTIVE_PATIENCE',
        'ADAPTIVE_THRESHOLD',
        'check_sequence_names',
        'check_unique',
        'frame_parameters',
        'frame_reason',
        'HELD_OUT',
        'IMAGE_SIZE',
        'integers',
        'ITERATIONS',
        'LEARNING_RATE',
        'MAX_IMU_GAP_S',
        'MC_SAMPLES',
        'NODE_ITERATIONS',
        'NOISE_SEED',
        'non_empty',
        'Number',
        'PLAY_RATE',
        'pose_option',
        'pose_parameter',
        'POSE_PART',
        'positive',
        'REPEATS',
        'SEED',
        'sequence_name',
        'Size',
        'UniqueList',
        'validate_parameter',
        'WAIT_FOR_SUBSCRIBERS',
        'WAIT_TIMEOUT_S',
    ),
    'shipped': (
        'default_model_path',
        'model_dirs',
    ),
    'uncertainty': (
        'Calibration',
        'chi2_cdf',
        'chi2_quantile',
        'Consistency',
        'coverage',
        'FEATURES',
        'fit_calibration',
        'flow_magnitude_px',
        'gyro_turn_rad',
        'nees',
        'pose_nees',
        'propagate',
        'score_spread',
        'step_bias_covariance',
        'step_errors',
        'step_features',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)

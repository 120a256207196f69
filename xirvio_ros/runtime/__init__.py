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

"""The ROS-free core of the node: IMU resampling, windows, flow provider, engine, integrator."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'camera_source': (
        'camera_k_parameter',
        'CameraSource',
        'HOLD_MAX',
    ),
    'engine': ('Engine',),
    'estimator': (
        'bounded_number',
        'Estimate',
        'Estimator',
    ),
    'extrinsic': (
        'chain',
        'EXTRINSIC_HINT',
        'ExtrinsicResolver',
        'static_lookup',
    ),
    'integrator': (
        'bridge_step',
        'DEGRADED_INFLATION',
        'Integrator',
        'STEP_FLOOR_STD',
    ),
    'rest': (
        'for_image_width',
        'GyroBias',
        'RestDetector',
        'RestSettings',
    ),
    'status': (
        'camera_notes',
        'diagnostics_summary',
        'node_summary',
    ),
    'sync': (
        'Drops',
        'FrameItem',
        'IMU_KEEP_NS',
        'MAX_ACCEL_MPS2',
        'MAX_BUFFERED_IMAGES',
        'MAX_DROP_REASONS',
        'MAX_GYRO_RPS',
        'OTHER_REASONS',
        'physical_imu',
        'STAMP_NOT_AFTER',
        'Synchronizer',
    ),
    'worker': (
        'MAX_PENDING',
        'RuntimeConfig',
        'RuntimeStats',
        'VioRuntime',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)

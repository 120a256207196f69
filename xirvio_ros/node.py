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
``vio_node``: ROS 2 Jazzy wiring around the ROS-free runtime. The only module importing rclpy.

Subscriptions: ``image`` (``sensor_msgs/Image``) and ``imu`` (``sensor_msgs/Imu``), sensor-data
QoS, the IMU queue deep enough for a second of samples at 200 Hz. Publications: ``~/odom``
(``nav_msgs/Odometry``), ``~/policy_weights`` (``geometry_msgs/Vector3Stamped``), TF
``odom_frame -> base_frame`` when ``publish_tf``, and ``/diagnostics`` when diagnostic_updater is
installed. Every output carries the image stamp it was computed for, so it is right under
``use_sim_time`` and bag replay. Remap ``image`` and ``imu`` on the command line or in a launch
file; with the default node name the outputs are ``/xirvio/odom`` and
``/xirvio/policy_weights``.

Heavy work runs on the runtime's worker thread; the callbacks only convert and buffer.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from xirvio_ros.errors import XirvioError


try:  # Keep ``vio_node --help``-style failures readable on machines without ROS.
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
except ImportError:  # pragma: no cover - exercised on machines with ROS
    rclpy = None  # type: ignore[assignment]
    Node = object  # type: ignore[misc, assignment]

IMU_QUEUE_DEPTH = 200


def _descriptor(text: str, lo: float | None = None, hi: float | None = None, integer: bool = False,
                read_only: bool = False) -> Any:  # fmt: skip
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None and hi is not None:
        if integer:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
    return desc


class VioNode(Node):  # type: ignore[misc, valid-type]
    """The XIRVIO odometry node (see the module doc)."""

    def __init__(self, name: str = 'xirvio') -> None:
        """Declare parameters, load the model, subscribe and advertise."""
        super().__init__(name)
        from xirvio_ros.runtime.ros_messages import RUNTIME_RANGES

        it_hi = RUNTIME_RANGES['iterations'][1]
        mc_lo, mc_hi = RUNTIME_RANGES['mc_samples']
        p = self.declare_parameter
        p('model_path', '', _descriptor('exported XIRVIO .ts file', read_only=True))
        p('device', 'auto', _descriptor('auto, cpu or cuda', read_only=True))
        p('iterations', 0, _descriptor('refinement iterations (0: as trained)', 0, it_hi, True))
        p('mc_samples', 1, _descriptor('Monte-Carlo noise samples per frame', mc_lo, mc_hi, True))
        p('odom_frame', 'odom', _descriptor('frame of the published pose', read_only=True))
        p('base_frame', 'base_link', _descriptor('body frame of the twist', read_only=True))
        p('publish_tf', True, _descriptor('broadcast odom_frame -> base_frame'))
        p('max_imu_gap', 0.05, _descriptor('IMU gap [s] that marks a step degraded', 0.001, 1.0))
        extrinsic_doc = 'camera pose in base_frame [x, y, z, qx, qy, qz, qw]; [0.0]: from TF'
        p('extrinsic', [0.0], _descriptor(extrinsic_doc))
        self._frames = (self._str('odom_frame'), self._str('base_frame'))
        self._runtime = self._make_runtime()
        self._types = _rclpy_types()
        self._odom_pub = self.create_publisher(self._types.Odometry, '~/odom', 10)
        self._weights_pub = self.create_publisher(
            self._types.Vector3Stamped, '~/policy_weights', 10
        )
        self._tf = _tf_broadcaster(self)
        self._tf_buffer, self._tf_listener = _tf_listener(self)
        self._extrinsic_known = self._runtime.cfg.t_base_cam is not None
        self._images_without_tf = 0
        self._last_input = self._last_estimate = time.monotonic()
        from sensor_msgs.msg import Image, Imu

        imu_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=IMU_QUEUE_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )
        self.create_subscription(Image, 'image', self._on_image, qos_profile_sensor_data)
        self.create_subscription(Imu, 'imu', self._on_imu, imu_qos)
        self.add_on_set_parameters_callback(self._on_parameters)
        self._diagnostics = _diagnostics(self)
        self.get_logger().info(
            f'XIRVIO-{self._runtime.engine.meta["variant"]} ({self._runtime.engine.backend} flow) '
            f'on {self._runtime.engine.device}; listening on {self.resolve_topic_name("image")} '
            f'and {self.resolve_topic_name("imu")}'
        )

    def _str(self, name: str) -> str:
        return str(self.get_parameter(name).value)

    def _make_runtime(self) -> Any:
        from pathlib import Path

        from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime

        model = self._str('model_path')
        if not model:
            raise XirvioError('parameter model_path is empty; pass -p model_path:=models/NAME.ts')
        iterations = int(self.get_parameter('iterations').value) or None
        extrinsic = list(self.get_parameter('extrinsic').value)
        cfg = RuntimeConfig(
            Path(model),
            device=self._str('device'),
            iterations=iterations,
            mc_samples=int(self.get_parameter('mc_samples').value),
            max_imu_gap_ns=int(float(self.get_parameter('max_imu_gap').value) * 1e9),
            t_base_cam=_pose_from_list(extrinsic) if len(extrinsic) == 7 else None,
        )
        return VioRuntime(cfg, on_estimate=self._publish)

    # Callbacks -----------------------------------------------------------------------

    def _on_image(self, msg: Any) -> None:
        from xirvio_ros.runtime.convert import image_to_numpy, stamp_ns

        self._last_input = time.monotonic()
        if not self._extrinsic_known:
            self._lookup_extrinsic(msg.header.frame_id)
        try:
            self._runtime.add_image(stamp_ns(msg.header), image_to_numpy(msg))
        except XirvioError as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)

    def _on_imu(self, msg: Any) -> None:
        from xirvio_ros.runtime.convert import imu_to_numpy, stamp_ns

        self._last_input = time.monotonic()
        self._runtime.add_imu(stamp_ns(msg.header), imu_to_numpy(msg))

    def _lookup_extrinsic(self, camera_frame: str) -> None:
        if self._tf_buffer is None:
            return
        try:
            tf = self._tf_buffer.lookup_transform(self._frames[1], camera_frame, rclpy.time.Time())
        except Exception:  # tf2 raises LookupException and friends until TF arrives
            return
        from xirvio_ros.bag.messages import matrix_from_transform

        self._runtime.set_extrinsic(matrix_from_transform(tf.transform))
        self._extrinsic_known = True
        self.get_logger().info(f'camera extrinsic {self._frames[1]} -> {camera_frame} from TF')

    def _on_parameters(self, params: list[Parameter]) -> Any:
        from xirvio_ros.runtime.ros_messages import validate_parameter

        for param in params:
            reason = validate_parameter(param.name, param.value)
            if param.name == 'iterations' and param.value == 0:
                reason = None
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        for param in params:
            if param.name == 'iterations':
                trained = self._runtime.engine.iterations_trained
                self._runtime.set_iterations(int(param.value) or trained)
            elif param.name == 'mc_samples':
                self._runtime.set_samples(int(param.value))
            elif param.name == 'max_imu_gap':
                self._runtime.estimator.max_imu_gap_ns = int(float(param.value) * 1e9)
        return SetParametersResult(successful=True)

    def _publish(self, est: Any) -> None:
        from xirvio_ros.runtime.ros_messages import odometry_msg, transform_msg, weights_msg

        odom_frame, base_frame = self._frames
        self._last_estimate = time.monotonic()
        self._odom_pub.publish(odometry_msg(self._types, est, odom_frame, base_frame))
        self._weights_pub.publish(weights_msg(self._types, est, base_frame))
        if self._tf is not None and bool(self.get_parameter('publish_tf').value):
            self._tf.sendTransform(transform_msg(self._types, est, odom_frame, base_frame))

    def diagnose(self, stat: Any) -> Any:
        """Fill a diagnostic_updater status from the runtime's statistics."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from xirvio_ros.runtime.ros_messages import diagnostics_summary

        now = time.monotonic()
        level, message, values = diagnostics_summary(
            self._runtime.stats(), now - self._last_estimate, now - self._last_input
        )
        stat.summary(DiagnosticStatus.OK if level == 'OK' else DiagnosticStatus.WARN, message)
        for key, value in values.items():
            stat.add(key, value)
        return stat

    def destroy_node(self) -> None:
        """Stop the worker, then the node."""
        self._runtime.close()
        super().destroy_node()


def _pose_from_list(values: list[float]) -> tuple[tuple[float, ...], ...]:
    from xirvio_ros.geometry import make_pose, matrix_from_quat_xyzw

    pose = make_pose(matrix_from_quat_xyzw(values[3:7]), values[:3])
    return tuple(tuple(float(v) for v in row) for row in pose)


def _rclpy_types() -> Any:
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import (
        Point,
        Pose,
        PoseWithCovariance,
        Quaternion,
        Transform,
        TransformStamped,
        Twist,
        TwistWithCovariance,
        Vector3,
        Vector3Stamped,
    )
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Header
    from xirvio_ros.runtime.ros_messages import MessageTypes

    return MessageTypes(
        Header, Time, Odometry, PoseWithCovariance, Pose, Point, Quaternion,
        TwistWithCovariance, Twist, Vector3, Vector3Stamped, TransformStamped, Transform,
    )  # fmt: skip


def _tf_broadcaster(node: Any) -> Any:
    from tf2_ros import TransformBroadcaster

    return TransformBroadcaster(node)


def _tf_listener(node: Any) -> tuple[Any, Any]:
    from tf2_ros import Buffer, TransformListener

    buffer = Buffer()
    return buffer, TransformListener(buffer, node)


def _diagnostics(node: VioNode) -> Any:
    try:
        from diagnostic_updater import Updater
    except ImportError:
        node.get_logger().info('diagnostic_updater not installed: no /diagnostics')
        return None
    updater = Updater(node)
    updater.setHardwareID('xirvio')
    updater.add('xirvio odometry', node.diagnose)
    return updater


def main(args: list[str] | None = None) -> int:
    """Run the node (the Jazzy pattern); 1 on a missing ROS or a bad model, else 0."""
    if rclpy is None:
        print(
            'vio_node: error: rclpy not found; source a ROS 2 Jazzy installation (source '
            '/opt/ros/jazzy/setup.bash) before running the node',
            file=sys.stderr,
        )
        return 1
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = VioNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except XirvioError as exc:
        rclpy.logging.get_logger('xirvio').fatal(str(exc))
        status = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())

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
``vio_node``: ROS 2 Jazzy wiring around the ROS-free runtime.

Subscriptions: ``image`` (``sensor_msgs/Image``) and ``imu`` (``sensor_msgs/Imu``), sensor-data
QoS, the IMU queue deep enough for a second of samples at 200 Hz. Publications: ``~/odom``
(``nav_msgs/Odometry``), ``~/policy_weights`` (``geometry_msgs/Vector3Stamped``), TF
``odom_frame -> base_frame`` when ``publish_tf`` and tf2_ros is installed, and
``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` at 1 Hz. Every output carries the image
stamp it was computed for, so it is right under ``use_sim_time`` and bag replay. Remap ``image``
and ``imu`` on the command line or in a launch file; with the default node name the outputs are
``/xirvio/odom`` and ``/xirvio/policy_weights``.

It runs with only the Jazzy rclpy and common_interfaces wheels: tf2_ros is optional. The camera
extrinsic is never silently the identity: it comes from the ``extrinsic`` parameter, or from TF
``base_frame -> image frame`` (no estimate is published until TF has it); with neither, the
node stops with one FATAL line.

Heavy work runs on the runtime's worker thread; the callbacks only convert and buffer. SIGINT,
SIGTERM and SIGHUP stop the spin loop, then the worker, then the node, in that order, so that
nothing is published on a context that is gone.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from xirvio_ros.errors import XirvioError


try:  # Keep ``vio_node`` failures readable on machines without ROS.
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
except ImportError:  # pragma: no cover - exercised on machines without ROS
    rclpy = None  # type: ignore[assignment]
    Node = object  # type: ignore[misc, assignment]

IMU_QUEUE_DEPTH = 200
#: Seconds without a TF extrinsic before the node warns (it keeps waiting).
TF_WAIT_WARN_S = 5.0
#: How often the spin loop checks for a stop signal [s].
SPIN_PERIOD_S = 0.1
EXTRINSIC_HINT = 'extrinsic:=[x, y, z, qx, qy, qz, qw]'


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
        self._declare_parameters()
        self._frames = (self._str('odom_frame'), self._str('base_frame'))
        self._tf_module = _import_tf2()
        extrinsic = self._extrinsic_parameter()
        self._runtime = self._make_runtime(extrinsic)
        self._types = _rclpy_types()
        self._odom_pub = self.create_publisher(self._types.Odometry, '~/odom', 10)
        self._weights_pub = self.create_publisher(
            self._types.Vector3Stamped, '~/policy_weights', 10
        )
        self._tf = None if self._tf_module is None else self._tf_module.TransformBroadcaster(self)
        self._tf_buffer: Any = None
        self._imu_from_tf = self._runtime.cfg.r_base_imu is None and self._tf_module is not None
        if extrinsic is None or self._imu_from_tf:  # both need tf2_ros, checked above
            self._tf_buffer = self._tf_module.Buffer()
            self._tf_listener = self._tf_module.TransformListener(self._tf_buffer, self)
        self._extrinsic_source = 'parameter' if extrinsic is not None else 'waiting for TF'
        self._camera_known = extrinsic is not None
        self._imu_frame = ''
        if self._runtime.cfg.r_base_imu is not None:
            self._imu_source = 'imu_extrinsic parameter'
        elif self._imu_from_tf:
            self._imu_source = 'waiting for TF'
        else:
            self._imu_source = 'as received (taken as x forward, y left, z up)'
            self.get_logger().warn(
                'no imu_extrinsic and no TF: IMU samples are taken as already x forward, y left, '
                'z up (the model\'s KITTI OXTS convention); pass -p "imu_extrinsic:=[x, y, z, '
                'qx, qy, qz, qw]" if the IMU is mounted otherwise'
            )
        self._held_back = 0
        self._camera_frame = ''
        self._first_held_back = 0.0
        self._closing = False
        self._warned: set[str] = set()
        self._started = self._last_input = self._last_estimate = time.monotonic()
        self._tf_warned = False
        self._subscribe()
        self.add_on_set_parameters_callback(self._on_parameters)
        self._diag_pub = self._make_diagnostics()
        if self._tf_module is None:
            self.get_logger().warn(
                'tf2_ros is not installed: TF is off (no odom -> base transform is broadcast; '
                'the camera extrinsic comes from the extrinsic parameter)'
            )
        engine = self._runtime.engine
        self.get_logger().info(
            f'XIRVIO-{engine.meta["variant"]} ({engine.backend} flow) on {engine.device} from '
            f'{self._runtime.cfg.model_path}; listening on {self.resolve_topic_name("image")} '
            f'and {self.resolve_topic_name("imu")}'
        )

    # Set-up --------------------------------------------------------------------------

    def _declare_parameters(self) -> None:
        from xirvio_ros.messages.estimate import RUNTIME_RANGES

        it_hi = RUNTIME_RANGES['iterations'][1]
        mc_lo, mc_hi = RUNTIME_RANGES['mc_samples']
        p = self.declare_parameter
        model_doc = 'exported XIRVIO .ts file ("": the shipped models/xirvio_synth.ts)'
        p('model_path', '', _descriptor(model_doc, read_only=True))
        p('device', 'auto', _descriptor('auto, cpu or cuda', read_only=True))
        p('iterations', 0, _descriptor('refinement iterations (0: as trained)', 0, it_hi, True))
        p('mc_samples', 1, _descriptor('Monte-Carlo noise samples per frame', mc_lo, mc_hi, True))
        p('seed', -1, _descriptor('noise seed; -1: random each run', -1, 2**31 - 1, True, True))
        p('odom_frame', 'odom', _descriptor('frame of the published pose', read_only=True))
        p('base_frame', 'base_link', _descriptor('body frame of the twist', read_only=True))
        p('publish_tf', True, _descriptor('broadcast odom_frame -> base_frame (needs tf2_ros)'))
        p('max_imu_gap', 0.05, _descriptor('IMU gap [s] that marks a step degraded', 0.001, 1.0))
        extrinsic_doc = 'camera pose in base_frame [x, y, z, qx, qy, qz, qw]; [0.0]: from TF'
        p('extrinsic', [0.0], _descriptor(extrinsic_doc, read_only=True))
        imu_doc = (
            'IMU pose in base_frame [x, y, z, qx, qy, qz, qw] (its rotation is used); [0.0]: TF'
        )
        p('imu_extrinsic', [0.0], _descriptor(imu_doc, read_only=True))

    def _str(self, name: str) -> str:
        return str(self.get_parameter(name).value)

    def _pose_parameter(self, name: str) -> tuple[tuple[float, ...], ...] | None:
        """Return the pose a 7-number parameter gives, or None for ``[0.0]`` (from TF)."""
        from xirvio_ros.messages.estimate import validate_parameter

        values = list(self.get_parameter(name).value)
        hint = f'pass -p "{name}:=[x, y, z, qx, qy, qz, qw]"'
        reason = validate_parameter('extrinsic', values)
        if reason is None and len(values) == 1 and values[0] != 0.0:
            reason = f'a single number must be 0.0 (from TF), got {values[0]}'
        if reason is not None:
            raise XirvioError(f'{name}: {reason}; {hint}')
        if len(values) == 1:
            return None
        norm = math.sqrt(sum(float(v) ** 2 for v in values[3:7]))
        if not 0.5 < norm < 2.0:
            raise XirvioError(
                f'{name}: quaternion {values[3:7]} has norm {norm:.3g}, not 1; {hint}'
            )
        return _pose_from_list([*values[:3], *(float(v) / norm for v in values[3:7])])

    def _imu_rotation_parameter(self) -> tuple[tuple[float, ...], ...] | None:
        pose = self._pose_parameter('imu_extrinsic')
        if pose is None:
            return None
        return tuple(row[:3] for row in pose[:3])

    def _extrinsic_parameter(self) -> tuple[tuple[float, ...], ...] | None:
        pose = self._pose_parameter('extrinsic')
        if pose is not None:
            return pose
        if self._tf_module is None:
            raise XirvioError(
                'no camera extrinsic: tf2_ros is not installed, so it cannot come from TF; pass '
                f'the camera pose in {self._frames[1]} as -p "{EXTRINSIC_HINT}" (xirvio kitti2bag '
                'prints it for the bags it writes)'
            )
        return None

    def _make_runtime(self, extrinsic: tuple[tuple[float, ...], ...] | None) -> Any:
        from pathlib import Path

        from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime
        from xirvio_ros.shipped import default_model_path

        model = self._str('model_path') or str(default_model_path())
        iterations = int(self.get_parameter('iterations').value) or None
        seed = int(self.get_parameter('seed').value)
        cfg = RuntimeConfig(
            Path(model),
            device=self._str('device'),
            iterations=iterations,
            mc_samples=int(self.get_parameter('mc_samples').value),
            max_imu_gap_ns=int(float(self.get_parameter('max_imu_gap').value) * 1e9),
            t_base_cam=extrinsic,
            seed=None if seed < 0 else seed,
            r_base_imu=self._imu_rotation_parameter(),
        )
        return VioRuntime(cfg, on_estimate=self._publish)

    def _subscribe(self) -> None:
        from sensor_msgs.msg import Image, Imu

        imu_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=IMU_QUEUE_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )
        self.create_subscription(Image, 'image', self._on_image, qos_profile_sensor_data)
        self.create_subscription(Imu, 'imu', self._on_imu, imu_qos)

    def _make_diagnostics(self) -> Any:
        from diagnostic_msgs.msg import DiagnosticArray

        pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)  # also under sim time
        return pub

    # Callbacks -----------------------------------------------------------------------

    def _on_image(self, msg: Any) -> None:
        from xirvio_ros.messages.convert import image_to_numpy, stamp_ns

        self._last_input = time.monotonic()
        if self._tf_buffer is not None and not self._frames_from_tf(msg.header.frame_id):
            self._held_back += 1
            self._first_held_back = self._first_held_back or time.monotonic()
            return
        try:
            self._runtime.add_image(stamp_ns(msg.header), image_to_numpy(msg))
        except XirvioError as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)

    def _on_imu(self, msg: Any) -> None:
        from xirvio_ros.messages.convert import imu_to_numpy, stamp_ns

        self._last_input = time.monotonic()
        self._imu_frame = self._imu_frame or msg.header.frame_id
        self._runtime.add_imu(stamp_ns(msg.header), imu_to_numpy(msg))

    def _lookup(self, frame: str) -> Any:
        """Return TF ``base_frame -> frame`` as ``[4, 4]``, or None while it does not resolve."""
        from xirvio_ros.messages.build import matrix_from_transform

        try:
            tf = self._tf_buffer.lookup_transform(self._frames[1], frame, rclpy.time.Time())
        except Exception:  # tf2 raises LookupException and friends until TF arrives
            return None
        return matrix_from_transform(tf.transform)

    def _frames_from_tf(self, camera_frame: str) -> bool:
        """Take the extrinsics from TF once they resolve; False while one does not."""
        base = self._frames[1]
        if not self._camera_known:
            t_base_cam = self._lookup(camera_frame)
            if t_base_cam is not None:
                self._runtime.set_extrinsic(t_base_cam)
                self._camera_known = True
                self._extrinsic_source = f'TF {base} -> {camera_frame}'
                self.get_logger().info(f'camera extrinsic {base} -> {camera_frame} from TF')
        if self._imu_from_tf and self._imu_frame:
            t_base_imu = self._lookup(self._imu_frame)
            if t_base_imu is not None:
                self._runtime.set_imu_rotation(t_base_imu[:3, :3])
                self._imu_from_tf = False
                self._imu_source = f'TF {base} -> {self._imu_frame}'
                self.get_logger().info(f'IMU orientation {base} -> {self._imu_frame} from TF')
        if self._camera_known and not self._imu_from_tf:
            self._tf_buffer = None
            if self._held_back:
                self.get_logger().info(f'{self._held_back} images were held back for TF')
            return True
        self._camera_frame = camera_frame
        self._warn_tf_wait()
        return False

    def _warn_tf_wait(self) -> None:
        """WARN once when images have been held back for TF longer than TF_WAIT_WARN_S."""
        waited = time.monotonic() - (self._first_held_back or time.monotonic())
        if waited <= TF_WAIT_WARN_S or self._tf_warned or self._tf_buffer is None:
            return
        self._tf_warned = True
        missing = [] if self._camera_known else [self._camera_frame or 'the camera frame']
        if self._imu_from_tf:
            missing.append(self._imu_frame or 'the IMU frame')
        self.get_logger().warn(
            f'no TF {self._frames[1]} -> {", ".join(missing)} after {waited:.0f} s: '
            f'{self._held_back} images held back; publish it, or pass -p "{EXTRINSIC_HINT}" '
            'and -p "imu_extrinsic:=[x, y, z, qx, qy, qz, qw]"'
        )

    def _on_parameters(self, params: list[Parameter]) -> Any:
        from xirvio_ros.messages.estimate import validate_parameter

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
        """Publish one estimate (worker thread); dropped quietly once the context is gone."""
        from xirvio_ros.messages.estimate import odometry_msg, transform_msg, weights_msg

        odom_frame, base_frame = self._frames
        self._last_estimate = time.monotonic()
        if self._closing:
            return
        try:
            self._odom_pub.publish(odometry_msg(self._types, est, odom_frame, base_frame))
            self._weights_pub.publish(weights_msg(self._types, est, base_frame))
            if self._tf is not None and bool(self.get_parameter('publish_tf').value):
                self._tf.sendTransform(transform_msg(self._types, est, odom_frame, base_frame))
        except Exception as exc:
            if self.context.ok() and not self._closing:
                self.get_logger().error(f'publish failed: {exc}', throttle_duration_sec=5.0)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._diag_pub.publish(msg)

    def diagnostic_status(self) -> Any:
        """Return the node's ``diagnostic_msgs/DiagnosticStatus`` from the runtime's statistics."""
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        from xirvio_ros.messages.estimate import diagnostics_summary

        now = time.monotonic()
        stats = self._runtime.stats()
        for warning in stats.warnings:  # each kind of runtime warning reaches the log once
            kind = ' '.join(warning.split()[:3])  # its numbers change from second to second
            if kind not in self._warned:
                self._warned.add(kind)
                self.get_logger().warn(warning)
        level, message, values = diagnostics_summary(
            stats, now - self._last_estimate, now - self._last_input
        )
        if self._tf_buffer is not None:
            values['images held back for TF'] = str(self._held_back)
            if self._first_held_back and now - self._first_held_back > TF_WAIT_WARN_S:
                self._warn_tf_wait()  # the log says it no later than /diagnostics does
                waiting = [] if self._camera_known else ['camera']
                waiting += ['IMU'] if self._imu_from_tf else []
                note = f'waiting for TF {self._frames[1]} -> {" and ".join(waiting)} frame'
                level = 'WARN'
                message = note if message.endswith(' ms') else f'{message}; {note}'
        values['camera extrinsic'] = self._extrinsic_source
        values['IMU orientation'] = self._imu_source
        values['TF'] = 'on' if self._tf_module is not None else 'off (tf2_ros not installed)'
        status = DiagnosticStatus()
        status.level = DiagnosticStatus.OK if level == 'OK' else DiagnosticStatus.WARN
        status.name = f'{self.get_name()}: xirvio odometry'
        status.message = message
        status.hardware_id = 'xirvio'
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        return status

    def destroy_node(self) -> None:
        """Stop the worker, then the node; a publish from here on is dropped quietly."""
        self._closing = True
        self._runtime.close()
        super().destroy_node()


def _pose_from_list(values: list[float]) -> tuple[tuple[float, ...], ...]:
    from xirvio_ros.geometry import make_pose, matrix_from_quat_xyzw

    pose = make_pose(matrix_from_quat_xyzw(values[3:7]), values[:3])
    return tuple(tuple(float(v) for v in row) for row in pose)


def _import_tf2() -> Any:
    """Return the tf2_ros module, or None where it is not installed (the pip wheels)."""
    try:
        import tf2_ros
    except ImportError:
        return None
    return tf2_ros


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
    from xirvio_ros.messages.estimate import MessageTypes

    return MessageTypes(
        Header, Time, Odometry, PoseWithCovariance, Pose, Point, Quaternion,
        TwistWithCovariance, Twist, Vector3, Vector3Stamped, TransformStamped, Transform,
    )  # fmt: skip


def _spin(node: VioNode, stop: Any) -> None:
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    stop.interrupt = False  # from here on a signal ends the loop below
    try:
        while not stop.event.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        executor.shutdown(timeout_sec=SPIN_PERIOD_S)


def run(args: list[str] | None, stop: Any) -> int:
    """
    Run the node until ``stop`` (a :class:`xirvio_ros.vio_node.StopRequest`) is set.

    Returns 1 on a missing ROS, a bad model or bad parameters (one FATAL line), else 0.
    """
    if rclpy is None:
        if stop.event.is_set():  # the stop signal broke the import of rclpy itself
            return 0
        print(
            'vio_node: error: rclpy not found; source a ROS 2 Jazzy installation (source '
            '/opt/ros/jazzy/setup.bash) or pip install -r requirements-ros.txt',
            file=sys.stderr,
        )
        return 1
    node = None
    status = 0
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # RCLError: malformed --ros-args, bad remap names
            print(f'vio_node: error: {" ".join(str(exc).split())}', file=sys.stderr)
            return 1
        node = VioNode()
        _spin(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (XirvioError, ParameterException) as exc:
        rclpy.logging.get_logger('xirvio').fatal(' '.join(str(exc).split()))
        status = 1
    finally:
        stop.interrupt = False  # let the clean-up below finish
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status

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
QoS, the IMU queue deep enough for a second of samples at 200 Hz; for a model with a canonical
camera also ``camera_info`` (``sensor_msgs/CameraInfo``): by default the image topic's sibling
(``.../image_raw`` -> ``.../camera_info``, as image_transport pairs them), or wherever
``camera_info`` is remapped to, unless the ``camera_k`` parameter gives the intrinsics. Images
wait for the first CameraInfo (:class:`~xirvio_ros.runtime.camera_source.CameraSource`).
Publications: ``~/odom``
(``nav_msgs/Odometry``), ``~/policy_weights`` (``geometry_msgs/Vector3Stamped``), TF
``odom_frame -> base_frame`` when ``publish_tf`` and tf2_ros is installed, and
``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` at 1 Hz. Every output carries the image
stamp it was computed for, so it is right under ``use_sim_time`` and bag replay. Remap ``image``
and ``imu`` on the command line or in a launch file; with the default node name the outputs are
``/xirvio/odom`` and ``/xirvio/policy_weights``.

It runs with only the Jazzy rclpy and common_interfaces wheels: tf2_ros is optional. The camera
extrinsic is never silently the identity: it comes from the ``extrinsic`` parameter, or from TF
``base_frame -> image frame`` (no estimate is published until TF has it); with neither, the
node stops with one FATAL line. What is known and what is still awaited is decided by
:class:`~xirvio_ros.runtime.extrinsic.ExtrinsicResolver`; the node feeds it TF lookups.

Parameters are declared with the ranges of :mod:`xirvio_ros.core.options`; an on-set callback
rejects a bad value with its reason, a post-set callback hands accepted ones to the runtime.
Heavy work runs on the runtime's worker thread; the callbacks only convert and buffer. SIGINT,
SIGTERM and SIGHUP stop the spin loop, then the worker, then the node, in that order, so that
nothing is published on a context that is gone.
"""

from __future__ import annotations

from pathlib import Path
import sys
import threading
import time
from typing import Protocol

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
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
import numpy as np
from numpy.typing import NDArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu
from std_msgs.msg import Header
from xirvio_ros.core.camera import Intrinsics
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.iterations import as_trained
from xirvio_ros.core.names import (
    BASE_FRAME,
    camera_info_topic,
    DIAGNOSTICS_TOPIC,
    NODE_NAME,
    ODOM_FRAME,
)
from xirvio_ros.core.options import (
    Adaptive,
    ADAPTIVE_PATIENCE,
    ADAPTIVE_THRESHOLD,
    frame_parameters,
    MAX_IMU_GAP_S,
    MC_SAMPLES,
    NODE_ITERATIONS,
    NOISE_SEED,
    Number,
    pose_parameter,
    validate_parameter,
)
from xirvio_ros.core.shipped import default_model_path
from xirvio_ros.messages.build import MessageTypes, odometry_msg, transform_msg, weights_msg
from xirvio_ros.messages.convert import (
    BadMessageError,
    camera_info_intrinsics,
    check_image,
    check_stamp,
    compressed_to_numpy,
    image_to_numpy,
    imu_to_numpy,
    is_compressed,
    matrix_from_transform,
    stamp_ns,
)
from xirvio_ros.runtime.camera_source import camera_k_parameter, CameraSource
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.extrinsic import EXTRINSIC_HINT, ExtrinsicResolver
from xirvio_ros.runtime.status import node_summary
from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime


try:  # tf2_ros is not a wheel: without it TF is off (see the module doc)
    import tf2_ros
except ImportError:
    tf2_ros = None  # type: ignore[assignment]

IMU_QUEUE_DEPTH = 200
#: Seconds without a TF extrinsic before the node warns (it keeps waiting).
TF_WAIT_WARN_S = 5.0
#: How often the spin loop checks for a stop signal [s].
SPIN_PERIOD_S = 0.1
#: The classes the message builders fill here: rclpy's.
RCLPY_TYPES = MessageTypes(
    Header, TimeMsg, Odometry, PoseWithCovariance, Pose, Point, Quaternion, TwistWithCovariance,
    Twist, Vector3, Vector3Stamped, TransformStamped, Transform,
)  # fmt: skip


class StopSignal(Protocol):
    """What :func:`run` needs of :class:`xirvio_ros.ros.vio_node.StopRequest`."""

    event: threading.Event
    interrupt: bool


def _descriptor(text: str, number: Number | None = None,
                read_only: bool = False) -> ParameterDescriptor:  # fmt: skip
    """Return a parameter's descriptor, with the range of ``number`` when one is given."""
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if number is not None and number.kind is int:
        desc.integer_range = [
            IntegerRange(from_value=int(number.lo), to_value=int(number.hi), step=1)
        ]
    elif number is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(number.lo), to_value=float(number.hi), step=0.0)
        ]
    return desc


def _ns(seconds: float) -> int:
    return int(float(seconds) * 1e9)


class VioNode(Node):
    """The XIRVIO odometry node (see the module doc)."""

    def __init__(self, name: str = NODE_NAME) -> None:
        """Declare parameters, load the model, subscribe and advertise."""
        super().__init__(name)
        self._declare_parameters()
        self._frames = frame_parameters(self._str('odom_frame'), self._str('base_frame'))
        self._extrinsics = self._make_resolver()
        self._runtime = self._make_runtime()
        self._camera = CameraSource(
            self._runtime.needs_camera,
            camera_k_parameter(list(self.get_parameter('camera_k').value)),
            self._camera_info_topic(),
            TF_WAIT_WARN_S,
        )
        self._odom_pub = self.create_publisher(Odometry, '~/odom', 10)
        self._weights_pub = self.create_publisher(Vector3Stamped, '~/policy_weights', 10)
        self._tf = None if tf2_ros is None else tf2_ros.TransformBroadcaster(self)
        if not self._extrinsics.done:  # only tf2_ros can tell what is missing (checked above)
            self._tf_buffer = tf2_ros.Buffer()
            self._tf_listener = tf2_ros.TransformListener(self._tf_buffer, self)
        if self._extrinsics.r_base_imu is None and tf2_ros is None:
            self.get_logger().warn(
                'no imu_extrinsic and no TF: IMU samples are taken as already x forward, y left, '
                'z up (the model\'s KITTI OXTS convention); pass -p "imu_extrinsic:=[x, y, z, '
                'qx, qy, qz, qw]" if the IMU is mounted otherwise'
            )
        self._imu_frame = ''
        #: The input topics as resolved (remapped), named in the warnings of dropped messages.
        self._topics = {name: self.resolve_topic_name(name) for name in ('image', 'imu')}
        self._closing = False
        self._warned: set[str] = set()
        self._same_name_warned = False
        self._last_input = self._last_estimate = time.monotonic()
        self._subscribe()
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._diag_pub = self._make_diagnostics()
        if tf2_ros is None:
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
        if engine.native is not None:
            self.get_logger().info("G_T's iterations run by the native kernel")
        else:
            self.get_logger().info(f"G_T's iterations run in TorchScript: {engine.native_reason}")

    # Set-up --------------------------------------------------------------------------

    def _declare_parameters(self) -> None:
        p = self.declare_parameter
        model_doc = 'exported XIRVIO .ts file ("": the shipped models/xirvio_synth.ts)'
        p('model_path', '', _descriptor(model_doc, read_only=True))
        p('device', 'auto', _descriptor('auto, cpu or cuda', read_only=True))
        native_doc = "run G_T's iterations by the compiled kernel on a CPU (false: TorchScript's)"
        p('native_iterations', True, _descriptor(native_doc, read_only=True))
        rest_doc = 'hold the pose at rest and learn the gyro bias there (false: the model alone)'
        p('rest_detection', True, _descriptor(rest_doc, read_only=True))
        p('iterations', 0, _descriptor('refinement iterations (0: as trained)', NODE_ITERATIONS))
        p('mc_samples', 1, _descriptor('Monte-Carlo noise samples per frame', MC_SAMPLES))
        adaptive_doc = 'stop the iterations once the critic has converged (iterations: the cap)'
        p('adaptive_iterations', False, _descriptor(adaptive_doc))
        threshold_doc = 'adaptive: a critic-score rise above this counts as an improvement'
        p('adaptive_threshold', Adaptive.threshold, _descriptor(threshold_doc, ADAPTIVE_THRESHOLD))
        patience_doc = 'adaptive: iterations without an improvement before it stops'
        p('adaptive_patience', Adaptive.patience, _descriptor(patience_doc, ADAPTIVE_PATIENCE))
        p('seed', -1, _descriptor('noise seed; -1: random each run', NOISE_SEED, read_only=True))
        p('odom_frame', ODOM_FRAME, _descriptor('frame of the published pose', read_only=True))
        p('base_frame', BASE_FRAME, _descriptor('body frame of the twist', read_only=True))
        p('publish_tf', True, _descriptor('broadcast odom_frame -> base_frame (needs tf2_ros)'))
        gap_doc = 'IMU gap [s] that marks a step degraded'
        p('max_imu_gap', 0.05, _descriptor(gap_doc, MAX_IMU_GAP_S))
        extrinsic_doc = 'camera pose in base_frame [x, y, z, qx, qy, qz, qw]; [0.0]: from TF'
        p('extrinsic', [0.0], _descriptor(extrinsic_doc, read_only=True))
        imu_doc = (
            'IMU pose in base_frame [x, y, z, qx, qy, qz, qw] (its rotation is used); [0.0]: TF'
        )
        p('imu_extrinsic', [0.0], _descriptor(imu_doc, read_only=True))
        k_doc = 'camera intrinsics [fx, fy, cx, cy] in pixels of the images; [0.0]: camera_info'
        p('camera_k', [0.0], _descriptor(k_doc, read_only=True))
        transport_doc = (
            'raw: sensor_msgs/Image on image; compressed: sensor_msgs/CompressedImage (jpeg, png) '
            "on image/compressed, as image_transport names it (camera_info: the raw's sibling)"
        )
        p('image_transport', 'raw', _descriptor(transport_doc, read_only=True))

    def _str(self, name: str) -> str:
        return str(self.get_parameter(name).value)

    def _pose(self, name: str) -> NDArray[np.float64] | None:
        return pose_parameter(name, list(self.get_parameter(name).value))

    def _make_resolver(self) -> ExtrinsicResolver:
        """Take the extrinsics the parameters give; what they leave out must come from TF."""
        t_base_cam = self._pose('extrinsic')
        if t_base_cam is None and tf2_ros is None:
            raise XirvioError(
                'no camera extrinsic: tf2_ros is not installed, so it cannot come from TF; pass '
                f'the camera pose in {self._frames[1]} as -p "{EXTRINSIC_HINT}" (xirvio kitti2bag '
                'prints it for the bags it writes)'
            )
        return ExtrinsicResolver(
            self._frames[1], t_base_cam, self._pose('imu_extrinsic'), TF_WAIT_WARN_S,
            imu_from_lookup=tf2_ros is not None,
        )  # fmt: skip

    def _make_runtime(self) -> VioRuntime:
        seed = int(self.get_parameter('seed').value)
        cfg = RuntimeConfig(
            Path(self._str('model_path') or default_model_path()),
            device=self._str('device'),
            iterations=int(self.get_parameter('iterations').value) or None,
            mc_samples=int(self.get_parameter('mc_samples').value),
            max_imu_gap_ns=_ns(self.get_parameter('max_imu_gap').value),
            t_base_cam=self._extrinsics.t_base_cam,
            seed=None if seed < 0 else seed,
            r_base_imu=self._extrinsics.r_base_imu,
            adaptive=self._adaptive(),
            native_iterations=bool(self.get_parameter('native_iterations').value),
            rest_detection=bool(self.get_parameter('rest_detection').value),
        )
        return VioRuntime(cfg, on_estimate=self._publish)

    def _adaptive(self) -> Adaptive | None:
        """Return the adaptive-iteration settings of the parameters (None: off)."""
        if not bool(self.get_parameter('adaptive_iterations').value):
            return None
        return Adaptive(
            float(self.get_parameter('adaptive_threshold').value),
            int(self.get_parameter('adaptive_patience').value),
        )

    def _subscribe(self) -> None:
        imu_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=IMU_QUEUE_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )
        reason = validate_parameter('image_transport', self._str('image_transport'))
        if reason is not None:
            raise XirvioError(f'{reason}, got {self._str("image_transport")!r}')
        if self._str('image_transport') == 'compressed':  # image_transport's topic name
            compressed = self.resolve_topic_name('image') + '/compressed'
            self._topics['image'] = compressed
            self.create_subscription(
                CompressedImage, compressed, self._on_image, qos_profile_sensor_data
            )
        else:
            self.create_subscription(Image, 'image', self._on_image, qos_profile_sensor_data)
        self.create_subscription(Imu, 'imu', self._on_imu, imu_qos)
        if self._camera.uses_topic:
            self.create_subscription(
                CameraInfo, self._camera.topic, self._on_camera_info, qos_profile_sensor_data
            )

    def _camera_info_topic(self) -> str:
        """Return ``camera_info`` as remapped, else the image topic's sibling."""
        remapped = self.resolve_topic_name('camera_info')
        if remapped != self.resolve_topic_name('camera_info', only_expand=True):
            return remapped
        return camera_info_topic(self.resolve_topic_name('image'))

    def _make_diagnostics(self) -> Publisher:
        pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)  # also under sim time
        return pub

    # Callbacks -----------------------------------------------------------------------

    def _drop(self, reason: str, topic: str, t_ns: int | None, detail: str = '') -> None:
        """Count a message dropped where it entered; WARN at most once a second."""
        warning = self._runtime.drop(reason, f'the message on {topic}', t_ns, detail)
        if warning is not None:
            self.get_logger().warn(warning)

    def _on_image(self, msg: Image | CompressedImage) -> None:
        """Check the image where it enters (a bad one is dropped and counted), then take it."""
        self._last_input = time.monotonic()
        topic = self._topics['image']
        pixels = None
        try:
            t_ns = check_stamp(msg.header, 'image')
            if is_compressed(msg):  # decoded at once: its size is in its data only
                pixels = compressed_to_numpy(msg)
            else:
                check_image(msg)  # sizes against the data, before anything is allocated
        except BadMessageError as bad:
            self._drop(bad.reason, topic, stamp_ns(msg.header), str(bad))
            return
        if not self._extrinsics.done and not self._resolve_extrinsics(msg.header.frame_id):
            return  # held back until TF has the extrinsics
        height, width = pixels.shape[:2] if pixels is not None else (msg.height, msg.width)
        ok, camera = self._camera.for_image(int(height), int(width), time.monotonic(), msg)
        if camera is not None:
            self._set_camera(camera)
        if not ok:
            warning = self._camera.wait_warning(time.monotonic())
            if warning is not None:
                self.get_logger().warn(warning)
            if self._camera.refusal:  # its size is not the camera's: dropped, counted
                self._drop(self._camera.refusal, topic, t_ns, self._camera.error)
            return  # held back until camera_info, or refused (its size)
        px = pixels if pixels is not None else image_to_numpy(msg)  # type: ignore[arg-type]
        warning = self._runtime.add_image(t_ns, px, f'the image on {topic}')
        if warning is not None:  # its stamp was not after the previous
            self.get_logger().warn(warning)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        try:
            camera = camera_info_intrinsics(msg, self._camera.topic)
        except BadMessageError as bad:
            self._camera.on_info(None, str(bad))
            self._drop(bad.reason, self._camera.topic, stamp_ns(msg.header), str(bad))
            return
        new = self._camera.on_info(camera)
        if new is not None:
            self._set_camera(new)
            for held in self._camera.release_held():  # images that came before it, in order
                self._on_image(held)

    def _set_camera(self, camera: Intrinsics) -> None:
        try:
            self._runtime.set_camera(camera)
        except XirvioError as exc:
            self._camera.on_info(None, str(exc))
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)
            return
        fov = camera.fov_deg()
        self.get_logger().info(
            f'camera {camera.width}x{camera.height} fx {camera.fx:.1f} fy {camera.fy:.1f} '
            f'({fov[0]:.1f} x {fov[1]:.1f} deg) from {self._camera.described}: images are '
            "warped into the model's camera"
        )

    def _on_imu(self, msg: Imu) -> None:
        self._last_input = time.monotonic()
        try:
            t_ns = check_stamp(msg.header, 'imu')
        except BadMessageError as bad:
            self._drop(bad.reason, self._topics['imu'], stamp_ns(msg.header), str(bad))
            return
        self._imu_frame = self._imu_frame or msg.header.frame_id
        self._runtime.add_imu(t_ns, imu_to_numpy(msg))

    def _lookup(self, parent: str, child: str) -> NDArray[np.float64] | None:
        """Return TF ``parent -> child`` as ``[4, 4]``, or None while it does not resolve."""
        try:
            tf = self._tf_buffer.lookup_transform(parent, child, Time())
        except Exception:  # tf2 raises LookupException and friends until TF arrives
            return None
        # A NaN or non-unit transform is an XirvioError naming the frames: the FATAL line.
        return matrix_from_transform(tf.transform, f'TF {parent} -> {child}')

    def _resolve_extrinsics(self, camera_frame: str) -> bool:
        """Feed the resolver a TF lookup and apply what it found; False while images wait."""
        ext = self._extrinsics
        known = ext.resolve(self._lookup, camera_frame, self._imu_frame, time.monotonic())
        base, log = ext.base_frame, self.get_logger()
        if 'camera' in ext.resolved_now and ext.t_base_cam is not None:
            self._runtime.set_extrinsic(ext.t_base_cam)
            log.info(f'camera extrinsic {base} -> {camera_frame} from TF')
        if 'IMU' in ext.resolved_now and ext.r_base_imu is not None:
            self._runtime.set_imu_rotation(ext.r_base_imu)
            log.info(f'IMU orientation {base} -> {self._imu_frame} from TF')
        if known and ext.held_back:
            log.info(f'{ext.held_back} images were held back for TF')
        self._warn_tf_wait()
        return known

    def _warn_tf_wait(self) -> None:
        """WARN once when images have been held back for TF longer than TF_WAIT_WARN_S."""
        warning = self._extrinsics.wait_warning(time.monotonic())
        if warning is not None:
            self.get_logger().warn(warning)

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse the whole change when one value is out of its range (on-set callback)."""
        for param in params:
            reason = validate_parameter(param.name, param.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Hand the accepted values to the runtime (post-set callback)."""
        for param in params:
            if param.name == 'iterations':
                trained = self._runtime.engine.iterations_trained
                self._runtime.set_iterations(as_trained(int(param.value), trained))
            elif param.name == 'mc_samples':
                self._runtime.set_samples(int(param.value))
            elif param.name.startswith('adaptive_'):  # the parameters hold the new values here
                self._runtime.set_adaptive(self._adaptive())
            elif param.name == 'max_imu_gap':
                self._runtime.set_max_imu_gap_ns(_ns(param.value))

    def _publish(self, est: Estimate) -> None:
        """Publish one estimate (worker thread); dropped quietly once the context is gone."""
        odom_frame, base_frame = self._frames
        self._last_estimate = time.monotonic()
        if self._closing:
            return
        try:
            self._odom_pub.publish(odometry_msg(RCLPY_TYPES, est, odom_frame, base_frame))
            self._weights_pub.publish(weights_msg(RCLPY_TYPES, est, base_frame))
            if self._tf is not None and bool(self.get_parameter('publish_tf').value):
                self._tf.sendTransform(transform_msg(RCLPY_TYPES, est, odom_frame, base_frame))
        except Exception as exc:
            if self.context.ok() and not self._closing:
                self.get_logger().error(f'publish failed: {exc}', throttle_duration_sec=5.0)

    def _warn_same_name(self) -> None:
        """WARN once when another node of the graph has this node's name (ROS allows it)."""
        if self._same_name_warned:
            return
        me = (self.get_name(), self.get_namespace())
        count = sum(1 for named in self.get_node_names_and_namespaces() if tuple(named) == me)
        if count > 1:
            self._same_name_warned = True
            self.get_logger().warn(
                f'{count} nodes are named {self.get_fully_qualified_name()}: their outputs, '
                'parameters and services share one name, so a client cannot tell them apart; '
                'start each with its own name (--ros-args -r __node:=NAME)'
            )

    def _publish_diagnostics(self) -> None:
        self._warn_same_name()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._diag_pub.publish(msg)

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the node's ``diagnostic_msgs/DiagnosticStatus`` from the runtime's statistics."""
        now = time.monotonic()
        stats = self._runtime.stats()
        for warning in stats.warnings:  # each kind of runtime warning reaches the log once
            kind = ' '.join(warning.split()[:3])  # its numbers change from second to second
            if kind not in self._warned:
                self._warned.add(kind)
                self.get_logger().warn(warning)
        level, message, values, waiting = node_summary(
            stats,
            now - self._last_estimate,
            now - self._last_input,
            self._extrinsics,
            now,
            tf2_ros is not None,
            self._camera,
        )
        if waiting:
            self._warn_tf_wait()  # the log says it no later than /diagnostics does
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


def _spin(node: VioNode, stop: StopSignal) -> None:
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    stop.interrupt = False  # from here on a signal ends the loop below
    try:
        while not stop.event.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        executor.shutdown(timeout_sec=SPIN_PERIOD_S)


def run(args: list[str] | None, stop: StopSignal) -> int:
    """
    Run the node until ``stop`` (a :class:`xirvio_ros.ros.vio_node.StopRequest`) is set.

    Returns 1 on malformed ROS arguments, a bad model or bad parameters (one line), else 0.
    """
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
        rclpy.logging.get_logger(NODE_NAME).fatal(' '.join(str(exc).split()))
        status = 1
    finally:
        stop.interrupt = False  # let the clean-up below finish
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status

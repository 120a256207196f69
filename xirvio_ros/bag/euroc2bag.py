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
EuRoC (ASL layout) to a ROS 2 Jazzy rosbag2: :func:`convert_euroc`, behind ``xirvio euroc2bag``.

Topics (``CAM`` is the camera chosen, ``cam0`` or ``cam1``):

- ``/euroc/CAM/image_raw`` (``sensor_msgs/Image``, mono8, the PNGs' pixels) and
  ``/euroc/CAM/camera_info`` (``sensor_msgs/CameraInfo``, same stamp: ``K`` from
  ``intrinsics``, ``D`` = k1 k2 p1 p2 0 as ``plumb_bob``, ``R`` = I, ``P`` = [K | 0]) per frame,
  in frame ``CAM_optical_frame``;
- ``/euroc/imu0`` (``sensor_msgs/Imu``, frame ``imu0_link``) at the IMU's rate: angular velocity
  and linear acceleration as EuRoC gives them, in the IMU frame; no orientation
  (``orientation_covariance[0] = -1``); the covariances from sensor.yaml's noise densities;
- ``/euroc/ground_truth/odom`` (``nav_msgs/Odometry``, ``world`` -> ``base_link``) when there is
  ground truth; the twist is the constant body twist since the previous pose; covariances zero;
- ``/tf_static`` (``base_link`` -> ``CAM_optical_frame``, ``base_link`` -> ``imu0_link``, from
  each sensor's ``T_BS``) once, at the first image's stamp, transient-local.

``base_link`` (REP-103: x forward, y left, z up) sits at the origin of EuRoC's body frame (the
IMU), its axes the body's relabelled (:data:`T_BASE_BODY`): x along body z (where the cameras
look), y along body -y, z along body x (up at rest). It is not levelled: the VI-sensor looks
forward and down, so on V1_01 at rest base_link's x points about 22 deg below the horizon.

Stamps are the files' integer nanoseconds; the bag is written by the one pass of
:mod:`~xirvio_ros.bag.conversion`, as kitti2bag's.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import replace
import math
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.bag.conversion import (
    BagOptions,
    BagPlan,
    BagSummary,
    check_downscale,
    decoded,
    downscaled,
    Event,
    EXTRINSIC_KEY,
    extrinsic_parameter,
    IMU_EXTRINSIC_KEY,
    IMU_KEY,
    scaled_projection,
    SOURCE_KEY,
    topic_counts,
    truth_twists,
    write_bag,
)
from xirvio_ros.bag.euroc import EurocSource
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose, quat_xyzw_from_matrix, se3_inverse
from xirvio_ros.core.names import BASE_FRAME, camera_info_topic
from xirvio_ros.files.images import read_image_file
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts


#: The mark of euroc2bag's bags (``--overwrite`` replaces only these).
TOOL = 'euroc2bag'
EUROC_IMU_TOPIC = '/euroc/imu0'
EUROC_IMU_FRAME = 'imu0_link'
EUROC_TRUTH_TOPIC = '/euroc/ground_truth/odom'
#: The frame of the ground truth (EuRoC's Vicon world, z up).
EUROC_WORLD_FRAME = 'world'
#: base_link in EuRoC's body frame: x forward = body z, y left = body -y, z up = body x.
R_BASE_BODY = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
#: ``T_base_body``: the body frame in base_link (the same origin).
T_BASE_BODY = make_pose(R_BASE_BODY, np.zeros(3))
_TYPES = m.rosbags_types()


def euroc_camera_topics(camera: str) -> tuple[str, str]:
    """Return the image and camera-info topics of EuRoC camera ``camera`` (``cam0``)."""
    image = f'/euroc/{camera}/image_raw'
    return image, camera_info_topic(image)


def euroc_camera_frame(camera: str) -> str:
    """Return the optical frame id of EuRoC camera ``camera``."""
    return f'{camera}_optical_frame'


def imu_std(source: EurocSource) -> m.ImuStd:
    """
    Return the IMU's one-sigma figures: each noise density times the square root of the rate.

    That is the white noise of one sample; a figure sensor.yaml does not give keeps
    :class:`~xirvio_ros.messages.build.ImuStd`'s default.
    """
    imu = source.imu
    root_hz = math.sqrt(imu.rate_hz or imu.median_rate_hz())
    std = m.ImuStd()
    if imu.accel_noise > 0:
        std = replace(std, accel_m_s2=imu.accel_noise * root_hz)
    if imu.gyro_noise > 0:
        std = replace(std, gyro_rad_s=imu.gyro_noise * root_hz)
    return std


def t_base_cam(source: EurocSource) -> NDArray[np.float64]:
    """Return the camera's optical frame in base_link."""
    return T_BASE_BODY @ source.camera.t_body_cam


def t_base_imu(source: EurocSource) -> NDArray[np.float64]:
    """Return the IMU frame in base_link."""
    return T_BASE_BODY @ source.imu.t_body_imu


def t_world_base(source: EurocSource) -> NDArray[np.float64]:
    """Return the ground truth as base_link's poses in the world (``[G, 4, 4]``)."""
    if source.truth is None:
        return np.zeros((0, 4, 4))
    return source.truth.t_world_body @ se3_inverse(T_BASE_BODY)


def _load(
    resize_hw: tuple[int, int] | None, size_hw: tuple[int, int], sensor_yaml: Path
) -> Callable[[Path], tuple[Path, NDArray[np.uint8]]]:
    """Return the decoder of one grey frame, checked against sensor.yaml's resolution."""

    def load(path: Path) -> tuple[Path, NDArray[np.uint8]]:
        raw = read_image_file(path)
        if raw is None:
            raise XirvioError(f'{path}: not a readable image (corrupt or truncated file?)')
        if raw.dtype != np.uint8 or raw.ndim != 2:
            kind = f'{raw.dtype}, {1 if raw.ndim == 2 else raw.shape[2]} channel(s)'
            raise XirvioError(f'{path}: {kind}; EuRoC cameras give 8-bit grey images (mono8)')
        if raw.shape != size_hw:
            raise XirvioError(
                f'{path}: {raw.shape[1]}x{raw.shape[0]} pixels (width x height), but '
                f'{sensor_yaml} gives resolution [{size_hw[1]}, {size_hw[0]}]'
            )
        check_downscale(path, size_hw, resize_hw)
        return path, downscaled(raw, resize_hw)

    return load


def _frame_events(source: EurocSource, resize_hw: tuple[int, int] | None) -> Iterator[Event]:
    cam = source.camera
    frame_id = euroc_camera_frame(cam.name)
    image_topic, info_topic = euroc_camera_topics(cam.name)
    size_hw = cam.intrinsics.size_hw
    out_hw = resize_hw or size_hw
    k = scaled_projection(cam.intrinsics.k, size_hw, out_hw)
    projection = np.concatenate([k, np.zeros((3, 1))], axis=1)
    distortion = np.array([*cam.intrinsics.distortion, 0.0])
    frames = decoded(cam.paths, _load(resize_hw, size_hw, cam.sensor_yaml))
    for t, (_, pixels) in zip(cam.t_ns.tolist(), frames, strict=True):
        info = m.camera_info(_TYPES, t, frame_id, out_hw, projection)
        yield t, 0, image_topic, m.image(_TYPES, t, frame_id, pixels)
        yield t, 0, info_topic, replace(info, d=distortion)


def _imu_events(source: EurocSource) -> Iterator[Event]:
    std = imu_std(source)
    for t, sample in zip(source.imu.t_ns.tolist(), source.imu.samples, strict=True):
        yield t, 1, EUROC_IMU_TOPIC, m.imu(_TYPES, t, EUROC_IMU_FRAME, sample, None, std)


def _truth_events(source: EurocSource) -> Iterator[Event]:
    if source.truth is None:
        return
    poses = t_world_base(source)
    twists = truth_twists(source.truth.t_ns, poses)
    quats = quat_xyzw_from_matrix(poses[:, :3, :3])
    for i, t in enumerate(source.truth.t_ns.tolist()):
        msg = m.odometry(
            _TYPES, t, EUROC_WORLD_FRAME, BASE_FRAME, poses[i], twists[i], quat_xyzw=quats[i]
        )
        yield t, 2, EUROC_TRUTH_TOPIC, msg


def _static_tf(source: EurocSource) -> Any:
    t0 = int(source.camera.t_ns[0])
    cam = euroc_camera_frame(source.camera.name)
    return m.tf_message(
        _TYPES,
        [
            m.transform(_TYPES, t0, BASE_FRAME, cam, t_base_cam(source)),
            m.transform(_TYPES, t0, BASE_FRAME, EUROC_IMU_FRAME, t_base_imu(source)),
        ],
    )


def _imu_origin(source: EurocSource) -> str:
    return f'{source.imu.origin}, {source.imu.median_rate_hz():.0f} Hz'


def _plan(source: EurocSource) -> BagPlan:
    image_topic, info_topic = euroc_camera_topics(source.camera.name)
    topics = {image_topic: ts.IMAGE, info_topic: ts.CAMERA_INFO, EUROC_IMU_TOPIC: ts.IMU}
    if source.truth is not None:
        topics[EUROC_TRUTH_TOPIC] = ts.ODOMETRY
    return BagPlan(
        topics,
        image_topic,
        int(source.camera.t_ns.size),
        int(source.camera.t_ns[0]),
        _static_tf(source),
        {
            SOURCE_KEY: source.description,
            IMU_KEY: _imu_origin(source),
            EXTRINSIC_KEY: extrinsic_parameter(t_base_cam(source)),
            IMU_EXTRINSIC_KEY: extrinsic_parameter(t_base_imu(source)),
        },
    )


def _truth_note(source: EurocSource) -> str:
    if source.truth is None:
        return 'ground truth: none (no state_groundtruth_estimate0/data.csv; pass --gt FILE)'
    truth = source.truth
    rate = 1e9 / float(np.median(np.diff(truth.t_ns))) if truth.t_ns.size > 1 else 0.0
    return (
        f'ground truth: {truth.origin}, {truth.t_ns.size} poses at {rate:.0f} Hz, as {BASE_FRAME} '
        f'in {EUROC_WORLD_FRAME} on {EUROC_TRUTH_TOPIC}'
    )


def convert_euroc(
    source: EurocSource,
    out: str | Path,
    options: BagOptions = BagOptions(),
    overwrite: bool = False,
    progress: bool = True,
) -> BagSummary:
    """
    Write ``source`` (from :func:`~xirvio_ros.bag.euroc.open_euroc`) as a rosbag2 at ``out``.

    Raises
    ------
    XirvioError
        On bad options, an existing ``out`` without ``overwrite`` (or one that is not an
        earlier bag of euroc2bag), an ``out`` that is, contains or sits inside an input, or a
        bad image (named); nothing is left behind.

    """
    options.check()
    began = time.perf_counter()
    plan = _plan(source)
    streams = [
        _frame_events(source, options.resize_hw),
        _imu_events(source),
        _truth_events(source),
    ]
    counts, size = write_bag(
        out, plan, streams, options, tool=TOOL, overwrite=overwrite, inputs=source.inputs,
        progress=progress,
    )  # fmt: skip
    t_ns = source.camera.t_ns
    span = (int(t_ns[-1]) - int(t_ns[0])) * 1e-9
    return BagSummary(
        Path(out),
        source.description,
        plan.custom_data[IMU_KEY],
        options.describe(),
        options.resize_hw or source.camera.intrinsics.size_hw,
        topic_counts(plan, counts, span),
        span,
        size,
        time.perf_counter() - began,
        plan.custom_data[EXTRINSIC_KEY],
        plan.custom_data[IMU_EXTRINSIC_KEY],
        notes=(_truth_note(source),),
    )

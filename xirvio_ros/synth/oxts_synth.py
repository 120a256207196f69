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
OXTS packets consistent with a synthetic motion, for the raw-layout writer.

The world frame (x right, y down, z forward) is placed in a local east-north-up frame whose origin
(the first IMU position) sits at ``ORIGIN_LAT_LON_ALT`` (Karlsruhe, where KITTI drove) and
whose first forward direction is
``heading0_rad`` (0 = east, counter-clockwise positive, as OXTS yaw). Positions go to lat/lon
through KITTI's Mercator projection, so :func:`xirvio_ros.kitti.oxts.oxts_poses_enu` recovers the
IMU path exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation
from xirvio_ros.core.geometry import euler_zyx_from_matrix
from xirvio_ros.kitti.oxts import (
    FIELD_INDEX,
    FIELD_NAMES,
    latlon_to_mercator,
    mercator_scale,
    mercator_to_latlon,
    OxtsData,
)
from xirvio_ros.synth.imu import ImuMotion


ORIGIN_LAT_LON_ALT = (49.011, 8.4243, 115.0)
#: World axes (x right, y down, z forward) in ENU for heading 0: forward east, right south.
R_ENU_W0 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_STATUS = {
    'pos_accuracy': 0.02,
    'vel_accuracy': 0.01,
    'navstat': 4,
    'numsats': 10,
    'posmode': 5,
    'velmode': 5,
    'orimode': 6,
}


def r_enu_w(heading0_rad: float) -> NDArray[np.float64]:
    """Rotation from the synthetic world frame to ENU."""
    return Rotation.from_rotvec([0.0, 0.0, heading0_rad]).as_matrix() @ R_ENU_W0


def oxts_from_motion(
    t_ns: NDArray[np.int64], motion: ImuMotion, imu: NDArray[np.float64], heading0_rad: float = 0.0
) -> OxtsData:
    """Packets ``[N, 30]`` at ``t_ns`` (UTC) from the exact motion and IMU readings ``[N, 6]``."""
    rot_enu_w = r_enu_w(heading0_rad)
    # The first packet sits exactly at the origin, so the devkit's Mercator scale is ours.
    pos = (motion.poses_w_imu[:, :3, 3] - motion.poses_w_imu[0, :3, 3]) @ rot_enu_w.T
    rot = rot_enu_w @ motion.poses_w_imu[:, :3, :3]  # [N, 3, 3] body -> ENU
    rpy = euler_zyx_from_matrix(rot)
    # The level frame: ENU turned by the heading only (forward, left, up parallel to the ground).
    r_level = Rotation.from_rotvec(np.outer(rpy[:, 2], [0.0, 0.0, 1.0])).as_matrix()
    to_level = np.swapaxes(r_level, 1, 2)
    vel = motion.vel_w_mps @ rot_enu_w.T
    lat0, lon0, alt0 = ORIGIN_LAT_LON_ALT
    scale = mercator_scale(lat0)
    mx0, my0 = latlon_to_mercator(np.array(lat0), np.array(lon0), scale)
    lat, lon = mercator_to_latlon(mx0 + pos[:, 0], my0 + pos[:, 1], scale)
    values = np.zeros((t_ns.size, len(FIELD_NAMES)))

    def put(names: str, cols: NDArray[np.float64]) -> None:
        for j, name in enumerate(names.split()):
            values[:, FIELD_INDEX[name]] = cols[:, j] if cols.ndim == 2 else cols

    put('lat lon alt', np.stack([lat, lon, alt0 + pos[:, 2]], axis=-1))
    put('roll pitch yaw', rpy)
    put('vn ve vu', vel[:, [1, 0, 2]])
    put('vf vl', np.einsum('nij,nj->ni', to_level, vel)[:, :2])
    put('ax ay az wx wy wz', imu)
    put('af al au', np.einsum('nij,njk,nk->ni', to_level, rot, imu[:, :3]))
    put('wf wl wu', np.einsum('nij,njk,nk->ni', to_level, rot, imu[:, 3:]))
    for name, value in _STATUS.items():
        values[:, FIELD_INDEX[name]] = value
    return OxtsData(np.asarray(t_ns, dtype=np.int64), values)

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
SE(3) and SO(3) in numpy: exp/log, composition, pose 6-vectors, Euler and quaternions.

Conventions (DESIGN.md): a pose ``T_a_b`` is a 4x4 homogeneous matrix that maps points of frame b
into frame a. A relative camera pose of step k is ``T_k^-1 T_{k+1}``. Its 6-vector is
``pose6 = [tx, ty, tz, rx, ry, rz]``: the translation in metres, then the rotation vector (so(3)
log, radians). VSVIO/VIFT use ``vsvio6 = [rx, ry, rz, tx, ty, tz]`` with ZYX Euler angles
(``R = Rz(rz) @ Ry(ry) @ Rx(rx)``); :func:`vsvio6_from_pose6` and :func:`pose6_from_vsvio6`
convert, and nothing else in the project uses that layout.

Every function accepts leading batch dimensions: ``[..., 3]`` vectors, ``[..., 3, 3]`` rotations,
``[..., 4, 4]`` poses.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from xirvio_ros.core.errors import XirvioError


Array = NDArray[np.float64]

_SMALL_ANGLE = 1e-6


def skew(vec: ArrayLike) -> Array:
    """Return the cross-product matrix ``[v]_x`` of ``[..., 3]`` vectors as ``[..., 3, 3]``."""
    v = np.asarray(vec, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def so3_exp(rotvec: ArrayLike) -> Array:
    """Rotation matrices ``[..., 3, 3]`` from rotation vectors ``[..., 3]`` (Rodrigues)."""
    w = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    k = skew(w)
    return np.eye(3) + a * k + b * (k @ k)


def quat_xyzw_from_matrix(rot: ArrayLike) -> Array:
    """Return unit quaternions ``[..., 4]`` (x, y, z, w; w >= 0) of rotations (Shepperd)."""
    r = np.asarray(rot, dtype=np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    pick = np.argmax(cand, axis=-1)
    q = np.zeros(r.shape[:-2] + (4,))
    # Each branch divides by the largest of the four diagonal combinations (numerically safe).
    s = np.sqrt(np.maximum(1.0 + trace, 1e-300)) * 2.0
    qw = np.stack(
        [
            0.25 * s,
            (r[..., 2, 1] - r[..., 1, 2]) / s,
            (r[..., 0, 2] - r[..., 2, 0]) / s,
            (r[..., 1, 0] - r[..., 0, 1]) / s,
        ],
        axis=-1,
    )
    s = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    qx = np.stack(
        [
            (r[..., 2, 1] - r[..., 1, 2]) / s,
            0.25 * s,
            (r[..., 0, 1] + r[..., 1, 0]) / s,
            (r[..., 0, 2] + r[..., 2, 0]) / s,
        ],
        axis=-1,
    )
    s = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 1e-300)) * 2.0
    qy = np.stack(
        [
            (r[..., 0, 2] - r[..., 2, 0]) / s,
            (r[..., 0, 1] + r[..., 1, 0]) / s,
            0.25 * s,
            (r[..., 1, 2] + r[..., 2, 1]) / s,
        ],
        axis=-1,
    )
    s = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 1e-300)) * 2.0
    qz = np.stack(
        [
            (r[..., 1, 0] - r[..., 0, 1]) / s,
            (r[..., 0, 2] + r[..., 2, 0]) / s,
            (r[..., 1, 2] + r[..., 2, 1]) / s,
            0.25 * s,
        ],
        axis=-1,
    )
    for idx, branch in enumerate((qw, qx, qy, qz)):
        q = np.where((pick == idx)[..., None], branch, q)
    wxyz = q
    xyzw = np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)
    xyzw = np.where(xyzw[..., 3:4] < 0.0, -xyzw, xyzw)
    return xyzw / np.linalg.norm(xyzw, axis=-1, keepdims=True)


def matrix_from_quat_xyzw(quat_xyzw: ArrayLike) -> Array:
    """Rotation matrices ``[..., 3, 3]`` from quaternions ``[..., 4]`` (x, y, z, w), normalised."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def so3_log(rot: ArrayLike) -> Array:
    """
    Rotation vectors ``[..., 3]`` (angle in [0, pi]) from rotation matrices.

    Goes through the quaternion, which stays accurate near both 0 and pi.
    """
    q = quat_xyzw_from_matrix(rot)
    xyz, w = q[..., :3], q[..., 3]
    norm = np.linalg.norm(xyz, axis=-1)
    angle = 2.0 * np.arctan2(norm, w)
    small = norm < _SMALL_ANGLE
    # For small angles angle/norm -> 2/w (w ~ 1); otherwise the exact ratio.
    scale = np.where(small, 2.0 / np.where(w == 0.0, 1.0, w), angle / np.where(small, 1.0, norm))
    return xyz * scale[..., None]


def make_pose(rot: ArrayLike, trans: ArrayLike) -> Array:
    """Poses ``[..., 4, 4]`` from rotations ``[..., 3, 3]`` and translations ``[..., 3]``."""
    r = np.asarray(rot, dtype=np.float64)
    t = np.asarray(trans, dtype=np.float64)
    shape = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


#: A quaternion may be this far (relative) from unit norm; it is then normalised. The one rule
#: for every pose the project reads (TF, ``/tf_static``, CLI options, node parameters).
QUAT_NORM_TOLERANCE = 1e-3
#: The largest translation part of a pose the project reads [m].
MAX_TRANSLATION_M = 1e6


def _numbers(values: Array) -> str:
    return '(' + ', '.join(f'{v:.6g}' for v in values) + ')'


def rigid_pose(translation: ArrayLike, quat_xyzw: ArrayLike, where: str = 'transform') -> Array:
    """
    Return ``[4, 4]`` from a translation and an ``x, y, z, w`` quaternion, both checked.

    The translation must be finite and at most :data:`MAX_TRANSLATION_M` in size each, the
    quaternion finite and of unit norm within :data:`QUAT_NORM_TOLERANCE` (it is then
    normalised).

    Raises
    ------
    XirvioError
        ``WHERE: ...`` naming the bad part and what was expected.

    """
    t = np.asarray(translation, dtype=np.float64).reshape(3)
    q = np.asarray(quat_xyzw, dtype=np.float64).reshape(4)
    if not np.all(np.abs(t) <= MAX_TRANSLATION_M):  # NaN fails too
        raise XirvioError(
            f'{where}: translation {_numbers(t)}: expected finite metres, at most '
            f'{MAX_TRANSLATION_M:g} in size each'
        )
    norm = math.hypot(*(float(v) for v in q))  # no overflow; NaN or inf for such parts
    if not abs(norm - 1.0) <= QUAT_NORM_TOLERANCE:
        raise XirvioError(
            f'{where}: rotation quaternion (x, y, z, w) {_numbers(q)} has norm {norm:.6g}; '
            'expected a unit quaternion (norm 1, e.g. (0, 0, 0, 1) for no rotation)'
        )
    return make_pose(matrix_from_quat_xyzw(q / norm), t)


def pose_from_xyz_quat_xyzw(values: ArrayLike, where: str = 'pose') -> Array:
    """
    Return a pose ``[4, 4]`` from ``[x, y, z, qx, qy, qz, qw]`` (:func:`rigid_pose`'s rule).

    Raises
    ------
    XirvioError
        For another length, naming ``where``; and as :func:`rigid_pose`.

    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.shape != (7,):
        raise XirvioError(f'{where}: a pose is x y z qx qy qz qw (7 numbers), got {v.size}')
    return rigid_pose(v[:3], v[3:], where)


def se3_inverse(pose: ArrayLike) -> Array:
    """Inverse of poses ``[..., 4, 4]`` (uses the rotation's transpose)."""
    p = np.asarray(pose, dtype=np.float64)
    r_t = np.swapaxes(p[..., :3, :3], -1, -2)
    return make_pose(r_t, -(r_t @ p[..., :3, 3:4])[..., 0])


def se3_compose(a: ArrayLike, b: ArrayLike) -> Array:
    """Composition ``a @ b`` of poses (``T_x_y @ T_y_z = T_x_z``)."""
    return np.asarray(a, dtype=np.float64) @ np.asarray(b, dtype=np.float64)


def _left_jacobian(phi: Array) -> Array:
    """Left Jacobian ``V`` of SO(3) for rotation vectors ``[..., 3]`` -> ``[..., 3, 3]``."""
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    k = skew(phi)
    return np.eye(3) + b * k + c * (k @ k)


def se3_exp(xi: ArrayLike) -> Array:
    """Poses from twists ``xi = [rho (3), phi (3)]`` (se(3) exponential, rotation vector last)."""
    x = np.asarray(xi, dtype=np.float64)
    rho, phi = x[..., :3], x[..., 3:]
    return make_pose(so3_exp(phi), (_left_jacobian(phi) @ rho[..., None])[..., 0])


def se3_log(pose: ArrayLike) -> Array:
    """Twists ``[rho, phi]`` ``[..., 6]`` from poses (inverse of :func:`se3_exp`)."""
    p = np.asarray(pose, dtype=np.float64)
    phi = so3_log(p[..., :3, :3])
    rho = np.linalg.solve(_left_jacobian(phi), p[..., :3, 3:4])[..., 0]
    return np.concatenate([rho, phi], axis=-1)


def se3_interpolate(a: ArrayLike, b: ArrayLike, fraction: ArrayLike) -> Array:
    """
    Poses ``fraction`` of the way from ``a`` to ``b`` on SE(3): ``a exp(s log(a^-1 b))``.

    The constant body twist that takes ``a`` to ``b`` (a screw motion), run for the fraction
    ``s`` (``[...]``, 0 gives ``a`` exactly, 1 gives ``b``) of its time.
    """
    s = np.asarray(fraction, dtype=np.float64)[..., None]
    a = np.asarray(a, dtype=np.float64)
    return a @ se3_exp(s * se3_log(se3_inverse(a) @ np.asarray(b, dtype=np.float64)))


def pose6_from_matrix(pose: ArrayLike) -> Array:
    """``[tx, ty, tz, rx, ry, rz]`` (metres, rotation vector) from poses ``[..., 4, 4]``."""
    p = np.asarray(pose, dtype=np.float64)
    return np.concatenate([p[..., :3, 3], so3_log(p[..., :3, :3])], axis=-1)


def matrix_from_pose6(pose6: ArrayLike) -> Array:
    """Poses ``[..., 4, 4]`` from ``[tx, ty, tz, rx, ry, rz]`` 6-vectors."""
    v = np.asarray(pose6, dtype=np.float64)
    return make_pose(so3_exp(v[..., 3:]), v[..., :3])


def relative_poses(poses_world: ArrayLike) -> Array:
    """Relative poses ``T_k^-1 T_{k+1}`` ``[N-1, 4, 4]`` from absolute poses ``[N, 4, 4]``."""
    p = np.asarray(poses_world, dtype=np.float64)
    return se3_inverse(p[:-1]) @ p[1:]


def accumulate_relative(rel_poses: ArrayLike, start: ArrayLike | None = None) -> Array:
    """Absolute poses ``[N+1, 4, 4]`` from relative poses ``[N, 4, 4]`` (inverse of above)."""
    rel = np.asarray(rel_poses, dtype=np.float64)
    out = np.empty((rel.shape[0] + 1, 4, 4))
    out[0] = np.eye(4) if start is None else np.asarray(start, dtype=np.float64)
    for k in range(rel.shape[0]):
        out[k + 1] = out[k] @ rel[k]
    return out


def _rot_x(a: Array) -> Array:
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def _rot_y(a: Array) -> Array:
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def _rot_z(a: Array) -> Array:
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def matrix_from_euler_zyx(euler_xyz: ArrayLike) -> Array:
    """Rotation ``Rz(rz) @ Ry(ry) @ Rx(rx)`` from angles ``[..., 3]`` ordered ``[rx, ry, rz]``."""
    e = np.asarray(euler_xyz, dtype=np.float64)
    return _rot_z(e[..., 2]) @ _rot_y(e[..., 1]) @ _rot_x(e[..., 0])


def euler_zyx_from_matrix(rot: ArrayLike) -> Array:
    """
    Angles ``[rx, ry, rz]`` (ry in [-pi/2, pi/2]) with ``R = Rz @ Ry @ Rx``.

    At gimbal lock (``|ry| = pi/2``) rx is set to 0 and rz carries the whole remaining rotation.
    """
    r = np.asarray(rot, dtype=np.float64)
    cy = np.hypot(r[..., 0, 0], r[..., 1, 0])
    locked = cy < 1e-9
    ry = np.arctan2(-r[..., 2, 0], cy)
    rx = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    rz = np.where(
        locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]), np.arctan2(r[..., 1, 0], r[..., 0, 0])
    )
    return np.stack([rx, ry, rz], axis=-1)


def vsvio6_from_pose6(pose6: ArrayLike) -> Array:
    """VSVIO ``[rx, ry, rz, tx, ty, tz]`` (ZYX Euler) from our ``[t, rotvec]`` 6-vectors."""
    v = np.asarray(pose6, dtype=np.float64)
    return np.concatenate([euler_zyx_from_matrix(so3_exp(v[..., 3:])), v[..., :3]], axis=-1)


def pose6_from_vsvio6(vsvio6: ArrayLike) -> Array:
    """Our ``[t, rotvec]`` 6-vectors from VSVIO ``[rx, ry, rz, tx, ty, tz]`` (ZYX Euler)."""
    v = np.asarray(vsvio6, dtype=np.float64)
    return np.concatenate([v[..., 3:], so3_log(matrix_from_euler_zyx(v[..., :3]))], axis=-1)


def matrix_from_kitti_row(row12: ArrayLike) -> Array:
    """Poses ``[..., 4, 4]`` from KITTI's row-major 3x4 rows of 12 numbers ``[..., 12]``."""
    r = np.asarray(row12, dtype=np.float64)
    out = np.zeros(r.shape[:-1] + (4, 4))
    out[..., :3, :] = r.reshape(r.shape[:-1] + (3, 4))
    out[..., 3, 3] = 1.0
    return out


def kitti_row_from_matrix(pose: ArrayLike) -> Array:
    """Return KITTI's 12-number rows ``[..., 12]`` (row-major 3x4) from poses ``[..., 4, 4]``."""
    p = np.asarray(pose, dtype=np.float64)
    return p[..., :3, :].reshape(p.shape[:-2] + (12,))

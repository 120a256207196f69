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
Cameras and the canonical camera: the only way an image reaches a flow backend.

A model sees its own **canonical camera**: KITTI odometry 00's left camera (the paper's input)
at the model's image size, i.e. KITTI's field of view (81.6 x 28.3 deg) on 256 x 512 pixels,
which are not square (fx 296.6, fy 489.4). A KITTI image resized to 256 x 512, as the paper feeds
it, *is* that view, so KITTI input stays what it was; any other camera is warped into it.

:class:`CameraWarp` maps an image of a real camera (:class:`Intrinsics`: ``K``, plumb-bob,
rational or fisheye distortion, size) into the canonical view at the size the flow runs on
(``view``): a source much finer than the view is first shrunk per axis with area averaging (no
aliasing), then one ``cv2.remap`` (maps built once per camera by
``cv2.initUndistortRectifyMap``, or ``cv2.fisheye.initUndistortRectifyMap`` for a fisheye)
undistorts and re-projects it. Parts of the canonical view the camera does not see are black;
:attr:`CameraWarp.coverage` is the share it does see, for a fisheye as for a pinhole camera.

A fisheye (CameraInfo's ``equidistant``, OpenCV's fisheye model, Kannala-Brandt with four
coefficients) maps a ray at ``theta`` from the optical axis to the radius
``f theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`` (in pixels along each
axis's focal length); its ``K`` is the pinhole matrix of that formula.

Pixel convention: pixel centres at integer coordinates, as OpenCV and ``sensor_msgs/CameraInfo``;
scaling an image by ``s`` maps ``c`` to ``(c + 0.5) s - 0.5``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from xirvio_ros.core.errors import XirvioError


#: KITTI odometry's rectified cameras (fx = fy, cx, cy, width, height) by sequence.
KITTI_CAMERAS: dict[str, tuple[float, float, float, int, int]] = {
    **dict.fromkeys(('00', '01', '02'), (718.856, 607.1928, 185.2157, 1241, 376)),
    '03': (721.5377, 609.5593, 172.854, 1242, 375),
    **dict.fromkeys(
        ('04', '05', '06', '07', '08', '09', '10'), (707.0912, 601.8873, 183.1104, 1226, 370)
    ),
}
#: The canonical camera's source: KITTI odometry 00's left camera.
CANONICAL_SOURCE = '00'
#: Below this share of the canonical view covered, the runtime warns.
COVERAGE_WARN = 0.8
#: CameraInfo's name of the fisheye model (OpenCV's ``cv2.fisheye``: k1 k2 k3 k4).
EQUIDISTANT = 'equidistant'
#: Distortion models the warp undistorts (``sensor_msgs/CameraInfo`` names).
DISTORTION_MODELS = ('plumb_bob', 'rational_polynomial', EQUIDISTANT)
#: The focal lengths a real camera can have [px]: below 1 px a pixel sees more than 90 deg,
#: above 1e6 px less than a millidegree (a CameraInfo of 1e-300 px or 1e300 px is no camera).
MIN_FOCAL_PX = 1.0
MAX_FOCAL_PX = 1e6


@dataclass(frozen=True)
class Intrinsics:
    """
    A pinhole camera with optional distortion, or a fisheye.

    Attributes
    ----------
        fx, fy, cx, cy: Focal lengths and principal point [px].
        width, height: Image size [px].
        distortion: OpenCV-ordered coefficients ``k1 k2 p1 p2 [k3 [k4 k5 k6]]``; empty: none.
            For a fisheye: its four ``k1 k2 k3 k4``.
        fisheye: The lens is a fisheye (``equidistant``; module doc), not a pinhole: four
            coefficients, all zero meaning ``r = f theta``.

    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, ...] = ()
    fisheye: bool = False

    @property
    def k(self) -> NDArray[np.float64]:
        """Return the ``[3, 3]`` camera matrix."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    @property
    def size_hw(self) -> tuple[int, int]:
        """Return ``(height, width)``."""
        return self.height, self.width

    def scaled(self, sx: float, sy: float) -> Intrinsics:
        """Return the same camera with its image resized by ``sx`` across and ``sy`` down."""
        return replace(
            self,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width=int(round(self.width * sx)),
            height=int(round(self.height * sy)),
        )

    def resized(self, height: int, width: int) -> Intrinsics:
        """Return the same camera with its image resized to ``height`` x ``width`` (per axis)."""
        return replace(
            self.scaled(width / self.width, height / self.height), width=width, height=height
        )

    def fov_deg(self) -> tuple[float, float]:
        """Return the horizontal and vertical field of view [deg] (a pinhole's: its K only)."""
        angle = self._fisheye_angle if self.fisheye else math.atan
        h = angle((self.cx + 0.5) / self.fx) + angle((self.width - 0.5 - self.cx) / self.fx)
        v = angle((self.cy + 0.5) / self.fy) + angle((self.height - 0.5 - self.cy) / self.fy)
        return math.degrees(h), math.degrees(v)

    def _fisheye_angle(self, r: float) -> float:
        """Return the angle from the axis [rad] of the fisheye's normalised radius ``r``."""
        theta = np.linspace(0.0, math.pi, 4097)
        radius = fisheye_radius(theta, self.distortion)
        falls = np.flatnonzero(np.diff(radius) <= 0)
        end = len(theta) if falls.size == 0 else int(falls[0]) + 1  # the lens's rising part
        return float(np.interp(r, radius[:end], theta[:end]))

    def describe(self) -> dict[str, Any]:
        """Return plain types: ``k``, ``size`` ``[h, w]``, ``distortion``, a fisheye's model."""
        out: dict[str, Any] = {
            'k': [self.fx, self.fy, self.cx, self.cy],
            'size': [self.height, self.width],
            'distortion': list(self.distortion),
        }
        if self.fisheye:
            out['distortion_model'] = EQUIDISTANT
        return out

    def check(self, where: str) -> Intrinsics:
        """Return ``self``; raise :class:`XirvioError` (naming ``where``) if not a camera."""
        values = (self.fx, self.fy, self.cx, self.cy, *self.distortion)
        if not all(math.isfinite(v) for v in values):
            raise XirvioError(f'{where}: camera intrinsics must be finite, got {_short(values)}')
        if not (plausible_focal(self.fx) and plausible_focal(self.fy)):
            raise XirvioError(
                f'{where}: focal lengths must be > 0 px and plausible, {MIN_FOCAL_PX:g} to '
                f'{MAX_FOCAL_PX:g} px, got fx {self.fx:.6g}, fy {self.fy:.6g}'
            )
        if not (0 < self.width <= 100_000 and 0 < self.height <= 100_000):
            raise XirvioError(
                f'{where}: image size {self.width}x{self.height} (width x height): expected '
                '1 to 100000 pixels each way'
            )
        if not (
            -self.width <= self.cx <= 2 * self.width and -self.height <= self.cy <= 2 * self.height
        ):
            raise XirvioError(
                f'{where}: principal point ({self.cx:.6g}, {self.cy:.6g}) is far outside the '
                f'{self.width}x{self.height} image: are K and the image size of the same camera?'
            )
        if self.fisheye and len(self.distortion) != 4:
            raise XirvioError(
                f'{where}: {len(self.distortion)} distortion coefficients of a fisheye; expected '
                f'4 ({EQUIDISTANT}: k1 k2 k3 k4)'
            )
        if len(self.distortion) not in (0, 4, 5, 8):
            raise XirvioError(
                f'{where}: {len(self.distortion)} distortion coefficients; expected 0, 4, 5 '
                '(plumb_bob) or 8 (rational_polynomial)'
            )
        return self

    @staticmethod
    def from_describe(data: Any, where: str) -> Intrinsics:
        """Return the inverse of :meth:`describe`, checked (``where`` is named in errors)."""
        try:
            fx, fy, cx, cy = (float(v) for v in data['k'])
            height, width = (int(v) for v in data['size'])
            dist = tuple(float(v) for v in data.get('distortion', ()))
            model = data.get('distortion_model', '')
        except (KeyError, TypeError, ValueError, OverflowError, AttributeError) as exc:
            raise XirvioError(
                f"{where}: expected {{'k': [fx, fy, cx, cy], 'size': [h, w]}}, got {_short(data)}"
            ) from exc
        if model not in ('', EQUIDISTANT):
            raise XirvioError(
                f'{where}: distortion_model {_short(model)}: expected {EQUIDISTANT!r} or none'
            )
        fisheye = model == EQUIDISTANT
        return Intrinsics(fx, fy, cx, cy, width, height, dist, fisheye).check(where)


def kitti_camera(sequence: str = CANONICAL_SOURCE) -> Intrinsics:
    """Return KITTI odometry's rectified left camera of ``sequence`` at its own size."""
    if sequence not in KITTI_CAMERAS:
        raise XirvioError(
            f'KITTI camera {sequence!r}: expected a sequence 00 to 10 ({", ".join(KITTI_CAMERAS)})'
        )
    f, cx, cy, w, h = KITTI_CAMERAS[sequence]
    return Intrinsics(f, f, cx, cy, w, h)


def canonical_camera(size_hw: tuple[int, int]) -> Intrinsics:
    """Return the canonical camera at ``size_hw``: KITTI 00's field of view on that many pixels."""
    return kitti_camera().resized(int(size_hw[0]), int(size_hw[1]))


def fisheye_radius(theta_rad: ArrayLike, k: tuple[float, ...]) -> NDArray[np.float64]:
    """Return the normalised radius of rays at ``theta_rad`` through a fisheye of ``k1..k4``."""
    t = np.asarray(theta_rad, dtype=np.float64)
    t2 = t * t
    k1, k2, k3, k4 = (float(v) for v in k) if k else (0.0,) * 4
    return t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))


def plausible_focal(f_px: float) -> bool:
    """Return whether ``f_px`` is a focal length a camera can have (:data:`MIN_FOCAL_PX`..)."""
    return MIN_FOCAL_PX <= f_px <= MAX_FOCAL_PX  # NaN fails too


def pinhole_k(values: Any, what: str, hint: str = '') -> tuple[float, float, float, float]:
    """
    Return ``values`` as ``(fx, fy, cx, cy)``: four finite numbers, fx and fy of 1 to 1e6 px.

    Raises
    ------
    XirvioError
        ``WHAT [...]: expected [fx, fy, cx, cy] ...`` and ``hint``.

    """
    try:
        vals = [float(v) for v in values]
    except (TypeError, ValueError):
        vals = []
    finite = len(vals) == 4 and all(math.isfinite(v) for v in vals)
    if not finite or not (plausible_focal(vals[0]) and plausible_focal(vals[1])):
        shown = vals or list(values)
        raise XirvioError(
            f'{what} {shown}: expected [fx, fy, cx, cy] in pixels of the images (finite, fx '
            f'and fy > 0, from {MIN_FOCAL_PX:g} to {MAX_FOCAL_PX:g} px){hint}'
        )
    return vals[0], vals[1], vals[2], vals[3]


def pinhole(k: tuple[float, float, float, float], size_hw: tuple[int, int]) -> Intrinsics:
    """Return a distortion-free camera of ``k`` = ``(fx, fy, cx, cy)`` at ``size_hw``."""
    return Intrinsics(*(float(v) for v in k), int(size_hw[1]), int(size_hw[0]))


def parse_camera(spec: str, size_hw: tuple[int, int]) -> Intrinsics:
    """
    Return the camera of an image of ``size_hw`` from a spec.

    - ``kitti`` / ``kitti:NN``: KITTI odometry NN's camera (00 by default) scaled to the size per
      axis (square pixels at KITTI's aspect, for example 132x434; the canonical view at 256x512);
    - ``square``: square pixels with KITTI's horizontal field of view (this project's camera
      before the canonical one);
    - ``hfov:DEG``: square pixels, principal point at the centre, DEG horizontal field of view;
    - ``fx,fy,cx,cy``: those intrinsics at the size.
    """
    h, w = int(size_hw[0]), int(size_hw[1])
    text = spec.strip()
    if text == 'kitti' or text.startswith('kitti:'):
        return kitti_camera(text.partition(':')[2] or CANONICAL_SOURCE).resized(h, w)
    if text == 'square':
        f = w * KITTI_CAMERAS[CANONICAL_SOURCE][0] / KITTI_CAMERAS[CANONICAL_SOURCE][3]
        return Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0, w, h)
    if text.startswith('hfov:'):
        try:
            deg = float(text[5:])
        except ValueError:
            deg = math.nan
        if not 1.0 <= deg <= 170.0:
            raise XirvioError(f'camera {spec!r}: hfov:DEG needs 1 <= DEG <= 170')
        f = (w / 2.0) / math.tan(math.radians(deg) / 2.0)
        return Intrinsics(f, f, (w - 1) / 2.0, (h - 1) / 2.0, w, h)
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        values = []
    if len(values) != 4:
        raise XirvioError(
            f'camera {spec!r}: expected kitti, kitti:NN, square, hfov:DEG or fx,fy,cx,cy'
        )
    return pinhole((values[0], values[1], values[2], values[3]), (h, w)).check(f'camera {spec!r}')


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + '...'


def _undistort_maps(
    source: Intrinsics, view: Intrinsics
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Return the ``[H, W]`` source x and y of each pixel of ``view`` (OpenCV's maps)."""
    dist = np.asarray(source.distortion, dtype=np.float64)
    size = (view.width, view.height)
    if not source.fisheye:
        return cv2.initUndistortRectifyMap(source.k, dist, None, view.k, size, cv2.CV_32FC1)
    return cv2.fisheye.initUndistortRectifyMap(
        source.k, dist.reshape(4, 1), np.eye(3), view.k, size, cv2.CV_32FC1
    )


class CameraWarp:
    """
    Warps images of one camera into a target (canonical) view; built once per camera.

    ``warp(image)`` takes ``[H, W]`` gray or ``[H, W, 3]`` colour uint8 of the source's size and
    returns the same kind at the view's size.
    """

    def __init__(self, source: Intrinsics, view: Intrinsics) -> None:
        """Build the maps from ``source`` into ``view`` (both checked)."""
        self.source = source.check('camera')
        self.view = view.check('canonical camera')
        # Shrink a finer source per axis to about the view's pixel scale first (area averaging).
        sx = min(1.0, view.fx / source.fx)
        sy = min(1.0, view.fy / source.fy)
        pre_w = max(1, int(round(source.width * sx)))
        pre_h = max(1, int(round(source.height * sy)))
        self._pre_wh = (pre_w, pre_h) if (pre_w, pre_h) != (source.width, source.height) else None
        pre = source.scaled(pre_w / source.width, pre_h / source.height)
        pre = replace(pre, width=pre_w, height=pre_h)
        mx, my = _undistort_maps(pre, view)
        inside = (mx >= -0.5) & (mx <= pre_w - 0.5) & (my >= -0.5) & (my <= pre_h - 0.5)
        #: Share of the view that the camera sees (0..1).
        self.coverage = float(inside.mean())
        u, v = np.meshgrid(np.arange(view.width), np.arange(view.height))
        identity = pre_w == view.width and pre_h == view.height
        #: The view is the (shrunk) source itself: no remap needed.
        self.identity = bool(
            identity and np.abs(mx - u).max() < 1e-3 and np.abs(my - v).max() < 1e-3
        )
        self._maps = None if self.identity else cv2.convertMaps(mx, my, cv2.CV_16SC2)

    def warp(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Return ``image`` seen through the view (black where the camera does not see)."""
        if tuple(image.shape[:2]) != (self.source.height, self.source.width):
            raise XirvioError(
                f'image of {image.shape[1]}x{image.shape[0]} pixels (width x height), but its '
                f'camera intrinsics are for {self.source.width}x{self.source.height}: the '
                'camera_info (or the intrinsics given) must be those of this image stream'
            )
        img = image
        if self._pre_wh is not None:
            img = cv2.resize(img, self._pre_wh, interpolation=cv2.INTER_AREA)
        if self._maps is None:
            return np.ascontiguousarray(img)
        return cv2.remap(
            img, self._maps[0], self._maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
        )


def fisheye_image(
    image: NDArray[np.uint8], pinhole_camera: Intrinsics, fisheye: Intrinsics
) -> NDArray[np.uint8]:
    """
    Return what ``fisheye`` sees of a scene that ``pinhole_camera`` imaged as ``image``.

    Synthetic fisheye data: each fisheye pixel's ray (the lens formula inverted on its rising
    part, not OpenCV's) is looked up in the pinhole image, bilinearly; rays the pinhole does not
    see (beyond its image, or 89 deg or more off its axis) are black. Both cameras share their
    optical centre and axes.
    """
    if not fisheye.fisheye or pinhole_camera.fisheye:
        raise XirvioError('fisheye_image: expected a pinhole camera and a fisheye')
    v, u = np.indices((fisheye.height, fisheye.width), dtype=np.float64)
    x, y = (u - fisheye.cx) / fisheye.fx, (v - fisheye.cy) / fisheye.fy
    r = np.hypot(x, y)
    theta = np.linspace(0.0, math.radians(89.0), 4097)
    radius = fisheye_radius(theta, fisheye.distortion)
    falls = np.flatnonzero(np.diff(radius) <= 0)
    end = len(theta) if falls.size == 0 else int(falls[0]) + 1
    t = np.interp(r, radius[:end], theta[:end], right=np.nan)
    scale = np.divide(np.tan(t), r, out=np.ones_like(r), where=r > 0)  # pinhole over fisheye
    mx = (pinhole_camera.fx * x * scale + pinhole_camera.cx).astype(np.float32)
    my = (pinhole_camera.fy * y * scale + pinhole_camera.cy).astype(np.float32)
    mx[~np.isfinite(mx)], my[~np.isfinite(my)] = -1e6, -1e6
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

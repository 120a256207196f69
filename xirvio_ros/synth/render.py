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
Ray-casting renderer of the synthetic world (numpy + OpenCV, no GL).

``Renderer(world, camera).render(T_w_cam)`` returns an RGB image ``[H, W, 3]`` uint8 and the depth
``[H, W]`` float32: the z coordinate in the camera frame (metres), ``inf`` for the sky. Pixel
``(u, v)`` looks along ``K^-1 [u, v, 1]`` (pinhole, no distortion, pixel centres at integers).

Per frame: rays hit the height field by Newton steps on ``y(t) = g(x(t), z(t))``; each wall close
enough to matter is intersected only inside the bounding box of its projection; colours come from
mip-mapped textures at the hit's surface coordinates, with a distance haze.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.synth.textures import sample
from xirvio_ros.synth.world import GROUND_CELL_M, World


KITTI_FX_PER_WIDTH = 718.856 / 1241.0  # KITTI odometry focal length over image width
MAX_RANGE_M = 400.0
WALL_RANGE_M = 180.0
NEAR_M = 0.2
HAZE_RGB = np.array([0.72, 0.76, 0.82], dtype=np.float32)
HAZE_M = 350.0
Array = NDArray[np.float64]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``k`` ``[3, 3]`` and the image size in pixels."""

    k: Array
    height: int
    width: int


def kitti_like_camera(height: int, width: int) -> Camera:
    """Square-pixel camera with KITTI's horizontal field of view (about 82 degrees)."""
    f = width * KITTI_FX_PER_WIDTH
    k = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return Camera(k, height, width)


@dataclass(frozen=True)
class _Hits:
    """Per-pixel ray hits of one frame, ``[H, W]`` each (a z-buffer with surface coordinates)."""

    depth: Array  # camera z of the nearest hit, inf for the sky
    surf: NDArray[np.int32]  # 0 sky, 1 ground, 2 + i wall i
    tex_u: Array  # surface coordinates of the hit, metres
    tex_v: Array

    @staticmethod
    def empty(shape: tuple[int, ...]) -> _Hits:
        return _Hits(
            np.full(shape, np.inf), np.zeros(shape, np.int32), np.zeros(shape), np.zeros(shape)
        )


class Renderer:
    """Renders one world through one camera."""

    def __init__(self, world: World, camera: Camera) -> None:
        """Precompute the per-pixel ray directions of ``camera``."""
        self.world = world
        self.camera = camera
        v, u = np.mgrid[slice(0, camera.height), slice(0, camera.width)].astype(np.float64)
        k = camera.k
        self._xn = (u - k[0, 2]) / k[0, 0]  # [H, W] normalised image x
        self._yn = (v - k[1, 2]) / k[1, 1]  # [H, W] normalised image y
        self._ray_norm = np.sqrt(self._xn**2 + self._yn**2 + 1.0)
        self._grid = np.stack([world.ground_y, world.ground_dy_dx, world.ground_dy_dz], axis=-1)

    def render(self, pose_w_cam: Array) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """Render the view from ``pose_w_cam`` ``[4, 4]``: RGB ``[H, W, 3]``, depth ``[H, W]``."""
        rot, origin = pose_w_cam[:3, :3], pose_w_cam[:3, 3]
        # World ray directions with unit camera z, so the ray parameter t is the depth.
        d = [rot[i, 0] * self._xn + rot[i, 1] * self._yn + rot[i, 2] for i in range(3)]
        hits = _Hits.empty(self._xn.shape)
        self._ground(origin, d, hits)
        self._walls(rot, origin, d, hits)
        return self._shade(d, hits), hits.depth.astype(np.float32)

    def _ground_lookup(self, x: Array, z: Array) -> NDArray[np.float32]:
        """``[..., 3]`` ground y and its two slopes at world points (bilinear, via cv2.remap)."""
        ox, oz = self.world.ground_origin_xz
        map_x = ((x - ox) / GROUND_CELL_M).astype(np.float32)
        map_y = ((z - oz) / GROUND_CELL_M).astype(np.float32)
        return cv2.remap(
            self._grid, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def _ground(self, origin: Array, d: list[Array], hits: _Hits) -> None:
        down = d[1] > 1e-4
        g0 = float(self.world.ground_at(np.array(origin[0]), np.array(origin[2])))
        t = np.where(down, (g0 - origin[1]) / np.where(down, d[1], 1.0), np.inf)
        t = np.minimum(t, MAX_RANGE_M)
        for _ in range(4):
            x, z = origin[0] + t * d[0], origin[2] + t * d[2]
            g = self._ground_lookup(x, z)
            f = origin[1] + t * d[1] - g[..., 0]
            slope = d[1] - g[..., 1] * d[0] - g[..., 2] * d[2]
            t = np.clip(t - f / np.maximum(slope, 1e-4), NEAR_M, MAX_RANGE_M)
        hit = down & (t < MAX_RANGE_M) & (np.abs(f) < 0.05)
        hits.depth[hit] = t[hit]
        hits.surf[hit] = 1
        hits.tex_u[hit] = origin[0] + t[hit] * d[0][hit]
        hits.tex_v[hit] = origin[2] + t[hit] * d[2][hit]

    def _wall_boxes(self, rot: Array, origin: Array) -> list[tuple[int, int, int, int, int]]:
        """Pixel boxes ``(i, v0, v1, u0, u1)`` of the walls in view (near-plane clipped)."""
        walls = self.world.walls
        if walls.count == 0:
            return []
        mid = (walls.p0_xz + walls.p1_xz) / 2
        half = np.linalg.norm(walls.p1_xz - walls.p0_xz, axis=1) / 2
        near = np.linalg.norm(mid - origin[[0, 2]], axis=1) - half < WALL_RANGE_M
        boxes = []
        for i in np.nonzero(near)[0]:
            box = self._project_quad(rot, origin, i)
            if box is not None:
                boxes.append((int(i), *box))
        return boxes

    def _project_quad(self, rot: Array, origin: Array, i: int) -> tuple[int, int, int, int] | None:
        walls = self.world.walls
        (x0, z0), (x1, z1) = walls.p0_xz[i], walls.p1_xz[i]
        top, bottom = walls.top_y[i], walls.base_y[i] + 5.0
        quad = np.array([[x0, top, z0], [x1, top, z1], [x1, bottom, z1], [x0, bottom, z0]])
        cam = (quad - origin) @ rot  # [4, 3] corners in the camera frame
        clipped = _clip_near(cam, NEAR_M)
        if clipped.shape[0] == 0:
            return None
        k = self.camera.k
        u = k[0, 0] * clipped[:, 0] / clipped[:, 2] + k[0, 2]
        v = k[1, 1] * clipped[:, 1] / clipped[:, 2] + k[1, 2]
        u0, u1 = max(int(np.floor(u.min())), 0), min(int(np.ceil(u.max())) + 1, self.camera.width)
        v0, v1 = max(int(np.floor(v.min())), 0), min(int(np.ceil(v.max())) + 1, self.camera.height)
        return (v0, v1, u0, u1) if u0 < u1 and v0 < v1 else None

    def _walls(self, rot: Array, origin: Array, d: list[Array], hits: _Hits) -> None:
        walls = self.world.walls
        for i, v0, v1, u0, u1 in self._wall_boxes(rot, origin):
            box = (slice(v0, v1), slice(u0, u1))
            dx, dy, dz = d[0][box], d[1][box], d[2][box]
            ex, ez = walls.p1_xz[i] - walls.p0_xz[i]
            wx, wz = walls.p0_xz[i][0] - origin[0], walls.p0_xz[i][1] - origin[2]
            det = ex * dz - dx * ez
            with np.errstate(divide='ignore', invalid='ignore'):
                t = (ex * wz - wx * ez) / det
                s = (dx * wz - dz * wx) / det
            y = origin[1] + t * dy
            hit = (
                (s >= 0) & (s <= 1) & (t > NEAR_M) & (y >= walls.top_y[i]) & (t < hits.depth[box])
            )
            if not hit.any():
                continue
            hits.depth[box][hit] = t[hit]
            hits.surf[box][hit] = 2 + i
            length = float(np.hypot(ex, ez))
            hits.tex_u[box][hit] = s[hit] * length + walls.tex_offset[i, 0]
            hits.tex_v[box][hit] = walls.base_y[i] - y[hit] + walls.tex_offset[i, 1]

    def _shade(self, d: list[Array], hits: _Hits) -> NDArray[np.uint8]:
        world, f = self.world, self.camera.k[0, 0]
        surf, tex_u, tex_v = hits.surf, hits.tex_u, hits.tex_v
        rgb = np.zeros(hits.depth.shape + (3,), dtype=np.float32)
        rng_m = hits.depth * self._ray_norm  # [H, W] range along the ray
        sky = surf == 0
        horiz = np.hypot(d[0][sky], d[2][sky])
        azimuth, elevation = np.arctan2(d[0][sky], d[2][sky]), np.arctan2(-d[1][sky], horiz)
        sky_rgb = sample(world.sky_tex, azimuth, elevation, np.full(azimuth.shape, 1.0 / f))
        fade = np.clip(elevation / 0.35, 0.0, 1.0)[:, None]
        rgb[sky] = sky_rgb * fade + HAZE_RGB * (1 - fade)
        ground = surf == 1
        grazing = np.maximum(d[1][ground] / self._ray_norm[ground], 0.02)
        rgb[ground] = sample(
            world.ground_tex, tex_u[ground], tex_v[ground], rng_m[ground] / f / np.sqrt(grazing)
        )
        wall = surf >= 2
        ids = surf[wall] - 2
        colour = sample(world.facade_tex, tex_u[wall], tex_v[wall], rng_m[wall] / f * 1.3)
        rgb[wall] = colour * world.walls.tint[ids] * world.walls.shade[ids][:, None]
        solid = ~sky
        haze = (1.0 - np.exp(-rng_m[solid] / HAZE_M)).astype(np.float32)[:, None]
        rgb[solid] = rgb[solid] * (1 - haze) + HAZE_RGB * haze
        return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _clip_near(points: Array, near: float) -> Array:
    """Clip a planar polygon ``[N, 3]`` (camera frame) to ``z >= near`` (Sutherland-Hodgman)."""
    out = []
    n = points.shape[0]
    for j in range(n):
        a, b = points[j], points[(j + 1) % n]
        a_in, b_in = a[2] >= near, b[2] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            out.append(a + (b - a) * (near - a[2]) / (b[2] - a[2]))
    return np.array(out).reshape(-1, 3)

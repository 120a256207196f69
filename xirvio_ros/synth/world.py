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
The static synthetic world built around a trajectory.

- Ground: a height field ``y = g(x, z)`` on a 2 m grid that follows the path's height (camera
  ``CAMERA_HEIGHT_M`` above the road, as on the KITTI car), smoothed so slopes stay gentle.
- Buildings: boxes along both sides of the path at varying lateral offsets (5-18 m) and heights,
  with gaps between them; each has a front facade and two side walls, kept clear of every part of
  the path (loops included). Walls are vertical quads; a wall spans ``y`` from its top down to
  below the ground, which hides its foot.
- Sky: a texture at infinity.

The world is a pure function of the path, the seed and its :class:`WorldStyle`, so every frame
sees the same world. The default style is the one above; :meth:`WorldStyle.draw` randomises the
street (how far the buildings stand from the road, how tall and deep they are, how often the
road runs open between them) and the picture (exposure, sensor noise, vignetting), so that flow
magnitude alone cannot tell speed (domain randomisation for training).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree
from xirvio_ros.synth.textures import facade_texture, ground_texture, sky_texture, Texture


CAMERA_HEIGHT_M = 1.65
GROUND_CELL_M = 2.0
GROUND_MARGIN_M = 160.0
ROAD_CLEARANCE_M = 4.0
Array = NDArray[np.float64]


@dataclass(frozen=True)
class WorldStyle:
    """
    What a world looks like beyond its path (the defaults: this module's fixed street).

    Attributes
    ----------
        offset_m: Range of a building's distance from the path [m] (street width).
        depth_m: Range of a building's depth [m].
        height_m: Range of a building's height [m].
        open_chance: Chance that the gap after a building is long (open road).
        long_gap_m: Range of a long gap [m].
        gain: Exposure factor on every pixel.
        noise: Standard deviation of the sensor noise [grey levels].
        vignette: Darkening at the image corners (0: none, 0.5: half).

    """

    offset_m: tuple[float, float] = (5.0, 18.0)
    depth_m: tuple[float, float] = (6.0, 14.0)
    height_m: tuple[float, float] = (5.0, 24.0)
    open_chance: float = 0.25
    long_gap_m: tuple[float, float] = (12.0, 35.0)
    gain: float = 1.0
    noise: float = 0.0
    vignette: float = 0.0

    @staticmethod
    def draw(rng: np.random.Generator) -> WorldStyle:
        """Return a random style: narrow or wide streets, low or tall, open or built-up."""
        near = float(rng.uniform(3.0, 9.0))
        tall = float(rng.uniform(6.0, 32.0))
        return WorldStyle(
            offset_m=(near, near + float(rng.uniform(3.0, 16.0))),
            depth_m=(float(rng.uniform(3.0, 8.0)), float(rng.uniform(9.0, 18.0))),
            height_m=(float(rng.uniform(3.0, 0.6 * tall)), tall),
            open_chance=float(rng.uniform(0.05, 0.8)),
            long_gap_m=(12.0, float(rng.uniform(20.0, 90.0))),
            gain=float(rng.uniform(0.6, 1.4)),
            noise=float(rng.uniform(0.0, 6.0)),
            vignette=float(rng.uniform(0.0, 0.5)),
        )

    def photometric(self, rgb: NDArray[np.uint8], rng: np.random.Generator) -> NDArray[np.uint8]:
        """Return ``rgb`` ``[H, W, 3]`` with this style's exposure, vignetting and noise."""
        if self.gain == 1.0 and self.noise == 0.0 and self.vignette == 0.0:
            return rgb
        h, w = rgb.shape[:2]
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((u - (w - 1) / 2) / (w / 2)) ** 2 + ((v - (h - 1) / 2) / (h / 2)) ** 2  # [H, W]
        scale = self.gain * (1.0 - self.vignette * np.clip(r2 / 2.0, 0.0, 1.0))
        out = rgb.astype(np.float32) * scale[..., None]
        if self.noise > 0:
            out += rng.normal(0.0, self.noise, size=out.shape).astype(np.float32)
        return np.clip(out, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Walls:
    """
    ``M`` vertical wall quads.

    Attributes
    ----------
        p0_xz, p1_xz: ``[M, 2]`` end points in the ground plane (world x, z).
        top_y: ``[M]`` world y of the top edge (y is down).
        base_y: ``[M]`` world y of the ground reference used for texture heights.
        tint: ``[M, 3]`` colour multiplier.
        tex_offset: ``[M, 2]`` texture offsets (m) so that walls do not repeat each other.
        shade: ``[M]`` Lambert factor from the wall's facing and the sun.

    """

    p0_xz: Array
    p1_xz: Array
    top_y: Array
    base_y: Array
    tint: NDArray[np.float32]
    tex_offset: Array
    shade: NDArray[np.float32]

    @property
    def count(self) -> int:
        """Return the number of walls."""
        return int(self.top_y.size)


@dataclass(frozen=True)
class World:
    """
    Everything the renderer needs.

    Attributes
    ----------
        ground_origin_xz: World (x, z) of grid node ``[0, 0]``.
        ground_y: ``[Nz, Nx]`` float32 ground y at the grid nodes.
        ground_dy_dx, ground_dy_dz: ``[Nz, Nx]`` float32 slopes of the height field.
        walls: The building walls.
        ground_tex, facade_tex, sky_tex: Textures.

    """

    ground_origin_xz: tuple[float, float]
    ground_y: NDArray[np.float32]
    ground_dy_dx: NDArray[np.float32]
    ground_dy_dz: NDArray[np.float32]
    walls: Walls
    ground_tex: Texture
    facade_tex: Texture
    sky_tex: Texture

    def ground_at(self, x: Array, z: Array) -> Array:
        """Bilinear ground y at world points ``x``, ``z`` (any matching shapes)."""
        return ground_lookup(self.ground_origin_xz, self.ground_y, x, z)


def ground_lookup(
    origin_xz: tuple[float, float], grid: NDArray[np.float32], x: Array, z: Array
) -> Array:
    """Bilinear lookup of a ground grid (node ``[0, 0]`` at ``origin_xz``) at world x, z."""
    gx = (np.asarray(x, dtype=np.float64) - origin_xz[0]) / GROUND_CELL_M
    gz = (np.asarray(z, dtype=np.float64) - origin_xz[1]) / GROUND_CELL_M
    nz, nx = grid.shape
    gx, gz = np.clip(gx, 0, nx - 1.001), np.clip(gz, 0, nz - 1.001)
    ix, iz = gx.astype(int), gz.astype(int)
    fx, fz = gx - ix, gz - iz
    return (grid[iz, ix] * (1 - fx) + grid[iz, ix + 1] * fx) * (1 - fz) + (
        grid[iz + 1, ix] * (1 - fx) + grid[iz + 1, ix + 1] * fx
    ) * fz


def _ground(path: Array) -> tuple[tuple[float, float], NDArray[np.float32]]:
    lo = path[:, [0, 2]].min(axis=0) - GROUND_MARGIN_M
    hi = path[:, [0, 2]].max(axis=0) + GROUND_MARGIN_M
    nx, nz = np.ceil((hi - lo) / GROUND_CELL_M).astype(int) + 1
    xs, zs = lo[0] + np.arange(nx) * GROUND_CELL_M, lo[1] + np.arange(nz) * GROUND_CELL_M
    grid = np.stack(np.meshgrid(xs, zs), axis=-1).reshape(-1, 2)
    _, nearest = cKDTree(path[:, [0, 2]]).query(grid)
    height = (path[nearest, 1] + CAMERA_HEIGHT_M).reshape(nz, nx)
    return (float(lo[0]), float(lo[1])), gaussian_filter(height, 3.0, mode='nearest').astype(
        np.float32
    )


def _arc_length_points(path: Array, step_m: float) -> tuple[Array, Array]:
    """Points every ``step_m`` along the path (x, z) and the unit left normal there."""
    xz = path[:, [0, 2]]
    seg = np.linalg.norm(np.diff(xz, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 1e-6])
    s, xz = s[keep], xz[keep]
    if s[-1] < step_m:
        return np.empty((0, 2)), np.empty((0, 2))
    grid = np.arange(0.0, s[-1], step_m)
    pts = np.stack([np.interp(grid, s, xz[:, 0]), np.interp(grid, s, xz[:, 1])], axis=-1)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    # Seen from above (from -y) x turns into z counter-clockwise: left is the tangent turned +90.
    left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)
    return pts, left


def _clear_of_path(tree: cKDTree, a: Array, b: Array) -> bool:
    samples = a[None] + np.linspace(0, 1, 12)[:, None] * (b - a)[None]
    dist, _ = tree.query(samples)
    return bool(dist.min() >= ROAD_CLEARANCE_M)


def _buildings(
    rng: np.random.Generator, path: Array, style: WorldStyle
) -> list[tuple[Array, Array, float]]:
    pts, left = _arc_length_points(path, 1.0)
    tree = cKDTree(path[:, [0, 2]])
    quads: list[tuple[Array, Array, float]] = []
    for side in (1.0, -1.0):
        i = int(rng.uniform(0, 10))
        while i < len(pts) - 2:
            length = int(rng.uniform(8, 26))
            j = min(i + length, len(pts) - 1)
            offset = rng.uniform(*style.offset_m)
            depth = rng.uniform(*style.depth_m)
            height = rng.uniform(*style.height_m)
            a = pts[i] + side * offset * left[i]
            b = pts[j] + side * offset * left[j]
            a_back = a + side * depth * left[i]
            b_back = b + side * depth * left[j]
            candidates = [(a, b), (a, a_back), (b, b_back)]
            if all(_clear_of_path(tree, p, q) for p, q in candidates):
                quads += [(p, q, height) for p, q in candidates]
            gap = (
                rng.uniform(0, 5)
                if rng.random() < 1.0 - style.open_chance
                else rng.uniform(*style.long_gap_m)
            )
            i = j + int(gap) + 1
    return quads


def _walls(
    rng: np.random.Generator,
    quads: list[tuple[Array, Array, float]],
    ground_y_at: Callable[[Array, Array], Array],
) -> Walls:
    m = len(quads)
    p0 = np.array([q[0] for q in quads]).reshape(m, 2)
    p1 = np.array([q[1] for q in quads]).reshape(m, 2)
    heights = np.array([q[2] for q in quads])
    mid = (p0 + p1) / 2
    base = ground_y_at(mid[:, 0], mid[:, 1]) if m else np.empty(0)
    edge = p1 - p0
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=-1) / np.maximum(
        np.linalg.norm(edge, axis=1, keepdims=True), 1e-9
    )
    sun = np.array([0.6, 0.8])
    shade = (0.55 + 0.45 * np.abs(normal @ sun)).astype(np.float32)
    tint = rng.uniform(0.55, 1.0, size=(m, 3)).astype(np.float32)
    return Walls(p0, p1, base - heights, base, tint, rng.uniform(0, 100, size=(m, 2)), shade)


def build_world(path_positions: Array, seed: int = 0, style: WorldStyle | None = None) -> World:
    """Build the world around camera positions ``[N, 3]`` (world frame) for ``seed``."""
    rng = np.random.default_rng(seed)
    origin, ground_y = _ground(path_positions)
    dy_dz, dy_dx = np.gradient(ground_y.astype(np.float64), GROUND_CELL_M)
    textures = ground_texture(rng), facade_texture(rng), sky_texture(rng)
    walls = _walls(
        rng,
        _buildings(rng, path_positions, style or WorldStyle()),
        lambda x, z: ground_lookup(origin, ground_y, x, z),
    )
    return World(
        origin, ground_y, dy_dx.astype(np.float32), dy_dz.astype(np.float32), walls, *textures
    )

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
Procedural, periodic textures with mip pyramids for the synthetic world.

Textures are tiles of ``[N, N, 3]`` uint8 that wrap seamlessly (noise is shaped in the Fourier
domain, so it is periodic by construction). Each tile carries its pyramid: level l has texels of
``texel_m * 2**l`` metres (radians, for the sky), made by 2x2 box averaging, which keeps the wrap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


U8 = NDArray[np.uint8]


@dataclass(frozen=True)
class Texture:
    """
    A periodic texture and its pyramid.

    Attributes
    ----------
        levels: ``levels[l]`` is ``[N / 2**l, N / 2**l, 3]`` uint8.
        texel: Size of one level-0 texel in surface units (metres; radians for the sky).

    """

    levels: list[U8]
    texel: float


def periodic_noise(
    rng: np.random.Generator, size: int, slope: float, min_period_px: float = 2.0
) -> NDArray[np.float32]:
    """Fractal noise ``[size, size]`` in [0, 1] with amplitude ``~ 1 / f**slope``, periodic."""
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    freq = np.hypot(fx, fy)
    amp = np.where(freq > 0, np.maximum(freq, 1.0 / size) ** -slope, 0.0)
    amp *= freq < 1.0 / min_period_px
    field = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(size, size))
    field -= field.min()
    return (field / max(field.max(), 1e-12)).astype(np.float32)


def _pyramid(tile: U8, texel: float) -> Texture:
    levels = [tile]
    while levels[-1].shape[0] > 4:
        prev = levels[-1]
        levels.append(
            cv2.resize(
                prev, (prev.shape[1] // 2, prev.shape[0] // 2), interpolation=cv2.INTER_AREA
            )
        )
    return Texture(levels, texel)


def _to_u8(rgb: NDArray[np.float32]) -> U8:
    return np.clip(rgb * 255.0, 0, 255).astype(np.uint8)


def ground_texture(rng: np.random.Generator, size: int = 1024, texel_m: float = 0.04) -> Texture:
    """Asphalt-like grey with blotches at several scales (strong enough for optical flow)."""
    fine = periodic_noise(rng, size, 0.9)
    coarse = periodic_noise(rng, size, 1.8)
    grey = 0.12 + 0.45 * coarse + 0.6 * (fine - 0.5) + 0.15
    rgb = np.stack([grey * 0.98, grey, grey * 1.03], axis=-1)
    return _pyramid(_to_u8(np.clip(rgb, 0, 1)), texel_m)


def facade_texture(rng: np.random.Generator, size: int = 1024, texel_m: float = 0.04) -> Texture:
    """Plaster noise with a grid of windows (8 across and 6 up per tile), tinted per wall later."""
    plaster = (
        0.55
        + 0.35 * (periodic_noise(rng, size, 1.3) - 0.5)
        + 0.25 * (periodic_noise(rng, size, 2.2) - 0.5)
    )
    v, u = np.mgrid[0:size, 0:size]
    cell_u, cell_v = size // 8, size // 6
    in_u = (u % cell_u) > cell_u * 0.3
    in_v = (v % cell_v) > cell_v * 0.35
    windows = in_u & in_v
    glass = 0.18 + 0.25 * periodic_noise(rng, size, 1.0)
    value = np.where(windows, glass, plaster)
    rgb = np.stack([value, value, value * (1.0 + 0.2 * windows)], axis=-1)
    return _pyramid(_to_u8(np.clip(rgb, 0, 1)), texel_m)


def sky_texture(rng: np.random.Generator, size: int = 1024) -> Texture:
    """Clouds on blue, indexed by azimuth and elevation (radians): four tiles span the horizon."""
    clouds = np.clip((periodic_noise(rng, size, 1.6) - 0.45) * 2.5, 0, 1)
    blue = np.array([0.45, 0.62, 0.9], dtype=np.float32)
    white = np.array([0.95, 0.95, 0.97], dtype=np.float32)
    rgb = blue * (1 - clouds[..., None]) + white * clouds[..., None]
    return _pyramid(_to_u8(rgb), 2.0 * np.pi / (4 * size))


def _remap_flat(
    tex: U8, map_x: NDArray[np.float32], map_y: NDArray[np.float32]
) -> NDArray[np.float32]:
    """``cv2.remap`` of 1-D maps (folded into rows: OpenCV limits each side to 32767)."""
    n = map_x.size
    cols = 1024
    rows = -(-n // cols)
    pad = rows * cols - n
    mx = np.pad(map_x, (0, pad)).reshape(rows, cols)
    my = np.pad(map_y, (0, pad)).reshape(rows, cols)
    out = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(rows * cols, -1)[:n].astype(np.float32)


def sample(
    texture: Texture,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    footprint: NDArray[np.float64],
) -> NDArray[np.float32]:
    """
    Trilinear lookup: colours ``[P, 3]`` in [0, 1] at surface coordinates ``(u, v)``.

    Parameters
    ----------
    texture
        The texture.
    u
        ``[P]`` first surface coordinate (same units as ``texture.texel``).
    v
        ``[P]`` second surface coordinate.
    footprint
        ``[P]`` size of a pixel on the surface; picks and blends two pyramid levels.

    """
    top = len(texture.levels) - 1
    level = np.clip(np.log2(np.maximum(footprint / texture.texel, 1e-6)), 0, top - 1e-3)
    low = np.floor(level).astype(np.int32)
    frac = (level - low).astype(np.float32)[:, None]
    out = np.zeros(u.shape + (3,), dtype=np.float32)
    for lvl in np.unique(low):
        idx = np.nonzero(low == lvl)[0]
        for offset in (0, 1):
            tex = texture.levels[lvl + offset]
            size = tex.shape[0]
            scale = 1.0 / (texture.texel * 2 ** (lvl + offset))
            map_x = np.mod(u[idx] * scale, size).astype(np.float32)
            map_y = np.mod(v[idx] * scale, size).astype(np.float32)
            weight = frac[idx] if offset else 1.0 - frac[idx]
            out[idx] += _remap_flat(tex, map_x, map_y) * weight
    return out / 255.0

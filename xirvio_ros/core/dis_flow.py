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
The ``dis`` flow backend: OpenCV DIS optical flow on the CPU, outside the network.

``dis_flow(img0, img1, out_hw, image_hw)`` returns the flow from ``img0`` to ``img1`` as
``[2, h, w]`` float32 on an ``out_hw`` grid, in pixels of the model's ``image_hw`` (so a flow
computed on smaller images has its vectors scaled up). Colour images are converted to gray.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError


#: DIS presets by name (OpenCV's).
PRESETS = {
    'ultrafast': cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    'fast': cv2.DISOPTICAL_FLOW_PRESET_FAST,
    'medium': cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


def to_gray(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``[H, W]`` uint8 from gray ``[H, W]`` or RGB ``[H, W, 3]``."""
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    raise XirvioError(f'image of shape {img.shape}: expected [H, W] gray or [H, W, 3] RGB')


class DisFlow:
    """A reusable DIS instance (one per thread: OpenCV's object keeps state)."""

    def __init__(self, preset: str = 'medium') -> None:
        """Create DIS with an OpenCV ``preset`` (ultrafast, fast, medium)."""
        if preset not in PRESETS:
            raise XirvioError(f'DIS preset {preset!r}: expected one of {", ".join(PRESETS)}')
        self.preset = preset
        self._dis = cv2.DISOpticalFlow_create(PRESETS[preset])

    def __call__(
        self,
        img0: NDArray[np.uint8],
        img1: NDArray[np.uint8],
        out_hw: tuple[int, int],
        image_hw: tuple[int, int],
    ) -> NDArray[np.float32]:
        """Flow ``[2, out_h, out_w]`` from ``img0`` to ``img1``, pixels at ``image_hw``."""
        g0, g1 = to_gray(img0), to_gray(img1)
        if g0.shape != g1.shape:
            raise XirvioError(f'flow between images of shapes {g0.shape} and {g1.shape}')
        flow = self._dis.calc(g0, g1, None)  # [H, W, 2] pixels of the input
        h, w = g0.shape
        if (h, w) != tuple(out_hw):
            flow = cv2.resize(flow, (out_hw[1], out_hw[0]), interpolation=cv2.INTER_AREA)
        scale = np.array([image_hw[1] / w, image_hw[0] / h], dtype=np.float32)
        return np.ascontiguousarray((flow * scale).transpose(2, 0, 1))  # [2, h, w]

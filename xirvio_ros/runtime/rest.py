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
Standing still: a rest detector from the flow and the IMU, and the gyro's bias learnt at rest.

Every robot starts at rest, and a learned model has seen few stops: with zero flow it may
predict a cruising car's speed (a frozen camera on a moving car gives zero flow too). So the
runtime tells rest apart itself, as filters do (the zero-velocity update of OpenVINS):

- A step is **still** when the camera saw almost no motion (the mean flow magnitude at most
  :attr:`RestSettings.flow_px` pixels of the model's image, over images that are not byte
  copies of each other: a frozen camera repeats its image, a still one does not) and the IMU
  shows no sustained motion (the mean specific force within :attr:`RestSettings.accel_mps2`
  of gravity, the mean rate within :attr:`RestSettings.gyro_rps` of the gyro's bias).
- After :attr:`RestSettings.still_steps` still steps in a row the robot is **at rest**, and it
  stays so until a step is not still; at rest, a step may show up to
  :attr:`RestSettings.stay_factor` times the flow and stay still (a shaking MAV, an exposure
  change: one flicker would otherwise cost the steps until rest is found again). At rest the
  runtime holds the pose and publishes zero twist; every step at rest adds its gyro samples to
  the bias estimate.
- :class:`GyroBias` is the running mean of the gyro over the samples of steps at rest (at
  start-up and at every later stop), clipped to :attr:`RestSettings.max_bias_rps`; the runtime
  removes it from the gyro before the model sees it.

Shapes: a step's IMU is ``[K, 6]`` (``ax, ay, az, wx, wy, wz``, m/s^2 and rad/s, the model's
IMU convention), the bias ``[3]`` rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.imu import GRAVITY_MPS2


@dataclass(frozen=True)
class RestSettings:
    """The thresholds of the rest detector (defaults: a car at a light, a MAV on the ground)."""

    flow_px: float = 0.5  # mean flow of a still step, at most [px of a 512 px wide model image]
    accel_mps2: float = 0.6  # | |mean specific force| - g | of a still step, at most
    gyro_rps: float = 0.05  # |mean rate - bias| of a still step, at most (once a bias is known)
    first_gyro_rps: float = 0.2  # the same before any rest has given a bias
    still_steps: int = 3  # still steps in a row before the robot is taken to be at rest
    stay_factor: float = 2.0  # at rest, a step stays still with up to this times the flow
    max_bias_rps: float = 0.2  # the largest bias believed (a larger one is a turn, not a bias)


#: The model image width that :attr:`RestSettings.flow_px` is given for [px].
FLOW_REFERENCE_WIDTH = 512


def for_image_width(settings: RestSettings, width_px: int) -> RestSettings:
    """Return ``settings`` with the flow threshold scaled to a model image ``width_px`` wide."""
    return replace(settings, flow_px=settings.flow_px * width_px / FLOW_REFERENCE_WIDTH)


class GyroBias:
    """The gyro's bias: the running mean of the gyro over samples taken at rest."""

    def __init__(self, max_bias_rps: float = RestSettings.max_bias_rps) -> None:
        """Start with no bias known (zero)."""
        self.max_bias_rps = max_bias_rps
        self._sum = np.zeros(3)
        self.samples = 0

    @property
    def known(self) -> bool:
        """Return whether any sample at rest has been seen."""
        return self.samples > 0

    @property
    def value(self) -> NDArray[np.float64]:
        """Return the bias ``[3]`` [rad/s] (zero before any rest)."""
        if not self.samples:
            return np.zeros(3)
        return np.clip(self._sum / self.samples, -self.max_bias_rps, self.max_bias_rps)

    def add(self, gyro: NDArray[np.floating]) -> None:
        """Add gyro samples ``[K, 3]`` taken at rest."""
        g = np.asarray(gyro, np.float64).reshape(-1, 3)
        finite = np.isfinite(g).all(axis=1)
        self._sum += g[finite].sum(axis=0)
        self.samples += int(finite.sum())

    def removed(self, imu: NDArray[np.floating]) -> NDArray[np.float32]:
        """Return a step's IMU ``[K, 6]`` with the bias taken off its gyro."""
        out = np.array(imu, dtype=np.float32, copy=True)
        out[..., 3:] -= self.value.astype(np.float32)
        return out


class RestDetector:
    """Decides, a step at a time, whether the robot is at rest (module doc)."""

    def __init__(self, settings: RestSettings = RestSettings()) -> None:
        """Start moving (no still step yet), with no bias known."""
        self.settings = settings
        self.bias = GyroBias(settings.max_bias_rps)
        self.run = 0  # still steps in a row
        self.at_rest = False
        self.rest_steps = 0  # steps at rest so far
        self.stops = 0  # times the robot came to rest

    def still(self, imu: NDArray[np.floating], flow_px: float, repeated: bool) -> bool:
        """Return whether one step ``imu`` ``[K, 6]`` with mean flow ``flow_px`` is still."""
        s = self.settings
        samples = np.asarray(imu, np.float64).reshape(-1, 6)
        flow_limit = s.flow_px * (s.stay_factor if self.at_rest else 1.0)  # a hysteresis
        if repeated or not np.isfinite(flow_px) or flow_px > flow_limit:
            return False
        if not np.isfinite(samples).all():
            return False
        accel = np.linalg.norm(samples[:, :3].mean(axis=0))
        rate = np.linalg.norm(samples[:, 3:].mean(axis=0) - self.bias.value)
        gyro_limit = s.gyro_rps if self.bias.known else s.first_gyro_rps
        return abs(accel - GRAVITY_MPS2) <= s.accel_mps2 and rate <= gyro_limit

    def update(self, imu: NDArray[np.floating], flow_px: float, repeated: bool = False) -> bool:
        """Take one step (raw IMU ``[K, 6]``, its flow); return whether the robot is at rest."""
        if self.still(imu, flow_px, repeated):
            self.run += 1
        else:
            self.run = 0
        was = self.at_rest
        self.at_rest = self.run >= self.settings.still_steps
        if self.at_rest:
            self.rest_steps += 1
            self.stops += int(not was)
            self.bias.add(np.asarray(imu, np.float64).reshape(-1, 6)[:, 3:])
        return self.at_rest

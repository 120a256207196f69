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
Helpers of the live tests: ``vio_node`` and ``xirvio play`` as subprocesses over real DDS.

The DDS settings (loopback-only FastDDS profile, LOCALHOST discovery, a random domain) are set
by ``conftest.py`` in ``os.environ`` before any rclpy context exists; the subprocesses inherit
them.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time


BIN = Path(sys.executable).parent
IMAGE_TOPIC = '/kitti/camera_color_left/image_raw'
IMU_TOPIC = '/kitti/oxts/imu'
OUTPUTS = {
    '/xirvio/odom': 'nav_msgs/msg/Odometry',
    '/xirvio/policy_weights': 'geometry_msgs/msg/Vector3Stamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def node_command(model: Path, extrinsic: str | None, *params: str) -> list[str]:
    """Return the ``vio_node`` command line with the KITTI remaps and ``params`` (``k:=v``)."""
    cmd = [str(BIN / 'vio_node'), '--ros-args', '-p', f'model_path:={model}']
    if extrinsic is not None:
        cmd += ['-p', f'extrinsic:={extrinsic}']
    for param in params:
        cmd += ['-p', param]
    return cmd + ['-r', f'image:={IMAGE_TOPIC}', '-r', f'imu:={IMU_TOPIC}']


def start(cmd: list[str]) -> subprocess.Popen[str]:
    """Start ``cmd`` with the default SIGINT disposition, stdout and stderr merged."""
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED='1'),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def play_command(bag: Path, *options: str) -> list[str]:
    """Return the ``xirvio play`` command line for ``bag``."""
    return [str(BIN / 'xirvio'), 'play', str(bag), '--quiet', *options]


def wait_matched(recorder: object, topic: str, timeout_s: float = 30.0) -> None:
    """Wait until DDS has matched a publisher of ``topic`` to ``recorder``."""
    deadline = time.monotonic() + timeout_s
    while recorder.matched_publishers(topic) < 1:  # type: ignore[attr-defined]
        if time.monotonic() > deadline:
            raise AssertionError(f'no publisher of {topic} after {timeout_s} s')
        time.sleep(0.05)


def stop(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> tuple[int, str, float]:
    """SIGINT ``proc``; return its exit status, its output and how long it took to exit [s]."""
    began = time.monotonic()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, time.monotonic() - began


def stamp_ns(header: object) -> int:
    """Return a header's stamp in nanoseconds."""
    stamp = header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)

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

"""A kitti2bag bag as the runtime's inputs, for the tests that drive the runtime directly."""

from pathlib import Path
from typing import Any

from xirvio_ros.bag.reader import read_topics
from xirvio_ros.messages.convert import (
    camera_info_intrinsics,
    image_to_numpy,
    imu_to_numpy,
    stamp_ns,
)


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
INFO = '/kitti/camera_color_left/camera_info'


def bag_events(bag: Path) -> list[tuple[str, int, Any]]:
    """Return the bag's IMU and image messages by stamp (images after IMU of their stamp)."""
    msgs = read_topics(bag, [IMAGE, IMU])
    out = [('imu', stamp_ns(x.header), imu_to_numpy(x)) for _, x in msgs[IMU]]
    out += [('image', stamp_ns(x.header), image_to_numpy(x)) for _, x in msgs[IMAGE]]
    return sorted(out, key=lambda e: (e[1], e[0] == 'image'))


def bag_camera(bag: Path) -> Any:
    """Return the camera of the bag's images, from its first CameraInfo."""
    return camera_info_intrinsics(read_topics(bag, [INFO])[INFO][0][1])


def feed(runtime: Any, kind: str, t_ns: int, value: Any) -> None:
    """Give a :class:`~xirvio_ros.runtime.worker.VioRuntime` one event of :func:`bag_events`."""
    if kind == 'image':
        runtime.add_image(t_ns, value)
    else:
        runtime.add_imu(t_ns, value)

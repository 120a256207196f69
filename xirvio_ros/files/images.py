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
Image files read and written through Python's file functions.

They take any file name (OpenCV's own readers crash on a name that is not UTF-8).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import not_written


def read_image_file(path: str | Path, flags: int | None = None) -> Any:
    """
    Return the image in the file ``path`` decoded by OpenCV (None: not a readable image).

    ``flags`` are ``cv2.imdecode``'s (default ``cv2.IMREAD_UNCHANGED``). The bytes are read by
    Python, which takes any file name; ``cv2.imread`` takes the name as UTF-8 text and crashes
    on one that is not (a Linux name may hold any byte).

    Raises
    ------
    XirvioError
        When the file exists but cannot be read (no permission, a folder), naming it.

    """
    import cv2
    import numpy as np

    p = Path(path)
    if not p.exists():
        return None
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as exc:
        raise XirvioError(f'{p}: cannot be read ({exc.strerror or exc})') from exc
    if data.size == 0:
        return None
    try:
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED if flags is None else flags)
    except cv2.error:
        return None


def write_image_file(path: str | Path, image: Any) -> None:
    """
    Encode ``image`` in the format its name's suffix gives (``.png``) and write it to ``path``.

    The bytes are written by Python (see :func:`read_image_file`).

    Raises
    ------
    XirvioError
        When OpenCV cannot encode the image, or the file cannot be written, naming it.

    """
    import cv2

    p = Path(path)
    try:
        ok, encoded = cv2.imencode(p.suffix or '.png', image)
    except cv2.error as exc:
        raise XirvioError(f'{p}: the image cannot be encoded ({exc.err or exc})') from exc
    if not ok:
        raise XirvioError(f'{p}: the image cannot be encoded as {p.suffix or ".png"}')
    try:
        p.write_bytes(encoded.tobytes())
    except OSError as exc:
        raise not_written(p, exc) from exc

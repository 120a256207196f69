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
Where the images' camera intrinsics come from, and what waits for them (ROS-free).

:class:`CameraSource` decides, per image, whether it may go to the runtime: a model without a
canonical camera needs nothing; otherwise the intrinsics come from a parameter (``camera_k``
``[fx, fy, cx, cy]``, the size taken from the images) or from ``sensor_msgs/CameraInfo``
messages. Images that arrive before the first CameraInfo are held back (counted; the last
:data:`HOLD_MAX` are kept and released in order when it comes, so a camera that publishes its
first image before its first CameraInfo loses nothing; a warning after ``warn_after_s``, as for
TF), and an image whose size is not the CameraInfo's is refused
with the reason (never warped with the wrong intrinsics). A CameraInfo that differs from the
last one is handed on, so the runtime rebuilds its warp between frames.

With ``camera_k`` the camera takes the size of the first image that fits it (its principal
point inside); ``camera_k`` is in pixels of those images, so a later image of another size is
refused with the reason (only a CameraInfo of the new size could say its camera). A refused
image is the caller's to drop and count (:attr:`CameraSource.refusal`: the reason); nothing
here raises for an image.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from xirvio_ros.core.camera import Intrinsics, pinhole, pinhole_k
from xirvio_ros.core.errors import XirvioError


#: Images kept while waiting for the first CameraInfo (older ones are dropped, counted).
HOLD_MAX = 30


class CameraSource:
    """The node's view of the camera intrinsics (see the module doc)."""

    def __init__(
        self,
        needed: bool,
        fixed_k: tuple[float, float, float, float] | None = None,
        topic: str = 'camera_info',
        warn_after_s: float = 5.0,
    ) -> None:
        """
        Set up for a model that ``needed`` intrinsics, from ``fixed_k`` or ``topic``.

        Raises
        ------
        XirvioError
            When ``fixed_k`` is not four finite numbers with positive focal lengths.

        """
        self.needed = needed
        self.fixed_k = None if fixed_k is None else pinhole_k(fixed_k, 'camera_k')
        self.topic = topic
        self.warn_after_s = warn_after_s
        self.camera: Intrinsics | None = None
        self.held_back = 0
        self.refused = 0
        #: The last problem with a CameraInfo or an image's size ('' : none).
        self.error = ''
        #: Why :meth:`for_image` refused the last image, the reason it is counted under
        #: ('': it was not refused; held back for CameraInfo is no refusal).
        self.refusal = ''
        self._wait_since: float | None = None
        self._warned = False
        self._held: deque[Any] = deque(maxlen=HOLD_MAX)

    @property
    def uses_topic(self) -> bool:
        """Return whether CameraInfo messages are needed (no ``camera_k``)."""
        return self.needed and self.fixed_k is None

    @property
    def described(self) -> str:
        """Return where the intrinsics come from, in words (for diagnostics)."""
        if not self.needed:
            return 'not needed (the model has no canonical camera)'
        if self.fixed_k is not None:
            return 'camera_k parameter'
        return f'CameraInfo on {self.topic}'

    def on_info(self, camera: Intrinsics | None, error: str = '') -> Intrinsics | None:
        """
        Take one CameraInfo (already converted; None with ``error`` when it was bad).

        Returns the camera when it is new or changed (hand it to the runtime), else None.
        """
        if camera is None:
            self.error = error
            return None
        if camera == self.camera:
            return None
        self.camera, self.error = camera, ''
        return camera

    def release_held(self) -> list[Any]:
        """Return the images held while waiting (oldest first) and forget them."""
        held, self._held = list(self._held), deque(maxlen=HOLD_MAX)
        return held

    def for_image(
        self, height: int, width: int, now_s: float, item: Any = None
    ) -> tuple[bool, Intrinsics | None]:
        """
        Return whether an image of ``height`` x ``width`` may go on, and a camera to set first.

        With ``camera_k``, the camera is built at the first fitting image's size (module doc).
        While no CameraInfo has come, ``item`` (the image) is kept for :meth:`release_held`.
        A refused image says why in :attr:`refusal` and :attr:`error`.
        """
        self.refusal = ''
        if not self.needed:
            return True, None
        if self.fixed_k is not None:
            return self._accepted(*self._fixed_camera(height, width))
        if self.camera is None:
            self.held_back += 1
            self._held.append(item)
            if self._wait_since is None:
                self._wait_since = now_s
            return False, None
        if self.camera.size_hw != (height, width):
            cam = self.camera
            return self._refuse(
                f'image: size {width}x{height} differs from camera_info {cam.width}x{cam.height}',
                f'images are {width}x{height} but {self.topic} says {cam.width}x{cam.height} '
                '(width x height): frames are dropped until they agree (is camera_info the '
                "image topic's sibling? remap camera_info)",
            )
        return self._accepted(True, None)

    def _accepted(self, ok: bool, camera: Intrinsics | None) -> tuple[bool, Intrinsics | None]:
        """Return ``(ok, camera)``; an image taken ends the last problem's note."""
        if ok:
            self.error = ''
        return ok, camera

    def _fixed_camera(self, height: int, width: int) -> tuple[bool, Intrinsics | None]:
        assert self.fixed_k is not None
        if self.camera is None:
            try:
                self.camera = pinhole(self.fixed_k, (height, width)).check('camera_k')
            except XirvioError as exc:  # e.g. the principal point outside this size
                return self._refuse(
                    f'image: size {width}x{height} does not fit camera_k', str(exc)
                )
            return True, self.camera
        if self.camera.size_hw != (height, width):
            cam = self.camera
            return self._refuse(
                f'image: size {width}x{height} differs from the camera {cam.width}x{cam.height} '
                '(only camera_k known)',
                f'camera_k is for images of {cam.width}x{cam.height} (the first ones); an image '
                f'of {width}x{height} has other intrinsics: publish camera_info (and give '
                'camera_k [0.0]) for a camera whose size changes',
            )
        return True, None

    def _refuse(self, reason: str, error: str) -> tuple[bool, Intrinsics | None]:
        self.refused += 1
        self.refusal, self.error = reason, error
        return False, None

    def waited_s(self, now_s: float) -> float:
        """Return how long images have waited for the first CameraInfo [s] (0: not waiting)."""
        if self.camera is not None or self._wait_since is None or not self.uses_topic:
            return 0.0
        return now_s - self._wait_since

    def wait_warning(self, now_s: float) -> str | None:
        """Return the waiting warning once, after ``warn_after_s`` of waiting (else None)."""
        if self._warned or self.waited_s(now_s) <= self.warn_after_s:
            return None
        self._warned = True
        return self.wait_note()

    def wait_note(self) -> str:
        """Return what is awaited, in words."""
        return (
            f'waiting for sensor_msgs/CameraInfo on {self.topic}: {self.held_back} images held '
            'back (the model warps images into its camera; publish camera_info, remap '
            'camera_info, or give -p "camera_k:=[fx, fy, cx, cy]")'
        )


def camera_k_parameter(values: list[float]) -> tuple[float, float, float, float] | None:
    """
    Return the node's ``camera_k`` parameter as intrinsics (None: ``[0.0]``, from CameraInfo).

    Raises
    ------
    XirvioError
        Unless ``[0.0]`` or four finite numbers ``[fx, fy, cx, cy]`` with fx, fy > 0.

    """
    if [float(v) for v in values] == [0.0]:
        return None
    return pinhole_k(values, 'camera_k', ', or [0.0] to take the intrinsics from camera_info')

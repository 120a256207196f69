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
A stand-in for tf2_ros (not a wheel), for the live tests of vio_node's TF paths only.

The real tf2_ros is not installable here, so this fakes the few calls the node makes.
``XIRVIO_TEST_TF`` holds JSON ``{child_frame: [x, y, z, qx, qy, qz, qw]}`` of transforms from
the base frame; they resolve once the file ``XIRVIO_TEST_TF_FILE`` exists, or else
``XIRVIO_TEST_TF_AFTER_S`` seconds after the buffer is made. ``sendTransform`` counts what the
node broadcasts.
"""

import json
import os
import time

from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3


class LookupException(Exception):  # noqa: N818 (tf2_ros's name)
    """As tf2_ros raises before a transform is known."""


class Buffer:
    """Transforms from ``XIRVIO_TEST_TF``, known after ``XIRVIO_TEST_TF_AFTER_S``."""

    def __init__(self) -> None:
        """Read the environment."""
        self.poses = json.loads(os.environ.get('XIRVIO_TEST_TF', '{}'))
        self.after_s = float(os.environ.get('XIRVIO_TEST_TF_AFTER_S', '0'))
        self.trigger = os.environ.get('XIRVIO_TEST_TF_FILE', '')
        self.made = time.monotonic()

    def lookup_transform(self, target: str, source: str, when: object) -> TransformStamped:
        """Return ``target -> source`` once due, else raise :class:`LookupException`."""
        if self.trigger:
            due = os.path.exists(self.trigger)
        else:
            due = time.monotonic() - self.made >= self.after_s
        if not due or source not in self.poses:
            raise LookupException(f'{target} -> {source} not known')
        x, y, z, qx, qy, qz, qw = self.poses[source]
        out = TransformStamped()
        out.header.frame_id, out.child_frame_id = target, source
        out.transform = Transform(
            translation=Vector3(x=x, y=y, z=z), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)
        )
        return out


class TransformListener:
    """Nothing to listen to: the buffer knows its transforms."""

    def __init__(self, buffer: Buffer, node: object) -> None:
        """Keep the buffer."""
        self.buffer = buffer


class TransformBroadcaster:
    """Count the broadcast transforms."""

    def __init__(self, node: object) -> None:
        """Start at zero."""
        self.sent = 0

    def sendTransform(self, transform: object) -> None:  # noqa: N802 (tf2_ros's name)
        """Count one."""
        self.sent += 1

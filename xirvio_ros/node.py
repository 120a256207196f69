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

"""The ``vio_node`` entry point: the only module that imports rclpy.

The node itself (subscriptions, the runtime, publishers) is built in a later step on top of the
ROS-free ``runtime/``; until then this entry point checks for ROS 2 and says plainly that the node
is not available yet, with a non-zero exit.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Start the node (not yet available: exits 1 with a one-line reason)."""
    try:
        import rclpy  # noqa: F401
    except ImportError:
        print(
            'vio_node: error: rclpy not found; source a ROS 2 Jazzy installation (source '
            '/opt/ros/jazzy/setup.bash) before running the node',
            file=sys.stderr,
        )
        return 1
    print(
        'vio_node: error: the odometry node is not implemented in this version of xirvio_ros; '
        "use 'xirvio synth' for data in the meantime",
        file=sys.stderr,
    )
    return 1


if __name__ == '__main__':
    sys.exit(main())

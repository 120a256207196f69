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
Launch vio_node with parameters from config/xirvio.yaml and remappable input topics.

ros2 launch xirvio_ros vio.launch.py model:=/path/model.ts image:=/camera/image_raw \
        imu:=/imu/data
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from xirvio_ros.core.names import NODE_NAME


def generate_launch_description() -> LaunchDescription:
    """Return the node, its parameter file, and the topic remaps as arguments."""
    share = Path(get_package_share_directory('xirvio_ros'))
    args = [
        DeclareLaunchArgument(
            'model', default_value='', description='exported .ts model ("": the shipped one)'
        ),
        DeclareLaunchArgument('image', default_value='image', description='image topic'),
        DeclareLaunchArgument('imu', default_value='imu', description='IMU topic'),
        DeclareLaunchArgument('params', default_value=str(share / 'config' / 'xirvio.yaml')),
        DeclareLaunchArgument('use_sim_time', default_value='false'),
        DeclareLaunchArgument('iterations', default_value='0', description='0: as trained'),
    ]
    node = Node(
        package='xirvio_ros',
        executable='vio_node',
        name=NODE_NAME,
        output='screen',
        parameters=[
            LaunchConfiguration('params'),
            {
                'model_path': LaunchConfiguration('model'),
                'use_sim_time': LaunchConfiguration('use_sim_time'),
                'iterations': LaunchConfiguration('iterations'),
            },
        ],
        remappings=[('image', LaunchConfiguration('image')), ('imu', LaunchConfiguration('imu'))],
    )
    return LaunchDescription([*args, node])

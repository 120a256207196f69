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
Replay a kitti2bag bag into vio_node on simulated time.

    ros2 launch xirvio_ros kitti_replay.launch.py bag:=bags/drive_0001 model:=models/m.ts \
        camera:=camera_gray_left rviz:=true

``ros2 bag play --clock`` publishes /clock; the node is ``vio.launch.py`` with ``use_sim_time``
and the KITTI topics remapped onto its ``image`` and ``imu`` inputs. ``/tf_static`` from the bag
gives the camera extrinsic.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from xirvio_ros.core.names import kitti_camera_topics, KITTI_IMU_TOPIC


def generate_launch_description() -> LaunchDescription:
    """Bag player, node, and optionally rviz2."""
    share = Path(get_package_share_directory('xirvio_ros'))
    camera = LaunchConfiguration('camera')
    args = [
        DeclareLaunchArgument('bag', description='a bag written by xirvio kitti2bag'),
        DeclareLaunchArgument(
            'model', default_value='', description='exported .ts model ("": the shipped one)'
        ),
        DeclareLaunchArgument('camera', default_value='camera_color_left'),
        DeclareLaunchArgument('rate', default_value='1.0', description='playback rate'),
        DeclareLaunchArgument('rviz', default_value='false'),
    ]
    play = ExecuteProcess(
        cmd=['ros2', 'bag', 'play', LaunchConfiguration('bag'), '--clock', '--rate',
             LaunchConfiguration('rate')],
        output='screen',
    )  # fmt: skip
    before, after = kitti_camera_topics('CAMERA')[0].split('CAMERA')  # kitti2bag's topic names
    image_topic = PythonExpression([f"'{before}' + '", camera, f"' + '{after}'"])
    node = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(share / 'launch' / 'vio.launch.py')),
        launch_arguments={
            'model': LaunchConfiguration('model'),
            'image': image_topic,
            'imu': KITTI_IMU_TOPIC,
            'use_sim_time': 'true',
        }.items(),
    )
    rviz = Node(
        package='rviz2',
        executable='rviz2',
        arguments=['-d', str(share / 'config' / 'kitti.rviz')],
        parameters=[{'use_sim_time': True}],
        condition=IfCondition(LaunchConfiguration('rviz')),
    )
    return LaunchDescription([*args, play, node, rviz])

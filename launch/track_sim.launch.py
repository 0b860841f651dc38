# Copyright 2026 The wheelflat_ros Authors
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

"""Launch the node track_sim with the parameters file shipped in the package share.

    ros2 launch wheelflat_ros track_sim.launch.py
    ros2 launch wheelflat_ros track_sim.launch.py params_file:=/path/to/my.yaml
    ros2 launch wheelflat_ros track_sim.launch.py namespace:=site_a

The shipped file is keyed ``/**:``, which rcl applies to the node in any
namespace.  A file of your own may be keyed ``/**:`` too, or
``/site_a/track_sim:`` for one namespaced node; a file keyed ``track_sim:``
applies only to a node without a namespace (the node warns when no given
params file applies to it).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'wheelflat_ros'


def generate_launch_description():
    """Return the launch description: one track_sim node and its arguments."""
    shipped = os.path.join(get_package_share_directory(PACKAGE), 'config', 'params.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=shipped,
                              description='ROS parameters file of track_sim'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its relative topics'),
        Node(package=PACKAGE, executable='track_sim', name='track_sim',
             namespace=LaunchConfiguration('namespace'),
             parameters=[LaunchConfiguration('params_file')],
             output='screen', emulate_tty=True),
    ])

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

"""Packaging of wheelflat_ros (ament_python: colcon, or pip into a venv).

Dependencies are only named here and in package.xml; the pinned, verified
set is requirements.txt.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'wheelflat_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml') + glob('config/*.csv'))),
        # the example trains and timetables (a timetable names its trains as ../trains/...)
        ('share/' + PACKAGE + '/config/trains', sorted(glob('config/trains/*.yaml'))),
        ('share/' + PACKAGE + '/config/timetables', sorted(glob('config/timetables/*.yaml'))),
        # the Foxglove/Lichtblick layout of wheelflat-sim view and of the bags (docs/VIEW.md)
        ('share/' + PACKAGE + '/config/foxglove', sorted(glob('config/foxglove/*.json'))),
        # The launch files may not exist yet: an empty glob is fine.
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    python_requires='>=3.12',
    # Unpinned, ROS style: the pins live in requirements.txt only.  rclpy and
    # the message packages come from ROS (or the ros-jazzy-* wheels).
    # Upper bounds only on the dependencies whose undocumented internals the
    # package uses (numba, rosbags; rclpy in package.xml): a release past the
    # tested ones may change them.  requirements.txt pins the tested set.
    install_requires=['setuptools', 'numpy', 'scipy', 'numba<0.69', 'PyYAML', 'matplotlib',
                      'tqdm', 'rosbags<0.12', 'mcap', 'dask', 'distributed', 'pyarrow', 'pandas',
                      'rich', 'scikit-learn', 'foxglove-sdk'],
    zip_safe=True,
    maintainer='The wheelflat_ros Authors',
    maintainer_email='maintainers@wheelflat-ros.invalid',
    description=('Virtual instrumented track: a wheel with a flat over 41 sleepers '
                 '(Bogdevicius et al. 2015), as a ROS 2 node and an offline command.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wheelflat-sim = wheelflat_ros.commands:entry',
            'track_sim = wheelflat_ros.node.track_sim:main',
        ],
    },
)

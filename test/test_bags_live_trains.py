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

"""``wheelflat-sim record-live`` of a node playing a day of trains.

A node process plays one-wagon trains at real_time_factor 1 with short
headways, in the root namespace of this test process's DDS domain
(conftest.py); ``record-live`` records its default topics for a few
seconds and the bag holds the trains' topics: every wheel slot's, the
labels of the slots, the site's, and the report of each train that ended.
"""

import signal
import sys

import pytest

pytest.importorskip('rclpy')

from harness import Process  # noqa: E402
from wheelflat_ros import bags  # noqa: E402

#: The first start of the node may compile the numba kernels.
START_TIMEOUT_S = 300.0


@pytest.fixture(scope='module')
def day(tmp_path_factory):
    root = tmp_path_factory.mktemp('live_trains')
    (root / 'one.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}\n')
    args = []
    for name, value in (('vehicle_model', 'train'), ('train_file', str(root / 'one.yaml')),
                        ('speed_kmh', '140.0'), ('train_headway_s', '0.2'),
                        ('real_time_factor', '1.0')):
        args += ['-p', f'{name}:={value}']
    node = Process([sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args', *args])
    out = root / 'bag'
    try:
        recorder = Process([sys.executable, '-m', 'wheelflat_ros.commands', 'record-live',
                            '--out', str(out), '--quiet', '--wait', str(START_TIMEOUT_S),
                            '--duration', '4'])
        try:
            status = recorder.proc.wait(START_TIMEOUT_S + 60.0)
        finally:
            recorder.kill()
            recorder.join_readers()
    finally:
        assert node.end(signal.SIGINT) == 0, node.stderr
    assert status == 0, recorder.stderr
    return bags.read(out), recorder


def test_the_bag_holds_every_wheel_slot_and_their_labels(day):
    data, _ = day
    assert {'/train/wheel_slots', '/wheel/state', '/axle_12/state', '/axle_12/contact_force',
            '/track/shear_bridges', '/track/sleepers', '/clock'} <= set(data)
    labels = data['/train/wheel_slots']
    held = [name for name in labels['names'] if name.endswith('/axle_in_train')]
    assert len(held) == 12


def test_each_train_that_ended_is_reported(day):
    data, recorder = day
    reports = data.get('/site/passage_report', {}).get('status', [])
    assert reports, recorder.stdout
    for statuses in reports:
        names = [s['name'] for s in statuses]
        assert names[0].startswith('wheel impact load detector: train ')
        assert names[1:] == [f'wheel impact load detector: car 1 axle {a}'
                             for a in range(1, 5)]

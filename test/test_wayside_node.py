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

"""The node as a measuring site: the acquisition chain's topics and site/passage_report."""

import os
import threading

import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from test_node import node_running, wait_for  # noqa: E402
from wheelflat_ros import schema  # noqa: E402
from wheelflat_ros.wayside.report import level_of  # noqa: E402

NS = f'/wheelflat_site_{os.getpid()}'
#: Passages that cross the instrumented zone (13.9-19.3 m), daq, as fast as possible.
OVERRIDES = {'start_position_m': 13.0, 'end_position_m': 20.0, 'sensor_model': 'daq',
             'real_time_factor': 0.0}


@pytest.fixture(scope='module')
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_the_site_publishes_its_report_and_its_measured_topics(context):
    with node_running(context, NS, OVERRIDES) as (node, probe):
        got = {'track/sleepers_peak': [], 'track/shear_bridges_peak': [],
               'track/shear_bridges': [], 'track/rail_accel_1': []}
        lock = threading.Lock()

        def keep(topic, msg):
            with lock:
                got[topic].append(msg)

        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic in got:
            kind = Imu if topic.startswith('track/rail_accel') else JointState
            probe.create_subscription(kind, f'{NS}/{topic}',
                                      lambda m, t=topic: keep(t, m), reliable)
        wait_for(lambda: all(len(v) > 10 for v in got.values()), 120.0, 'the site topics')
        with lock:
            assert got['track/sleepers_peak'][0].name == [f'sleeper_{j}' for j in range(27, 37)]
            assert got['track/shear_bridges'][0].name == [f'crib_{k}' for k in range(26, 37)]
            assert len(got['track/shear_bridges_peak'][0].effort) == 11
            assert got['track/rail_accel_1'][0].header.frame_id == 'rail_accel_1'
        # a report published before this subscriber existed still reaches it
        wait_for(lambda: node._stats.snapshot()['passages_done'] >= 1, 300.0,
                 'the first passage')
        reports = []
        late = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.create_subscription(DiagnosticArray, f'{NS}/site/passage_report',
                                  reports.append, late)
        wait_for(lambda: reports, 60.0, 'the site report')
        # the thresholds are live: the next passage's report is judged by the new ones
        refused = probe.set(Parameter('report_warn_kn', value=5000.0))   # above the error's
        assert not refused[0].successful and 'report_error_kn' in refused[0].reason
        result = probe.set_atomically(Parameter('report_warn_kn', value=5000.0),
                                      Parameter('report_error_kn', value=6000.0))
        assert result.successful, result.reason
        changed_at = int(_values(reports[-1].status[0])['passage'])
        wait_for(lambda: int(_values(reports[-1].status[0])['passage']) > changed_at + 1,
                 300.0, 'a report after the change')
        assert reports[-1].status[0].level == DiagnosticStatus.OK
    (status,) = reports[0].status
    values = _values(status)
    assert status.name == 'wheel impact load detector: axle 1'
    for key in ('speed_kmh', 'mean_load_kN', 'peak_load_kN', 'dynamic_ratio', 'axle',
                'truth_peak_load_kN', 'passage'):
        assert key in values, key
    assert values['axle'] == '1'
    params = schema.resolve(OVERRIDES)
    level = level_of(float(values['peak_load_kN']), params['report_warn_kn'],
                     params['report_error_kn'])
    assert status.level == {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
                            'ERROR': DiagnosticStatus.ERROR}[level]
    assert abs(float(values['speed_kmh']) - 100.0) < 0.5
    assert abs(float(values['mean_load_kN']) - float(values['truth_mean_load_kN'])) < 2.0

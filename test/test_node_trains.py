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

"""The node plays a timetable: two trains, the quiet track between them, a report per train."""

import os
import threading

import numpy as np
import pytest

import harness

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from wheelflat_ros.node.sim_node import TrackSimNode  # noqa: E402

NS = f'/wheelflat_trains_{os.getpid()}'
HEADWAY_S = 0.3
SAMPLE_NS = 500_000                     # 2 kHz
TOPICS = {'wheel/contact_force': WrenchStamped, 'track/sleepers': JointState,
          'train/wheel_slots': JointState, 'clock': Clock,
          'site/passage_report': DiagnosticArray, 'diagnostics': DiagnosticArray}


class Listener(Node):
    """Keeps every message of the topics the test reads, with its stamp."""

    def __init__(self, context, ns):
        super().__init__(f'{ns[1:]}_listener', context=context)
        self.lock = threading.Lock()
        self.msgs = {topic: [] for topic in TOPICS}
        for topic, kind in TOPICS.items():
            qos = QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)
            if topic == 'site/passage_report':
                qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.create_subscription(kind, f'{ns}/{topic}', self._keep(topic), qos)

    def _keep(self, topic):
        def keep(msg):
            with self.lock:
                self.msgs[topic].append(msg)
        return keep

    def take(self, topic):
        with self.lock:
            return list(self.msgs[topic])


def stamp_ns(msg):
    stamp = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def play(root, ns, headway_s, sound_after=0, **more):
    """Run a node on a day of two trains written in ``root``; return its messages.

    Train 0 is one sound wagon, train 1 a wagon with an 80 mm flat on axle
    2 and ``sound_after`` sound wagons behind it.
    """
    (root / 'sound.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (root / 'flatted.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}\n'
        + (f'  - {{type: wagon, count: {sound_after}, axle_flat_lengths_mm: [0, 0, 0, 0]}}\n'
           if sound_after else ''))
    (root / 'day.yaml').write_text(
        'trains:\n'
        f'  - {{consist: sound.yaml, speed_kmh: 100, headway_s: {headway_s}}}\n'
        f'  - {{consist: flatted.yaml, speed_kmh: 100, headway_s: {headway_s}}}\n')
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = dict({'vehicle_model': 'train', 'timetable_file': str(root / 'day.yaml'),
                      'sample_rate_hz': 2000.0, 'real_time_factor': 0.0,
                      'report_warn_kn': 250.0, 'marker_rate_hz': 0.0}, **more)
    node = TrackSimNode(namespace=ns, context=context,
                        cli_args=['--ros-args', '-r', f'/clock:={ns}/clock', '-r',
                                  f'/diagnostics:={ns}/diagnostics'],
                        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    listener = Listener(context, ns)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(listener)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    node.start()
    try:
        harness.wait_for(lambda: len(listener.take('site/passage_report')) >= 2, 600.0,
                         'two trains reported')
        harness.wait_for(lambda: len(listener.take('diagnostics')) >= 2, 30.0,
                         'diagnostics')
        return {topic: listener.take(topic) for topic in TOPICS}
    finally:
        node.stop()
        executor.shutdown(timeout_sec=10.0)
        thread.join(timeout=10.0)
        node.destroy_node()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def day(tmp_path_factory):
    return play(tmp_path_factory.mktemp('node_day'), NS, HEADWAY_S)


def test_the_node_reports_each_train_per_wheel_and_as_a_train(day):
    reports = day['site/passage_report'][:2]
    for number, report in enumerate(reports):
        assert [s.name for s in report.status] == [
            f'wheel impact load detector: train {number}'] + [
            f'wheel impact load detector: car 1 axle {a}' for a in range(1, 5)]
    levels = [[ord(s.level) for s in report.status] for report in reports]  # bytes in rclpy
    assert levels[0] == [0] * 5
    assert levels[1][0] == 1 and levels[1][2] == 1 and max(levels[1][3:] + levels[1][1:2]) == 0


def test_the_node_publishes_the_quiet_track_between_trains(day):
    """The site runs on at the sample rate; the wheels fall silent for the headway."""
    site = np.array([stamp_ns(m) for m in day['track/sleepers']])
    assert np.all(np.diff(site) == SAMPLE_NS)
    clock = np.array([stamp_ns(m) for m in day['clock']])
    assert np.all(np.diff(clock) == np.diff(clock)[0])
    wheels = np.array([stamp_ns(m) for m in day['wheel/contact_force']])
    quiet = int(round(HEADWAY_S * 1e9 / SAMPLE_NS))
    gaps = np.diff(wheels)
    assert gaps.max() == (quiet + 1) * SAMPLE_NS and np.sum(gaps > SAMPLE_NS) == 1
    between = (site > wheels[np.argmax(gaps)]) & (site < wheels[np.argmax(gaps) + 1])
    assert between.sum() == quiet
    loads = np.array([m.effort for m in day['track/sleepers']])[between]
    assert not np.any(loads)                                    # ideal sensors at rest
    slots = np.array([stamp_ns(m) for m in day['train/wheel_slots']])
    np.testing.assert_array_equal(slots, wheels[:slots.size])


def test_trains_from_worker_processes_late_for_the_timetable_are_delayed(tmp_path):
    """One worker behind a timetable of short trains played as fast as possible.

    Train 1 is submitted when train 0 is, but one worker computes them one
    after the other while the node publishes train 0 faster than real time
    and its headway is 5 ms: train 1, four wagons long against train 0's
    one (published at 500 Hz, so quickly), is late.  The quiet track fills the wait
    in whole samples (/clock and the site's samples run on evenly, the wheels
    silent for more than the headway) and /diagnostics says WARN with the
    delay.  The day's first train is waited for: nothing comes before it.
    """
    late = play(tmp_path, f'{NS}_late', 0.005, sound_after=3, solver_workers=1,
                sample_rate_hz=500.0)               # publishing train 0 is quick
    sample_ns = 4 * SAMPLE_NS
    site = np.array([stamp_ns(m) for m in late['track/sleepers']])
    assert np.all(np.diff(site) == sample_ns)
    clock = np.array([stamp_ns(m) for m in late['clock']])
    assert np.all(np.diff(clock) == np.diff(clock)[0])
    wheels = np.array([stamp_ns(m) for m in late['wheel/contact_force']])
    assert wheels[0] == site[0] == sample_ns                    # the day begins with train 0
    gap = np.diff(wheels).max()
    assert gap > (int(round(0.005 * 1e9 / sample_ns)) + 1) * sample_ns   # beyond the headway
    assert gap % sample_ns == 0
    statuses = [s for msg in late['diagnostics'] for s in msg.status
                if s.name.endswith('simulation')]
    assert any(ord(s.level) == 1 and 'train 1 late by' in s.message for s in statuses)


def test_trains_from_a_dask_scheduler_are_the_day_s_trains(tmp_path):
    """A Dask scheduler's worker computes the trains; the day plays as with local ones.

    The day starts with 0.75 ms of quiet track (first_train_delay_s): one
    sample before the first train, which starts midway between two samples,
    its worker's record grid on the node's.
    """
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        dask = play(tmp_path, f'{NS}_dask', HEADWAY_S, solver_workers=1,
                    dask_scheduler_address=cluster.scheduler_address,
                    first_train_delay_s=0.00075)
        with distributed.Client(cluster.scheduler_address) as client:   # it did the work
            assert client.run_on_scheduler(
                lambda dask_scheduler: dask_scheduler.transition_counter) > 0
    reports = dask['site/passage_report'][:2]
    assert [r.status[0].name for r in reports] == [
        f'wheel impact load detector: train {k}' for k in (0, 1)]
    assert ord(reports[1].status[2].level) == 1                 # the flatted wheel, WARN
    site = np.array([stamp_ns(m) for m in dask['track/sleepers']])
    assert np.all(np.diff(site) == SAMPLE_NS)
    wheels = np.array([stamp_ns(m) for m in dask['wheel/contact_force']])
    assert site[0] == SAMPLE_NS and wheels[0] == 2 * SAMPLE_NS   # one quiet sample first

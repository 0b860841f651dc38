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

"""Per-axle topics of the wagon: the topic set, the offline bag, the node.

Axle 1's topics keep their names (``wheel/contact_force``, ``axlebox/imu``,
``wheel/state``); axles 2..4 of the wagon add ``axle_k/contact_force``,
``axle_k/imu`` and ``axle_k/state``.
"""

import math
import os
import threading

from harness import same_message
import numpy as np
import pytest
from wheelflat_ros import bags, schema
from wheelflat_ros.bags.live import default_topics, node_wheels, site_topics
from wheelflat_ros.commands.common import resolve_params
from wheelflat_ros.commands.main import main
from wheelflat_ros.topics import catalogue, fields
from wheelflat_ros.solver.simulation import Simulation

#: A short wagon recording: distinct entry angles, so that each axle's state differs.
WAGON_SETTINGS = ['vehicle_model=wagon', 'axle_flat_angles_deg=[10, 100, 200, 300]']
DURATION_S = 0.02
STATUS_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
AXLE_TYPES = {'contact_force': 'geometry_msgs/msg/WrenchStamped',
              'imu': 'sensor_msgs/msg/Imu', 'state': 'sensor_msgs/msg/JointState'}


def test_one_wheel_has_the_topics_of_today():
    assert catalogue.sample_topics(1) == ('wheel/contact_force', 'axlebox/imu',
                                          'track/sleepers', 'wheel/state')
    assert catalogue.sample_topics() == catalogue.SAMPLE_TOPICS
    assert catalogue.topic_types(1) == catalogue.TOPIC_TYPES
    assert set(fields.constant_fields(catalogue.TopicSet(instrumented=(27,)))) == \
        set(catalogue.SAMPLE_TOPICS)
    assert default_topics(1) == ['/clock', '/wheel/contact_force', '/axlebox/imu',
                                 '/track/sleepers', '/wheel/state', '/site/passage_report']


def test_four_wheels_add_axles_2_to_4():
    topics = catalogue.sample_topics(4)
    assert topics[:4] == catalogue.SAMPLE_TOPICS            # axle 1 as today, first
    assert topics[4:] == tuple(f'axle_{k}/{kind}' for k in (2, 3, 4)
                               for kind in ('contact_force', 'imu', 'state'))
    types = catalogue.topic_types(4)
    for k in (2, 3, 4):
        for kind, msgtype in AXLE_TYPES.items():
            assert types[f'axle_{k}/{kind}'] == msgtype
    constants = fields.constant_fields(catalogue.TopicSet(instrumented=(27, 28), n_wheels=4))
    assert set(constants) == set(topics)
    assert constants['axle_3/contact_force']['header.frame_id'] == 'wheel_contact_3'
    assert constants['axle_3/imu']['header.frame_id'] == 'axlebox_3'
    assert constants['axle_3/state'] == constants['wheel/state']
    assert constants['wheel/contact_force']['header.frame_id'] == 'wheel_contact'
    wagon = schema.axle_count(schema.resolve({'vehicle_model': 'wagon'}))
    assert catalogue.sample_topics(wagon) == topics
    assert node_wheels(default_topics(4)) == 4 and node_wheels(default_topics(1)) == 1
    with pytest.raises(ValueError):                     # beyond a train's wheel slots
        catalogue.sample_topics(catalogue.MAX_WHEELS + 1)
    with pytest.raises(ValueError):
        catalogue.sample_topics(0)


@pytest.fixture(scope='module')
def wagon_bag(tmp_path_factory):
    """Record DURATION_S of the wagon with ``wheelflat-sim record``."""
    out = tmp_path_factory.mktemp('wagon') / 'bag'
    argv = ['record', '--out', str(out), '--quiet', '--duration', f'{DURATION_S:g}']
    for text in WAGON_SETTINGS:
        argv += ['--set', text]
    assert main(argv) == 0
    return out


@pytest.fixture(scope='module')
def wagon_reference():
    """Run the same passage offline: return its parameters, record and passage."""
    params = resolve_params(None, WAGON_SETTINGS)
    sim = Simulation(params)
    passage = sim.start_passage()
    record = passage.advance(int(round(DURATION_S / params['time_step_s'])))
    return sim.params, record, passage


def test_wagon_bag_holds_the_node_topics(wagon_bag):
    topics = {t['topic']: t['type'] for t in bags.info(wagon_bag)['topics']}
    wagon = catalogue.topic_set(resolve_params(None, WAGON_SETTINGS))
    expected = {bags.writer.bag_topic(t): ty
                for t, ty in catalogue.bag_topic_types(wagon).items()}
    assert topics == expected
    site = ['/track/shear_bridges', '/track/rail_accel_1', '/track/rail_accel_2']
    assert sorted(topics) == sorted(default_topics(4) + site + ['/diagnostics'])
    assert site_topics(topics) == sorted(site)


def test_wagon_bag_carries_each_axle(wagon_bag, wagon_reference):
    params, record, passage = wagon_reference
    assert record.n_wheels == 4
    data = bags.read(wagon_bag)
    dt = params['time_step_s']
    g = params['gravity_mps2']
    state = data['/wheel/state']
    rows = np.rint(state['passage_time'] / dt).astype(int) - 1
    assert len(rows) == int(DURATION_S / dt) // 10 and np.all((rows + 1) % 10 == 0)
    axle_1 = record.axle(1).contact_force[rows]
    for k in (1, 2, 3, 4):
        contact = data['/wheel/contact_force' if k == 1 else f'/axle_{k}/contact_force']
        imu = data['/axlebox/imu' if k == 1 else f'/axle_{k}/imu']
        joints = data['/wheel/state' if k == 1 else f'/axle_{k}/state']
        axle = record.axle(k)
        np.testing.assert_array_equal(contact['stamp_ns'], state['stamp_ns'])
        np.testing.assert_array_equal(contact['force'][:, 2], axle.contact_force[rows])
        np.testing.assert_array_equal(contact['force'][:, 0], axle.friction_force[rows])
        np.testing.assert_array_equal(contact['torque'][:, 1], axle.friction_torque[rows])
        np.testing.assert_array_equal(imu['linear_acceleration'][:, 2],
                                      axle.vehicle_acceleration[rows, 1] + g)
        assert joints['names'] == catalogue.WHEEL_STATE_NAMES
        np.testing.assert_array_equal(joints['wheel_position'], axle.wheel_position[rows])
        np.testing.assert_array_equal(joints['flat_angle'], axle.flat_angle[rows])
        np.testing.assert_array_equal(joints['passage_time'], state['passage_time'])
        assert np.all(joints['flat_entry_angle'] == passage.flat_angles_rad[k - 1])
        if k > 1:
            assert contact['frame_id'] == f'wheel_contact_{k}'
            assert imu['frame_id'] == f'axlebox_{k}'
            assert not np.array_equal(axle.contact_force[rows], axle_1)   # not axle 1's
    angles = [data[f'/axle_{k}/state']['flat_entry_angle'][0] for k in (2, 3, 4)]
    assert np.allclose(angles, [math.radians(a) for a in (100, 200, 300)])
    assert data['/wheel/contact_force']['frame_id'] == 'wheel_contact'


# -- the node ------------------------------------------------------------------------

def test_wagon_node_publishes_every_axle():
    rclpy = pytest.importorskip('rclpy')
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from test_node import remaps, START_TIMEOUT_S, wait_for
    from wheelflat_ros.node.sim_node import TrackSimNode

    ns = f'/wheelflat_wagon_{os.getpid()}'
    overrides = {'vehicle_model': 'wagon', 'n_sleepers': 64, 'start_position_m': 13.2175,
                 'end_position_m': 13.2575, 'sample_rate_hz': 5000.0,
                 'real_time_factor': 0.0, 'axle_flat_angles_deg': [10.0, 100.0, 200.0, 300.0]}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = probe = executor = spinner = None
    try:
        node = TrackSimNode(namespace=ns, cli_args=remaps(ns), context=context,
                            parameter_overrides=[Parameter(k, value=v)
                                                 for k, v in overrides.items()])
        probe = Node(f'{ns[1:]}_probe', context=context)
        got = {'wheel/contact_force': [], 'axle_3/contact_force': []}
        reliable = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, msgs in got.items():
            probe.create_subscription(WrenchStamped, f'{ns}/{topic}', msgs.append, reliable)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(probe)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        node.start()
        expected = {f'{ns}/{t}': ty for t, ty in catalogue.topic_types(4).items()
                    if not t.startswith('/')}

        def advertised():
            found = dict(probe.get_topic_names_and_types())
            return all(ty in found.get(name, []) for name, ty in expected.items())
        wait_for(advertised, 30.0, 'the wagon topics')
        wait_for(lambda: len(got['axle_3/contact_force']) >= 5, START_TIMEOUT_S,
                 'samples on axle_3/contact_force')
        params = node.values
        sim = Simulation(params)
        record = sim.start_passage().advance(sim.passage_steps())
        first = {m.header.stamp.nanosec: m for m in got['wheel/contact_force']}
        compared = 0
        for msg in got['axle_3/contact_force'][:5]:
            assert msg.header.frame_id == 'wheel_contact_3'
            ns_stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            row = int(round(ns_stamp * 1e-9 / params['time_step_s'])) - 1
            if row >= record.n_samples:       # a later passage
                continue
            assert msg.wrench.force.z == pytest.approx(record.axle(3).contact_force[row],
                                                       rel=1e-9)
            assert msg.wrench.force.z != first[msg.header.stamp.nanosec].wrench.force.z
            compared += 1
        assert compared >= 1
    finally:
        if node is not None:
            node.stop()
        if executor is not None:
            executor.shutdown(timeout_sec=10.0)
            spinner.join(timeout=10.0)      # before the nodes' handles go
        for n in (node, probe):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown(context=context)


# -- record-live of a wagon node -------------------------------------------------------

#: A wagon node in the root namespace: short passages (4 cm), at real time.
LIVE_SETTINGS = ['vehicle_model=wagon', 'n_sleepers=64', 'start_position_m=13.2175',
                 'end_position_m=13.2575']


@pytest.mark.slow
def test_record_live_of_a_wagon_node_is_the_offline_bag(tmp_path):
    """record-live's default topics of a wagon node are every axle's, as the offline bag's."""
    pytest.importorskip('rclpy')
    import signal
    import sys
    from test_bags_live import (assert_clean, Process, raw_by_stamp, record_live,
                                wait_for_file)
    args = []
    for text in LIVE_SETTINGS + ['real_time_factor=1.0']:
        name, value = text.split('=')
        args += ['-p', f'{name}:={value}']
    node = Process([sys.executable, '-m', 'wheelflat_ros.node.track_sim', '--ros-args', *args])
    out = tmp_path / 'live'
    try:
        proc = record_live(out)
        try:
            wait_for_file(proc, out / 'live.mcap', 50_000)
            wait_for_file(proc, out / 'live.mcap', 200_000, timeout=60.0)
            status = proc.end(signal.SIGINT)
        finally:
            proc.kill()
    finally:
        assert node.end(signal.SIGINT) == 0, node.stderr
    assert_clean(proc, status)
    got = raw_by_stamp(out)
    live = catalogue.topic_set(resolve_params(None, LIVE_SETTINGS))
    # record-live's default: the node's topics and its report (not /diagnostics)
    expected = {bags.writer.bag_topic(t) for t in catalogue.topic_types(live)} | {
        '/site/passage_report'}
    assert set(got) == expected
    last_ns = max(max(by_stamp) for by_stamp in got.values())
    offline = tmp_path / 'offline'
    # 10 ms more: a passage's report is stamped at its last sample, before its last step
    argv = ['record', '--out', str(offline), '--quiet', '--duration',
            f'{last_ns * 1e-9 + 0.01:.6f}']
    for text in LIVE_SETTINGS:
        argv += ['--set', text]
    assert main(argv) == 0
    want = raw_by_stamp(offline)
    assert set(want) == expected | {'/diagnostics'}
    for topic, by_stamp in got.items():
        assert set(by_stamp) <= set(want[topic]), topic
        for ns, raw in by_stamp.items():
            kind = STATUS_ARRAY if topic == '/site/passage_report' else None
            assert same_message(raw, want[topic][ns], kind), (topic, ns)

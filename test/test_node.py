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

"""The node track_sim in this process: topics, stamps, parameters, values.

One node runs for the module with short passages (4 cm, a few samples
each) and ``real_time_factor`` 0; a probe node in the same executor
subscribes to every topic and calls the parameter services, as a ROS
client elsewhere would.  The node runs in a namespace of its own, with
/clock and /diagnostics remapped into it, so that other nodes on the same
DDS domain (other test runs on this machine) cannot mix in; that also
checks that a namespace and remaps move every topic.  No test asserts a
duration.
"""

import contextlib
import functools
import itertools
import math
import os
import re
import threading

import pytest

import harness

# conftest.py has set this process's own DDS domain (ROS_DOMAIN_ID).
NS = f'/wheelflat_test_{os.getpid()}'

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rcl_interfaces.msg import Log, ParameterType  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import (DescribeParameters, GetParameters,  # noqa: E402
                                SetParameters, SetParametersAtomically)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import (qos_profile_sensor_data, QoSProfile,  # noqa: E402
                       ReliabilityPolicy)
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402
from wheelflat_ros import schema  # noqa: E402
from wheelflat_ros.node.sim_node import TrackSimNode  # noqa: E402
from wheelflat_ros.model.compiled import compile_model  # noqa: E402
from wheelflat_ros.schema import ParameterError  # noqa: E402
from wheelflat_ros.solver.simulation import Simulation  # noqa: E402
from wheelflat_ros.topics import catalogue  # noqa: E402
from wheelflat_ros.wayside.sampling import CLOCK_PERIOD_S  # noqa: E402

#: Short passages (4 cm, 1.4 ms at 100 km/h), 5 kHz samples, as fast as possible.
OVERRIDES = {
    'start_position_m': 5.435,
    'end_position_m': 5.475,
    'sample_rate_hz': 5000.0,
    'real_time_factor': 0.0,
    # a corrugated rail, so that the ground truth's rail_irregularity varies
    'corrugation_amplitude_mm': 0.02,
    'corrugation_wavelength_mm': 30.0,
}
TOPICS = {
    'wheel/contact_force': WrenchStamped,
    'axlebox/imu': Imu,
    'track/sleepers': JointState,
    'wheel/state': JointState,
    'clock': Clock,
    'diagnostics': DiagnosticArray,
    'track/markers': MarkerArray,
}
SAMPLE_TOPICS = ('wheel/contact_force', 'axlebox/imu', 'track/sleepers', 'wheel/state')
#: The first start may compile the numba kernels.
START_TIMEOUT_S = 300.0
#: Samples a best-effort subscriber must get (a few passages' worth).
BEST_EFFORT_SAMPLES = 200
STATE = {name: i for i, name in enumerate(catalogue.WHEEL_STATE_NAMES)}


def ns_of(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def close(value, expected, rtol=1e-9, atol=1e-300):
    return abs(value - expected) <= rtol * abs(expected) + atol


class Probe(Node):
    """Subscribes to every topic of the node and calls its parameter services."""

    def __init__(self, context, ns=NS):
        super().__init__(f'{ns[1:]}_probe', context=context)
        self.ns = ns
        self.lock = threading.Lock()
        self.msgs = {topic: [] for topic in TOPICS}
        self.sensor_qos_msgs = []
        self.logs = []
        reliable = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, kind in TOPICS.items():
            self.create_subscription(kind, f'{ns}/{topic}',
                                     functools.partial(self._got, topic), reliable)
        # Consumers may use sensor-data QoS (best effort) on the reliable topics;
        # a deep queue here, so that what is lost is what the node did not send.
        sensor = QoSProfile(depth=10000, reliability=qos_profile_sensor_data.reliability,
                            durability=qos_profile_sensor_data.durability,
                            history=qos_profile_sensor_data.history)
        self.create_subscription(WrenchStamped, f'{ns}/wheel/contact_force',
                                 self._got_best_effort, sensor)
        self.create_subscription(Log, '/rosout', self._log, QoSProfile(depth=1000))
        service = f'{ns}/track_sim/'
        self.set_client = self.create_client(SetParameters, service + 'set_parameters')
        self.atomic_client = self.create_client(SetParametersAtomically,
                                                service + 'set_parameters_atomically')
        self.get_client = self.create_client(GetParameters, service + 'get_parameters')
        self.describe_client = self.create_client(DescribeParameters,
                                                  service + 'describe_parameters')

    def _log(self, msg):
        if msg.name == f'{self.ns[1:]}.track_sim':
            self.logs.append(msg)

    def _got_best_effort(self, msg):
        with self.lock:
            self.sensor_qos_msgs.append(msg)

    def take_best_effort(self):
        with self.lock:
            return list(self.sensor_qos_msgs)

    def _got(self, topic, msg):
        with self.lock:
            self.msgs[topic].append(msg)

    def take(self, topic):
        with self.lock:
            return list(self.msgs[topic])

    def call(self, client, request, timeout=30.0):
        assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} missing'
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'{client.srv_name} did not answer'
        return future.result()

    def set(self, *params):
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        return self.call(self.set_client, request).results

    def set_atomically(self, *params):
        request = SetParametersAtomically.Request(
            parameters=[p.to_parameter_msg() for p in params])
        return self.call(self.atomic_client, request).result

    def get_typed(self, *names):
        values = self.call(self.get_client, GetParameters.Request(names=list(names))).values
        return [Parameter.from_parameter_msg(ParameterMsg(name=name, value=value))
                for name, value in zip(names, values)]

    def get(self, *names):
        return {p.name: p.value for p in self.get_typed(*names)}


def wait_for(predicate, timeout=60.0, what='condition'):
    return harness.wait_for(predicate, timeout, what)


def state_value(msg, name):
    return msg.position[STATE[name]]


def start_spinning(context, node, other):
    """Spin ``node`` and ``other`` in a background executor, then start the node."""
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(other)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    node.start()
    return executor, thread


def stop_spinning(spinning, node, other):
    """Stop ``node``, then the executor and its thread, and only then destroy both nodes.

    A spin thread still in its wait set when a node is destroyed fails on the
    destroyed handles (rclpy's InvalidHandle), so the thread is joined first.
    """
    executor, thread = spinning
    node.stop()
    executor.shutdown(timeout_sec=10.0)
    thread.join(timeout=10.0)
    node.destroy_node()
    other.destroy_node()


def remaps(ns):
    return ['--ros-args', '-r', f'/clock:={ns}/clock', '-r', f'/diagnostics:={ns}/diagnostics']


@contextlib.contextmanager
def node_running(context, ns, overrides=OVERRIDES, wait=True):
    """Run a node of its own in namespace ``ns`` with its probe, started and spinning."""
    node = TrackSimNode(namespace=ns, cli_args=remaps(ns), context=context,
                        parameter_overrides=[Parameter(k, value=v)
                                             for k, v in overrides.items()])
    probe = Probe(context, ns)
    spinning = start_spinning(context, node, probe)
    try:
        if wait:
            wait_for(lambda: len(probe.take('wheel/state')) > 0, START_TIMEOUT_S,
                     'the first sample')
        yield node, probe
    finally:
        stop_spinning(spinning, node, probe)


@pytest.fixture(scope='module')
def context():
    context = rclpy.Context()     # a context of our own: other modules may use rclpy
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def running(context):
    """Run the module's node.  Tests that change parameters use a node of their own."""
    with node_running(context, NS) as both:
        yield both


OWN_NODES = itertools.count()


@pytest.fixture
def own_node(context):
    """Run a node for one test only (the tests that change parameters)."""
    with node_running(context, f'{NS}_own_{next(OWN_NODES)}') as both:
        yield both


def passages_seen(probe):
    return {int(state_value(m, 'passage_index')) for m in probe.take('wheel/state')}


# -- graph and parameters ---------------------------------------------------------

def test_every_topic_appears_with_its_type(running):
    node, probe = running
    expected = {
        f'{NS}/wheel/contact_force': 'geometry_msgs/msg/WrenchStamped',
        f'{NS}/axlebox/imu': 'sensor_msgs/msg/Imu',
        f'{NS}/track/sleepers': 'sensor_msgs/msg/JointState',
        f'{NS}/wheel/state': 'sensor_msgs/msg/JointState',
        f'{NS}/clock': 'rosgraph_msgs/msg/Clock',
        f'{NS}/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
        f'{NS}/track/markers': 'visualization_msgs/msg/MarkerArray',
    }

    def advertised():
        found = dict(probe.get_topic_names_and_types())
        return all(expected[name] in found.get(name, []) for name in expected)
    wait_for(advertised, 30.0, 'the topics')
    for topic in TOPICS:
        wait_for(lambda: probe.take(topic), 30.0, f'a message on {topic}')
    assert node.get_name() == schema.NODE_NAME
    assert node.get_fully_qualified_name() == f'{NS}/track_sim'


def test_every_schema_parameter_is_described(running):
    _, probe = running
    names = [p.name for p in schema.PARAMETERS]
    response = probe.call(probe.describe_client, DescribeParameters.Request(names=names))
    assert len(response.descriptors) == len(names)
    kinds = {'float': ParameterType.PARAMETER_DOUBLE, 'int': ParameterType.PARAMETER_INTEGER,
             'bool': ParameterType.PARAMETER_BOOL, 'str': ParameterType.PARAMETER_STRING,
             'path': ParameterType.PARAMETER_STRING, 'address': ParameterType.PARAMETER_STRING,
             'int_list': ParameterType.PARAMETER_INTEGER_ARRAY,
             'float_list': ParameterType.PARAMETER_DOUBLE_ARRAY}
    for spec, desc in zip(schema.PARAMETERS, response.descriptors):
        assert desc.name == spec.name
        assert desc.type == kinds[spec.type], spec.name
        assert desc.read_only == (not spec.live), spec.name
        assert spec.description in desc.description
        if spec.unit:
            assert f'[{spec.unit}]' in desc.description, spec.name
        assert spec.allowed() in desc.additional_constraints
        if spec.type in ('float', 'float_list'):
            (rng,) = desc.floating_point_range
            assert (rng.from_value, rng.to_value, rng.step) == (spec.min, spec.max, 0.0)
        elif spec.type in ('int', 'int_list'):
            (rng,) = desc.integer_range
            assert (rng.from_value, rng.to_value, rng.step) == (spec.min, spec.max, 0)


def test_parameter_values_are_the_resolved_set(running):
    node, probe = running
    # All in one request, as `ros2 param dump` asks: the service answers a
    # request naming an unset parameter with nothing at all, so the empty
    # lists must hold typed empty arrays.
    got_all = probe.get_typed(*[p.name for p in schema.PARAMETERS])
    assert len(got_all) == len(schema.PARAMETERS)
    expected = schema.resolve(OVERRIDES)
    arrays = {'int_list': Parameter.Type.INTEGER_ARRAY,
              'float_list': Parameter.Type.DOUBLE_ARRAY}
    assert any(spec.type in arrays and not expected[spec.name] for spec in schema.PARAMETERS)
    for spec, got in zip(schema.PARAMETERS, got_all):
        if spec.type in arrays:
            assert got.type_ == arrays[spec.type], spec.name
        value = list(got.value) if spec.type in arrays else got.value
        assert value == expected[spec.name], spec.name
    assert node.values == expected


# -- samples ------------------------------------------------------------------------

def test_stamps_strictly_increase_over_passage_changes(running):
    node, probe = running
    wait_for(lambda: len(passages_seen(probe)) >= 4, 120.0, 'four passages')
    plan = node.plan
    step_ns = plan.sample_step * round(plan.dt * 1e9)
    for topic in SAMPLE_TOPICS:
        stamps = [ns_of(m.header.stamp) for m in probe.take(topic)]
        gaps = {b - a for a, b in zip(stamps, stamps[1:])}
        # Every sample in order, none missing: exactly k*dt apart.
        assert gaps == {step_ns}, f'{topic}: sample spacings {sorted(gaps)[:5]} ns'
    states = probe.take('wheel/state')
    indices = [int(state_value(m, 'passage_index')) for m in states]
    assert indices == sorted(indices) and len(set(indices)) >= 4


def test_every_topic_carries_the_same_samples(running):
    _, probe = running
    lists = [[ns_of(m.header.stamp) for m in probe.take(topic)] for topic in SAMPLE_TOPICS]
    # The subscriptions matched at slightly different times: compare from the
    # last first sample on.
    begin = max(stamps[0] for stamps in lists)
    lists = [[ns for ns in stamps if ns >= begin] for stamps in lists]
    shortest = min(len(stamps) for stamps in lists)
    assert shortest > 10
    for stamps in lists:
        assert stamps[:shortest] == lists[0][:shortest]


PASSAGE_LINE = re.compile(
    r'passage (\d+): (.+?); peak contact force ([\d.]+) kN at x (-?[\d.]+) m '
    r'\(largest of the ([\d.]+) Hz samples\); (?:no loss of contact|contact lost ([\d.]+) ms); '
    r'site report(?: (?:OK|WARN|ERROR) \(peak load [\d.]+ kN, ratio [\d.]+\)|: not measured); '
    r'real-time factor [\d.]+(?: \((\d+) passages? since the last line not shown\))?$')


def test_one_line_per_passage_says_what_its_samples_said(running):
    _, probe = running

    def lines():
        return [m for m in map(PASSAGE_LINE.fullmatch, (log.msg for log in list(probe.logs)))
                if m]

    wait_for(lambda: len(lines()) >= 3, 120.0, 'three passage lines')
    found = lines()
    params = schema.resolve(OVERRIDES)
    assert found[0].group(2) == (f"{params['speed_kmh']:g} km/h, {params['flat_shape']} flat "
                                 f"{params['flat_length_mm']:g} mm")
    # Throttled: each line counts the passages it did not show since the last.
    for before, after in zip(found, found[1:]):
        assert int(after.group(7) or 0) == int(after.group(1)) - int(before.group(1)) - 1
    # The figures are those of the samples a subscriber received for that
    # passage: those whose samples all arrived (the next passage's have begun
    # on both topics, which keep their order; the first line's passage may
    # have begun before the probe matched, and a log line can overtake them).

    def complete():
        states = probe.take('wheel/state')
        forces = {ns_of(m.header.stamp): m.wrench.force.z
                  for m in probe.take('wheel/contact_force')}
        by_passage = {}
        for m in states:
            by_passage.setdefault(int(state_value(m, 'passage_index')), []).append(m)
        period = round(1e9 / OVERRIDES['sample_rate_hz'])
        out = []
        for line in found[1:]:
            index = int(line.group(1))
            if not all(by_passage.get(i) for i in (index - 1, index, index + 1)):
                continue
            # no sample missing: from the last of the passage before to the
            # first of the next, the stamps are one sample period apart
            stamps = sorted([ns_of(by_passage[index - 1][-1].header.stamp)]
                            + [ns_of(m.header.stamp) for m in by_passage[index]]
                            + [ns_of(by_passage[index + 1][0].header.stamp)])
            if any(abs(b - a - period) > 1 for a, b in zip(stamps, stamps[1:])) or not all(
                    ns_of(m.header.stamp) in forces for m in by_passage[index]):
                continue
            out.append((line, [(forces[ns_of(m.header.stamp)], state_value(m, 'wheel_position'))
                               for m in by_passage[index]]))
        return out

    checked = wait_for(complete, 120.0, 'a passage line whose samples all arrived')
    for line, samples in checked:
        peak, x = max(samples)
        rate = float(line.group(5))
        assert rate == 5000.0
        assert abs(float(line.group(3)) - peak / 1e3) <= 0.05 + 1e-9       # printed to 0.1 kN
        assert abs(float(line.group(4)) - x) <= 0.0005 + 1e-12               # to 1 mm
        lost_ms = sum(force <= 0.0 for force, _ in samples) / rate * 1e3
        assert abs(float(line.group(6) or 0.0) - lost_ms) <= 0.05 + 1e-9


def test_markers_draw_the_track_in_its_frame(running):
    node, probe = running
    wait_for(lambda: len(probe.take('track/markers')) >= 3, 60.0, 'three MarkerArrays')
    arrays = probe.take('track/markers')
    model = compile_model(node.values)
    stamps = [ns_of(a.markers[0].header.stamp) for a in arrays]
    assert stamps == sorted(stamps)
    for array in arrays:
        by_ns = {m.ns: m for m in array.markers}
        assert set(by_ns) == {'rail', 'sleepers', 'wheel', 'contact_force'}
        assert {m.header.frame_id for m in array.markers} == {catalogue.FRAME_TRACK}
        rail = by_ns['rail']
        assert rail.type == Marker.LINE_STRIP and len(rail.points) == model.n_nodes
        assert all(close(p.x, i * model.element_length) for i, p in enumerate(rail.points))
        cubes = by_ns['sleepers']
        assert len(cubes.points) == len(cubes.colors) == model.n_sleepers
        wheel, arrow = by_ns['wheel'], by_ns['contact_force']
        centre = sum(p.x for p in wheel.points[:-1]) / (len(wheel.points) - 1)
        assert OVERRIDES['start_position_m'] - 1e-9 <= centre <= OVERRIDES['end_position_m'] + 1e-9
        assert close(arrow.points[0].x, centre, rtol=1e-6)
        assert arrow.points[1].z > arrow.points[0].z        # the wheel presses on the rail


def test_sample_rate_and_clock_match_the_parameters(running):
    node, probe = running
    wait_for(lambda: len(probe.take('clock')) > 20, 120.0, '/clock ticks')
    stamps = [ns_of(m.header.stamp) for m in probe.take('wheel/contact_force')]
    window_s = (stamps[-1] - stamps[0]) * 1e-9
    rate = (len(stamps) - 1) / window_s
    assert close(rate, OVERRIDES['sample_rate_hz'], rtol=1e-9)
    plan = node.plan
    assert plan.exact
    assert plan.sample_step == round(1.0 / (plan.dt * OVERRIDES['sample_rate_hz']))
    ticks = [ns_of(m.clock) for m in probe.take('clock')]
    spacing = {b - a for a, b in zip(ticks, ticks[1:])}
    assert spacing == {plan.clock_step * round(plan.dt * 1e9)}
    assert plan.clock_step * plan.dt <= CLOCK_PERIOD_S * (1 + 1e-9)
    clock_rate = (len(ticks) - 1) / ((ticks[-1] - ticks[0]) * 1e-9)
    assert clock_rate >= 100.0
    # /clock ticks fall on sample instants (samples are denser than 200 Hz here);
    # compare the ticks inside the samples' span (the two lists were taken at
    # different moments, and /clock may arrive ahead of the samples).
    inside = [ns for ns in ticks if stamps[0] <= ns <= stamps[-1]]
    assert len(inside) >= 5
    assert set(inside) <= set(stamps)


def wrench(msg):
    f, t = msg.wrench.force, msg.wrench.torque
    return (msg.header.frame_id, f.x, f.y, f.z, t.x, t.y, t.z)


def test_sensor_data_qos_subscribers_receive_too(running):
    """A best-effort subscriber gets the samples at their rate, the same as a reliable one."""
    _, probe = running
    start = len(probe.take_best_effort())
    wait_for(lambda: len(probe.take_best_effort()) >= start + BEST_EFFORT_SAMPLES, 60.0,
             f'{BEST_EFFORT_SAMPLES} samples on a best-effort subscription')
    best = probe.take_best_effort()[start:]
    stamps = [ns_of(m.header.stamp) for m in best]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    period_ns = round(1e9 / OVERRIDES['sample_rate_hz'])
    assert all((b - a) % period_ns == 0 for a, b in zip(stamps, stamps[1:])), 'off the grid'
    # Over the window they span, at most a few samples of the grid are missing.
    grid = (stamps[-1] - stamps[0]) // period_ns + 1
    assert len(best) >= 0.95 * grid, f'{len(best)} of {grid} samples'
    # The content is the reliable subscription's, message for message.
    wait_for(lambda: any(ns_of(m.header.stamp) >= stamps[-1]
                         for m in probe.take('wheel/contact_force')), 30.0,
             'the reliable subscription to catch up')
    reliable = {ns_of(m.header.stamp): m for m in probe.take('wheel/contact_force')}
    for msg, ns in zip(best, stamps):
        assert all(math.isfinite(v) for v in wrench(msg)[1:])
        assert wrench(msg) == wrench(reliable[ns])
    assert any(wrench(m)[3] != 0.0 for m in best)              # a real force, not zeros


def test_messages_follow_the_conventions(running):
    node, probe = running
    params = node.values
    imu = probe.take('axlebox/imu')[-1]
    assert imu.header.frame_id == 'axlebox'
    assert imu.orientation_covariance[0] == -1.0
    assert close(imu.angular_velocity.y, params['speed_kmh'] / 3.6 / params['wheel_radius_m'])
    assert probe.take('wheel/contact_force')[-1].header.frame_id == 'wheel_contact'
    joints = probe.take('track/sleepers')[-1]
    assert joints.name == [f'sleeper_{j:02d}' for j in params['instrumented_sleepers']]
    assert joints.name[0] == 'sleeper_27' and len(joints.name) == 10
    assert len(joints.effort) == len(joints.position) == len(joints.velocity) == 10
    state = probe.take('wheel/state')[-1]
    assert list(state.name) == list(catalogue.WHEEL_STATE_NAMES)
    assert len(state.position) == len(state.name)
    assert close(state_value(state, 'wheel_speed'), params['speed_kmh'] / 3.6)
    assert close(state_value(state, 'flat_entry_angle'), math.radians(180.0))


def test_values_equal_the_offline_model(running):
    node, probe = running
    params = node.values
    dt = params['time_step_s']
    sim = Simulation(params)
    record = sim.start_passage().advance(sim.passage_steps() + 10)
    by_stamp = {topic: {ns_of(m.header.stamp): m for m in probe.take(topic)}
                for topic in SAMPLE_TOPICS}
    states = [m for m in probe.take('wheel/state')
              if int(state_value(m, 'passage_index')) in (1, 2)]
    assert len(states) >= 6
    columns = [j - 1 for j in params['instrumented_sleepers']]
    g = params['gravity_mps2']
    for state in states:
        ns = ns_of(state.header.stamp)
        t = state_value(state, 'passage_time')
        row = int(round(t / dt)) - 1
        assert close(record.t[row], t, rtol=1e-12)
        wrench = by_stamp['wheel/contact_force'][ns].wrench
        imu = by_stamp['axlebox/imu'][ns]
        joints = by_stamp['track/sleepers'][ns]
        assert close(wrench.force.z, record.contact_force[row])
        assert close(wrench.force.x, record.friction_force[row])
        assert close(wrench.torque.y, record.friction_torque[row])
        assert close(imu.linear_acceleration.z, record.vehicle_acceleration[row, 1] + g)
        for k, col in enumerate(columns):
            assert close(joints.effort[k], record.pad_force[row, col])
            assert close(joints.position[k], record.sleeper_displacement[row, col])
            assert close(joints.velocity[k], record.sleeper_velocity[row, col])
        assert close(state_value(state, 'wheel_position'), record.wheel_position[row])
        assert close(state_value(state, 'flat_angle'), record.flat_angle[row])
        assert close(state_value(state, 'max_penetration'), record.max_penetration[row])
        assert state_value(state, 'in_contact') == float(record.max_penetration[row] > 0)
        assert close(state_value(state, 'contact_length'), record.contact_length[row])
        assert close(state_value(state, 'rail_displacement'),
                     record.rail_displacement_at_contact[row])
        assert state_value(state, 'newton_iterations') == record.newton_iterations[row]
        assert close(state_value(state, 'rail_irregularity'), record.rail_irregularity[row])


def test_diagnostics_report_the_run(running):
    _, probe = running
    wait_for(lambda: len(probe.take('diagnostics')) >= 2, 30.0, 'two diagnostics')
    status = probe.take('diagnostics')[-1].status[0]
    assert status.name == f'{NS[1:]}/track_sim: simulation'
    values = {kv.key: kv.value for kv in status.values}
    for key in ('real_time_factor_target', 'real_time_factor_achieved', 'solver_us_per_step',
                'newton_iterations_mean', 'newton_iterations_max', 'samples_published',
                'passages_done', 'scenario'):
        assert key in values, key
    assert float(values['real_time_factor_target']) == 0.0
    assert int(values['samples_published']) > 0
    assert int(values['passages_done']) > 0
    assert float(values['solver_us_per_step']) > 0.0
    assert int(values['newton_iterations_max']) >= 1
    assert 'km/h' in values['scenario']
    # As fast as possible has no target to miss.
    assert status.level == DiagnosticStatus.OK, status.message


# -- parameter changes --------------------------------------------------------------

@pytest.mark.parametrize('param, words', [
    (Parameter('speed_kmh', value=400.0), ["'speed_kmh'", 'allowed', '[1, 300] km/h']),
    (Parameter('speed_kmh', value=0.0), ['[1, 300] km/h']),
    (Parameter('speed_kmh', value=math.nan), ['nan', 'finite', '[1, 300] km/h']),
    (Parameter('speed_kmh', value='fast'), ["'fast'", '[1, 300] km/h']),
    # ROS's type rules: a STRING for a DOUBLE is refused, even one that reads as a number.
    (Parameter('speed_kmh', value='120'), ["'speed_kmh'", "'120'", 'STRING', 'DOUBLE',
                                           '[1, 300] km/h']),
    (Parameter('flat_angle_mode', value=1), ["'flat_angle_mode'", 'one of fixed, random',
                                             'STRING']),
    (Parameter('random_seed', value='7'), ["'random_seed'", "'7'", 'STRING', 'INTEGER']),
    (Parameter('speed_kmh', value=True), ['[1, 300] km/h']),
    (Parameter('random_seed', value=-1), ["'random_seed'", 'an integer in [0,']),
    (Parameter('fourier_harmonics', value=2.5), ['an integer in [0, 4000]']),
    (Parameter('flat_angle_mode', value='sometimes'), ['one of fixed, random']),
    (Parameter('n_sleepers', value=21), ['read-only', 'an integer in [3, 2001]']),
    (Parameter('time_step_s', value=1e-5), ['read-only', '[1e-07, 0.0001] s']),
    (Parameter('end_position_m', value=5.0), ["'end_position_m'", 'start_position_m']),
    (Parameter('wheel_radius_m', value=0.1), ["'flat_length_mm'", 'shorter than 100 mm']),
    (Parameter('no_such_parameter', value=1.0), ['unknown parameter']),
    (Parameter('flat_lenght_mm', value=60.0), ["unknown parameter 'flat_lenght_mm' (did "
                                               'you mean flat_length_mm?)']),
    # a file is never read while the node runs: the path is read-only
    (Parameter('rail_profile_csv', value='/etc/hostname'),
     ["'rail_profile_csv'", 'read-only']),
    (Parameter('rail_psd', value='fra9'), ["'rail_psd'", 'one of none, fra1']),
    (Parameter('rail_psd_min_wavelength_m', value=80.0), ["'rail_psd_min_wavelength_m'",
                                                          'rail_psd_max_wavelength_m']),
    (Parameter('weld_dip_depth_mm', value=-1.0), ["'weld_dip_depth_mm'", '[0, 10] mm']),
    (Parameter('wheel_polygon_amplitude_mm', value=0.1), ["'wheel_polygon_order'"]),
])
def test_bad_changes_are_refused_with_a_reason(running, param, words):
    _, probe = running
    before = probe.get('speed_kmh', 'end_position_m', 'wheel_radius_m')
    (result,) = probe.set(param)
    assert not result.successful
    for word in words:
        assert word in result.reason, result.reason
    assert '\n' not in result.reason
    assert probe.get('speed_kmh', 'end_position_m', 'wheel_radius_m') == before


def test_a_rail_profile_that_is_no_profile_is_refused_without_its_content(
        context, tmp_path):
    # A ROS parameter must not let anyone on the graph read a file: a file
    # that is not a profile is refused at start-up, and the one-line error
    # names the file and the problem but quotes nothing of it.
    secret = tmp_path / 'secrets.txt'
    secret.write_text('password=hunter2\ntoken,s3cr3t\n')
    with pytest.raises(ParameterError) as info:
        TrackSimNode(context=context, parameter_overrides=[
            Parameter('rail_profile_csv', value=str(secret))])
    message = str(info.value)
    assert "'rail_profile_csv'" in message and str(secret) in message and 'line 1' in message
    assert '\n' not in message
    for fragment in ('password', 'hunter2', 'token', 's3cr3t'):
        assert fragment not in message, message


def test_a_rail_profile_too_short_for_the_track_is_refused_at_start_up(context, tmp_path):
    # The coverage is checked when the file is read, before the node runs,
    # not later in the solver thread (where it would only be logged).
    short = tmp_path / 'one_metre.csv'
    short.write_text('x_m,dz_mm\n' + ''.join(f'{0.25 * i},0.1\n' for i in range(5)))
    with pytest.raises(ParameterError, match='the track needs'):
        TrackSimNode(context=context, parameter_overrides=[
            Parameter('rail_profile_csv', value=str(short))])


def test_an_inconsistent_combination_is_refused_as_a_whole(running):
    _, probe = running
    result = probe.set_atomically(Parameter('speed_kmh', value=50.0),
                                  Parameter('start_position_m', value=6.0))
    assert not result.successful
    assert "'end_position_m'" in result.reason and 'start_position_m' in result.reason
    assert probe.get('speed_kmh', 'start_position_m') == {
        'speed_kmh': 100.0, 'start_position_m': OVERRIDES['start_position_m']}


def test_a_passage_that_would_cost_too_much_is_refused_and_the_node_goes_on(context):
    """A change whose passage exceeds the step limit is refused with the limit named.

    At a time step of 1e-6 s (read-only), 1 km/h over the default span would
    be 56 million steps a passage: the passage would never end, and every
    later change would wait for it.
    """
    overrides = dict(OVERRIDES, time_step_s=1e-6)
    with node_running(context, f'{NS}_own_{next(OWN_NODES)}', overrides) as (node, probe):
        result = probe.set_atomically(Parameter('speed_kmh', value=1.0),
                                      Parameter('end_position_m', value=20.9906))
        assert not result.successful
        for word in ("'speed_kmh'", 'MAX_PASSAGE_STEPS', '20,000,000', 'time_step_s'):
            assert word in result.reason, result.reason
        assert '\n' not in result.reason
        assert probe.get('speed_kmh', 'end_position_m') == {
            'speed_kmh': 100.0, 'end_position_m': OVERRIDES['end_position_m']}
        last = max(passages_seen(probe))
        wait_for(lambda: max(passages_seen(probe) or {0}) > last + 1, 60.0,
                 'passages after the refused change')
        assert node.fatal is None
        later = probe.take('wheel/state')[-20:]
        assert all(close(state_value(m, 'wheel_speed'), 100.0 / 3.6) for m in later)


def test_the_node_keeps_publishing_after_refusals(running):
    """Refused changes, one at a time and atomically, leave the node publishing as before."""
    node, probe = running
    before = probe.get('speed_kmh', 'start_position_m', 'n_sleepers')
    results = [*probe.set(Parameter('speed_kmh', value=400.0)),
               *probe.set(Parameter('speed_kmh', value='120')),
               *probe.set(Parameter('n_sleepers', value=21)),
               probe.set_atomically(Parameter('speed_kmh', value=50.0),
                                    Parameter('start_position_m', value=6.0))]
    assert [r.successful for r in results] == [False] * 4
    count = len(probe.take('wheel/contact_force'))
    wait_for(lambda: len(probe.take('wheel/contact_force')) > count + 20, 60.0,
             'samples after the refused changes')
    assert node.fatal is None
    assert probe.get('speed_kmh', 'start_position_m', 'n_sleepers') == before
    later = probe.take('wheel/state')[-20:]
    assert all(close(state_value(m, 'wheel_speed'), 100.0 / 3.6) for m in later)


def test_a_change_applies_at_the_next_passage(own_node):
    node, probe = own_node
    last_before = max(passages_seen(probe))
    # An INTEGER for a float parameter is accepted (as `ros2 param set` sends it).
    result = probe.set_atomically(Parameter('speed_kmh', value=80),
                                  Parameter('flat_angle_mode', value='random'),
                                  Parameter('random_seed', value=7))
    assert result.successful, result.reason
    assert probe.get('speed_kmh', 'flat_angle_mode', 'random_seed') == {
        'speed_kmh': 80.0, 'flat_angle_mode': 'random', 'random_seed': 7}
    new_speed = 80.0 / 3.6

    def new_passages():
        states = probe.take('wheel/state')
        firsts = sorted({int(state_value(m, 'passage_index')) for m in states
                         if close(state_value(m, 'wheel_speed'), new_speed)})
        return firsts if len(firsts) >= 3 else None
    first, second, third = wait_for(new_passages, 120.0, 'passages at the new speed')[:3]
    assert first > last_before
    states = probe.take('wheel/state')
    for msg in states:
        index = int(state_value(msg, 'passage_index'))
        speed = state_value(msg, 'wheel_speed')
        # A passage runs with one parameter set: the change starts at a passage.
        assert close(speed, new_speed if index >= first else 100.0 / 3.6), index

    # The random entry angles follow the seed from the first new passage on.
    new_params = schema.resolve({'speed_kmh': 80.0, 'flat_angle_mode': 'random',
                                 'random_seed': 7}, base=node.values)
    sim = Simulation(new_params)
    passages = [sim.start_passage() for _ in range(3)]
    entry = {int(state_value(m, 'passage_index')): state_value(m, 'flat_entry_angle')
             for m in states}
    for index, passage in zip((first, second, third), passages):
        assert close(entry[index], passage.flat_angle_rad, rtol=1e-12)

    # And the values are the offline model's for the new scenario.
    record = passages[0].advance(sim.passage_steps() + 10)
    forces = {ns_of(m.header.stamp): m.wrench.force.z
              for m in probe.take('wheel/contact_force')}
    checked = 0
    for msg in states:
        if int(state_value(msg, 'passage_index')) == first:
            row = int(round(state_value(msg, 'passage_time') / new_params['time_step_s'])) - 1
            assert close(forces[ns_of(msg.header.stamp)], record.contact_force[row])
            checked += 1
    assert checked >= 2

    # The node said when the change took effect.
    applied = [log.msg for log in list(probe.logs) if 'applying' in log.msg]
    assert any(f'passage {first}: applying' in text and 'speed_kmh = 80.0' in text
               for text in applied), applied


def test_an_unreachable_target_is_reported_as_a_warning(own_node):
    _, probe = own_node
    (result,) = probe.set(Parameter('real_time_factor', value=1000.0))
    assert result.successful, result.reason

    def warned():
        for msg in probe.take('diagnostics'):
            status = msg.status[0]
            values = {kv.key: kv.value for kv in status.values}
            if values['real_time_factor_target'] == '1000':
                return status
        return None
    status = wait_for(warned, 60.0, 'diagnostics with the new target')
    assert status.level == DiagnosticStatus.WARN
    assert 'below the target' in status.message


def test_solver_errors_are_logged_and_the_node_goes_on(context):
    """Newton-Raphson allowed one iteration fails at once: logged, counted, next passage."""
    ns = f'{NS}_failing'
    node = TrackSimNode(
        namespace=ns, context=context,
        cli_args=['--ros-args', '-r', f'/clock:={ns}/clock', '-r',
                  f'/diagnostics:={ns}/diagnostics'],
        parameter_overrides=[Parameter(k, value=v) for k, v in OVERRIDES.items()]
        + [Parameter('newton_max_iterations', value=1)])
    watcher = Node('track_sim_failing_probe', context=context)
    reports, logs = [], []
    watcher.create_subscription(DiagnosticArray, f'{ns}/diagnostics', reports.append, 10)
    watcher.create_subscription(
        Log, '/rosout', lambda m: logs.append(m) if m.name == f'{ns[1:]}.track_sim' else None,
        QoSProfile(depth=1000))
    spinning = start_spinning(context, node, watcher)
    try:
        def failed_twice():
            for msg in reports:
                values = {kv.key: kv.value for kv in msg.status[0].values}
                if int(values['solver_errors']) >= 2:
                    return msg.status[0]
            return None
        status = wait_for(failed_twice, START_TIMEOUT_S, 'two solver errors')
        assert status.level == DiagnosticStatus.WARN
        assert 'solver error' in status.message and 'Newton-Raphson' in status.message
        errors = [m.msg for m in logs if 'did not converge' in m.msg]
        assert errors and all('\n' not in text for text in errors)
        assert all(thread.is_alive() for thread in node._threads)
    finally:
        stop_spinning(spinning, node, watcher)


def test_a_string_for_a_float_changes_nothing(running):
    """The refused '120' leaves speed_kmh as it was, and no passage applies it."""
    node, probe = running
    (result,) = probe.set(Parameter('speed_kmh', value='120'))
    assert not result.successful
    assert probe.get_typed('speed_kmh')[0].type_ == Parameter.Type.DOUBLE
    assert probe.get('speed_kmh') == {'speed_kmh': 100.0}
    assert not node._gate.has_news()


def test_the_refusal_stand_in_is_never_applied(running):
    """A refused change of a read-only parameter leaves real_time_factor untouched too.

    The pre-set callback hands rclpy a stand-in (real_time_factor at its
    value) for a refused change; this fails if rclpy ever applied it.
    """
    node, probe = running
    events = []
    node.add_post_set_parameters_callback(events.append)
    try:
        (result,) = probe.set(Parameter('n_sleepers', value=21))
        assert not result.successful and 'read-only' in result.reason
    finally:
        node.remove_post_set_parameters_callback(events.append)
    assert events == []
    assert probe.get('real_time_factor', 'n_sleepers') == {
        'real_time_factor': 0.0, 'n_sleepers': 41}


def test_the_first_diagnostics_report_the_start_up_not_the_solver(context, monkeypatch):
    """While the first model builds (held here), /diagnostics says so, level OK."""
    from wheelflat_ros.solver import simulation

    built = simulation.Simulation
    building, release = threading.Event(), threading.Event()

    def held_build(*args):
        building.set()
        release.wait(START_TIMEOUT_S)        # until the test has read the diagnostics
        return built(*args)
    monkeypatch.setattr(simulation, 'Simulation', held_build)
    ns = f'{NS}_starting'
    with node_running(context, ns, dict(OVERRIDES, real_time_factor=1.0), wait=False) as (
            node, probe):
        try:
            wait_for(building.is_set, START_TIMEOUT_S, 'the model build')
            wait_for(lambda: probe.take('diagnostics'), 30.0, 'the first diagnostics')
            first = probe.take('diagnostics')[0].status[0]
        finally:
            release.set()
        assert first.level == DiagnosticStatus.OK, first.message
        assert first.message.startswith('starting: '), first.message
        assert 'building the model' in first.message
        assert 'solver' not in first.message.replace('loading the solver', '')
        wait_for(lambda: probe.take('wheel/state'), START_TIMEOUT_S, 'the first sample')


# -- the command-line adapter against rcl ---------------------------------------------

ADAPTER_CASES = {
    'wildcard': ("'/**':\n  ros__parameters:\n    speed_kmh: 80.0\n    a_b: 1\n", '/ns_a'),
    'own_key': ('/ns_a/track_sim:\n  ros__parameters:\n    speed_kmh: 80.0\n'
                'other:\n  ros__parameters:\n    not_mine: 1\n', '/ns_a'),
    'bare_name_no_ns': ('track_sim:\n  ros__parameters:\n    flat_length_mm: 60.0\n', ''),
    'bare_name_in_ns': ('track_sim:\n  ros__parameters:\n    flat_length_mm: 60.0\n',
                        '/ns_a'),
    'star': ('/*/track_sim:\n  ros__parameters:\n    sped_kmh: 1.0\n', '/ns_a'),
    'double_star': ('/**/track_sim:\n  ros__parameters:\n    random_seed: 3\n', '/x/y'),
    'other_node': ('/ns_a/other:\n  ros__parameters:\n    random_seed: 3\n', '/ns_a'),
}


@pytest.mark.parametrize('text, namespace', ADAPTER_CASES.values(),
                         ids=ADAPTER_CASES.keys())
def test_command_line_adapter_matches_what_rcl_gives_the_node(tmp_path, text, namespace):
    """``command_line.sources`` names exactly the overrides rcl matched to the node.

    The node has no public rclpy API for this (see command_line); rclpy's
    private ``_parameter_overrides`` is the reference here, so that a change
    of rcl's matching rules fails this test.
    """
    from rclpy.node import Node as RosNode
    from wheelflat_ros.node import command_line

    path = tmp_path / 'params.yaml'
    path.write_text(text)
    argv = ['track_sim', '--ros-args', '--params-file', str(path), '-p', 'end_position_m:=21.0',
            '-p', 'track_sim:start_position_m:=5.5', '-p', 'other:random_seed:=9']
    own = rclpy.Context()
    rclpy.init(args=argv, context=own)
    try:
        node = RosNode('track_sim', namespace=namespace or None, context=own)
        try:
            expected = set(node._parameter_overrides)
            found = command_line.sources(argv, node.get_fully_qualified_name())
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=own)
    assert set(found) == expected
    assert found['end_position_m'] == '-p end_position_m:=21.0'


# -- stopping a solver thread inside a native library's callback -------------------

class _InCallbacks:
    """A stand-in for the solver worker: it spends the stop's first moments in ctypes callbacks.

    It waits for the stop flag in Python, then for half a second calls
    libc's qsort with a Python comparator (as llvmlite calls numba back
    while a cached kernel loads: nearly all of its time inside the
    callback, where the stop's exception lands), then waits in Python again
    for up to ten seconds without looking at the flag.
    """

    def __init__(self, stop):
        self.stop = stop
        self.fatal = None
        self.finished = False

    def run(self):
        import ctypes
        import time
        libc = ctypes.CDLL(None)
        compare = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(
            lambda a, b: 0)
        values = (ctypes.c_int * 200)()
        while not self.stop.is_set():
            time.sleep(0.001)
        until = time.monotonic() + 0.5
        while time.monotonic() < until:
            libc.qsort(values, len(values), ctypes.sizeof(ctypes.c_int), compare)
        until = time.monotonic() + 10.0
        while time.monotonic() < until:
            time.sleep(0.001)
        self.finished = True


def test_a_stop_that_lands_in_a_native_callback_is_raised_again(context, capfd):
    """The stop's exception, dropped inside a ctypes callback, is raised again, and silently.

    CPython prints an exception raised in a ctypes callback ("Exception
    ignored on calling ctypes callback function") and drops it; the node
    must neither print that nor wait for the thread's next look at the flag.
    """
    node = TrackSimNode(namespace=f'{NS}_callbacks', context=context)
    fake = _InCallbacks(node._stop)
    node._worker = fake
    try:
        node.start()
        assert node.stop(timeout=3.0), 'the solver thread did not end'
    finally:
        node.destroy_node()
    assert not fake.finished
    err = capfd.readouterr().err
    assert 'Exception ignored' not in err and '_Stopped' not in err, err

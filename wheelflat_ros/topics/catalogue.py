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

"""The topic catalogue: names, message types, frames, the axles' and the site's topics.

What the node publishes, and what the bag writer and the live recorder
write under the same names: the sample topics of one wheel
(:data:`SAMPLE_TOPICS`), ``/clock``, ``/diagnostics`` and the site's report
``site/passage_report`` (:data:`STATUS_TOPIC_TYPES`), the topics of
axles 2.. and of the measuring site, each with its message type (ROS 2
names, as rosbag2 and ``ros2 topic`` show them) and frame, and the keep-last
depth of their QoS (:func:`qos_depth`).

The measuring site (:class:`TopicSet`): ``track/shear_bridges`` (the
cribs' shear bridges), ``track/rail_accel_k`` (the rail-foot
accelerometers, k = 1.. in the order of their parameter) and, with
``sensor_model: daq``, the peak-hold topics ``track/sleepers_peak`` and
``track/shear_bridges_peak``.

Axles: the quarter model has one wheel, the wagon four (axle 1 leading),
a train (``vehicle_model: train``) its section's wheel slots: axle k is
slot k, whose wheel changes as the train's wagons pass, and
``train/wheel_slots`` says per sample which wheel of the train each slot
holds (:data:`~.chunks.SLOT_LABELS`).  Between trains only the site's
topics are published.
The topics without an axle number (``wheel/contact_force``, ``axlebox/imu``,
``wheel/state``) carry axle 1; axles 2.. get ``axle_k/contact_force``,
``axle_k/imu`` and ``axle_k/state`` (:func:`axle_topics`), so a quarter
model's topics are the same whatever the vehicle model.  No ROS import here.
"""

from typing import Dict, List, NamedTuple

from .. import schema
from ..wayside.sampling import SamplingPlan

TOPIC_CONTACT = 'wheel/contact_force'
TOPIC_IMU = 'axlebox/imu'
TOPIC_SLEEPERS = 'track/sleepers'
TOPIC_STATE = 'wheel/state'
TOPIC_CLOCK = '/clock'
TOPIC_DIAGNOSTICS = '/diagnostics'
TOPIC_BRIDGES = 'track/shear_bridges'
TOPIC_SLEEPERS_PEAK = 'track/sleepers_peak'
TOPIC_BRIDGES_PEAK = 'track/shear_bridges_peak'
TOPIC_REPORT = 'site/passage_report'
TOPIC_WHEEL_SLOTS = 'train/wheel_slots'
#: The topic of rail-foot accelerometer k >= 1 (``str.format(k=k)``) and its frame.
RAIL_ACCEL_TOPIC = 'track/rail_accel_{k}'
FRAME_RAIL_ACCEL = 'rail_accel_{k}'
#: Most rail-foot accelerometers the topic names are matched for (bags/live).
MAX_RAIL_ACCELEROMETERS = 100

FRAME_CONTACT = 'wheel_contact'
FRAME_AXLEBOX = 'axlebox'
FRAME_TRACK = 'track'

#: Per-axle topics of axle k >= 2 (``str.format(k=k)``), those of axle 1 beside them.
AXLE_TOPIC_FORMATS = (('axle_{k}/contact_force', TOPIC_CONTACT),
                      ('axle_{k}/imu', TOPIC_IMU),
                      ('axle_{k}/state', TOPIC_STATE))
#: Frames of axle k >= 2 (``str.format(k=k)``).
FRAME_CONTACT_AXLE = FRAME_CONTACT + '_{k}'
FRAME_AXLEBOX_AXLE = FRAME_AXLEBOX + '_{k}'
#: Most wheels a vehicle model has: the wagon's four axles, a train's wheel slots
#: (schema.MAX_WAGON_SLOTS wagons of four).
MAX_WHEELS = 4 * schema.MAX_WAGON_SLOTS

#: Names of ``wheel/state`` (JointState): every value is in ``position``.
WHEEL_STATE_NAMES = (
    'wheel_position',        # m, wheel centre along the track (sleeper 1 at 0)
    'wheel_speed',           # m/s, train speed V
    'flat_angle',            # rad, rotation still needed to bring the flat onto the rail
    'flat_entry_angle',      # rad, flat_angle at the start of this passage
    'max_penetration',       # m, largest penetration over the window (<= 0: no contact)
    'in_contact',            # 1.0 when max_penetration > 0, else 0.0
    'contact_length',        # m, length of the window in contact
    'rail_displacement',     # m, rail displacement under the wheel centre (up positive)
    'passage_index',         # passage number since the node started (0-based)
    'passage_time',          # s, simulated time since the start of this passage
    'newton_iterations',     # Newton-Raphson iterations of the step
    'rail_irregularity',     # m, rail unevenness Delta Z under the wheel centre (up positive)
)


class TopicSet(NamedTuple):
    """What decides the sample topics of a run: the vehicle and the site's sensors."""

    instrumented: tuple = ()      # sleepers (1-based) with a load cell: track/sleepers
    n_wheels: int = 1
    bridge_cribs: tuple = ()      # cribs with a shear bridge: track/shear_bridges
    n_accelerometers: int = 0     # rail-foot accelerometers: track/rail_accel_k
    peak_hold: bool = False       # sensor_model daq: the *_peak topics
    wheel_slots: bool = False     # vehicle_model train: train/wheel_slots labels the wheels


def topic_set(params) -> TopicSet:
    """Return the :class:`TopicSet` of a resolved parameter set."""
    return TopicSet(instrumented=tuple(params['instrumented_sleepers']),
                    n_wheels=schema.axle_count(params),
                    bridge_cribs=tuple(params['shear_bridge_cribs']),
                    n_accelerometers=len(params['rail_accelerometer_positions_m']),
                    peak_hold=params['sensor_model'] == 'daq',
                    wheel_slots=params['vehicle_model'] == 'train')


def as_topic_set(topics) -> TopicSet:
    """Return a TopicSet, itself or that of a number of wheels (no site sensors)."""
    return topics if isinstance(topics, TopicSet) else TopicSet(n_wheels=topics)


def rail_accel_topics(count: int) -> List[str]:
    """``track/rail_accel_k`` of each rail-foot accelerometer, k = 1..count."""
    return [RAIL_ACCEL_TOPIC.format(k=k) for k in range(1, count + 1)]


#: Message type of each topic of one wheel (ROS 2 names, as rosbag2 and
#: ``ros2 topic`` show them); :func:`topic_types` adds those of more axles.
TOPIC_TYPES = {
    TOPIC_CONTACT: 'geometry_msgs/msg/WrenchStamped',
    TOPIC_IMU: 'sensor_msgs/msg/Imu',
    TOPIC_SLEEPERS: 'sensor_msgs/msg/JointState',
    TOPIC_STATE: 'sensor_msgs/msg/JointState',
    TOPIC_CLOCK: 'rosgraph_msgs/msg/Clock',
}
#: Message type of a train's labels of its wheel slots.
TRAIN_TOPIC_TYPES = {TOPIC_WHEEL_SLOTS: 'sensor_msgs/msg/JointState'}
#: Message type of each topic of the site (:class:`TopicSet`); track/rail_accel_k is an Imu.
SITE_TOPIC_TYPES = {
    TOPIC_BRIDGES: 'sensor_msgs/msg/JointState',
    TOPIC_SLEEPERS_PEAK: 'sensor_msgs/msg/JointState',
    TOPIC_BRIDGES_PEAK: 'sensor_msgs/msg/JointState',
    RAIL_ACCEL_TOPIC: 'sensor_msgs/msg/Imu',
}
#: The topics of the labels and the status (diagnostic_msgs/DiagnosticArray, topics.report):
#: ``wheelflat-sim record`` writes them beside the samples.
STATUS_TOPIC_TYPES = {
    TOPIC_REPORT: 'diagnostic_msgs/msg/DiagnosticArray',
    TOPIC_DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
#: The sample topics of one wheel, in the order the node publishes a sample's messages.
SAMPLE_TOPICS = (TOPIC_CONTACT, TOPIC_IMU, TOPIC_SLEEPERS, TOPIC_STATE)


def axle_topics(axle: int) -> Dict[str, str]:
    """Return the topics of ``axle`` (1-based), each with the topic of axle 1 it mirrors.

    Axle 1's are ``wheel/contact_force``, ``axlebox/imu`` and ``wheel/state``
    themselves; axle k >= 2 has ``axle_k/contact_force``, ``axle_k/imu`` and
    ``axle_k/state``.
    """
    if axle == 1:
        return {base: base for _, base in AXLE_TOPIC_FORMATS}
    return {fmt.format(k=axle): base for fmt, base in AXLE_TOPIC_FORMATS}


def sample_topics(topics=1) -> tuple:
    """Return the sample topics of a :class:`TopicSet` (or a number of wheels), in order.

    :data:`SAMPLE_TOPICS` (axle 1 and the sleepers), then the topics of axles
    2..n_wheels (:func:`axle_topics`), axle by axle, then the site's:
    the shear bridges, the rail accelerometers, the peak-hold topics.
    """
    topics = as_topic_set(topics)
    if not 1 <= topics.n_wheels <= MAX_WHEELS:
        raise ValueError(f'{topics.n_wheels} wheels, allowed 1..{MAX_WHEELS}')
    out = list(SAMPLE_TOPICS)
    for k in range(2, topics.n_wheels + 1):
        out.extend(axle_topics(k))
    if topics.bridge_cribs:
        out.append(TOPIC_BRIDGES)
    out.extend(rail_accel_topics(topics.n_accelerometers))
    if topics.peak_hold:
        out.append(TOPIC_SLEEPERS_PEAK)
        if topics.bridge_cribs:
            out.append(TOPIC_BRIDGES_PEAK)
    if topics.wheel_slots:
        out.append(TOPIC_WHEEL_SLOTS)
    return tuple(out)


def base_topic(topic: str) -> str:
    """Return the topic whose messages ``topic`` mirrors: axle 1's, the rail accelerometers'.

    ``axle_k/imu`` gives ``axlebox/imu``, ``track/rail_accel_k`` gives
    :data:`RAIL_ACCEL_TOPIC`; any other topic itself.
    """
    for k in range(2, MAX_WHEELS + 1):
        base = axle_topics(k).get(topic)
        if base is not None:
            return base
    head, _, number = topic.rpartition('_')
    if head + '_{k}' == RAIL_ACCEL_TOPIC and number.isdigit() and not number.startswith('0'):
        return RAIL_ACCEL_TOPIC
    return topic


def node_topic_type(topic: str) -> str:
    """Return the message type of one of the node's topics ('' if it publishes none such).

    ``topic`` as the node names it, or fully qualified in the root namespace.
    """
    if topic != TOPIC_CLOCK and topic.startswith('/'):
        topic = topic[1:]
    base = base_topic(topic)
    return (TOPIC_TYPES.get(base) or SITE_TOPIC_TYPES.get(base)
            or TRAIN_TOPIC_TYPES.get(base, ''))


def topic_types(topics=1) -> Dict[str, str]:
    """Return the message type of /clock and of every sample topic of ``topics``."""
    out = dict(TOPIC_TYPES)
    for topic in sample_topics(topics)[len(SAMPLE_TOPICS):]:
        out[topic] = node_topic_type(topic)
    return out


def bag_topic_types(topics=1) -> Dict[str, str]:
    """Return :func:`topic_types` and the report's and /diagnostics': a recorded bag's topics."""
    return dict(topic_types(topics), **STATUS_TOPIC_TYPES)


def qos_depth(plan: SamplingPlan) -> int:
    """Keep-last depth of the sample topics and /clock: 1000 samples, or two chunks."""
    return max(1000, 2 * plan.samples_per_chunk)

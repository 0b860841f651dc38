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

"""From solver records to message fields: the sampling rule and the topics.

Sampling rule: the node numbers the solver's time steps continuously from
the moment it starts simulating (step 1 ends at dt, across passages too).
With ``k = round(1 / (time_step_s * sample_rate_hz))`` (at least 1), every
step whose number is a multiple of k is a sample, so samples are exactly
``k * dt`` apart in simulated time, also over passage changes; the
published rate is ``1 / (k dt)`` (equal to ``sample_rate_hz`` when it
divides the solver rate).  A sample's stamp is the simulated time at the
end of its step: the time since the node started simulating, in integer
nanoseconds (the passage's start time plus the step's time in the passage).
``/clock`` ticks on its own grid of steps, at most 5 ms of simulated time
apart (200 Hz with the default dt) and on sample instants when samples are
at least that dense.

Nothing here computes physics: the values are the record's, only picked,
unit-preserving, into standard messages.

This module imports no ROS package: the node (:mod:`.publishing`) and the
bag writer (:mod:`wheelflat_ros.bags`, which runs where rclpy is not
installed) share its one mapping from a sample to message fields,
:func:`topic_fields` and :func:`constant_fields`, and the topic set
:func:`sample_topics`.

The measuring site (:class:`TopicSet`): ``track/shear_bridges`` (the
cribs' shear bridges), ``track/rail_accel_k`` (the rail-foot
accelerometers, k = 1.. in the order of their parameter) and, with
``sensor_model: daq``, the peak-hold topics ``track/sleepers_peak`` and
``track/shear_bridges_peak``.  With ``daq`` the measured channels (the
load cells' pad forces, the shear bridges, the axlebox's and the rail's
accelerations) are those of the acquisition chain
(:mod:`wheelflat_ros.wayside.acquisition`); the rest stays exact.

Axles: the quarter model has one wheel, the wagon four (axle 1 leading).
The topics without an axle number (``wheel/contact_force``, ``axlebox/imu``,
``wheel/state``) carry axle 1; axles 2.. get ``axle_k/contact_force``,
``axle_k/imu`` and ``axle_k/state`` (:func:`axle_topics`), so a quarter
model's topics are the same whatever the vehicle model.
"""

import math
from typing import Dict, List, NamedTuple, Sequence

import numpy as np

from . import passage_log
from .. import schema
from ..solver.record import AXLEBOX, CHANNELS

#: Simulated time advanced by one solver chunk (a few ms keeps pacing smooth).
CHUNK_S = 0.005
#: Longest simulated time between two /clock ticks.
CLOCK_PERIOD_S = 0.005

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
#: Most wheels a vehicle model has (the wagon's four axles).
MAX_WHEELS = 4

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


def topic_set(params) -> TopicSet:
    """Return the :class:`TopicSet` of a resolved parameter set."""
    return TopicSet(instrumented=tuple(params['instrumented_sleepers']),
                    n_wheels=schema.axle_count(params),
                    bridge_cribs=tuple(params['shear_bridge_cribs']),
                    n_accelerometers=len(params['rail_accelerometer_positions_m']),
                    peak_hold=params['sensor_model'] == 'daq')


def _as_set(topics) -> TopicSet:
    """Return a TopicSet, itself or that of a number of wheels (no site sensors)."""
    return topics if isinstance(topics, TopicSet) else TopicSet(n_wheels=topics)


class SamplingPlan(NamedTuple):
    """How solver steps become samples, /clock ticks and chunks."""

    dt: float                # s, solver time step
    sample_step: int         # k: every k-th step is a sample
    clock_step: int          # every clock_step-th step is a /clock tick
    record_step: int         # the solver records every record_step-th step (gcd)
    chunk_steps: int         # steps per solver chunk
    rate_hz: float           # published sample rate 1 / (k dt)
    requested_hz: float      # sample_rate_hz as set

    @property
    def exact(self) -> bool:
        """Whether the published rate is the requested one."""
        return abs(self.rate_hz - self.requested_hz) <= 1e-9 * self.requested_hz

    @property
    def samples_per_chunk(self) -> int:
        """Most samples one chunk can hold."""
        return int(math.ceil(self.chunk_steps / self.sample_step))


def sampling_plan(params) -> SamplingPlan:
    """Return the sampling plan of a resolved parameter set."""
    dt = params['time_step_s']
    rate = params['sample_rate_hz']
    k = max(1, int(round(1.0 / (dt * rate))))
    per_clock = max(1, int(math.floor(CLOCK_PERIOD_S / dt + 1e-9)))
    clock_step = k * (per_clock // k) if k <= per_clock else per_clock
    chunk = max(1, int(round(CHUNK_S / dt)))
    # the acquisition chain (sensor_model daq) filters every solver step
    record_step = 1 if params['sensor_model'] == 'daq' else math.gcd(k, clock_step)
    return SamplingPlan(dt=dt, sample_step=k, clock_step=clock_step,
                        record_step=record_step, chunk_steps=chunk,
                        rate_hz=1.0 / (k * dt), requested_hz=rate)


class PassageInfo(NamedTuple):
    """What the messages of one passage share."""

    index: int               # passage number since the node started
    start_ns: int            # simulated time at the start of the passage
    speed_mps: float         # V
    spin_rad_s: float        # wheel spin V / R0
    gravity_mps2: float      # g, added to the axlebox acceleration (REP 145)
    flat_entry_angle: float  # rad
    rtf: float               # real_time_factor to hold while publishing it
    scenario: str            # one line for /diagnostics
    flat_entry_angles: tuple = ()  # rad, every wheel's, axle 1 first (empty: one wheel)
    headline: str = ''       # speed and flats in words (passage_log.headline)

    def entry_angle(self, axle: int) -> float:
        """Return the flat entry angle of ``axle`` (1-based) [rad]."""
        if axle == 1 or not self.flat_entry_angles:
            return self.flat_entry_angle
        return self.flat_entry_angles[axle - 1]


#: The record's channels (:data:`wheelflat_ros.solver.record.CHANNELS`), each
#: a field of a :class:`Chunk` under the same name: ``(name, width)`` with
#: width 1, 'W' (one per wheel: axle 1's), 'S' (one column per sleeper: only
#: the instrumented ones are kept) or 'V' (one column per vehicle mass of
#: axle 1's chain).
RECORD_CHANNELS = tuple((name, width) for name, width, _, _ in CHANNELS)
#: The channels of one wheel (width 'W' or 'V'): per axle in ``Chunk.axles``.
WHEEL_CHANNELS = tuple(name for name, width in RECORD_CHANNELS if width in ('W', 'V'))
#: The node's own fields of a chunk, besides the record's channels.
CHUNK_FIELDS = (
    'info',             # PassageInfo
    'final',            # the last chunk of its passage
    'stamps',           # ns of each sample (list of int)
    'clock',            # ns of each /clock tick (list of int)
    'steps',            # solver steps the chunk advanced (recorded or not)
    'solver_wall_s',    # wall time the solver took for them
    'newton_sum',       # Newton-Raphson iterations summed over the recorded steps
    'newton_max',       # and their maximum
    'markers',          # (stamp ns, markers.Shapes) of the state at its end, or None
    'axles',            # per axle 2..n: {wheel channel: column} (empty for one wheel)
    'pad_force_peak',   # daq: peak-hold of the load cells per sample interval, else None
    'rail_shear_force_peak',   # daq: and of the shear bridges
    'report',           # the last chunk of a passage: the site's report (wayside.report)
)


class Chunk:
    """The samples and /clock ticks of one solver chunk, ready to publish.

    Holds, for every sample, each channel of the solver's record under the
    record's own name (``t``, ``contact_force``, ... ``pad_force``: lists for
    the scalar channels, arrays with one row per sample for the others; the
    wheel channels are axle 1's), and the node's own fields
    :data:`CHUNK_FIELDS`; ``axles`` holds the wheel channels
    (:data:`WHEEL_CHANNELS`) of axles 2.. in the same form.
    """

    __slots__ = CHUNK_FIELDS + tuple(name for name, _ in RECORD_CHANNELS)

    def __init__(self, **fields):
        for name in self.__slots__:
            setattr(self, name, fields[name])

    @property
    def n_samples(self) -> int:
        """Return the number of samples in the chunk."""
        return len(self.stamps)


def passage_info(index: int, start_ns: int, params, model, flat_angle_rad: float,
                 flat_angles_rad: Sequence[float] = ()) -> PassageInfo:
    """Return the :class:`PassageInfo` of passage ``index`` of a model built from ``params``.

    ``flat_angle_rad`` is axle 1's flat entry angle, ``flat_angles_rad``
    every wheel's, axle 1 first (the passage's ``flat_angles_rad``).
    """
    return PassageInfo(
        index=index, start_ns=start_ns, speed_mps=model.speed, spin_rad_s=model.spin,
        gravity_mps2=params['gravity_mps2'], flat_entry_angle=flat_angle_rad,
        rtf=params['real_time_factor'], scenario=scenario_line(index, params, flat_angle_rad),
        flat_entry_angles=tuple(float(a) for a in flat_angles_rad),
        headline=passage_log.headline(params))


def scenario_line(index: int, p, angle_rad: float) -> str:
    """Return the one-line description of a passage (/diagnostics' ``scenario``)."""
    return (f"passage {index}: {p['speed_kmh']:g} km/h, {p['flat_shape']} flat "
            f"{1e3 * schema.flat_length_m(p):g} mm "
            f'entering at {math.degrees(angle_rad):.1f} deg '
            f"({p['flat_angle_mode']}), {p['contact_model']} contact, "
            f"x {p['start_position_m']:g} -> {p['end_position_m']:g} m")


def picked_channels(record, pick, sleepers: Sequence[int]) -> dict:
    """Return every channel of ``record`` at the rows ``pick``, by channel name.

    Scalar channels (width 1 and 'W') become lists (fast to index while
    publishing), the per-sleeper ones keep the ``sleepers`` columns only.
    The wheel channels are axle 1's; ``axles`` holds those of axles 2..
    (:meth:`Record.every_wheel <wheelflat_ros.solver.record.Record.every_wheel>`),
    one dict per axle.
    """
    record = record.take(pick)          # one copy of the rows; views on it below
    out = {}
    for name, width in RECORD_CHANNELS:
        if width in ('W', 'V'):
            continue
        column = getattr(record, name)
        if width == 1:
            out[name] = column.tolist()
        else:
            out[name] = np.ascontiguousarray(column[:, sleepers] if width == 'S' else column)
    axles = [{} for _ in range(record.n_wheels)]
    for name in WHEEL_CHANNELS:
        every = record.every_wheel(name)                # (m, wheels) or (m, wheels, 4)
        for w, axle in enumerate(axles):
            column = every[:, w]
            axle[name] = column.tolist() if column.ndim == 1 else np.ascontiguousarray(column)
    out.update(axles[0])
    out['axles'] = tuple(axles[1:])
    return out


def make_chunk(record, passage_first_step: int, info: PassageInfo, plan: SamplingPlan,
               sleepers: Sequence[int], final: bool, solver_wall_s: float,
               solver_steps: int, acquisition=None) -> Chunk:
    """Pick the samples and clock ticks of ``record``.

    ``record`` holds the solver steps on the grid of ``plan.record_step``;
    ``passage_first_step`` is the continuous number of the passage's first
    step, so a row at passage time t is step passage_first_step + t / dt - 1;
    ``solver_steps`` counts all the steps the chunk advanced; ``sleepers``
    are the 0-based columns of the instrumented sleepers.  The Newton
    statistics are those of the recorded steps.  With an ``acquisition``
    (:class:`wheelflat_ros.wayside.acquisition.Acquisition`, fed every
    solver step) the measured channels are its output (:func:`measured_channels`).
    """
    n = record.n_samples
    steps = passage_first_step + np.rint(record.t / plan.dt).astype(np.int64) - 1
    pick = np.nonzero(steps % plan.sample_step == 0)[0]
    ticks = np.nonzero(steps % plan.clock_step == 0)[0]
    stamps_ns = info.start_ns + np.rint(record.t * 1e9).astype(np.int64)
    iterations = record.newton_iterations
    channels = picked_channels(record, pick, sleepers)
    channels.update(pad_force_peak=None, rail_shear_force_peak=None)
    if acquisition is not None:
        measured_channels(channels, acquisition.measure(record, pick))
    return Chunk(
        info=info, final=final, stamps=stamps_ns[pick].tolist(),
        clock=stamps_ns[ticks].tolist(), steps=solver_steps, solver_wall_s=solver_wall_s,
        newton_sum=float(iterations.sum()) if n else 0.0,
        newton_max=int(iterations.max()) if n else 0, markers=None, report=None,
        **channels)


def measured_channels(channels: dict, measured: dict) -> None:
    """Put the acquisition chain's ``measured`` (Acquisition.measure) into ``channels``.

    The load cells replace ``pad_force``, the bridges ``rail_shear_force``,
    the rail accelerometers ``rail_acceleration``, and each axlebox
    accelerometer the axlebox's (m_bg2's) column of its axle's
    ``vehicle_acceleration``; the peak-hold values fill the ``*_peak`` fields.
    """
    channels['pad_force'], channels['pad_force_peak'] = measured['load_cell']
    channels['rail_shear_force'], channels['rail_shear_force_peak'] = measured['shear_bridge']
    channels['rail_acceleration'] = measured['rail_accelerometer'][0]
    axlebox = measured['axlebox_accelerometer'][0]
    wheels = [channels] + list(channels['axles'])
    for k, wheel in enumerate(wheels):
        vehicle = np.array(wheel['vehicle_acceleration'], dtype=np.float64)
        vehicle[:, 1] = axlebox[:, k]
        wheel['vehicle_acceleration'] = vehicle


def sleeper_names(instrumented: Sequence[int]) -> List[str]:
    """``sleeper_NN`` (1-based, two digits at least) of each instrumented sleeper."""
    return [f'sleeper_{j:02d}' for j in instrumented]


def crib_names(cribs: Sequence[int]) -> List[str]:
    """``crib_NN`` of each crib with a shear bridge (crib k: between sleepers k and k+1)."""
    return [f'crib_{k:02d}' for k in cribs]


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
#: Message type of each topic of the site (:class:`TopicSet`); track/rail_accel_k is an Imu.
SITE_TOPIC_TYPES = {
    TOPIC_BRIDGES: 'sensor_msgs/msg/JointState',
    TOPIC_SLEEPERS_PEAK: 'sensor_msgs/msg/JointState',
    TOPIC_BRIDGES_PEAK: 'sensor_msgs/msg/JointState',
    RAIL_ACCEL_TOPIC: 'sensor_msgs/msg/Imu',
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
    topics = _as_set(topics)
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
    return TOPIC_TYPES.get(base) or SITE_TOPIC_TYPES.get(base, '')


def topic_types(topics=1) -> Dict[str, str]:
    """Return the message type of /clock and of every sample topic of ``topics``."""
    out = dict(TOPIC_TYPES)
    for topic in sample_topics(topics)[len(SAMPLE_TOPICS):]:
        out[topic] = node_topic_type(topic)
    return out


#: Where each sample topic's stamp goes (``/clock``'s is ``clock``).
STAMP_FIELD = 'header.stamp'


def qos_depth(plan: SamplingPlan) -> int:
    """Keep-last depth of the sample topics and /clock: 1000 samples, or two chunks."""
    return max(1000, 2 * plan.samples_per_chunk)


def constant_fields(topics) -> Dict[str, Dict[str, object]]:
    """Return, per sample topic of a :class:`TopicSet`, the fields its messages share.

    By dotted path.  Axle k >= 2's topics are axle 1's with the frames
    ``wheel_contact_k`` and ``axlebox_k``; rail accelerometer k's frame is
    ``rail_accel_k``.
    """
    topics = _as_set(topics)
    no_orientation = [0.0] * 9
    no_orientation[0] = -1.0                      # REP 145: no orientation estimate
    sleepers = sleeper_names(topics.instrumented)
    out = {
        TOPIC_CONTACT: {'header.frame_id': FRAME_CONTACT},
        TOPIC_IMU: {'header.frame_id': FRAME_AXLEBOX,
                    'orientation_covariance': no_orientation},
        TOPIC_SLEEPERS: {'header.frame_id': FRAME_TRACK, 'name': sleepers},
        TOPIC_STATE: {'header.frame_id': FRAME_TRACK, 'name': list(WHEEL_STATE_NAMES)},
        TOPIC_BRIDGES: {'header.frame_id': FRAME_TRACK,
                        'name': crib_names(topics.bridge_cribs)},
        TOPIC_SLEEPERS_PEAK: {'header.frame_id': FRAME_TRACK, 'name': list(sleepers)},
        TOPIC_BRIDGES_PEAK: {'header.frame_id': FRAME_TRACK,
                             'name': crib_names(topics.bridge_cribs)},
    }
    for k, topic in enumerate(rail_accel_topics(topics.n_accelerometers), start=1):
        out[topic] = {'header.frame_id': FRAME_RAIL_ACCEL.format(k=k),
                      'orientation_covariance': list(no_orientation)}
    frames = {TOPIC_CONTACT: FRAME_CONTACT_AXLE, TOPIC_IMU: FRAME_AXLEBOX_AXLE}
    for k in range(2, topics.n_wheels + 1):
        for topic, base in axle_topics(k).items():
            fields = dict(out[base])
            if base in frames:
                fields['header.frame_id'] = frames[base].format(k=k)
            if 'name' in fields:
                fields['name'] = list(fields['name'])
            if 'orientation_covariance' in fields:
                fields['orientation_covariance'] = list(no_orientation)
            out[topic] = fields
    return {topic: out[topic] for topic in sample_topics(topics)}


def topic_fields(chunk: Chunk) -> Dict[str, Dict[str, np.ndarray]]:
    """Return, per sample topic, the fields that change from sample to sample.

    Each field (by dotted path in its message) is an array with one row per
    sample of ``chunk``: 1-D for a float64 field, 2-D for a float64 sequence.
    Every other field is :func:`constant_fields` or 0; the stamp is the
    sample's (``chunk.stamps``).  Units are the record's (docs/NODE.md).
    The topics are those of :func:`sample_topics` for the chunk's wheels
    and sensors (the site's only where the chunk has their channels).
    """
    axle_1 = {name: getattr(chunk, name) for name in WHEEL_CHANNELS}
    out = _wheel_fields(chunk, axle_1, 1)
    out[TOPIC_SLEEPERS] = {
        'position': np.asarray(chunk.sleeper_displacement, dtype=np.float64),
        'velocity': np.asarray(chunk.sleeper_velocity, dtype=np.float64),
        'effort': np.asarray(chunk.pad_force, dtype=np.float64)}
    out = {topic: out[topic] for topic in SAMPLE_TOPICS}      # publishing order
    for k, wheel in enumerate(chunk.axles, start=2):
        fields = _wheel_fields(chunk, wheel, k)
        for topic, base in axle_topics(k).items():
            out[topic] = fields[base]
    out.update(_site_fields(chunk))
    return out


def _site_fields(chunk: Chunk) -> Dict[str, Dict[str, np.ndarray]]:
    """Return the fields of the site's topics that ``chunk`` has channels for."""
    out = {}
    shear = np.asarray(chunk.rail_shear_force, dtype=np.float64)
    if shear.ndim == 2 and shear.shape[1]:
        out[TOPIC_BRIDGES] = {'effort': shear}
    accel = np.asarray(chunk.rail_acceleration, dtype=np.float64)
    for k, topic in enumerate(rail_accel_topics(accel.shape[1] if accel.ndim == 2 else 0)):
        # REP 145 as for the axlebox: +g upwards at rest
        out[topic] = {'linear_acceleration.z': accel[:, k] + chunk.info.gravity_mps2}
    if chunk.pad_force_peak is not None:
        out[TOPIC_SLEEPERS_PEAK] = {'effort': np.asarray(chunk.pad_force_peak,
                                                         dtype=np.float64)}
    if chunk.rail_shear_force_peak is not None and shear.ndim == 2 and shear.shape[1]:
        out[TOPIC_BRIDGES_PEAK] = {'effort': np.asarray(chunk.rail_shear_force_peak,
                                                        dtype=np.float64)}
    return out


def _wheel_fields(chunk: Chunk, wheel, axle: int) -> Dict[str, Dict[str, np.ndarray]]:
    """Return the fields of axle 1's per-wheel topics from ``wheel``, the channels of ``axle``."""
    info = chunk.info
    n = chunk.n_samples
    penetration = np.asarray(wheel['max_penetration'], dtype=np.float64)
    state = np.column_stack((
        wheel['wheel_position'], np.full(n, info.speed_mps), wheel['flat_angle'],
        np.full(n, info.entry_angle(axle)), penetration,
        (penetration > 0.0).astype(np.float64), wheel['contact_length'],
        wheel['rail_displacement_at_contact'], np.full(n, float(info.index)), chunk.t,
        np.asarray(chunk.newton_iterations, dtype=np.float64),
        wheel['rail_irregularity'])) if n else np.empty((0, len(WHEEL_STATE_NAMES)))
    vehicle = np.asarray(wheel['vehicle_acceleration'], dtype=np.float64).reshape(n, -1)
    return {
        TOPIC_CONTACT: {
            'wrench.force.x': np.asarray(wheel['friction_force'], dtype=np.float64),
            'wrench.force.z': np.asarray(wheel['contact_force'], dtype=np.float64),
            'wrench.torque.y': np.asarray(wheel['friction_torque'], dtype=np.float64)},
        TOPIC_IMU: {
            # REP 145: an accelerometer at rest reads +g upwards; the record's
            # acceleration is relative to the static equilibrium.
            # m_bg2, the axlebox (of this wheel's chain).
            'linear_acceleration.z': vehicle[:, AXLEBOX] + info.gravity_mps2,
            'angular_velocity.y': np.full(n, info.spin_rad_s)},
        TOPIC_STATE: {'position': np.asarray(state, dtype=np.float64)},
    }


def resolve_path(msg, path: str):
    """Return ``(parent, attribute)`` of the dotted ``path`` in ``msg``."""
    *parents, attribute = path.split('.')
    for name in parents:
        msg = getattr(msg, name)
    return msg, attribute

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

"""From samples to message fields: the one mapping the node and the bag writer share.

:func:`constant_fields` gives, per sample topic, the fields every message
of the topic shares (frames, names, covariances), :func:`topic_fields` the
fields that change from sample to sample, as arrays with one row per
sample of a :class:`~.chunks.Chunk`; :data:`STAMP_FIELD` is where the
sample's stamp goes.  The node publishes them (:mod:`wheelflat_ros.node.publishing`)
and the bag writer writes them (:mod:`wheelflat_ros.bags.writer`), both
through the CDR of :mod:`.cdr`.

Nothing here computes physics: the values are the record's, only picked,
unit-preserving, into standard messages.  No ROS import here.
"""

from typing import Dict, List, Sequence

import numpy as np

from .catalogue import (as_topic_set, axle_topics, FRAME_AXLEBOX, FRAME_AXLEBOX_AXLE,
                        FRAME_CONTACT, FRAME_CONTACT_AXLE, FRAME_RAIL_ACCEL, FRAME_TRACK,
                        rail_accel_topics, SAMPLE_TOPICS, sample_topics, TOPIC_BRIDGES,
                        TOPIC_BRIDGES_PEAK, TOPIC_CONTACT, TOPIC_IMU, TOPIC_SLEEPERS,
                        TOPIC_SLEEPERS_PEAK, TOPIC_STATE, TOPIC_WHEEL_SLOTS, WHEEL_STATE_NAMES)
from .chunks import Chunk, SLOT_LABELS
from ..solver.record import AXLEBOX
from ..wayside.channels import WHEEL_CHANNELS

#: Where each sample topic's stamp goes (``/clock``'s is ``clock``).
STAMP_FIELD = 'header.stamp'


def sleeper_names(instrumented: Sequence[int]) -> List[str]:
    """``sleeper_NN`` (1-based, two digits at least) of each instrumented sleeper."""
    return [f'sleeper_{j:02d}' for j in instrumented]


def crib_names(cribs: Sequence[int]) -> List[str]:
    """``crib_NN`` of each crib with a shear bridge (crib k: between sleepers k and k+1)."""
    return [f'crib_{k:02d}' for k in cribs]


def slot_label_names(n_slots: int) -> List[str]:
    """Return ``slot_K/label`` of each wheel slot and SLOT_LABELS entry (train/wheel_slots)."""
    return [f'slot_{k}/{label}' for k in range(1, n_slots + 1) for label in SLOT_LABELS]


def constant_fields(topics) -> Dict[str, Dict[str, object]]:
    """Return, per sample topic of a :class:`~.catalogue.TopicSet`, the fields its messages share.

    By dotted path.  Axle k >= 2's topics are axle 1's with the frames
    ``wheel_contact_k`` and ``axlebox_k``; rail accelerometer k's frame is
    ``rail_accel_k``.
    """
    topics = as_topic_set(topics)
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
    out[TOPIC_WHEEL_SLOTS] = {'header.frame_id': FRAME_TRACK,
                              'name': slot_label_names(topics.n_wheels)}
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
    and sensors (the site's only where the chunk has their channels); of a
    quiet chunk (the track between trains) the site's only.
    """
    if chunk.quiet:
        return dict(_sleeper_fields(chunk), **_site_fields(chunk))
    axle_1 = {name: getattr(chunk, name) for name in WHEEL_CHANNELS}
    out = dict(_wheel_fields(chunk, axle_1, 1), **_sleeper_fields(chunk))
    out = {topic: out[topic] for topic in SAMPLE_TOPICS}      # publishing order
    for k, wheel in enumerate(chunk.axles, start=2):
        fields = _wheel_fields(chunk, wheel, k)
        for topic, base in axle_topics(k).items():
            out[topic] = fields[base]
    out.update(_site_fields(chunk))
    if chunk.wheel_slots is not None:
        out[TOPIC_WHEEL_SLOTS] = {'position': np.asarray(chunk.wheel_slots, dtype=np.float64)}
    return out


def _sleeper_fields(chunk: Chunk) -> Dict[str, Dict[str, np.ndarray]]:
    """Return the fields of ``track/sleepers``: the instrumented sleepers' motion and load."""
    return {TOPIC_SLEEPERS: {
        'position': np.asarray(chunk.sleeper_displacement, dtype=np.float64),
        'velocity': np.asarray(chunk.sleeper_velocity, dtype=np.float64),
        'effort': np.asarray(chunk.pad_force, dtype=np.float64)}}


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

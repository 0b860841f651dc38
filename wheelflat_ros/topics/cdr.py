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

"""CDR of the node's messages in bulk, with numpy.

Every message the node publishes has a fixed layout within a run: the
frame_id and the names are the same in every message of a topic, and the
sequences have the same length.  So one message serialised by rosbags (the
*template*) fixes the byte layout; :class:`BulkCdr` finds the offsets of the
stamp and of each changing field in it (by serialising distinct sentinel
values), and then writes a whole chunk of messages as one numpy array of
records, the template's bytes with the stamps and values put in.  The bytes
are exactly what rosbags' ``serialize_cdr`` gives for each message (the tests
check it).  :class:`SampleCdr` does this for every sample topic of a chunk:
the bag writer writes its rows, and the node publishes them as they are
(rclpy's serialised publish, four to six times cheaper than filling and
converting a message).  rosbags' pure-Python typestore of Jazzy
(:func:`typestore`) serialises the templates: no ROS import here.
"""

import copy
from typing import Dict, Sequence

import numpy as np

from .catalogue import sample_topics, topic_types, TopicSet
from .chunks import Chunk
from .fields import constant_fields, resolve_path, STAMP_FIELD, topic_fields

#: A float64 whose bytes do not occur in a template by chance (a quiet NaN
#: with a payload); field k gets payload k.
_SENTINEL_BITS = 0x7FF8_5EC5_0000_0000
_SENTINEL_SEC = 0x5EC5_A11E
_SENTINEL_NANOSEC = 0x3ACE_D0C5


def find_unique(blob: bytes, pattern: bytes, what: str) -> int:
    """Return where ``pattern`` (a sentinel's bytes) stands in ``blob``: once, or an error."""
    at = blob.find(pattern)
    if at < 0 or blob.find(pattern, at + 1) >= 0:
        raise ValueError(f'cannot place {what} in the message layout')
    return at


class BulkCdr:
    """Serialise messages of one fixed layout in bulk.

    ``template`` is a rosbags message holding every constant field;
    ``stamp`` is the dotted path of its builtin_interfaces/Time;
    ``widths`` maps the dotted path of each changing float64 field to 0 (a
    scalar) or the length of its float64 sequence/array.
    """

    def __init__(self, typestore, template, stamp: str, widths: Dict[str, int]):
        probe = copy.deepcopy(template)
        time_msg = resolve_path(probe, stamp)
        time_msg = getattr(*time_msg)
        time_msg.sec = _SENTINEL_SEC
        time_msg.nanosec = _SENTINEL_NANOSEC
        serial = 0
        for path, width in widths.items():
            parent, name = resolve_path(probe, path)
            count = max(width, 1)
            bits = np.arange(serial, serial + count, dtype=np.uint64) + np.uint64(_SENTINEL_BITS)
            values = bits.view(np.float64)
            setattr(parent, name, values.copy() if width else float(values[0]))
            serial += count
        blob = bytes(typestore.serialize_cdr(probe, template.__msgtype__))
        names, formats, offsets = [], [], []
        names += ['sec', 'nanosec']
        formats += ['<i4', '<u4']
        offsets.append(find_unique(blob, np.int32(_SENTINEL_SEC).tobytes(), f'{stamp}.sec'))
        offsets.append(find_unique(blob, np.uint32(_SENTINEL_NANOSEC).tobytes(),
                                   f'{stamp}.nanosec'))
        serial = 0
        for path, width in widths.items():
            first = np.uint64(_SENTINEL_BITS + serial).tobytes()
            at = find_unique(blob, first, path)
            if width:
                run = (np.arange(serial, serial + width, dtype=np.uint64)
                       + np.uint64(_SENTINEL_BITS)).tobytes()
                if blob[at:at + len(run)] != run:
                    raise ValueError(f'{path} is not contiguous in the message layout')
            names.append(path)
            formats.append(('<f8', (width,)) if width else '<f8')
            offsets.append(at)
            serial += max(width, 1)
        self.msgtype = template.__msgtype__
        self.template = np.frombuffer(
            bytes(typestore.serialize_cdr(template, template.__msgtype__)), dtype=np.uint8)
        if len(self.template) != len(blob):
            raise ValueError(f'{self.msgtype}: the layout depends on the values')
        self.size = len(blob)
        self.dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                               'itemsize': self.size})
        self.paths = tuple(widths)

    def pack(self, stamps_ns: Sequence[int], fields: Dict[str, np.ndarray]) -> np.ndarray:
        """Return the messages as an (n, size) uint8 array, one row per stamp."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        n = len(stamps)
        raw = np.empty((n, self.size), dtype=np.uint8)
        raw[:] = self.template
        records = raw.view(self.dtype).reshape(n)
        records['sec'] = stamps // 1_000_000_000
        records['nanosec'] = stamps % 1_000_000_000
        for path in self.paths:
            records[path] = fields[path]
        return raw

    def unpack(self, raw: np.ndarray):
        """Return ``(stamps_ns, fields)`` of messages packed as :meth:`pack` packs them.

        Returns None unless every byte of ``raw`` (n x size) is what
        :meth:`pack` makes of the values read: a message whose constant
        fields differ from the template's is not of this layout.
        """
        raw = np.ascontiguousarray(raw, dtype=np.uint8)
        if raw.ndim != 2 or raw.shape[1] != self.size:
            return None
        records = raw.view(self.dtype).reshape(len(raw))
        stamps = (records['sec'].astype(np.int64) * 1_000_000_000
                  + records['nanosec'].astype(np.int64))
        fields = {path: np.array(records[path], dtype=np.float64) for path in self.paths}
        if not np.array_equal(self.pack(stamps, fields), raw):
            return None
        return stamps, fields


def typestore():
    """Return rosbags' typestore of ROS 2 Jazzy."""
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def _template(store, msgtype: str, constants: Dict[str, object], widths: Dict[str, int]):
    """Return a rosbags message of type ``msgtype`` with its constants, zeros elsewhere."""
    t = store.types
    time = t['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
    header = t['std_msgs/msg/Header'](stamp=time, frame_id=constants['header.frame_id'])
    vec = t['geometry_msgs/msg/Vector3']
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        wrench = t['geometry_msgs/msg/Wrench'](force=vec(x=0.0, y=0.0, z=0.0),
                                               torque=vec(x=0.0, y=0.0, z=0.0))
        return t[msgtype](header=header, wrench=wrench)
    if msgtype == 'sensor_msgs/msg/Imu':
        return t[msgtype](
            header=header,
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array(constants['orientation_covariance'], dtype=float),
            angular_velocity=vec(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
            linear_acceleration=vec(x=0.0, y=0.0, z=0.0),
            linear_acceleration_covariance=np.zeros(9))
    if msgtype == 'sensor_msgs/msg/JointState':
        def seq(name):
            return np.zeros(widths.get(name, 0))
        return t[msgtype](header=header, name=list(constants['name']), position=seq('position'),
                          velocity=seq('velocity'), effort=seq('effort'))
    raise ValueError(f'no template for {msgtype}')


def _widths(fields: Dict[str, np.ndarray]) -> Dict[str, int]:
    return {path: (values.shape[1] if values.ndim == 2 else 0)
            for path, values in fields.items()}


class SampleCdr:
    """The sample topics of a :class:`TopicSet` serialised a chunk at a time.

    One :class:`BulkCdr` per topic, made from the first chunk's fields (their
    widths fix the layout); ``store`` is rosbags' typestore of Jazzy (made
    here if None).
    """

    def __init__(self, topics: TopicSet, store=None):
        self.store = typestore() if store is None else store
        self.topics = sample_topics(topics)
        self._types = topic_types(topics)
        self._constants = constant_fields(topics)
        self._layouts: Dict[str, BulkCdr] = {}

    def _layout(self, topic: str, fields: Dict[str, np.ndarray]) -> BulkCdr:
        layout = self._layouts.get(topic)
        if layout is None:
            widths = _widths(fields)
            template = _template(self.store, self._types[topic], self._constants[topic],
                                 widths)
            layout = self._layouts[topic] = BulkCdr(self.store, template, STAMP_FIELD, widths)
        return layout

    def pack(self, chunk: Chunk) -> Dict[str, np.ndarray]:
        """Return each sample topic's messages of ``chunk``: (samples, size) uint8, in order.

        A quiet chunk (the track between trains) has the site's topics only.
        """
        fields = topic_fields(chunk)
        return {topic: self._layout(topic, fields[topic]).pack(chunk.stamps, fields[topic])
                for topic in self.topics if topic in fields}

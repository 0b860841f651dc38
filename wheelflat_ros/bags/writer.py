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

"""A rosbag2 bag of the node's topics, written with rosbags (no ROS install).

:class:`BagWriter` writes the chunks of :func:`wheelflat_ros.topics.chunks.make_chunk`
as the node would publish them: the sample topics and ``/clock`` with the
node's names (fully qualified, as ``ros2 bag record`` stores them for the
node in the root namespace), types, frame_ids, stamps and offered QoS.  The
receive time of every message is its stamp (simulated time); at one instant
``/clock`` comes first, then the sample topics in the node's order.
Metadata is rosbag2 version 9 (Jazzy), storage MCAP (default) or sqlite3,
the type descriptions and hashes of Jazzy's typestore.

The messages are the node's own bytes: :class:`~wheelflat_ros.topics.cdr.SampleCdr` serialises
them in bulk for both.  This module imports no ROS package.
"""

from typing import Dict

import numpy as np

from .. import __version__, schema
from ..compat import flush_storage
from ..topics import report as statuses
from ..topics.catalogue import (qos_depth, sample_topics, STATUS_TOPIC_TYPES, TOPIC_CLOCK,
                                TOPIC_DIAGNOSTICS, TOPIC_REPORT, topic_types, TopicSet)
from ..topics.cdr import BulkCdr, SampleCdr, typestore
from ..topics.chunks import Chunk
from ..wayside.sampling import SamplingPlan

#: Storage plugins by the name ``--storage`` takes.
STORAGES = ('mcap', 'sqlite3')
#: rmw's "infinite" duration, as rosbag2 writes it in offered QoS.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807


def bag_topic(topic: str) -> str:
    """Return the topic's name in the bag: fully qualified, for the root namespace."""
    return topic if topic.startswith('/') else '/' + topic


def offered_qos(plan: SamplingPlan, depth: int = None, transient_local: bool = False):
    """Return the node's publisher QoS (reliable, volatile, keep-last) as rosbags' Qos.

    ``depth`` (default: the sample topics') and ``transient_local`` give the
    QoS of the node's other publishers (/diagnostics: 10; the report: 1,
    transient local).
    """
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    infinite = QosTime(INFINITE_SEC, INFINITE_NSEC)
    durability = QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE
    return Qos(history=QosHistory.KEEP_LAST, depth=qos_depth(plan) if depth is None else depth,
               reliability=QosReliability.RELIABLE, durability=durability,
               deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)


class RawBagWriter:
    """A rosbag2 bag at ``path`` (which must not exist yet) of serialised (CDR) messages.

    :meth:`add_topic` declares a topic (its type must be in Jazzy's
    typestore), :meth:`write` adds one message, :meth:`flush` puts what was
    written on disk so that a killed process loses nothing before it, and
    :meth:`close` writes metadata.yaml (and MCAP's summary); until then the
    directory holds no metadata.yaml, which is how rosbag2 (and
    :mod:`.reader`) tell an unfinished bag.  :meth:`abort` closes without
    metadata (for a bag that must not be presented as complete).  With
    ``compress`` each MCAP chunk is zstd-compressed (rosbag2's storage
    compression; readers of MCAP decompress it themselves).
    """

    def __init__(self, path, storage: str = 'mcap', compress: bool = False):
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        if storage not in STORAGES:
            raise ValueError(f'unknown storage {storage!r}, allowed {", ".join(STORAGES)}')
        if compress and storage != 'mcap':
            raise ValueError(f'compression is for the mcap storage, not {storage}')
        self.store = typestore()
        self.storage = storage
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._writer = Writer(path, version=9, storage_plugin=plugin)
        if compress:                # zstd MCAP chunks, as `ros2 bag record` offers
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections = {}
        self.counts: Dict[str, int] = {}
        self._writer.open()
        # rosbag2 reads custom_data as a map of strings (metadata version >= 6)
        self._writer.set_custom_data('wheelflat_ros.version', __version__)

    def add_topic(self, topic: str, msgtype: str, qos) -> None:
        """Declare ``topic`` (fully qualified) of ``msgtype`` with the offered QoS ``qos``."""
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.store, serialization_format='cdr',
            offered_qos_profiles=list(qos))
        self.counts[topic] = 0

    def set_custom_data(self, key: str, value: str) -> None:
        """Set ``key`` of metadata.yaml's custom_data (written on :meth:`close`)."""
        self._writer.set_custom_data(key, value)

    def write(self, topic: str, receive_ns: int, raw) -> None:
        """Write the CDR bytes ``raw`` of one message on ``topic`` received at ``receive_ns``."""
        self._writer.write(self._connections[topic], receive_ns, raw)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put every message written so far into the file (compat.flush_storage)."""
        flush_storage(self._writer)

    def close(self) -> None:
        """Finish the bag: metadata.yaml and the storage's index."""
        if self._writer.storage is not None:
            self._writer.close()

    def abort(self) -> None:
        """Close the storage without metadata.yaml (the bag stays visibly unfinished)."""
        self._writer.abort()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class BagWriter:
    """Write a bag of the node's topics at ``path`` (which must not exist yet).

    The topics are those the node publishes for the :class:`TopicSet` ``topics``
    wheels (:func:`~wheelflat_ros.topics.catalogue.sample_topics`), and, at
    the end of each passage (its last chunk), ``site/passage_report`` (the
    chunk's report: the labels) and one ``/diagnostics`` status of the
    passage, both stamped at the chunk's last instant.  Use as a context
    manager, or call :meth:`close`: rosbags writes metadata.yaml (and MCAP's
    summary) on close.
    """

    def __init__(self, path, plan: SamplingPlan, topics: TopicSet, storage: str = 'mcap',
                 publish_clock: bool = True, compress: bool = False):
        self.bag = RawBagWriter(path, storage, compress)
        self.store = self.bag.store
        self.storage = storage
        self.counts = self.bag.counts
        self._plan = plan
        self._publish_clock = publish_clock
        self._sample_topics = sample_topics(topics)
        self._types = topic_types(topics)
        self._cdr = SampleCdr(topics, self.store)
        self.bag.set_custom_data('wheelflat_ros.sample_rate_hz', f'{plan.rate_hz:.12g}')
        qos = [offered_qos(plan)]
        topics = ((TOPIC_CLOCK,) if publish_clock else ()) + self._sample_topics
        for topic in topics:
            self.bag.add_topic(bag_topic(topic), self._types[topic], qos)
        self.bag.add_topic(bag_topic(TOPIC_REPORT), STATUS_TOPIC_TYPES[TOPIC_REPORT],
                           [offered_qos(plan, 1, transient_local=True)])
        self.bag.add_topic(TOPIC_DIAGNOSTICS, STATUS_TOPIC_TYPES[TOPIC_DIAGNOSTICS],
                           [offered_qos(plan, 10)])
        self._passage = {'samples': 0, 'newton_max': 0, 'passages': 0, 'samples_total': 0}
        if publish_clock:
            t = self.store.types
            clock = t['rosgraph_msgs/msg/Clock'](
                clock=t['builtin_interfaces/msg/Time'](sec=0, nanosec=0))
            self._clock = BulkCdr(self.store, clock, 'clock', {})

    def write_chunk(self, chunk: Chunk) -> int:
        """Write the /clock ticks and samples of ``chunk``; return the number of messages."""
        batches = []                       # (stamps, order at an instant, topic, raw rows)
        if self._publish_clock and chunk.clock:
            batches.append((chunk.clock, TOPIC_CLOCK, self._clock.pack(chunk.clock, {})))
        if chunk.n_samples:
            for topic, raw in self._cdr.pack(chunk).items():
                batches.append((chunk.stamps, topic, raw))
        if not batches:
            return self._write_status(chunk, None)
        stamps = np.concatenate([np.asarray(s, dtype=np.int64) for s, _, _ in batches])
        order = np.concatenate([np.full(len(s), k) for k, (s, _, _) in enumerate(batches)])
        rows = np.concatenate([np.arange(len(s)) for s, _, _ in batches])
        sequence = np.lexsort((order, stamps))
        write = self.bag.write
        topics = [bag_topic(topic) for _, topic, _ in batches]
        raws = [raw for _, _, raw in batches]
        for k, row, ns in zip(order[sequence].tolist(), rows[sequence].tolist(),
                              stamps[sequence].tolist()):
            write(topics[k], ns, raws[k][row].tobytes())
        return len(sequence) + self._write_status(chunk, int(stamps.max()))

    def _write_status(self, chunk: Chunk, ns) -> int:
        """Count the chunk; at a passage's end write its report and /diagnostics status."""
        tally = self._passage
        tally['samples'] += chunk.n_samples
        tally['newton_max'] = max(tally['newton_max'], chunk.newton_max)
        if not chunk.final:
            return 0
        ns = chunk.info.start_ns if ns is None else ns
        written = 0
        if chunk.report is not None:
            self._write_array(TOPIC_REPORT, ns,
                              statuses.statuses_for(chunk.report, chunk.info.index,
                                                    chunk.info.sample_phase))
            written += 1
        tally['passages'] += 1
        tally['samples_total'] += tally['samples']
        values = [('passage_index', chunk.info.index), ('passages_done', tally['passages']),
                  ('samples_published', tally['samples_total']),
                  ('passage_samples', tally['samples']),
                  ('newton_iterations_max', tally['newton_max']),
                  ('time_step_us', self._plan.dt * 1e6),
                  ('sample_rate_hz', self._plan.rate_hz),
                  ('simulated_time_s', ns * 1e-9), ('scenario', chunk.info.scenario)]
        self._write_array(TOPIC_DIAGNOSTICS, ns, [statuses.status(
            statuses.OK, f'{schema.NODE_NAME}: simulation',
            f'{chunk.info.scenario.partition(":")[0]} done (recorded offline)', values)])
        tally.update(samples=0, newton_max=0)
        return written + 1

    def _write_array(self, topic: str, ns: int, fields) -> None:
        """Write one diagnostic_msgs/DiagnosticArray of ``fields`` (topics.report.Status)."""
        t = self.store.types
        msg = t[statuses.DIAGNOSTIC_ARRAY](
            header=t['std_msgs/msg/Header'](
                stamp=t['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                       nanosec=ns % 1_000_000_000),
                frame_id=''),
            status=[t['diagnostic_msgs/msg/DiagnosticStatus'](
                level=f.level, name=f.name, message=f.message, hardware_id=f.hardware_id,
                values=[t['diagnostic_msgs/msg/KeyValue'](key=k, value=v) for k, v in f.values])
                for f in fields])
        raw = self.store.serialize_cdr(msg, statuses.DIAGNOSTIC_ARRAY)
        # as rclpy (and so a live recording) has it: padded to a multiple of 4 bytes
        self.bag.write(bag_topic(topic), ns, bytes(raw) + b'\x00' * (-len(raw) % 4))

    def flush(self) -> None:
        """Put every message written so far into the file."""
        self.bag.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Set ``key`` of metadata.yaml's custom_data."""
        self.bag.set_custom_data(key, value)

    def abort(self) -> None:
        """Close without metadata.yaml."""
        self.bag.abort()

    def close(self) -> None:
        """Finish the bag: metadata.yaml and the storage's index."""
        self.bag.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

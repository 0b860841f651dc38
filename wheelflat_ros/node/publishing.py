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

"""From samples to published ROS messages: the node's publishers.

The topics and the one mapping from a sample to message fields live in
:mod:`wheelflat_ros.topics` (no ROS import there: the bag writer shares
them); this module publishes the messages, serialised in bulk by
:class:`~wheelflat_ros.topics.cdr.SampleCdr` (the bag writer's too), and
builds the diagnostics and the site's report messages.

Nothing here computes physics: the values are the record's, only picked,
unit-preserving, into standard messages.
"""

from typing import Any, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from ..topics.catalogue import qos_depth, TOPIC_CLOCK, topic_types, TopicSet
from ..topics.cdr import SampleCdr
from ..topics.chunks import Chunk, PassageInfo
from ..topics.report import status as report_status, statuses_for
from ..wayside.sampling import SamplingPlan

#: rclpy message class of each message type of the sample topics.
TYPE_CLASSES = {'geometry_msgs/msg/WrenchStamped': WrenchStamped, 'sensor_msgs/msg/Imu': Imu,
                'sensor_msgs/msg/JointState': JointState}


def publisher_qos(plan: SamplingPlan) -> QoSProfile:
    """Reliable, volatile, keep-last, deep enough for 1000 samples and two chunks."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos_depth(plan),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def report_qos() -> QoSProfile:
    """site/passage_report: reliable, transient local, the last report kept for late joiners."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: DiagnosticStatus level of each level name (the node's diagnostics, wayside.report).
STATUS_LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
                 'ERROR': DiagnosticStatus.ERROR}


def report_array(reports, info: PassageInfo, ns: Optional[int]) -> DiagnosticArray:
    """Return the site's report of one passage (one status per wheel) or of a train.

    The fields are :func:`wheelflat_ros.topics.report.statuses_for`' (the bag writer's too).
    """
    return _array(statuses_for(reports, info.index, info.sample_phase), ns)


def _array(statuses, ns: Optional[int]) -> DiagnosticArray:
    """Return a DiagnosticArray of :class:`wheelflat_ros.topics.report.Status` fields."""
    out = DiagnosticArray()
    if ns is not None:
        set_stamp(out.header.stamp, ns)
    for fields in statuses:
        status = DiagnosticStatus(level=bytes([fields.level]), name=fields.name,
                                  message=fields.message, hardware_id=fields.hardware_id)
        status.values = [KeyValue(key=key, value=value) for key, value in fields.values]
        out.status.append(status)
    return out


def set_stamp(time_msg, ns: int) -> None:
    """Set a builtin_interfaces/Time message in place from integer nanoseconds."""
    time_msg.sec = ns // 1_000_000_000
    time_msg.nanosec = ns % 1_000_000_000


class TopicPublishers:
    """The publishers of the sample topics and /clock.

    The sample messages are published serialised:
    :class:`~wheelflat_ros.topics.cdr.SampleCdr` (the bag writer's) turns a
    whole chunk into the CDR bytes of every message at once, from
    :func:`~wheelflat_ros.topics.fields.constant_fields` and
    :func:`~wheelflat_ros.topics.fields.topic_fields`, and rclpy publishes
    the bytes as they are; filling a message and converting it took four to
    six times as long (docs/PERFORMANCE.md).  The topics are
    :func:`~wheelflat_ros.topics.catalogue.sample_topics` of ``topics`` (a
    :class:`~wheelflat_ros.topics.catalogue.TopicSet`), with their own types.
    """

    def __init__(self, node, plan: SamplingPlan, topics: TopicSet, publish_clock: bool):
        qos = publisher_qos(plan)
        self.clock = node.create_publisher(Clock, TOPIC_CLOCK, qos) if publish_clock else None
        self._clock = Clock()
        self._cdr = SampleCdr(topics)
        types = topic_types(topics)
        self._publishers = {topic: node.create_publisher(TYPE_CLASSES[types[topic]], topic, qos)
                            for topic in self._cdr.topics}
        self._chunk = None          # the chunk whose messages are in self._messages
        self._messages = []         # per topic: (publisher, [bytes of each sample])

    def publish_clock(self, ns: int) -> None:
        """Publish one /clock tick (if /clock is on)."""
        if self.clock is not None:
            set_stamp(self._clock.clock, ns)
            self.clock.publish(self._clock)

    def _prepare(self, chunk: Chunk) -> None:
        """Serialise every sample message of ``chunk``."""
        self._messages = [(self._publishers[topic], [row.tobytes() for row in raw])
                          for topic, raw in self._cdr.pack(chunk).items()]
        self._chunk = chunk

    def publish_sample(self, chunk: Chunk, i: int) -> None:
        """Publish sample ``i`` of ``chunk`` on every sample topic."""
        if chunk is not self._chunk:
            self._prepare(chunk)
        for publisher, messages in self._messages:
            publisher.publish(messages[i])


def diagnostics(name: str, level: bytes, message: str, values: Sequence[Tuple[str, Any]],
                ns: Optional[int] = None) -> DiagnosticArray:
    """Return a DiagnosticArray with one status (``level``: a DiagnosticStatus constant)."""
    return _array([report_status(level[0], name, message, values)], ns)

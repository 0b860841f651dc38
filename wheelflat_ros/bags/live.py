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


"""The live recorder: raw subscriptions of a running ROS graph written into a bag.

:class:`LiveRecorder` subscribes, on a node of the caller's, with raw
subscriptions (rclpy hands over the CDR bytes, nothing is decoded), and
writes the messages into a :class:`wheelflat_ros.bags.writer.RawBagWriter`
as they come; ``wheelflat-sim record-live``
(:mod:`wheelflat_ros.commands.record_live`) waits for the topics, runs it
and reports.  :func:`default_topics`, :func:`site_topics` and
:func:`node_wheels` name the node's topics in the root namespace (for a
wagon node, whose ``axle_k/...`` topics appear in the graph, those of every
axle).

Receiving: rclpy's executor costs about 0.5 ms of CPU per wake-up (measured
on the project's 2-core machine), far too much to wake once per message at
2 kHz x 4 topics.  So the loop takes messages in batches: it waits in the
executor until something arrives, then takes everything queued on every
subscription directly from its handle (:func:`~wheelflat_ros.compat.take_raw`, the call the
executor makes), writes it, and sleeps :data:`BATCH_S` before the next
batch.  The receive time of a message is rmw's reception time
(``received_timestamp``, the system clock when the middleware received it),
so batching does not move it; with ``sim_time`` it is the latest /clock
time received before the message (what a node with use_sim_time reads from
its clock), or the first /clock time for a message received before the
first tick.
"""

import importlib
import math
import time
from array import array
from bisect import bisect_right
from typing import Dict, List, Optional

from .stamps import cdr_time_ns, has_stamp
from ..compat import take_raw

#: Wall seconds between two batches of messages taken (see the module docstring).
BATCH_S = 0.005
#: Seconds of the node's samples each subscription holds: its keep-last depth.
HOLD_S = 5.0
#: Most messages taken from one subscription in one go (then the others get a turn).
TAKE_MAX = 5000


# -- the node's topics ----------------------------------------------------------------


def default_topics(n_wheels: int = 1) -> List[str]:
    """Return the node's topics in the root namespace: /clock, the samples, the site's report.

    The samples of ``n_wheels``; the report ``site/passage_report`` (the labels) last.
    """
    from ..topics.catalogue import sample_topics, TOPIC_CLOCK, TOPIC_REPORT
    from .writer import bag_topic
    return [TOPIC_CLOCK] + [bag_topic(t) for t in sample_topics(n_wheels)
                            ] + [bag_topic(TOPIC_REPORT)]


def site_topics(graph_topics) -> List[str]:
    """Return the node's site topics in the graph: bridges, rail accelerometers, peak-hold.

    And a train's ``train/wheel_slots`` (the labels of the wheel slots).
    """
    from ..topics.catalogue import base_topic, SITE_TOPIC_TYPES, TRAIN_TOPIC_TYPES
    return sorted(t for t in set(graph_topics)
                  if t.startswith('/') and (base_topic(t[1:]) in SITE_TOPIC_TYPES
                                            or t[1:] in TRAIN_TOPIC_TYPES))


def node_wheels(graph_topics) -> int:
    """Return the wheels of the node whose topics include ``graph_topics``' (1 without axle_k/).

    The largest axle k of which one of the node's per-axle topics
    (``/axle_k/contact_force``, ...) is in ``graph_topics``.
    """
    from ..topics.catalogue import axle_topics, MAX_WHEELS
    from .writer import bag_topic
    graph = set(graph_topics)
    wheels = 1
    for k in range(2, MAX_WHEELS + 1):
        if any(bag_topic(t) in graph for t in axle_topics(k)):
            wheels = k
    return wheels


def default_plan():
    """Return the sampling plan of the node's default parameters."""
    from .. import schema
    from ..wayside.sampling import sampling_plan
    return sampling_plan(schema.resolve({}))


def subscription_depth(plan) -> int:
    """Keep-last depth of the recorder's subscriptions: HOLD_S seconds of samples.

    The node publishes in bursts: a whole solver chunk (5 ms of simulated
    time) at once when it is behind its schedule, up to its whole queue of
    16 chunks (160 samples per topic at 2 kHz) at real_time_factor 0; its
    own publishers keep ``qos_depth`` (1000) samples.  The recorder must
    hold, besides such a burst, whatever arrives while it cannot take
    (a flush, a garbage collection, a machine busy with other processes):
    the DDS threads keep receiving into the subscription's history, which
    drops its oldest message when full.  HOLD_S = 5 s of samples (10000 at
    2 kHz, a few MB at most) rides out such a stall of up to 5 s at
    real_time_factor 1, and is never less than the node's own depth.
    """
    from ..topics.catalogue import qos_depth
    return max(qos_depth(plan), int(math.ceil(HOLD_S * plan.rate_hz)))


def message_class(msgtype: str):
    """Return rclpy's message class of ``msgtype`` (``pkg/msg/Name``), or None."""
    try:
        package, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        return None


def is_hidden(topic: str) -> bool:
    """Whether ``topic`` is hidden (a name part starting with ``_``), as ros2 bag skips it."""
    return any(part.startswith('_') for part in topic.split('/'))


def bag_qos(infos) -> list:
    """Return the offered QoS of the publishers ``infos`` (rclpy) as rosbags' Qos list."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def policy(kind, value):
        return getattr(kind, getattr(value, 'name', ''), kind.UNKNOWN)

    def span(duration):
        return QosTime(*divmod(int(duration.nanoseconds), 1_000_000_000))

    out = []
    for info in infos:
        q = info.qos_profile
        out.append(Qos(history=policy(QosHistory, q.history), depth=int(q.depth),
                       reliability=policy(QosReliability, q.reliability),
                       durability=policy(QosDurability, q.durability),
                       deadline=span(q.deadline), lifespan=span(q.lifespan),
                       liveliness=policy(QosLiveliness, q.liveliness),
                       liveliness_lease_duration=span(q.liveliness_lease_duration),
                       avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions)))
    return out


# -- the recorder ---------------------------------------------------------------------

class _Topic:
    """One subscription: its name, type, counts and stamps."""

    def __init__(self, name: str, msgtype: str, stamped: bool, record: bool):
        self.name = name
        self.msgtype = msgtype
        self.stamped = stamped
        self.record = record
        self.sub = None
        self.stamps = array('q')


class LiveRecorder:
    """Raw subscriptions of ``node`` written into ``writer`` (a RawBagWriter).

    :meth:`add` subscribes a topic, :meth:`collect` takes and writes what
    has arrived; :meth:`finish` takes the rest.  With ``sim_time`` the
    receive time is the latest /clock time received before the message;
    messages wait (in memory, for one batch) until /clock has been taken
    past their reception, so the time is exact.
    """

    def __init__(self, node, writer, depth: int, sim_time: bool, store):
        self.node = node
        self.writer = writer
        self.depth = depth
        self.sim_time = sim_time
        self.store = store
        self.topics: Dict[str, _Topic] = {}
        self.clock: Optional[_Topic] = None
        self._tick_recv: List[int] = []        # reception times of the /clock ticks
        self._tick_ns: List[int] = []          # and their times
        self._pending: List[tuple] = []        # (topic, reception ns, raw) waiting for /clock
        self.skipped = set()                   # topics seen that cannot be recorded
        self.taken = 0

    def add(self, name: str, msgtype: str, cls, publishers=(), record: bool = True) -> None:
        """Subscribe to ``name`` (raw), reliable unless every publisher is best effort."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from ..topics.catalogue import TOPIC_CLOCK
        best_effort = bool(publishers) and all(
            p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in publishers)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        topic = _Topic(name, msgtype, has_stamp(self.store, msgtype), record)
        if record:
            from ..topics.catalogue import node_topic_type
            from .writer import offered_qos
            ours = name.startswith('/') and node_topic_type(name) == msgtype
            offered = [offered_qos(default_plan())] if ours else bag_qos(publishers)
            self.writer.add_topic(name, msgtype, offered)
        topic.sub = self.node.create_subscription(
            cls, name, lambda raw, info, t=topic: self._take(t, raw, info), qos, raw=True)
        self.topics[name] = topic
        if name == TOPIC_CLOCK and msgtype == 'rosgraph_msgs/msg/Clock':
            self.clock = topic

    def _take(self, topic: _Topic, raw: bytes, info) -> None:
        self.taken += 1
        recv = (info or {}).get('received_timestamp') or time.time_ns()
        if topic is self.clock:
            self._tick_recv.append(recv)
            self._tick_ns.append(cdr_time_ns(raw))
            if len(self._tick_recv) > 20000:     # keep the last 10000 ticks (50 s at 200 Hz)
                del self._tick_recv[:10000], self._tick_ns[:10000]
        if not topic.record:
            return
        if topic.stamped:
            topic.stamps.append(cdr_time_ns(raw))
        if self.sim_time:
            self._pending.append((topic, recv, raw))
        else:
            self.writer.write(topic.name, recv, raw)

    def _drain(self, topic: _Topic) -> None:
        for _ in range(TAKE_MAX):
            taken = take_raw(topic.sub)
            if taken is None:
                return
            self._take(topic, taken[0], taken[1])

    def _resolve(self, horizon: float) -> None:
        """Write the waiting messages received before ``horizon`` at their /clock time.

        A message received before the first /clock tick (its subscription
        matched earlier than /clock's) waits for that tick and gets its
        time; if no tick ever comes, 0 (what a node's sim-time clock reads
        then).
        """
        recv, ticks = self._tick_recv, self._tick_ns
        if not ticks and horizon != math.inf:
            return
        keep = []
        for topic, ns, raw in self._pending:
            if ns > horizon:
                keep.append((topic, ns, raw))
                continue
            i = bisect_right(recv, ns) - 1
            self.writer.write(topic.name, ticks[max(i, 0)] if ticks else 0, raw)
        self._pending = keep

    def has_tick(self) -> bool:
        """Return True once a /clock tick has been taken."""
        return bool(self._tick_ns)

    def collect(self) -> None:
        """Take every message that has arrived and write it (see the class docstring)."""
        horizon = time.time_ns()
        if self.clock is not None:
            self._drain(self.clock)
        if self.sim_time:
            self._resolve(horizon)
        for topic in self.topics.values():
            if topic is not self.clock:
                self._drain(topic)

    def finish(self) -> None:
        """Take and write everything left."""
        self.collect()
        if self.clock is not None:
            self._drain(self.clock)
        self._resolve(math.inf)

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

"""The ROS side of ``wheelflat-sim score-live``: the site's reports against a detector's.

:class:`ScoreLiveNode` subscribes, in its namespace, to the site's report
``site/passage_report`` (reliable and transient local, as the node offers it, so a report
published while the subscription was being matched still arrives) and to the detector's
detections (diagnostic_msgs/DiagnosticArray, a status per wheel with the values ``train``,
``car``, ``axle``, ``score``), and feeds both to a
:class:`~wheelflat_ros.analysis.live_scoring.LiveScore`.  A report published before the
node started (the one the node keeps for late joiners: its source timestamp is earlier)
is of a train whose detections went out before anyone listened, and is left out
(``reports_before_start``).  Each time a train settles the node hands its line to
``on_line`` and publishes it on ``~/diagnostics`` (``<namespace>/score_live/diagnostics``)
as one status named ``score-live``, the numbers as KeyValues; the level is WARN once a
detection is missing, unknown, given twice or malformed.

:func:`run` spins it until the trains or the duration are over or ``stop()`` says so,
gives the detector a grace period for the trains not settled yet, and settles the rest.
"""

import time
from typing import Callable, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..analysis.live_scoring import Entry, LiveScore, LiveScoreError
from ..topics.catalogue import TOPIC_REPORT
from ..topics.report import HARDWARE_ID, LEVELS, value_text

NODE_NAME = 'score_live'
STATUS_NAME = 'score-live'
#: The level name of each diagnostic_msgs/DiagnosticStatus level.
LEVEL_NAMES = {level: name for name, level in LEVELS.items()}
#: The tallies that make the line's status a WARN.
WARN_COUNTS = ('missing', 'unknown', 'duplicates', 'malformed')
#: Longest wait for the subscribers to acknowledge the final counts [s].
FLUSH_S = 1.0


def entries(msg) -> List[Entry]:
    """Return a DiagnosticArray's statuses as :class:`Entry` (name, level name, values)."""
    out = []
    for status in msg.status:
        level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
        out.append(Entry(status.name, LEVEL_NAMES.get(level, ''),
                         {kv.key: kv.value for kv in status.values}))
    return out


class ScoreLiveNode(Node):
    """Subscriptions to the report and the detections, the score, the line's publisher."""

    def __init__(self, score: LiveScore, detections_topic: str,
                 on_line: Callable[[str], None], on_warning: Callable[[str], None],
                 node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self.score = score
        self.on_line = on_line
        self.on_warning = on_warning
        self.started_ns = time.time_ns()
        self.reports_before_start = 0
        self._warned = set()
        report_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        detections_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                    reliability=ReliabilityPolicy.RELIABLE)
        self.report_sub = self.create_subscription(DiagnosticArray, TOPIC_REPORT,
                                                   self._on_report, report_qos)
        self.detections_sub = self.create_subscription(DiagnosticArray, detections_topic,
                                                       self._on_detections, detections_qos)
        self.publisher = self.create_publisher(DiagnosticArray, '~/diagnostics', 10)

    def _warn_once(self, kind: str, text: str) -> None:
        if kind not in self._warned:
            self._warned.add(kind)
            self.on_warning(text)

    def _on_report(self, msg, info) -> None:
        if (info.get('source_timestamp') or self.started_ns) < self.started_ns:
            self.reports_before_start += 1
            self._warn_once('before', 'the site reported a train before score-live started; '
                            'its detections went out unheard: left out')
            return
        try:
            settled = self.score.add_report(entries(msg))
        except LiveScoreError as exc:
            self._warn_once('report', f'{exc}; such reports are left out')
            return
        self._settled(settled)

    def _on_detections(self, msg) -> None:
        before = self.score.malformed
        self._settled(self.score.add_detections(entries(msg)))
        if self.score.malformed > before:
            self._warn_once('malformed', 'a detection without whole-number train, car and '
                            'axle or a finite score (counted as malformed)')

    def _settled(self, trains: List[int]) -> None:
        for train in trains:
            line = self.score.line(train)
            self.on_line(line)
            self.publish(line)

    def counts(self) -> Dict[str, object]:
        """Return the score's counts and the reports left out for coming before the start."""
        return dict(self.score.counts(), reports_before_start=self.reports_before_start)

    def publish(self, line: str) -> None:
        """Publish ``line`` and the counts as the status ``score-live`` on ~/diagnostics."""
        counts = self.counts()
        level = DiagnosticStatus.WARN if any(counts[k] for k in WARN_COUNTS) \
            else DiagnosticStatus.OK
        out = DiagnosticArray()
        out.header.stamp = self.get_clock().now().to_msg()
        out.status.append(DiagnosticStatus(
            level=level, name=STATUS_NAME, message=line, hardware_id=HARDWARE_ID,
            values=[KeyValue(key=k, value=value_text(v)) for k, v in counts.items()]))
        self.publisher.publish(out)

    def finish(self) -> None:
        """Settle every train left (their lines out) and publish the final counts."""
        self._settled(self.score.finish())
        self.publish('final: ' + self.score.line(max(self.score.trains))
                     if self.score.trains else 'final: no train reported')
        self.publisher.wait_for_all_acked(Duration(seconds=FLUSH_S))   # before the node goes

    def look_for_publishers(self, wait_s: float) -> None:
        """Warn (once each) when the report or the detections have had no publisher ``wait_s``."""
        for sub, kind in ((self.report_sub, 'the site report'),
                          (self.detections_sub, 'the detections')):
            if sub.get_publisher_count() == 0:
                self._warn_once(sub.topic_name, f'no publisher of {kind} {sub.topic_name!r} '
                                f'after {wait_s:g} s; still waiting')


def run(executor, node: ScoreLiveNode, stop: Callable[[], bool], trains: Optional[int] = None,
        duration_s: Optional[float] = None, grace_s: float = 5.0,
        wait_s: float = 10.0) -> str:
    """Spin ``node`` until ``trains`` reports, ``duration_s``, or ``stop()``; return why.

    Then, unless stopped, up to ``grace_s`` more for the detections of the trains not
    settled yet (ending as soon as they are), and :meth:`ScoreLiveNode.finish`.  Returns
    'trains', 'duration', 'stopped'.  With no publisher of one of the two topics after
    ``wait_s``, one warning each.
    """
    began = time.monotonic()
    looked = False
    reason = 'stopped'
    while not stop():
        executor.spin_once(timeout_sec=0.05)
        if trains is not None and len(node.score.trains) >= trains:
            reason = 'trains'
            break
        if duration_s is not None and time.monotonic() - began >= duration_s:
            reason = 'duration'
            break
        if not looked and time.monotonic() - began >= wait_s:
            looked = True
            node.look_for_publishers(wait_s)
    node.score.close()
    deadline = time.monotonic() + grace_s
    while reason != 'stopped' and node.score.unsettled() and not stop() \
            and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    node.finish()
    return reason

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

"""The site's report and the recorder's status as diagnostic_msgs/DiagnosticArray fields.

One mapping, without ROS: the node (:mod:`wheelflat_ros.node.publishing`)
fills rclpy's messages from it, the bag writer rosbags' messages.

``site/passage_report`` is one DiagnosticArray per finished passage,
stamped at the passage's last published instant, with one status per
wheel (axle 1 first): level OK, WARN or ERROR (STALE for a wheel the site
could not measure), name ``wheel impact load detector: axle k``, the
report's line as message, and as values ``passage`` then the report's
numbers (:meth:`~wheelflat_ros.wayside.report.WheelReport.key_values`),
each written by :func:`value_text`.

A train's report (:mod:`wheelflat_ros.wayside.train_report`) is one
status for the train first, name ``wheel impact load detector: train n``,
the worst wheel's level and the summary's line, then one per wheel, front
to back, name ``wheel impact load detector: car c axle a`` (the axle in
its car); every status's values start with ``train``.
"""

import math
from typing import Any, List, NamedTuple, Sequence, Tuple

from ..wayside.train_report import TrainReport

#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR, STALE = 0, 1, 2, 3
#: The status level of each level name ('' : the wheel was not measured).
LEVELS = {'OK': OK, 'WARN': WARN, 'ERROR': ERROR, '': STALE}
HARDWARE_ID = 'wheelflat_ros'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


class Status(NamedTuple):
    """The fields of one diagnostic_msgs/DiagnosticStatus."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: Tuple[Tuple[str, str], ...]


def value_text(value: Any) -> str:
    """Return a value as a KeyValue's text: numbers to 6 significant digits, NaN or None 'nan'."""
    if value is None:
        return 'nan'
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.6g}'
    return str(value)


def status(level: int, name: str, message: str, values: Sequence[Tuple[str, Any]]) -> Status:
    """Return a status of this package's hardware id, its values as text."""
    return Status(level, name, message, HARDWARE_ID,
                  tuple((key, value_text(value)) for key, value in values))


def report_statuses(reports, passage: int, sample_phase: float = 0.0) -> List[Status]:
    """Return the statuses of the site's report of passage ``passage``: one per wheel.

    Each with the passage's number and its sample phase (chunks.PassageInfo).
    """
    return [status(LEVELS[r.level], f'wheel impact load detector: axle {r.axle}', r.line(),
                   [('passage', passage)] + r.key_values() + [('sample_phase', sample_phase)])
            for r in reports]


def train_report_statuses(report, sample_phase: float = 0.0) -> List[Status]:
    """Return the statuses of a train's report: the train's first, then one per wheel.

    The train's status carries its sample phase (chunks.PassageInfo).
    """
    train = [('train', report.train)]
    first = status(LEVELS[report.level], f'wheel impact load detector: train {report.train}',
                   report.line(), train + report.key_values() + [('sample_phase', sample_phase)])
    return [first] + [
        status(LEVELS[r.level], f'wheel impact load detector: car {r.car} axle {r.axle_in_car}',
               r.line(), train + r.key_values()) for r in report.wheels]


def statuses_for(report, passage: int, sample_phase: float = 0.0) -> List[Status]:
    """Return the statuses of a chunk's report: a train's (wayside.train_report) or a passage's."""
    if isinstance(report, TrainReport):
        return train_report_statuses(report, sample_phase)
    return report_statuses(report, passage, sample_phase)

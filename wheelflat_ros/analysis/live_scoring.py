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

"""The live score of a wheel-flat detector: the site's reports against its detections.

``wheelflat-sim score-live`` (its ROS side :mod:`wheelflat_ros.node.score_live`) feeds a
:class:`LiveScore` with the statuses of two topics, each status an :class:`Entry` (its
name, level and KeyValues as text):

* the site's report of each train (``site/passage_report``, :func:`report_rows`): the
  train's status first, then one per wheel with its ``train``, ``car``, ``axle``, flat and
  speed: the wheels that passed, with their truth;
* the detector's detections (:func:`detection_of`): one status per wheel whose values hold
  ``train``, ``car`` and ``axle`` (whole numbers) and ``score`` (a finite number); other
  values are ignored.

A detection is matched to the wheel that passed by (train, car, axle), whichever of the two
comes first.  What does not match is counted, never dropped in silence:

* **missing**: a wheel of a *settled* train without a detection.  A train settles when
  each of its wheels has a detection, when the report of a later train arrives, or at the
  end (:meth:`LiveScore.finish`).  A detection that comes after its train settled still
  counts (the wheel is then no longer missing).
* **unknown**: a detection of a wheel that never passed: of a reported train but of no
  wheel of it, or of a train not reported by the time a later train's report arrives or
  the score ends.
* **duplicates**: a second detection of a wheel (the first one is kept);
* **malformed**: a detection status without the four values, with a train, car or axle
  that is not a whole number, or a score that is not a finite number.

Two more are counted and left out, being of trains outside the score's window rather
than of trains that never passed: a detection of a train numbered before the first one
reported (``before_start``: the train passed before score-live listened), and, after
:meth:`LiveScore.close` (score-live's trains or duration are over; reports are no longer
taken), one of a train after the last one reported (``after_end``).

The numbers (:meth:`LiveScore.summary`) are those of :func:`.scoring.score_table` on the
wheels with a detection (split ``all``); the missing wheels are left out of them and
counted beside them.  :meth:`LiveScore.tables` gives the wheel table and the detections
for ``wheels.parquet`` and ``detections.csv``: the wheels with a detection are of split
``test`` and those without one of split ``train``, so that the offline scorer
(``wheelflat-sim score DIR DIR/detections.csv --split test``) scores exactly the wheels the
live score scored, with the same numbers.  No ROS import.
"""

import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .scoring import score_table, WHEEL_KEY

Key = Tuple[int, int, int]
#: The name of a train's status in the site's report, before its number.
TRAIN_STATUS = 'wheel impact load detector: train '
#: A wheel's values in the report that the wheel table takes as they are (the rest: report_<key>).
WHEEL_VALUES = ('train', 'car', 'axle', 'axle_in_train', 'load', 'flat_length_mm')
#: The values a detection needs.
DETECTION_VALUES = ('train', 'car', 'axle', 'score')
#: The split of the wheel table: a wheel with a detection, and one without.
SCORED_SPLIT = 'test'


class Entry(NamedTuple):
    """One diagnostic_msgs/DiagnosticStatus: its name, level name and values (as text)."""

    name: str
    level: str                       # 'OK', 'WARN', 'ERROR', '' (STALE: not measured)
    values: Mapping[str, str]


class LiveScoreError(ValueError):
    """A report that is not a train's report (one line)."""


def _whole(text) -> Optional[int]:
    """Return the whole number ``text`` spells (``3`` or ``3.0``), else None."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return int(value) if math.isfinite(value) and value == int(value) else None


def _number(text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def detection_of(entry: Entry) -> Optional[Tuple[Key, float]]:
    """Return ((train, car, axle), score) of a detection status, or None if it is malformed."""
    values = entry.values
    if any(name not in values for name in DETECTION_VALUES):
        return None
    key = tuple(_whole(values[name]) for name in WHEEL_KEY)
    score = _number(values['score'])
    if any(part is None for part in key) or not math.isfinite(score):
        return None
    return key, score


def report_rows(entries: Sequence[Entry]) -> Tuple[int, List[Dict[str, Any]]]:
    """Return (train, a row per wheel) of a train's report: the truth of its wheels.

    A row: train, car, axle, axle_in_train, load, flat_length_mm, speed_kmh (the train's
    true speed, ``truth_speed_kmh``), sample_phase (the train's), ``report_level`` and
    ``report_<key>`` of every other value (numbers; ``nan`` where the site could not
    measure).  Raises LiveScoreError for
    a report whose first status is not a train's.
    """
    if not entries or not entries[0].name.startswith(TRAIN_STATUS):
        raise LiveScoreError("a site report that is not a train's (its first status is "
                             f"{entries[0].name if entries else 'missing'!r}): score-live "
                             'scores trains, vehicle_model train')
    train = _whole(entries[0].values.get('train'))
    if train is None:
        raise LiveScoreError(f'a train report without its number ({entries[0].name!r})')
    phase = _number(entries[0].values.get('sample_phase'))
    rows = []
    for entry in entries[1:]:
        values = entry.values
        key = [_whole(values.get(name)) for name in WHEEL_KEY]
        if any(part is None for part in key):
            continue
        row = {'train': key[0], 'car': key[1], 'axle': key[2],
               'axle_in_train': _whole(values.get('axle_in_train')),
               'load': values.get('load', ''),
               'flat_length_mm': _number(values.get('flat_length_mm')),
               'speed_kmh': _number(values.get('truth_speed_kmh')),
               'sample_phase': phase, 'report_level': entry.level}
        for name, text in values.items():
            if name not in WHEEL_VALUES:
                row[f'report_{name}'] = _number(text)
        rows.append(row)
    return train, rows


class LiveScore:
    """The wheels that passed, the detections, what matched and what did not (module doc)."""

    def __init__(self, false_alarm_rate: float = 0.01):
        self.false_alarm_rate = float(false_alarm_rate)
        self.trains: Dict[int, List[Key]] = {}      # reported trains, in order: their wheels
        self.truth: Dict[Key, Dict[str, Any]] = {}  # each wheel that passed: its row
        self.scores: Dict[Key, float] = {}          # the detections of wheels that passed
        self.waiting: Dict[Key, float] = {}         # detections of trains not reported yet
        self.unknown: List[Tuple[Key, float]] = []
        self.settled: Dict[int, None] = {}          # settled trains, in order
        self.duplicates = 0
        self.malformed = 0
        self.before_start = 0
        self.after_end = 0
        self.repeated_reports = 0
        self.closed = False

    # -- input -----------------------------------------------------------------

    def add_report(self, entries: Sequence[Entry]) -> List[int]:
        """Take a train's report; return the trains it settles, in order.

        The trains reported before it settle (their wheels without a detection are
        missing from now on), the detections waiting for it are matched (or unknown), and
        it settles itself if each of its wheels has one.  A train reported again is
        counted in ``repeated_reports`` and left as it was.  Raises LiveScoreError for a
        report that is not a train's.
        """
        if self.closed:
            return []
        train, rows = report_rows(entries)
        if train in self.trains:
            self.repeated_reports += 1
            return []
        settled = [t for t in self.trains if t not in self.settled]
        self.trains[train] = [(r['train'], r['car'], r['axle']) for r in rows]
        for row, key in zip(rows, self.trains[train]):
            self.truth[key] = row
        first = next(iter(self.trains))
        for key in [k for k in self.waiting if k[0] <= train]:
            score = self.waiting.pop(key)
            if key in self.truth:
                self.scores[key] = score
            elif key[0] < first:
                self.before_start += 1
            else:
                self.unknown.append((key, score))
        if all(key in self.scores for key in self.trains[train]):
            settled.append(train)
        for t in settled:
            self.settled[t] = None
        return settled

    def add_detections(self, entries: Sequence[Entry]) -> List[int]:
        """Take a detections message (a status per wheel); return the trains it settles."""
        touched = []
        for entry in entries:
            found = detection_of(entry)
            if found is None:
                self.malformed += 1
                continue
            key, score = found
            train = key[0]
            if key in self.scores or key in self.waiting or \
                    any(key == k for k, _ in self.unknown):
                self.duplicates += 1
            elif train in self.trains:
                if key in self.truth:
                    self.scores[key] = score
                    touched.append(train)
                else:
                    self.unknown.append((key, score))
            elif self.trains and train < next(iter(self.trains)):
                self.before_start += 1
            elif self.trains and train < max(self.trains):
                self.unknown.append((key, score))         # a train skipped by the reports
            elif self.closed:
                self.after_end += 1
            else:
                self.waiting[key] = score
        settled = []
        for train in dict.fromkeys(touched):
            if train not in self.settled and all(k in self.scores for k in self.trains[train]):
                self.settled[train] = None
                settled.append(train)
        return settled

    def close(self) -> None:
        """End the window: no more reports; detections of trains not reported are left out."""
        self.closed = True

    def finish(self) -> List[int]:
        """Settle every train and count the detections still waiting as unknown."""
        self.closed = True
        settled = [t for t in self.trains if t not in self.settled]
        for t in settled:
            self.settled[t] = None
        self.unknown.extend(self.waiting.items())
        self.waiting.clear()
        return settled

    # -- the numbers -------------------------------------------------------------

    def unsettled(self) -> List[int]:
        """Return the reported trains not settled yet."""
        return [t for t in self.trains if t not in self.settled]

    def missing(self) -> List[Key]:
        """Return the wheels of settled trains without a detection, in report order."""
        return [k for t in self.settled for k in self.trains[t] if k not in self.scores]

    def matched(self) -> pd.DataFrame:
        """Return the wheels with a detection, as :func:`.scoring.match` gives them."""
        keys = [k for k in self.truth if k in self.scores]
        table = pd.DataFrame([dict(self.truth[k], score=self.scores[k]) for k in keys],
                             columns=list(_columns(self.truth)) + ['score'])
        for name in WHEEL_KEY:
            table[name] = table[name].astype(np.int64)
        table['flat_length_mm'] = table['flat_length_mm'].astype(float)
        table['speed_kmh'] = table['speed_kmh'].astype(float)
        table['flatted'] = table['flat_length_mm'].to_numpy() > 0
        return table

    def counts(self) -> Dict[str, Any]:
        """Return the running numbers: trains, wheels, flatted, the AUC so far, the tallies."""
        matched = self.matched()
        flatted = matched['flatted'].to_numpy(dtype=bool)
        auc = None
        if flatted.any() and not flatted.all():
            from sklearn.metrics import roc_auc_score
            auc = float(roc_auc_score(flatted, matched['score'].to_numpy(dtype=float)))
        return {'trains': len(self.trains),
                'wheels': len(self.truth),
                'flatted': sum(1 for row in self.truth.values() if row['flat_length_mm'] > 0),
                'scored': len(matched),
                'roc_auc': auc,
                'missing': len(self.missing()),
                'unknown': len(self.unknown),
                'duplicates': self.duplicates,
                'malformed': self.malformed,
                'waiting': len(self.waiting),
                'before_start': self.before_start,
                'after_end': self.after_end,
                'repeated_reports': self.repeated_reports}

    def line(self, train: int) -> str:
        """Return the running line printed when ``train`` settles."""
        c = self.counts()
        auc = '-' if c['roc_auc'] is None else f"{c['roc_auc']:.4f}"
        text = (f"train {train}: {c['trains']} trains, {c['wheels']} wheels "
                f"({c['flatted']} flatted), ROC AUC {auc}, {c['missing']} detections "
                f"missing, {c['unknown']} of wheels that never passed")
        for name in ('duplicates', 'malformed'):
            if c[name]:
                text += f', {c[name]} {name}'
        return text

    def summary(self) -> Dict[str, Any]:
        """Return the final numbers: :meth:`counts`, the wheels left out and the scores.

        ``scores`` is :func:`.scoring.score_table` of the wheels with a detection (None
        when none has one); ``missing_wheels`` and ``unknown_detections`` list the wheels
        of the two tallies.
        """
        out = self.counts()
        out['train_numbers'] = list(self.trains)
        out['missing_wheels'] = [_wheel(k) for k in self.missing()]
        out['unknown_detections'] = [dict(_wheel(k), score=s) for k, s in self.unknown]
        matched = self.matched()
        out['scores'] = score_table(matched, self.false_alarm_rate) if len(matched) else None
        return out

    def tables(self) -> Tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
        """Return the wheel table, the detections and the missed wheels, to write.

        wheels.parquet: one row per wheel that passed and has a detection, in
        report order, its split ``test``; detections.csv: their detections
        (train, car, axle, score), in the same order; missed.csv: the wheels
        that passed without one, with their truth.
        """
        columns = list(_columns(self.truth))
        every = pd.DataFrame([self.truth[k] for k in self.truth], columns=columns)
        scored = np.array([k in self.scores for k in self.truth], dtype=bool)
        wheels = every[scored].reset_index(drop=True)
        wheels.insert(columns.index('speed_kmh') + 1, 'split', SCORED_SPLIT)
        missed = every[~scored].reset_index(drop=True)
        detections = pd.DataFrame([dict(_wheel(k), score=self.scores[k])
                                   for k in self.truth if k in self.scores],
                                  columns=list(WHEEL_KEY) + ['score'])
        return wheels, detections, missed


def _wheel(key: Key) -> Dict[str, int]:
    return dict(zip(WHEEL_KEY, key))


def _columns(truth: Mapping[Key, Mapping[str, Any]]) -> Dict[str, None]:
    """Return the wheel table's columns: the fixed ones, then every report_<key> seen."""
    columns = dict.fromkeys(WHEEL_VALUES + ('speed_kmh', 'sample_phase', 'report_level'))
    for row in truth.values():
        columns.update(dict.fromkeys(row))
    return columns

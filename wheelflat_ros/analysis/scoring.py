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

"""The scores of a wheel-flat detector against a dataset's ground truth.

A detector gives every wheel passage a score (higher: more likely
flatted), in a detections CSV with the columns ``train, car, axle,
score``.  The dataset directory's ``wheels.parquet`` holds the truth, a
row per wheel passage.  The steps, each a pure function:

* :func:`read_detections` and :func:`read_wheels` read and check the two
  inputs;
* :func:`match` joins them on (train, car, axle) over one split, every
  wheel of the split scored exactly once;
* :func:`score_table` computes the numbers (plain JSON values): the ROC
  AUC, the threshold at a false-alarm rate, the detection rate overall,
  per flat-length bin and per speed band, and, given alarm thresholds, the
  confusion table of the alarm levels;
* :func:`summary_lines` renders them as text, :func:`write_figures` draws
  ``roc.png`` and ``detection_rate.png``.

**The threshold at a false-alarm rate r.**  A wheel alarms when its score
is at or above the threshold (ties alarm).  Of the N sound wheels at most
``floor(r * N)`` may alarm.  The threshold is the lowest score of the
matched wheels (sound or flatted) at which no more sound wheels than that
alarm; if no score qualifies (ties at the top make even the highest score
alarm too many), the threshold lies above every score: ``None``, and no
wheel alarms.  With no sound wheel there is no rate to hold: the
threshold and the detection rates are ``None``.

Every bad input raises :class:`ScoringError` with one line that names it.
"""

import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np
import pandas as pd
from sklearn.metrics import roc_auc_score, roc_curve

#: The columns of a detections CSV that are read (others are ignored).
DETECTION_COLUMNS = ('train', 'car', 'axle', 'score')
#: What identifies a wheel passage in a dataset.
WHEEL_KEY = ('train', 'car', 'axle')
#: The file of a dataset directory the truth is read from, and its columns used.
WHEELS_FILE = 'wheels.parquet'
WHEEL_COLUMNS = ('train', 'car', 'axle', 'flat_length_mm', 'speed_kmh', 'split')
#: The splits of a dataset, and what ``match`` may be asked for.
SPLITS = ('train', 'test')
SPLIT_CHOICES = ('test', 'train', 'all')
#: The flat-length bins [mm]: (low, high]; a last bin ``>100`` only if a flat is longer.
FLAT_EDGES_MM = (0.0, 20.0, 40.0, 60.0, 100.0)
#: The speed bands [km/h]: [low, high), the last [130, 160]; a band below or above
#: only if a speed lies there.
SPEED_EDGES_KMH = (40.0, 70.0, 100.0, 130.0, 160.0)
#: The alarm levels of the confusion table, lowest first.
LEVELS = ('OK', 'WARN', 'ERROR')
#: The figures of :func:`write_figures`.
FIG_ROC = 'roc.png'
FIG_DETECTION = 'detection_rate.png'
FIGURES = (FIG_ROC, FIG_DETECTION)
DPI = 120


class ScoringError(ValueError):
    """A detections file, dataset or option the scorer cannot accept (one line)."""


def _field(text: str) -> str:
    """Return a CSV field for a message: quoted, cut short (a wrong file shows little of it)."""
    return repr(text if len(text) <= 24 else text[:20] + '...')


def _wheel(row) -> str:
    return f'train {int(row.train)} car {int(row.car)} axle {int(row.axle)}'


# -- reading -------------------------------------------------------------------

def _integer(text: str) -> Optional[int]:
    """Return the whole number ``text`` spells (``3`` or ``3.0``), else None."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return None
    return int(value) if math.isfinite(value) and value == int(value) else None


def read_detections(path: str) -> pd.DataFrame:
    """Return the detections CSV at ``path``: train, car, axle, score and its line.

    ``line`` is the row's line number in the file (the header is line 1).
    Raises ScoringError for a file that cannot be read as CSV, a missing
    column, a train, car or axle that is not a whole number, a score that
    is not a finite number, and a wheel given twice.
    """
    where = f'detections {path!r}'
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True,
                          encoding='utf-8-sig')      # a spreadsheet's byte-order mark too
    except (OSError, UnicodeDecodeError, pd.errors.ParserError,
            pd.errors.EmptyDataError) as exc:
        why = getattr(exc, 'strerror', None) or str(exc).strip() or type(exc).__name__
        raise ScoringError(f'{where}: cannot be read as CSV: {why}') from None
    raw.columns = [str(c).strip() for c in raw.columns]
    missing = [c for c in DETECTION_COLUMNS if c not in raw.columns]
    if missing:
        raise ScoringError(f"{where}: no column {', '.join(missing)}; required: "
                           f"{', '.join(DETECTION_COLUMNS)} (others are ignored)")
    lines = np.arange(len(raw)) + 2
    table = {}
    for name in WHEEL_KEY:
        values = [_integer(text.strip()) for text in raw[name]]
        bad = [k for k, v in enumerate(values) if v is None]
        if bad:
            raise ScoringError(f'{where}: line {lines[bad[0]]}: {name} '
                               f'{_field(raw[name].iloc[bad[0]])} is not a whole number')
        table[name] = np.array(values, dtype=np.int64)
    scores = np.array([_number(text) for text in raw['score']], dtype=float)
    bad = np.flatnonzero(~np.isfinite(scores))
    if bad.size:
        raise ScoringError(f"{where}: line {lines[bad[0]]}: score "
                           f"{_field(raw['score'].iloc[bad[0]])} is not a finite number")
    detections = pd.DataFrame(dict(table, score=scores, line=lines))
    twice = detections.duplicated(list(WHEEL_KEY), keep=False)
    if twice.any():
        first = detections[twice].iloc[0]
        again = detections[twice & (detections[list(WHEEL_KEY)] == first[list(WHEEL_KEY)])
                           .all(axis=1)]
        raise ScoringError(f'{where}: {_wheel(first)} is given twice (lines '
                           f"{', '.join(str(n) for n in again['line'])}); one row per wheel")
    return detections


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def read_wheels(dataset_dir: str) -> pd.DataFrame:
    """Return the wheel table of the dataset directory ``dataset_dir``, checked.

    Raises ScoringError if ``wheels.parquet`` is absent or unreadable, lacks
    a column of :data:`WHEEL_COLUMNS`, or holds a wheel the scorer cannot
    place (a key that is not a whole number, a flat length or speed that
    is not a finite number >= 0, a split other than train or test, a wheel
    twice).
    """
    path = os.path.join(dataset_dir, WHEELS_FILE)
    where = f'dataset {dataset_dir!r}'
    if not os.path.isdir(dataset_dir):
        raise ScoringError(f'{where}: is not a directory (a dataset directory holds '
                           f'{WHEELS_FILE})')
    if not os.path.isfile(path):
        raise ScoringError(f'{where}: has no {WHEELS_FILE}')
    try:
        wheels = pd.read_parquet(path)
    except (OSError, ValueError) as exc:        # pyarrow's errors are both
        why = ' '.join(str(exc).split()) or type(exc).__name__
        raise ScoringError(f'{where}: cannot read {WHEELS_FILE}: {why}') from None
    return check_wheels(wheels, f'{where}: {WHEELS_FILE}')


def check_wheels(wheels: pd.DataFrame, where: str = 'the wheel table') -> pd.DataFrame:
    """Return ``wheels`` with whole-number keys, or raise ScoringError naming ``where``."""
    missing = [c for c in WHEEL_COLUMNS if c not in wheels.columns]
    if missing:
        raise ScoringError(f"{where}: no column {', '.join(missing)}; required: "
                           f"{', '.join(WHEEL_COLUMNS)}")
    wheels = wheels.reset_index(drop=True).copy()
    for name in WHEEL_KEY + ('flat_length_mm', 'speed_kmh'):
        values = pd.to_numeric(wheels[name], errors='coerce').to_numpy(dtype=float)
        bad = ~np.isfinite(values) | (values < 0)
        if name in WHEEL_KEY:
            bad |= values != np.round(values)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            what = 'a whole number' if name in WHEEL_KEY else 'a finite number >= 0'
            raise ScoringError(f'{where}: row {k}: {name} {wheels[name].iloc[k]!r} is not '
                               f'{what}')
        wheels[name] = values.astype(np.int64) if name in WHEEL_KEY else values
    splits = wheels['split'].astype(str)
    bad = ~splits.isin(SPLITS)
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        raise ScoringError(f"{where}: row {k}: split {wheels['split'].iloc[k]!r}, allowed "
                           f"{' or '.join(SPLITS)}")
    wheels['split'] = splits
    twice = wheels.duplicated(list(WHEEL_KEY))
    if twice.any():
        raise ScoringError(f'{where}: {_wheel(wheels[twice].iloc[0])} is in it twice')
    return wheels


# -- matching ------------------------------------------------------------------

def match(wheels: pd.DataFrame, detections: pd.DataFrame, split: str = 'test') -> pd.DataFrame:
    """Return the wheels of ``split`` with their detection's score and ``flatted``.

    ``split`` is test, train or all.  Every detection must be of a wheel of
    the dataset (those of the other split are left out: a detector scores
    every wheel, its training split's too) and every wheel of the split
    must have one; otherwise ScoringError names how many do not, and the
    first (by train, car, axle).  ``flatted`` is ``flat_length_mm > 0``; columns of the wheel
    table named score, line or flatted give way to the detections'.
    """
    if split not in SPLIT_CHOICES:
        raise ScoringError(f"split {split!r}: allowed one of {', '.join(SPLIT_CHOICES)}")
    wheels = check_wheels(wheels)
    chosen = wheels if split == 'all' else wheels[wheels['split'] == split]
    name = 'the dataset' if split == 'all' else f'split {split!r} of the dataset'
    if chosen.empty:
        raise ScoringError(f'{name} has no wheel')
    key = list(WHEEL_KEY)
    missing = [c for c in DETECTION_COLUMNS if c not in detections.columns]
    if missing:
        raise ScoringError(f"the detections have no column {', '.join(missing)}")
    twice = detections.duplicated(key)
    if twice.any():
        raise ScoringError(f'the detections give {_wheel(detections[twice].iloc[0])} twice')
    scores = detections[key + ['score'] + (['line'] if 'line' in detections else [])]
    chosen = chosen.drop(columns=[c for c in ('score', 'line', 'flatted') if c in chosen])
    known = scores.merge(wheels[key], on=key, how='left', indicator=True, sort=True)
    stray = known[known['_merge'] == 'left_only']
    if not stray.empty:
        first = stray.iloc[0]
        line = f" (line {int(first['line'])})" if 'line' in stray else ''
        count = len(stray)
        raise ScoringError(f"{count} detection{'s' if count > 1 else ''} of no wheel of "
                           f'the dataset: the first is {_wheel(first)}{line}')
    joined = chosen.merge(scores, on=key, how='left', indicator=True, sort=True)
    unscored = joined[joined['_merge'] == 'left_only']
    if not unscored.empty:
        count = len(unscored)
        raise ScoringError(f"{count} wheel{'s' if count > 1 else ''} of {name} "
                           f"{'have' if count > 1 else 'has'} no detection: the first is "
                           f'{_wheel(unscored.iloc[0])}')
    matched = joined.drop(columns=['_merge']).reset_index(drop=True)
    for column in key:
        matched[column] = matched[column].astype(np.int64)
    if 'line' in matched:
        matched['line'] = matched['line'].astype(np.int64)
    matched['flatted'] = matched['flat_length_mm'].to_numpy() > 0
    return matched


# -- the numbers ---------------------------------------------------------------

def threshold_at(sound: np.ndarray, scores: np.ndarray, rate: float) -> Optional[float]:
    """Return the lowest of ``scores`` at which at most floor(rate * N) sound wheels alarm.

    ``sound`` are the N sound wheels' scores; a wheel alarms at a score
    at or above the threshold.  None: no score qualifies (the threshold
    lies above every score) or there is no sound wheel.
    """
    if sound.size == 0:
        return None
    allowed = math.floor(rate * sound.size + 1e-9)
    candidates = np.unique(scores)          # ascending
    alarmed = sound.size - np.searchsorted(np.sort(sound), candidates, side='left')
    held = np.flatnonzero(alarmed <= allowed)     # a tail: alarmed does not increase
    return float(candidates[held[0]]) if held.size else None


def flat_bins(lengths: np.ndarray) -> List[Tuple[str, float, Optional[float]]]:
    """Return the flat-length bins (label, low, high] of :data:`FLAT_EDGES_MM`, ``>100`` if due."""
    edges = FLAT_EDGES_MM
    bins = [(f'{a:g}-{b:g}', a, b) for a, b in zip(edges[:-1], edges[1:])]
    if (lengths > edges[-1]).any():
        bins.append((f'>{edges[-1]:g}', edges[-1], None))
    return bins


def _in_bin(lengths: np.ndarray, low: float, high: Optional[float]) -> np.ndarray:
    return (lengths > low) & (lengths <= (math.inf if high is None else high))


def speed_bands(speeds: np.ndarray) -> List[Tuple[str, float, float]]:
    """Return the speed bands [label, low, high) of :data:`SPEED_EDGES_KMH`, the last closed.

    A band below the first edge or above the last is added only if a
    speed lies there.
    """
    edges = SPEED_EDGES_KMH
    bands = [(f'{a:g}-{b:g}', a, b) for a, b in zip(edges[:-1], edges[1:])]
    if (speeds < edges[0]).any():
        bands.insert(0, (f'<{edges[0]:g}', -math.inf, edges[0]))
    if (speeds > edges[-1]).any():
        bands.append((f'>{edges[-1]:g}', edges[-1], math.inf))
    return bands


def _in_band(speeds: np.ndarray, low: float, high: float) -> np.ndarray:
    inside = (speeds >= low) & (speeds < high)
    return inside | (speeds == high) if high == SPEED_EDGES_KMH[-1] else inside


def _rate(part: int, whole: int) -> Optional[float]:
    return part / whole if whole else None


def _bound(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


def score_table(matched: pd.DataFrame, false_alarm_rate: float = 0.01,
                thresholds: Optional[Sequence[float]] = None) -> Dict[str, Any]:
    """Return the scores of the matched wheels (:func:`match`) as plain JSON values.

    ``false_alarm_rate`` is r in (0, 1) of the threshold rule (module
    docstring); ``thresholds`` (warn, error) in the score's unit, for a
    detector whose score is a peak wheel load in kN, adds the confusion
    table of the alarm levels.
    """
    rate = float(false_alarm_rate)
    if not (math.isfinite(rate) and 0.0 < rate < 1.0):
        raise ScoringError(f'false-alarm rate {false_alarm_rate!r}: allowed a number '
                           'between 0 and 1 (exclusive)')
    scores = matched['score'].to_numpy(dtype=float)
    flatted = matched['flatted'].to_numpy(dtype=bool)
    lengths = matched['flat_length_mm'].to_numpy(dtype=float)
    speeds = matched['speed_kmh'].to_numpy(dtype=float)
    n_flat, n_sound = int(flatted.sum()), int((~flatted).sum())
    auc = float(roc_auc_score(flatted, scores)) if n_flat and n_sound else None
    threshold = threshold_at(scores[~flatted], scores, rate)
    if n_sound == 0:
        alarms = np.zeros(len(scores), dtype=bool)
    else:
        alarms = scores >= (math.inf if threshold is None else threshold)
    known = n_sound > 0

    def detected(mask):
        n, k = int((mask & flatted).sum()), int((mask & flatted & alarms).sum())
        return n, (k if known else None), (_rate(k, n) if known else None)

    by_length = []
    for label, low, high in flat_bins(lengths):
        n, k, r = detected(_in_bin(lengths, low, high))
        by_length.append({'bin': label, 'low_mm': low, 'high_mm': high, 'wheels': n,
                          'detected': k, 'detection_rate': r})
    by_speed = []
    for label, low, high in speed_bands(speeds):
        inside = _in_band(speeds, low, high)
        n, k, r = detected(inside)
        sound = int((inside & ~flatted).sum())
        false = int((inside & ~flatted & alarms).sum())
        by_speed.append({'band': label, 'low_kmh': _bound(low), 'high_kmh': _bound(high),
                         'flatted': n, 'detected': k, 'detection_rate': r, 'sound': sound,
                         'false_alarms': false if known else None,
                         'false_alarm_rate': _rate(false, sound) if known else None})
    total, hits, overall = detected(np.ones(len(scores), dtype=bool))
    false_alarms = int((alarms & ~flatted).sum())
    return {
        'wheels': int(len(scores)), 'flatted': n_flat, 'sound': n_sound,
        'roc_auc': auc,
        'false_alarm_rate': rate,
        'threshold': threshold,
        'false_alarms': false_alarms if known else None,
        'achieved_false_alarm_rate': _rate(false_alarms, n_sound),
        'detected': hits, 'detection_rate': overall,
        'by_flat_length': by_length,
        'by_speed': by_speed,
        'confusion': None if thresholds is None else confusion_table(matched, thresholds),
    }


def alarm_levels(scores: np.ndarray, thresholds: Sequence[float]) -> np.ndarray:
    """Return each score's level in :data:`LEVELS`: 0 below warn, 1 from warn, 2 from error."""
    warn, error = thresholds
    return (scores >= warn).astype(int) + (scores >= error).astype(int)


def confusion_table(matched: pd.DataFrame, thresholds: Sequence[float]) -> Dict[str, Any]:
    """Return the counts of the alarm levels (:data:`LEVELS`) per truth class.

    The rows: ``sound``, then each flat-length bin; a row counts its wheels
    at each level the score reaches against ``thresholds`` (warn, error).
    """
    warn, error = (float(t) for t in thresholds)
    if not (math.isfinite(warn) and math.isfinite(error) and 0 < warn < error):
        raise ScoringError(f'thresholds {warn:g}, {error:g}: allowed two numbers > 0, '
                           'warn below error')
    levels = alarm_levels(matched['score'].to_numpy(dtype=float), (warn, error))
    lengths = matched['flat_length_mm'].to_numpy(dtype=float)
    rows = [('sound', lengths <= 0)]
    rows += [(label, _in_bin(lengths, low, high)) for label, low, high in flat_bins(lengths)]
    table = []
    for truth, mask in rows:
        counts = np.bincount(levels[mask], minlength=len(LEVELS))
        table.append(dict({'truth': truth, 'wheels': int(mask.sum())},
                          **{name: int(c) for name, c in zip(LEVELS, counts)}))
    return {'warn': warn, 'error': error, 'levels': list(LEVELS), 'rows': table}


# -- text ----------------------------------------------------------------------

def length_interval(row: Dict[str, Any]) -> str:
    """Return a flat-length bin of a summary as the interval it is, e.g. ``(0, 20]``."""
    if row['high_mm'] is None:
        return f"> {row['low_mm']:g}"
    return f"({row['low_mm']:g}, {row['high_mm']:g}]"


def speed_interval(row: Dict[str, Any]) -> str:
    """Return a speed band of a summary as the interval it is, e.g. ``[40, 70)``."""
    low, high = row['low_kmh'], row['high_kmh']
    if low is None:
        return f'< {high:g}'
    if high is None:
        return f'> {low:g}'
    return f"[{low:g}, {high:g}{']' if high == SPEED_EDGES_KMH[-1] else ')'}"


def _percent(value: Optional[float]) -> str:
    return '-' if value is None else f'{100 * value:.1f} %'


def _count(value: Optional[int]) -> str:
    return '-' if value is None else str(value)


def threshold_text(summary: Dict[str, Any]) -> str:
    """Return the threshold of ``summary`` in words."""
    if summary['sound'] == 0:
        return 'none (no sound wheel: no false-alarm rate to hold)'
    if summary['threshold'] is None:
        return 'above every score (no wheel alarms)'
    return f"score >= {summary['threshold']:.6g}"


def summary_lines(summary: Dict[str, Any]) -> List[str]:
    """Return the text table of a :func:`score_table` summary, a line each."""
    s = summary
    auc = '- (one class only)' if s['roc_auc'] is None else f"{s['roc_auc']:.4f}"
    rows = [('wheels', f"{s['wheels']} ({s['flatted']} flatted, {s['sound']} sound)"),
            ('ROC AUC', auc),
            ('false-alarm rate', f"{100 * s['false_alarm_rate']:g} % of the sound wheels "
                                 'at most'),
            ('threshold', threshold_text(s)),
            ('false alarms', f"{_count(s['false_alarms'])} of {s['sound']} sound wheels "
                             f"({_percent(s['achieved_false_alarm_rate'])})"),
            ('detection rate', f"{_percent(s['detection_rate'])} ({_count(s['detected'])} "
                               f"of {s['flatted']} flatted wheels)")]
    lines = [f'{label:<24}{value}' for label, value in rows]
    lines += ['', f"{'flat length [mm]':<18}{'flatted':>8}{'detected':>10}{'rate':>9}"]
    for b in s['by_flat_length']:
        lines.append(f"{length_interval(b):<18}{b['wheels']:>8}{_count(b['detected']):>10}"
                     f"{_percent(b['detection_rate']):>9}")
    lines += ['', f"{'speed [km/h]':<18}{'flatted':>8}{'detected':>10}{'rate':>9}"
                  f"{'sound':>8}{'false alarms':>14}{'rate':>9}"]
    for b in s['by_speed']:
        lines.append(f"{speed_interval(b):<18}{b['flatted']:>8}{_count(b['detected']):>10}"
                     f"{_percent(b['detection_rate']):>9}{b['sound']:>8}"
                     f"{_count(b['false_alarms']):>14}{_percent(b['false_alarm_rate']):>9}")
    confusion = s.get('confusion')
    if confusion:
        lines += ['', f"alarm levels (OK below {confusion['warn']:g}, WARN from "
                      f"{confusion['warn']:g}, ERROR from {confusion['error']:g})",
                  f"{'truth [mm]':<18}{'wheels':>8}"
                  + ''.join(f'{name:>8}' for name in confusion['levels'])]
        intervals = {b['bin']: length_interval(b) for b in s['by_flat_length']}
        for row in confusion['rows']:
            truth = intervals.get(row['truth'], row['truth'])
            lines.append(f"{truth:<18}{row['wheels']:>8}"
                         + ''.join(f'{row[name]:>8}' for name in confusion['levels']))
    return lines


# -- figures -------------------------------------------------------------------

def _figure(n_cols: int, title: str):
    fig = Figure(figsize=(5.0 * n_cols, 4.6), layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    return fig, fig.subplots(1, n_cols, squeeze=False)[0]


def _roc_panel(ax, fpr, tpr, summary, limit: float) -> None:
    ax.plot(fpr, tpr, '-', color='C0', label=f"detector, AUC = {summary['roc_auc']:.4f}")
    ax.plot([0, 1], [0, 1], ':', color='0.6', label='chance, AUC = 0.5')
    ax.axvline(summary['false_alarm_rate'], color='C3', lw=0.8, ls='--')
    if summary['detection_rate'] is not None:
        ax.plot([summary['achieved_false_alarm_rate']], [summary['detection_rate']], 'o',
                color='C3', label=f"at {100 * summary['false_alarm_rate']:g} % false alarms: "
                                  f"{_percent(summary['detection_rate'])} detected")
    ax.set_xlim(-0.02 * limit, limit)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel('false-alarm rate (sound wheels alarmed)')
    ax.set_ylabel('detection rate (flatted wheels alarmed)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)


def _roc_figure(matched: pd.DataFrame, summary: Dict[str, Any], path: str) -> None:
    counts = f"{summary['flatted']} flatted, {summary['sound']} sound wheels"
    fig, axes = _figure(2, f'ROC curve ({counts})')
    if summary['roc_auc'] is None:
        for ax in axes:
            ax.text(0.5, 0.5, 'no ROC curve: the wheels are of one class only',
                    ha='center', va='center', transform=ax.transAxes)
    else:
        fpr, tpr, _ = roc_curve(matched['flatted'].to_numpy(dtype=bool),
                                matched['score'].to_numpy(dtype=float),
                                drop_intermediate=False)
        _roc_panel(axes[0], fpr, tpr, summary, 1.0)
        _roc_panel(axes[1], fpr, tpr, summary, min(1.0, 5 * summary['false_alarm_rate']))
        axes[0].set_title('whole curve')
        axes[1].set_title('low false-alarm rates')
    fig.savefig(path, dpi=DPI)


def _bars(ax, rows: List[Dict[str, Any]], label, count: str, xlabel: str) -> None:
    x = np.arange(len(rows))
    rates = [r['detection_rate'] for r in rows]
    ax.bar(x, [0.0 if v is None else v for v in rates], color='C0', width=0.7)
    for k, r in enumerate(rows):
        text = ('no wheel' if r[count] == 0 else
                f"{_count(r['detected'])}/{r[count]}")
        ax.text(k, (rates[k] or 0.0) + 0.02, text, ha='center', va='bottom', fontsize=8)
    ax.set_xticks(x, [label(r) for r in rows])
    ax.set_ylim(0, 1.12)
    ax.set_xlabel(xlabel)
    ax.set_ylabel('detection rate')
    ax.grid(True, axis='y', alpha=0.3)


def _detection_figure(summary: Dict[str, Any], path: str) -> None:
    fig, axes = _figure(2, f"detection rate at {100 * summary['false_alarm_rate']:g} % false "
                           f'alarms, threshold {threshold_text(summary)}\n(detected/flatted '
                           'wheels above each bar)')
    _bars(axes[0], summary['by_flat_length'], length_interval, 'wheels', 'flat length [mm]')
    _bars(axes[1], summary['by_speed'], speed_interval, 'flatted', 'speed [km/h]')
    fig.savefig(path, dpi=DPI)


def write_figures(matched: pd.DataFrame, summary: Dict[str, Any], out_dir: str) -> List[str]:
    """Draw :data:`FIGURES` of the matched wheels and their summary into ``out_dir``.

    ``roc.png``: the ROC curve with the AUC, the false-alarm rate and the
    point at its threshold, whole and zoomed on low rates;
    ``detection_rate.png``: the detection rate per flat-length bin and per
    speed band with the counts.  Returns the names written.
    """
    _roc_figure(matched, summary, os.path.join(out_dir, FIG_ROC))
    _detection_figure(summary, os.path.join(out_dir, FIG_DETECTION))
    return list(FIGURES)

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

"""``wheelflat-sim score DIR DETECTIONS.csv``: a wheel-flat detector against the truth.

The numbers are :mod:`wheelflat_ros.analysis.scoring`'s (docs/BENCHMARK.md):
the detections are matched to the wheels of one split of the dataset DIR,
scored, and printed as a text table or, with ``--json``, as the JSON
object.  With ``--out OUTDIR`` the same JSON (``score.json``) and the
figures ``roc.png`` and ``detection_rate.png`` are written into OUTDIR,
staged (:func:`write_staged`).  Every input is checked before anything is
written: bad input is one line and exit status 2, OUTDIR left as it was.
"""

import json
import math
import os
from typing import Optional, Tuple

from .. import schema
from .common import check_out_dir, CommandError, UsageError, write_staged

#: The file of OUTDIR that holds the numbers.
SCORE_FILE = 'score.json'
THRESHOLDS_ALLOWED = 'allowed WARN,ERROR: two numbers of kN > 0, WARN below ERROR'
#: What ``--thresholds`` given without a value stands for: :func:`default_thresholds`.
SITE_THRESHOLDS = object()


def parse_false_alarm_rate(text: str) -> float:
    """Return ``--false-alarm-rate``, a number in (0, 1), or raise UsageError."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise UsageError(f'--false-alarm-rate: got {text!r}, allowed a number between 0 and 1 '
                         '(exclusive), e.g. 0.01 for 1 %')
    return value


def default_thresholds() -> Tuple[float, float]:
    """Return the site's alarm thresholds: the schema's report_warn_kn and report_error_kn."""
    values = schema.defaults()
    return float(values['report_warn_kn']), float(values['report_error_kn'])


def parse_thresholds(text) -> Optional[Tuple[float, float]]:
    """Return ``--thresholds`` as (warn, error) kN; None if not given.

    The option given without a value is :func:`default_thresholds`.
    Raises UsageError for anything but two numbers > 0 with WARN < ERROR.
    """
    if text is None:
        return None
    if text is SITE_THRESHOLDS:
        return default_thresholds()
    parts = text.split(',')
    values = []
    for part in parts:
        try:
            values.append(float(part))
        except ValueError:
            values.append(math.nan)
    if (len(values) != 2 or not all(math.isfinite(v) and v > 0 for v in values)
            or values[0] >= values[1]):
        raise UsageError(f'--thresholds: got {text!r}, {THRESHOLDS_ALLOWED}')
    return values[0], values[1]


def score_command(args) -> int:
    """``wheelflat-sim score``: check everything, score, print; with --out write OUTDIR."""
    rate = parse_false_alarm_rate(args.false_alarm_rate)
    thresholds = parse_thresholds(args.thresholds)
    out = check_out_dir(args.out) if args.out is not None else None
    # pandas, scikit-learn and matplotlib load only when a score is due
    from ..analysis import scoring
    try:
        wheels = scoring.read_wheels(args.dataset)
        detections = scoring.read_detections(args.detections)
        matched = scoring.match(wheels, detections, args.split)
        numbers = scoring.score_table(matched, rate, thresholds)
    except scoring.ScoringError as exc:
        raise UsageError(str(exc)) from None
    summary = dict({'dataset': args.dataset, 'detections': args.detections,
                    'split': args.split}, **numbers)
    text = json.dumps(summary, indent=2, allow_nan=False)
    names = []
    if out is not None:
        def write(tmp):
            with open(os.path.join(tmp, SCORE_FILE), 'w', encoding='utf-8') as stream:
                stream.write(text + '\n')
            return [SCORE_FILE] + scoring.write_figures(matched, summary, tmp)
        try:
            names = write_staged(out, write)
        except OSError as exc:
            raise CommandError(f'--out {args.out!r}: cannot write the scores: '
                               f'{exc.strerror or exc}') from None
    if args.json:
        print(text)
        return 0
    print(f"{'dataset':<24}{args.dataset}, split {args.split}")
    print(f"{'detections':<24}{args.detections}")
    print('\n'.join(scoring.summary_lines(summary)))
    if names:
        print(f"\n{'written':<24}{os.path.join(args.out, '')}: {', '.join(names)}")
    return 0


def add_score(subparsers) -> None:
    """Register ``score``."""
    warn, error = default_thresholds()
    p = subparsers.add_parser(
        'score', help="score a wheel-flat detector's detections against a dataset's truth",
        description='Score the detections of a wheel-flat detector (a CSV with the columns '
                    'train, car, axle, score; higher score: more likely flatted) against '
                    'the ground truth of the dataset directory DIR (DIR/wheels.parquet): '
                    'the ROC AUC, the threshold at a false-alarm rate, and the detection '
                    'rate overall, per flat length and per speed band (docs/BENCHMARK.md).')
    p.add_argument('dataset', metavar='DIR', help='the dataset directory (holds wheels.parquet)')
    p.add_argument('detections', metavar='DETECTIONS.csv',
                   help='the detections: one row per wheel of the split')
    p.add_argument('--split', choices=('test', 'train', 'all'), default='test',
                   help="the dataset's wheels scored (default test); every one needs a "
                        'detection, and no other wheel may have one')
    p.add_argument('--false-alarm-rate', metavar='R', default='0.01',
                   help='the largest fraction of sound wheels that may alarm at the '
                        'threshold, in (0, 1) (default 0.01)')
    p.add_argument('--thresholds', metavar='WARN,ERROR', nargs='?', const=SITE_THRESHOLDS,
                   help='add the confusion table of the alarm levels for a score that is a '
                        'peak wheel load in kN: OK below WARN, WARN from WARN, ERROR from '
                        f"ERROR; given alone, the site's {warn:g},{error:g} "
                        '(report_warn_kn, report_error_kn); without this option no table')
    p.add_argument('--json', action='store_true', help='print the numbers as one JSON object')
    p.add_argument('--out', metavar='OUTDIR',
                   help=f'also write {SCORE_FILE}, roc.png and detection_rate.png into OUTDIR')
    p.set_defaults(handler=score_command)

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

"""``wheelflat-sim detect``: a baseline detector's scores of every wheel of a dataset.

Runs one of :data:`wheelflat_ros.benchmark.detectors.DETECTORS` on the
dataset in DIR and writes its detections CSV (``train,car,axle,score``,
the format ``wheelflat-sim score`` reads).  Bad input is one line, exit
status 2; the CSV is written whole or not at all.
"""

import os

from .common import CommandError, parse_count, UsageError


def detect_command(args) -> int:
    """``wheelflat-sim detect``: validate, score every wheel, write the CSV."""
    from ..analysis.scoring import read_wheels, ScoringError
    from ..benchmark.detectors import detect
    from ..sweep.store import staged_file
    workers = parse_count('--workers', args.workers, 1, default=os.cpu_count() or 1)
    try:
        wheels = read_wheels(args.dir)
    except ScoringError as exc:
        raise UsageError(str(exc)) from None
    out = os.path.abspath(args.out)
    if os.path.isdir(out):
        raise UsageError(f'--out {args.out!r}: is a directory, allowed a file to write')
    if not os.path.isdir(os.path.dirname(out)):
        raise UsageError(f'--out {args.out!r}: its directory does not exist')
    try:
        table = detect(args.dir, args.detector, wheels, workers)
    except (OSError, ValueError) as exc:
        raise CommandError(f'--detector {args.detector}: {" ".join(str(exc).split())}') \
            from None
    table = table.sort_values(['train', 'car', 'axle'])
    staged_file(out, lambda tmp: table.to_csv(tmp, index=False, float_format='%.9g'))
    print(f"{'detector':<24}{args.detector}")
    print(f"{'wheels':<24}{len(table)} of {table['train'].nunique()} trains")
    print(f"{'written':<24}{args.out}")
    return 0


def add_detect(subparsers) -> None:
    """Register ``detect``."""
    from ..benchmark.detectors import DETECTORS
    p = subparsers.add_parser(
        'detect', help="a baseline detector's score of every wheel of a dataset",
        description="Run a baseline detector on the dataset in DIR (wheelflat-sim dataset) "
                    'and write its detections CSV (train,car,axle,score; higher = more '
                    "likely flatted) for wheelflat-sim score.  wild: the site's impact load "
                    'detector (its peak wheel load, kN); wild-inertia: the same with the '
                    "rail's inertia from the accelerometers; accel-outlier: rail-acceleration "
                    'features per wheel, their Mahalanobis distance from the sound wheels '
                    'of the training split (docs/BENCHMARK.md).')
    p.add_argument('dir', metavar='DIR', help='the dataset directory')
    p.add_argument('--detector', choices=DETECTORS, required=True, help='the detector')
    p.add_argument('--out', metavar='FILE', required=True, help='the detections CSV to write')
    p.add_argument('--workers', metavar='N',
                   help='processes reading the bags (default: the cores)')
    p.set_defaults(handler=detect_command)

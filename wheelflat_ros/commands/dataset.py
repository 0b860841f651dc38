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

"""``wheelflat-sim dataset``: the detector benchmark's labelled trains, on the sweep's engine.

Draws the trains of a preset (:mod:`wheelflat_ros.benchmark.presets`),
writes their train files, runs each as one case (:mod:`.sweep`'s engine:
this process, a LocalCluster or a scheduler) with its bag, and rebuilds
``trains.parquet`` and ``wheels.parquet`` (:mod:`wheelflat_ros.benchmark.dataset`).
Bad input is one line and exit status 2 with nothing written; a rerun of
the same command resumes (the finished trains are skipped), one with more
``--trains`` extends the dataset; failed trains are recorded and counted
(exit status 1); SIGINT or SIGTERM cancels what has not run, rebuilds the
tables and exits with 130 or 143.
"""

import os
import time

from .common import check_out_dir, CommandError, parse_count, UsageError
from .place import StopSignals
from .sweep import engine_of, EXIT_INTERRUPTED, lock_dir, run_on_engine, say
from ..schema import ParameterError
from ..sweep import store


def dataset_command(args) -> int:
    """``wheelflat-sim dataset``: validate, draw, run the missing trains, rebuild the tables."""
    with StopSignals(interrupt=True) as stop:
        status = _dataset(args)
    return stop.status if status == EXIT_INTERRUPTED and stop.received else status


def _dataset(args) -> int:
    from ..benchmark import dataset as ds
    from ..benchmark.presets import PRESETS
    preset = PRESETS[args.preset]
    count = parse_count('--trains', args.trains, 1, default=preset.trains)
    seed = parse_count('--seed', args.seed, 0, default=1)
    out = check_out_dir(args.out)
    try:
        trains = ds.plan(out, preset, seed, count)
    except ParameterError as exc:
        raise UsageError(f'--preset {preset.name} --seed {seed}: a drawn train is refused: '
                         f'{exc}') from None
    spec = ds.describe(preset, seed, count)

    def check():
        try:
            ds.check_existing(out, spec)
        except ds.DatasetError as exc:
            raise UsageError(f'--out {args.out!r}: {exc}') from None

    engine = engine_of(args)
    made = not os.path.isdir(out)
    lock = lock_dir(out, args.out, check)
    try:
        return _run(args, out, spec, trains, preset, seed, engine)
    finally:
        lock.__exit__(None, None, None)
        if made and not os.path.exists(os.path.join(out, ds.SPEC)):   # nothing written
            try:
                os.rmdir(out)
            except OSError:
                pass


def _run(args, out, spec, trains, preset, seed, engine) -> int:
    from ..benchmark import dataset as ds
    where = store.SweepDir(out)
    began = time.perf_counter()
    done = where.finished()
    todo = [(out, t.case_id, t.params, 1, True, True) for t in trains if t.case_id not in done]

    def prepare():
        ds.write_spec(out, spec)
        ds.write_train_files(out, trains, preset, seed)
        os.makedirs(where.cases, exist_ok=True)
        where.clean()
        print(f"{'trains':<24}{len(trains)} ({preset.name}, seed {seed}): {len(todo)} to run, "
              f'{len(trains) - len(todo)} finished before, on {engine.description}')

    counts, interrupted = run_on_engine(args, engine, todo, prepare, 'train', 'dataset')
    where.clean()
    try:
        train_table, wheel_table = ds.write_tables(out, trains)
    except OSError as exc:
        raise CommandError(f'--out {args.out!r}: cannot write the tables: '
                           f'{exc.strerror or exc}') from None
    wall = time.perf_counter() - began
    rows = train_table.to_pylist()
    failed = sum(1 for r in rows if r['status'] == 'failed')
    wheels = wheel_table.to_pylist()
    flatted = sum(1 for w in wheels if (w.get('flat_length_mm') or 0.0) > 0.0)
    print(f"{'trains run':<24}{counts['ok'] + counts['failed']} ({counts['ok']} ok, "
          f"{counts['failed']} failed)" + (f", {counts['lost']} lost (rerun to retry)"
                                           if counts['lost'] else ''))
    print(f"{'wheels':<24}{len(wheels)}: {flatted} flatted, {len(wheels) - flatted} sound; "
          f"{sum(1 for r in rows if r['split'] == 'test')} of {len(rows)} trains in the test "
          'split')
    print(f"{'wall time':<24}{wall:.2f} s")
    print(f"{'written':<24}{os.path.join(args.out, '')}: {ds.TRAIN_TABLE}, {ds.WHEEL_TABLE} "
          '(and .csv), trains/, cases/')
    if interrupted:
        say(f'interrupted: {len(rows)} of {len(trains)} trains finished; rerun the same command '
            'to resume')
        return EXIT_INTERRUPTED
    if failed or counts['lost']:
        raise CommandError(f'{failed + counts["lost"]} of {len(trains)} trains failed: {failed} '
                           f'with their error.txt in '
                           f'{os.path.join(args.out, store.CASES, "<case_id>", "")} (remove '
                           'such a directory to retry the train)')
    return 0


def add_dataset(subparsers) -> None:
    """Register ``dataset``."""
    from ..benchmark.presets import PRESETS
    p = subparsers.add_parser(
        'dataset', help="the detector benchmark's dataset: labelled trains with their bags",
        description='Draw the trains of a preset (speeds, loads, flats, track classes, '
                    'sensors; docs/BENCHMARK.md), run each with its bag (zstd MCAP) on '
                    'the Dask engine of `sweep`, and write DIR/trains.parquet and '
                    'DIR/wheels.parquet (one row per wheel: its labels, the site report, '
                    'the train/test split).  A rerun resumes; more --trains extend it.')
    p.add_argument('--out', metavar='DIR', required=True, help='the dataset directory')
    p.add_argument('--preset', choices=sorted(PRESETS), default='small',
                   help='the distributions and size (default small: a few trains, minutes)')
    p.add_argument('--trains', metavar='N', help="trains to draw (default: the preset's)")
    p.add_argument('--seed', metavar='S', help='seed of every draw (default 1)')
    where = p.add_mutually_exclusive_group()
    where.add_argument('--workers', metavar='N',
                       help='worker processes of the embedded LocalCluster (default: the '
                            'cores; 0: run the trains in this process, without Dask)')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on the Dask scheduler at ADDRESS (tcp://HOST:PORT)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(handler=dataset_command)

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

"""``wheelflat-sim sweep``: every combination of a grid, on Dask, into one directory.

Everything is checked before a case runs: the grid and the base parameters
(:mod:`wheelflat_ros.sweep.grid`, every combination resolved), the output
directory, and, if DIR already holds a sweep, that it is this one (then the
finished cases are skipped: a rerun resumes).  Bad input is one line and
exit status 2 with nothing written.  Failed cases are recorded and counted
(exit status 1); SIGINT or SIGTERM cancels what has not run, rebuilds the
table from what finished and exits with 130 or 143.  The table is rebuilt
from the case directories at the end of every run.
"""

import os
import re
import sys
import time

from .. import schema
from ..schema import ParameterError
from ..sweep import grid as grids
from ..sweep import store, table as tables
from ..sweep.engine import CONNECT_TIMEOUT_S, DaskEngine, EngineError, SerialEngine, warm_kernels
from .common import (add_parameter_options, check_out_dir, CommandError, OUT_ALLOWED,
                     parse_count, PROG, read_params, UsageError)
from .place import StopSignals

EXIT_INTERRUPTED = 130


#: What a sweep may find in DIR besides a sweep: its own lock and staged sweep.yaml.
_OWN = re.compile(r'\.lock|\.sweep\.yaml\..*\.tmp')


def _check_dir(out: str, path: str, spec) -> store.SweepDir:
    """Return the sweep directory, or raise UsageError if DIR holds something else.

    DIR holds nothing, this sweep, or a sweep whose grid this one contains.
    """
    where = store.SweepDir(out)
    if not os.path.isdir(out):
        return where
    try:
        existing = where.read_spec()
    except (OSError, ValueError) as exc:
        raise UsageError(f'--out {path!r}: cannot read its {store.SPEC}: {exc}') from None
    if existing is None:
        if [n for n in os.listdir(out) if not _OWN.fullmatch(n)]:
            raise UsageError(f'--out {path!r}: exists, is not empty and holds no sweep '
                             f'(no {store.SPEC}); choose a new or empty directory')
        return where
    why = store.differs(spec, existing)
    if why is not None:
        raise UsageError(f'--out {path!r}: holds a different sweep ({store.SPEC}: {why}); '
                         'rerun its own command to resume it, or a grid that contains its '
                         'grid to extend it, or choose a new DIR')
    return where


def lock_dir(out: str, path: str, check) -> store.SweepLock:
    """Take DIR's lock (making DIR), ``check()`` before and again under it; or raise UsageError.

    ``check`` raises UsageError for a DIR that cannot take this run; under
    the lock it sees what another run left before it let go.
    """
    check()                               # refused before anything is made
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise UsageError(f'--out {path!r}: cannot make it ({exc.strerror or exc}), '
                         f'{OUT_ALLOWED}') from None
    lock = store.SweepLock(out)
    try:
        lock.__enter__()
    except store.Busy as exc:
        raise UsageError(f'{path}: {exc}') from None
    except OSError as exc:
        raise UsageError(f'--out {path!r}: cannot lock it ({exc.strerror or exc}), '
                         f'{OUT_ALLOWED}') from None
    try:
        check()
    except BaseException:
        lock.__exit__(None, None, None)
        raise
    return lock


def engine_of(args):
    """Return the engine of --workers N (0: this process) or --scheduler ADDRESS."""
    if args.scheduler:
        return DaskEngine(address=args.scheduler, timeout_s=CONNECT_TIMEOUT_S)
    workers = parse_count('--workers', args.workers, 0, default=os.cpu_count() or 1)
    return SerialEngine() if workers == 0 else DaskEngine(workers=workers)


def sweep_command(args) -> int:
    """``wheelflat-sim sweep``: validate, run the missing cases, rebuild the table.

    SIGINT and SIGTERM interrupt it (handlers of its own, so also where the
    process was started with SIGINT ignored): the cases not done are
    cancelled, the table is rebuilt, and the status is 130 or 143.
    """
    with StopSignals(interrupt=True) as stop:
        status = _sweep(args)
    return stop.status if status == EXIT_INTERRUPTED and stop.received else status


def _sweep(args) -> int:
    passages = parse_count('--passages', args.passages, 1, default=1)
    try:
        values = read_params(args.params, args.set or [])
        grid = grids.parse_grid(args.grid or [])
        cases = grids.expand(grid, values)
        grids.check_files(grid, cases)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    out = check_out_dir(args.out)
    ids = [store.case_id(p, passages) for p in cases]
    if len(set(ids)) != len(ids):
        raise UsageError('--grid: two combinations give the same parameters')
    try:
        base = schema.resolve(values)
    except ParameterError:              # what the fixed values need, the grid gives
        base = cases[0]
    fixed = {k: v for k, v in store.base_of(base).items() if k not in grid}
    spec = store.describe(grid, fixed, passages, args.bags, len(cases))
    engine = engine_of(args)
    made = not os.path.isdir(out)
    lock = lock_dir(out, args.out, lambda: _check_dir(out, args.out, spec))
    try:
        return _run(args, out, spec, grid, list(zip(ids, cases)), passages, engine)
    finally:
        lock.__exit__(None, None, None)
        if made:                            # nothing written: DIR goes again
            try:
                os.rmdir(out)
            except OSError:
                pass


def say(text: str) -> None:
    """Print one line of the command's own on stderr."""
    print(f'{PROG}: {text}', file=sys.stderr)


def run_on_engine(args, engine, todo, prepare, unit: str, desc: str):
    """Run the tasks ``todo`` on ``engine`` with a progress bar; return (counts, interrupted).

    ``prepare()`` runs once the engine is up (the directory's files, the
    first line of output).  The kernels are compiled here first when the
    workers are local.  ``args``: ``scheduler`` and ``quiet``.  A case
    lost by the engine is said on stderr; SIGINT or SIGTERM (as
    KeyboardInterrupt) cancels what has not run.
    """
    quiet = args.quiet or not getattr(sys.stderr, 'isatty', lambda: False)()
    if todo and not args.scheduler:
        warm_kernels(todo[0][2], say)       # compile here once, before the workers start
    try:
        engine.__enter__()
    except EngineError as exc:
        if args.scheduler:
            raise UsageError(f'--scheduler {args.scheduler!r}: cannot connect within '
                             f'{CONNECT_TIMEOUT_S:g} s: {exc}') from None
        raise CommandError(f'cannot start the Dask LocalCluster: {exc}') from None
    counts = {'ok': 0, 'failed': 0, 'lost': 0, 'existed': 0}
    interrupted = False
    try:
        prepare()
        sys.stdout.flush()
        if todo and args.scheduler and engine.idle():
            say(f'the scheduler at {args.scheduler} has no worker yet; the cases wait for one '
                '(start `dask worker ADDRESS`)')
        from tqdm import tqdm
        bar = tqdm(total=len(todo), unit=unit, desc=desc, file=sys.stderr,
                   disable=quiet, dynamic_ncols=True)
        try:
            for result in engine.run(todo):
                counts[result['status']] = counts.get(result['status'], 0) + 1
                if result['status'] == 'lost':
                    bar.write(f"{PROG}: case {result['case_id']} lost: {result['error']}",
                              file=sys.stderr)
                bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
            engine.cancel()
        finally:
            bar.close()
    finally:
        try:
            engine.__exit__(None, None, None)
        except KeyboardInterrupt:
            interrupted = True
    return counts, interrupted


def _run(args, out, spec, grid, cases, passages, engine) -> int:
    """Run the cases not finished in DIR (locked), rebuild the table; return the status."""
    where = store.SweepDir(out)
    began = time.perf_counter()
    done = where.finished()
    todo = [(out, cid, params, passages, args.bags) for cid, params in cases if cid not in done]
    skipped = len(cases) - len(todo)

    def prepare():
        where.create(spec)
        where.clean()
        print(f"{'cases':<24}{len(cases)}: {len(todo)} to run, {skipped} skipped "
              f'(finished before), on {engine.description}')

    counts, interrupted = run_on_engine(args, engine, todo, prepare, 'case', 'sweep')
    # an interrupt can land between a case's temporary directory and its
    # rename (or before the case's own clean-up): nothing is writing now
    where.clean()
    try:
        table = tables.write_table(out, list(grid))
    except OSError as exc:
        raise CommandError(f'--out {args.out!r}: cannot write the table: '
                           f'{exc.strerror or exc}') from None
    wall = time.perf_counter() - began
    finished = len(where.finished())
    # a worker may finish its case after an interrupt, its result never reported here
    late = max(0, finished - skipped - counts['ok'] - counts['failed']) if interrupted else 0
    ran = counts['ok'] + counts['failed'] + late
    rate = 60.0 * ran / wall if wall > 0 else 0.0
    print(f"{'cases run':<24}{ran} ({counts['ok']} ok, {counts['failed']} failed"
          + (f', {late} finished as the workers stopped' if late else '') + f'), '
          f'{skipped} skipped' + (f", {counts['lost']} lost (rerun to retry)"
                                  if counts['lost'] else ''))
    print(f"{'wall time':<24}{wall:.2f} s, {rate:.1f} cases per minute")
    print(f"{'written':<24}{os.path.join(args.out, '')}: {store.TABLE}, {store.CSV} "
          f'({table.num_rows} rows), {store.WHEELS}, {store.WHEELS_CSV}, {tables.BY_NAME}/')
    if interrupted:
        say(f'interrupted: {finished} of {len(cases)} cases finished, {len(cases) - finished} '
            'not run; rerun the same command to resume')
        return EXIT_INTERRUPTED
    failed = tables.failed_cases(table)
    if failed or counts['lost']:
        lost = f', {counts["lost"]} lost (rerun to retry)' if counts['lost'] else ''
        raise CommandError(f'{failed + counts["lost"]} of {len(cases)} cases failed: '
                           f'{failed} with their error.txt in '
                           f'{os.path.join(args.out, store.CASES, "<case_id>", "")} (remove '
                           f'such a directory to retry the case){lost}')
    return 0


def add_sweep(subparsers) -> None:
    """Register ``sweep``."""
    p = subparsers.add_parser(
        'sweep', help='run every combination of a parameter grid on Dask into one directory',
        description='Run every combination of the --grid values as one case (its '
                    'summary.json as `run` writes it, with --bags its bag) on a Dask '
                    'LocalCluster or at a Dask scheduler, into DIR, with the table of all '
                    'cases DIR/cases.parquet and DIR/cases.csv.  A rerun of the same '
                    'command skips the finished cases.')
    p.add_argument('--grid', metavar='NAME=VALUES', action='append',
                   help='a swept parameter: NAME=V1,V2,... or NAME=START:STOP:STEP '
                        '(inclusive; repeatable, every combination is a case)')
    add_parameter_options(p)
    p.add_argument('--passages', metavar='K', help='passages per case (default 1)')
    p.add_argument('--bags', action='store_true',
                   help='also write each case as a rosbag2 bag (as `record`)')
    p.add_argument('--out', metavar='DIR', required=True, help='the sweep directory')
    where = p.add_mutually_exclusive_group()
    where.add_argument('--workers', metavar='N',
                       help='worker processes of the embedded LocalCluster (default: the '
                            'cores; 0: run the cases in this process, without Dask)')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on the Dask scheduler at ADDRESS (tcp://HOST:PORT)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(handler=sweep_command)

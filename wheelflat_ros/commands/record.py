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

"""``wheelflat-sim record`` and ``wheelflat-sim bag-info``.

``record`` runs the node's passages offline and writes them as a rosbag2 bag
(:mod:`wheelflat_ros.bags.writer`) into DIR, with the run's params.yaml
beside the bag files.  The bag grows in DIR chunk by chunk (each flushed to
disk) and gets its metadata.yaml when it is closed (:mod:`.place`):

* a run that fails (the solver, a full disk) removes what it wrote, and a
  bag that ``--force`` replaced comes back: no half-written bag is left;
* SIGINT or SIGTERM stop it after the chunk in hand; the bag is closed,
  holds everything recorded until then, says ``wheelflat_ros.complete:
  'false'`` in its custom_data, and the exit status is 130 or 143;
* SIGKILL leaves the chunks flushed so far (it loses at most the chunk in
  hand, 0.1 s of simulated time at the default step) and no metadata.yaml;
  ``bag-info`` and :func:`wheelflat_ros.bags.read` read such a bag from its
  storage file, ``ros2 bag reindex`` restores its metadata.yaml.
"""

import os
import sys
import time

from ..bags.writer import STORAGES
from .common import (add_parameter_options, check_out_dir, CommandError, params_yaml,
                     parse_count, parse_duration, PROG, resolve_params, UsageError)
from .place import BagPlace, StopSignals


def record_command(args) -> int:
    """``wheelflat-sim record``: validate, run the passages, write the bag into DIR."""
    params = resolve_params(args.params, args.set or [])
    if args.compress and args.storage != 'mcap':
        raise UsageError(f"--compress: compresses the mcap storage's chunks, not "
                         f'{args.storage}; allowed with --storage mcap')
    passages = parse_count('--passages', args.passages, 1)
    duration = parse_duration(args.duration)
    out = check_out_dir(args.out)
    place = BagPlace(out, args.out, args.force)
    from tqdm import tqdm

    from ..bags.record import passage_chunks, record_plan, total_steps
    from ..bags.writer import BagWriter
    from ..solver.simulation import Simulation, SolverError
    from ..topics.catalogue import topic_set

    if params['vehicle_model'] == 'train':      # a day at the site: trains, quiet track
        from ..compute.day import TrainDay
        sim = TrainDay(params)
        steps = sim.total_steps(passages, duration)

        def chunks():
            return sim.chunks(plan, trains=passages, duration_s=duration)
    else:
        sim = Simulation(params)
        steps = total_steps(sim, passages, duration)

        def chunks():
            return passage_chunks(sim, plan, passages=passages, duration_s=duration)
    plan = record_plan(sim.params)
    if steps < 1:
        raise UsageError(f'the recording would have no time step of {params["time_step_s"]:g} '
                         's (check --duration, start_position_m and end_position_m)')
    quiet = args.quiet or not getattr(sys.stderr, 'isatty', lambda: False)()
    progress = _Progress()
    bar = tqdm(total=steps, unit='step', desc='record', file=sys.stderr, disable=quiet,
               leave=False, dynamic_ncols=True)
    writer = None
    try:
        with StopSignals() as stop:
            place.prepare()
            writer = BagWriter(out, plan, topic_set(sim.params), storage=args.storage,
                               compress=args.compress,
                               publish_clock=sim.params['publish_clock'])
            with open(os.path.join(out, 'params.yaml'), 'w', encoding='utf-8') as stream:
                stream.write(params_yaml(sim.params))
            for chunk in chunks():
                progress.add(chunk, writer)
                bar.update(chunk.steps)
                if stop.received:
                    break
            writer.set_custom_data('wheelflat_ros.complete',
                                   'false' if stop.received else 'true')
            if stop.received:
                writer.set_custom_data('wheelflat_ros.stopped_by', stop.name)
            progress.close(writer)
        place.keep()
    except SolverError as exc:
        _discard(writer, place)
        raise CommandError(f'the recording failed, no bag written: {exc}') from None
    except OSError as exc:
        _discard(writer, place)
        raise CommandError(f'--out {args.out!r}: cannot write the bag, none written: '
                           f'{exc.strerror or exc}') from None
    except BaseException:
        _discard(writer, place)
        raise
    finally:
        bar.close()
    progress.report(sim, writer, args, stop)
    if stop.received:
        print(f'{PROG}: {stop.name}: stopped early; the bag in {args.out!r} is closed '
              f'and holds the first {progress.simulated_s(sim):.4f} s', file=sys.stderr)
        return stop.status
    return 0


def _discard(writer, place) -> None:
    """Abort ``writer`` (no metadata) and remove the bag it started."""
    if writer is not None:
        try:
            writer.abort()
        except Exception:                     # already broken: removing it is what matters
            pass
    place.discard()


class _Progress:
    """What a recording has done: passages, messages, solver and writing time."""

    def __init__(self):
        self.began = time.perf_counter()
        self.solver_s = 0.0
        self.write_s = 0.0
        self.steps = 0
        self.messages = 0
        self.passages = 0

    def add(self, chunk, writer) -> None:
        """Write ``chunk`` and flush it, so that a killed recording keeps it."""
        self.solver_s += chunk.solver_wall_s
        began = time.perf_counter()
        self.messages += writer.write_chunk(chunk)
        writer.flush()
        self.write_s += time.perf_counter() - began
        self.steps += chunk.steps
        self.passages += int(chunk.final)

    def close(self, writer) -> None:
        """Close the bag (metadata.yaml, the MCAP summary)."""
        began = time.perf_counter()
        writer.close()
        self.write_s += time.perf_counter() - began

    def simulated_s(self, sim) -> float:
        """Return the simulated seconds recorded."""
        return self.steps * sim.integrator.dt

    def report(self, sim, writer, args, stop) -> None:
        """Print the summary of the recording."""
        wall = time.perf_counter() - self.began
        counts = ', '.join(f'{topic} {count}' for topic, count in writer.counts.items())
        print(f"{'passages':<24}{self.passages} ({self.simulated_s(sim):.4f} s simulated)")
        print(f"{'messages':<24}{self.messages}: {counts}")
        per = 1e6 * self.write_s / self.messages if self.messages else 0.0
        print(f"{'wall time':<24}{wall:.2f} s: solver {self.solver_s:.2f} s, writing "
              f'{self.write_s:.2f} s ({per:.1f} us per message)')
        state = f', stopped by {stop.name}' if stop.received else ''
        print(f"{'written':<24}{os.path.join(args.out, '')} ({args.storage}{state})")


def add_record(subparsers) -> None:
    """Register ``record``."""
    p = subparsers.add_parser(
        'record', help="run the node's passages offline and write them as a rosbag2 bag",
        description='Run the passages the node track_sim would run (same parameters, '
                    'sampling rule, flat angles and continuous stamps) as fast as the solver '
                    'goes, and write its topics and /clock as a ROS 2 Jazzy bag into DIR, '
                    'with params.yaml of the run.')
    add_parameter_options(p)
    length = p.add_mutually_exclusive_group()
    length.add_argument('--passages', metavar='N',
                        help='record N whole passages (default 1); under vehicle_model train '
                             'N trains, each with the quiet track after it')
    length.add_argument('--duration', metavar='S',
                        help='record S seconds of simulated time (passages one after another)')
    p.add_argument('--storage', choices=STORAGES, default='mcap',
                   help='storage plugin of the bag (default mcap, as Jazzy)')
    p.add_argument('--compress', action='store_true',
                   help='zstd-compress the MCAP chunks (some 9 times smaller; mcap storage only)')
    p.add_argument('--out', metavar='DIR', required=True, help='bag directory to write')
    p.add_argument('--force', action='store_true',
                   help='replace DIR if it holds a bag (never the working directory or a '
                        'parent of it, / or $HOME)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(handler=record_command)


def bag_info_command(args) -> int:
    """``wheelflat-sim bag-info``: print what the bag holds."""
    from ..bags.reader import BagError, format_info, info
    try:
        data = info(args.bag)
    except BagError as exc:
        raise UsageError(str(exc)) from None
    print(format_info(data))
    return 0


def add_bag_info(subparsers) -> None:
    """Register ``bag-info``."""
    p = subparsers.add_parser(
        'bag-info', help='print the topics, types, counts and duration of a bag',
        description='Print what a rosbag2 bag holds, laid out like `ros2 bag info`.')
    p.add_argument('bag', metavar='DIR', help='bag directory (with metadata.yaml)')
    p.set_defaults(handler=bag_info_command)

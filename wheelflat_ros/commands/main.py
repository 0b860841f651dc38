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

"""The offline command ``wheelflat-sim``: the model without ROS.

This module holds the parser (:data:`SUBCOMMANDS`, each subcommand
registered by its module in this package), :func:`main`, and the
subcommands ``run`` and ``params``.  ``wheelflat-sim run --out DIR`` runs
one passage as fast as the solver goes and writes summary.json,
params.yaml, timeseries.npz and the figures into DIR (docs/OUTPUTS.md);
``wheelflat-sim params`` prints the parameter schema.

Bad input ends with one line ``wheelflat-sim: error: ...`` on stderr and exit
status 2, a failed run with one such line and exit status 1; either way DIR
is left as it was.  Everything is validated before the run, and the run's
files are written into a temporary sibling of DIR and moved into DIR last.
"""

import argparse
import json
import math
import os
import sys
from typing import Any, Dict, List

from .. import __version__, schema
from ..schema import ParameterError
from . import (bench, dataset, detect, monitor, plot, profile, record, record_live, score,
               score_live, sweep, view)
from .common import (add_parameter_options, check_out_dir, CommandError, EXIT_USAGE,
                     OUT_ALLOWED, params_yaml, parse_duration, PROG, resolve_params, UsageError,
                     write_staged)
from .place import interrupted_by, SIGNAL_STATUS, sigterm_interrupts


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, printed by :func:`main`."""

    def error(self, message):
        raise UsageError(message)


# -- run ---------------------------------------------------------------------

def output_names(axles: int = 1) -> tuple:
    """Return the names of the files ``run`` writes into DIR (docs/OUTPUTS.md)."""
    from ..analysis.plots import figure_names
    from ..analysis.timeseries import FILE_NAME
    return ('summary.json', 'params.yaml', FILE_NAME, *figure_names(axles))


def check_out_names(out: str, path: str, names) -> None:
    """Raise UsageError if one of ``names`` is a directory in ``out``: no file can replace it."""
    taken = [n for n in names if os.path.isdir(os.path.join(out, n))
             and not os.path.islink(os.path.join(out, n))]
    if taken:
        raise UsageError(f'--out {path!r}: {taken[0]!r} in it is a directory, which the '
                         f'results cannot replace; {OUT_ALLOWED}')


def write_outputs(out: str, result, summary: Dict[str, Any]) -> list:
    """Write every output file of ``run`` into ``out`` (:func:`write_staged`)."""
    from ..analysis.plots import write_plots
    from ..analysis.timeseries import FILE_NAME, write_timeseries

    def write(tmp: str) -> List[str]:
        with open(os.path.join(tmp, 'summary.json'), 'w', encoding='utf-8') as stream:
            json.dump(summary, stream, indent=2, allow_nan=False)
            stream.write('\n')
        with open(os.path.join(tmp, 'params.yaml'), 'w', encoding='utf-8') as stream:
            stream.write(params_yaml(result.params))
        write_timeseries(result.record, os.path.join(tmp, FILE_NAME))
        write_plots(result.record, result.params, tmp)       # every axle's
        return sorted(os.listdir(tmp))
    return write_staged(out, write)


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def _which_impact(s: Dict[str, Any]) -> str:
    k = s.get('peak_sleeper_impact')
    return f' ({_ordinal(k)} impact)' if k else ''


def format_summary(s: Dict[str, Any]) -> str:
    """Return the human-readable summary of a run printed by ``run``."""
    losses = ', '.join(f'{a:.5f}-{b:.5f}' for a, b in s['contact_loss_intervals_s'])
    peak = s['peak_sleeper']
    rtf = s['sim_time_s'] / s['wall_time_s'] if s['wall_time_s'] > 0 else math.inf
    rows = [
        ('scenario', s['scenario']),
        ('flat depth', f"{s['flat_depth_mm']:.3f} mm"),
    ]
    if s.get('vehicle_model') == 'wagon':
        peaks = ', '.join(f"{a['axle']}: {a['peak_contact_force_kN']:.0f} kN" for a in s['axles'])
        rows.append(('vehicle', f"wagon, {len(s['axles'])} axles, peak contact force {peaks}; "
                                f"below axle {s['largest_impact_axle']}, "
                                'the largest'))
    rows += [
        ('static contact force', f"{s['static_contact_force_kN']:.2f} kN"),
        ('peak contact force', f"{s['peak_contact_force_kN']:.2f} kN at "
                               f"{s['t_peak_contact_force_s']:.5f} s"),
        (f"impacts ({len(s['impact_times_s'])})",
         ', '.join(f'{t:.5f} s ({f:.0f} kN)'
                   for t, f in zip(s['impact_times_s'], s['impact_forces_kN'])) or 'none'),
        (f"contact losses ({len(s['contact_loss_intervals_s'])})",
         losses + ' s' if losses else 'none'),
        ('hardest-hit sleeper', f"of the run: {peak}, {s['peak_pad_force_kN'][str(peak)]:.2f} kN "
                                f"at {s['t_peak_pad_force_s']:.5f} s{_which_impact(s)}"),
        ('hardest hit per impact', ', '.join(
            f"{_ordinal(k + 1)}: {hit['sleeper']} ({hit['pad_force_kN']:.0f} kN)"
            for k, hit in enumerate(s['impact_hardest_hit_sleepers'])) or 'no impact'),
        ('peak axlebox accel', f"{s['peak_axlebox_accel_mps2']:.1f} m/s^2 (m_bg2)"),
        ('peak car body accel', f"{s['peak_body_accel_mps2']:.3f} m/s^2 (m_bg4)"),
        ('wall time', f"{s['wall_time_s']:.2f} s for {s['sim_time_s']:.4f} s simulated "
                      f"({s['steps']} steps of {s['dt_s']:g} s, {s['n_dofs']} DOFs)"),
        ('real-time factor', f'{rtf:.2f} (simulated s per wall-clock s)'),
    ]
    for entry in s.get('site_report', []):
        rows.insert(-2, ('site report', entry['message']))
    return '\n'.join(f'{label:<24}{value}' for label, value in rows)


def run_command(args) -> int:
    """``wheelflat-sim run``: validate everything, run one passage, write DIR."""
    params = resolve_params(args.params, args.set or [])
    duration = parse_duration(args.duration)
    out = check_out_dir(args.out)
    from ..solver.record import check_record_size     # before the model is built
    steps = schema.passage_steps(params)
    if duration is not None:
        steps = min(steps, int(round(duration / params['time_step_s'])))
    check_record_size(params, steps)
    # The solver (numba) and matplotlib load only when a run is due.
    from tqdm import tqdm

    from ..analysis.summary import run_summary
    from ..solver.simulation import Simulation, SolverError

    sim = Simulation(params)
    check_out_names(out, args.out, output_names(sim.model.n_wheels))
    steps = sim.passage_steps()
    if duration is not None:
        steps = min(steps, int(round(duration / sim.integrator.dt)))
    if steps < 1:
        raise UsageError(f'the run would have no time step of {params["time_step_s"]:g} s '
                         '(check --duration, start_position_m and end_position_m)')
    quiet = args.quiet or not getattr(sys.stderr, 'isatty', lambda: False)()
    bar = tqdm(total=steps, unit='step', desc='passage', file=sys.stderr, disable=quiet,
               leave=False, dynamic_ncols=True)
    shown = [0]

    def progress(done, total):
        bar.update(done - shown[0])
        shown[0] = done

    try:
        result = sim.run(duration_s=duration, progress=progress)
    except SolverError as exc:
        raise CommandError(f'the run failed: {exc}') from None
    finally:
        bar.close()
    summary = run_summary(result)
    try:
        names = write_outputs(out, result, summary)
    except OSError as exc:
        raise CommandError(f'--out {args.out!r}: cannot write the results: '
                           f'{exc.strerror or exc}') from None
    print(format_summary(summary))
    print(f"{'written':<24}{os.path.join(args.out, '')}: {', '.join(names)}")
    return 0


def add_run(subparsers) -> None:
    """Register ``run``."""
    p = subparsers.add_parser(
        'run', help='run one passage and write its results into a directory',
        description='Run one passage of the wheel over the track (as fast as the solver '
                    'goes) and write summary.json, params.yaml, timeseries.npz and the '
                    'figures into DIR.')
    add_parameter_options(p)
    p.add_argument('--duration', metavar='S',
                   help='simulate only the first S seconds of the passage')
    p.add_argument('--out', metavar='DIR', required=True, help='output directory')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(handler=run_command)


# -- params ------------------------------------------------------------------

def params_command(args) -> int:
    """``wheelflat-sim params [NAME...] [--group GROUP]``: print the schema's rows."""
    chosen = None
    if args.names or args.group is not None:
        chosen = schema.select(args.names, args.group)
        if not chosen:
            raise UsageError(f'no parameter of group {args.group!r} has the names given: '
                             f"{', '.join(args.names)}")
    text = schema.to_markdown_table(chosen) if args.markdown else schema.to_yaml(chosen)
    sys.stdout.write(text)
    return 0


def add_params(subparsers) -> None:
    """Register ``params``."""
    p = subparsers.add_parser(
        'params', help='print the parameters with their defaults',
        description='Print the parameters with their defaults (every one, those named, or '
                    'those of a group): as a ROS parameters file for a copy of your own '
                    '(default) or as the table of docs/PARAMETERS.md.')
    p.add_argument('names', metavar='NAME', nargs='*', help='print only these parameters')
    p.add_argument('--group', metavar='GROUP',
                   help=f"print only this group's parameters: one of {', '.join(schema.GROUPS)}")
    form = p.add_mutually_exclusive_group()
    form.add_argument('--yaml', action='store_true', help='ROS parameters file (default)')
    form.add_argument('--markdown', action='store_true', help='Markdown table')
    p.set_defaults(handler=params_command)


# -- the subcommands -----------------------------------------------------------
# Each subcommand is one function that takes argparse's subparsers object,
# adds its parser and sets ``handler`` (parsed args -> exit status; raise
# CommandError or ParameterError for a one-line error).  A new subcommand is
# one more such function, here or in its own module of this package, added
# to this tuple.
SUBCOMMANDS = (add_run, add_params, profile.add_profile, bench.add_bench, record.add_record,
               record.add_bag_info, plot.add_plot, record_live.add_record_live,
               monitor.add_monitor, sweep.add_sweep, dataset.add_dataset, detect.add_detect,
               score.add_score, score_live.add_score_live, view.add_view)


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of ``wheelflat-sim`` with every subcommand."""
    parser = _Parser(prog=PROG, description='Wheel-flat vehicle-track model (Bogdevicius '
                     'et al. 2015) offline, without ROS.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for register in SUBCOMMANDS:
        register(subparsers)
    return parser


def main(argv=None) -> int:
    """Run ``wheelflat-sim`` with ``argv`` (default sys.argv[1:]); return the exit status.

    SIGINT and SIGTERM end a command alike (:func:`.place.sigterm_interrupts`):
    its clean-up runs, one line names the signal, the status is 130 or 143.
    """
    try:
        with sigterm_interrupts():
            try:
                args = build_parser().parse_args(argv)
            except SystemExit as exc:       # --help, --version
                return exc.code if isinstance(exc.code, int) else 0
            return args.handler(args)
    except (CommandError, ParameterError) as exc:
        status = exc.status if isinstance(exc, CommandError) else EXIT_USAGE
        message = ' '.join(str(exc).split())
        print(f'{PROG}: error: {message}', file=sys.stderr)
        return status
    except KeyboardInterrupt as exc:
        sig = interrupted_by(exc)
        print(f'{PROG}: error: interrupted by {sig.name}', file=sys.stderr)
        return SIGNAL_STATUS[sig]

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

"""The solver benchmark behind ``wheelflat-sim bench`` (one thread, wall time).

Each case builds a Simulation, lets numba load or compile its kernels with a
short warm-up, then times repeats of ``Passage.advance`` over a fixed span
of steps.  The full-model case starts 2 ms before the flat meets the rail,
so the timed steps include the drop, the loss of contact and the impact.
Cases record every step, as ``wheelflat-sim run`` does, except the one
named for the node's rate, which records the node's default 2 kHz samples.
The train cases (solver.train) time whole passages of a 3- and a 20-wagon
train.
"""

import json
import math
import statistics
import time
from typing import Dict, Iterator, List, NamedTuple, Optional, Sequence

from ..schema import lookup, resolve
from .common import UsageError


class Case(NamedTuple):
    """One benchmark case (``wagons`` > 0: a train of that many sound loaded wagons)."""

    name: str
    overrides: Dict
    steps: int
    repeats: int
    record_every: int = 1
    wagons: int = 0


def standard_cases(quick: bool = False) -> List[Case]:
    """Full model at dt 2e-5 s and at the defaults, the paper's dt, the scaling series.

    The defaults are timed on the smooth rail and on a rail drawn from the
    German high-disturbance spectrum (docs/PERFORMANCE.md: the target is within 10 %
    of the smooth).

    Every timed span but the paper-dt case's starts 2 ms before the flat
    meets the rail, so it includes the drop, the loss of contact and the
    impact.  The paper-dt case starts where the paper's passage does: in
    full it spans the whole 0.56 s, with --quick only the 20 ms before the
    first impact.
    """
    impact = {'flat_angle_deg': math.degrees(0.002 * (100 / 3.6) / 0.495)}
    standard = dict(impact, time_step_s=2e-5)
    repeats = 2 if quick else 5
    rate = lookup('sample_rate_hz').default             # the node's samples
    cases = [Case('full_dt2e-5', standard, 4000, repeats),
             Case(f'full_dt2e-5_{rate / 1000:g}kHz_samples', standard, 4000, repeats,
                  round(1.0 / (rate * 2e-5))),
             Case('defaults', impact, 4000, repeats),
             Case('defaults_german_high', dict(impact, rail_psd='german_high'), 4000,
                  repeats),
             Case('paper_dt1e-6_0.56s', {'time_step_s': 1e-6},
                  20_000 if quick else 560_000, 1)]
    for n in (41, 81, 161, 321):
        end = (n - 1) * 0.5435 - 0.2
        cases.append(Case(f'sleepers_{n}', dict(standard, n_sleepers=n, end_position_m=end),
                          2000, repeats))
    for npts in (1001, 2001, 4001, 8001):
        cases.append(Case(f'contact_points_{npts}', dict(standard, contact_points=npts),
                          2000, repeats))
    # the wagon over its default track at the default dt: axle 1's flat
    # strikes 2 ms in, axle 3's (the same flat, 120 degrees later) 22 ms in
    wagon = dict(impact, vehicle_model='wagon', axle_flat_lengths_mm=[100.0, 0.0, 100.0, 0.0],
                 axle_flat_angles_deg=[impact['flat_angle_deg'], 180.0,
                                       impact['flat_angle_deg'] + 0.02 * (100 / 3.6)
                                       / 0.495 * 180 / math.pi, 180.0])
    cases += [Case('wagon', wagon, 4000, repeats),
              Case(f'wagon_{rate / 1000:g}kHz_samples', wagon, 4000, repeats,
                   round(1.0 / (rate * lookup('time_step_s').default)))]
    # whole trains (solver.train) at 100 km/h, each its whole passage from the
    # first axle at the entry ramp to the last past the exit: per simulated
    # second, the cost of a long train against a short one's (the short
    # one's 2 s passage three times: one run of it varies by 15 % here)
    span = 20_000 if quick else 0
    cases += [Case(f'train_{n}', {'vehicle_model': 'wagon'}, span, times, wagons=n)
              for n, times in ((3, 1 if quick else 3), (20, 1))]
    return cases


def bench_consist(wagons: int, params: Dict):
    """Return a consist of ``wagons`` sound loaded wagons (schema.consist), built in memory."""
    import yaml
    from ..schema.consist import consist_from_node
    from ..schema.yaml_nodes import Source
    text = f'vehicles:\n  - {{type: wagon, count: {wagons}, axle_flat_lengths_mm: [0, 0, 0, 0]}}\n'
    return consist_from_node(yaml.compose(text, Loader=yaml.SafeLoader),
                             Source("the bench's train", '<bench>'), params)


def run_train_case(case: Case) -> Dict:
    """Time one train case (``Case.wagons``); steps 0: the whole passage."""
    from ..solver.train import TrainSimulation
    p = resolve(case.overrides)
    consist = bench_consist(case.wagons, p)
    sim = TrainSimulation(p, consist.types[0])
    sim.start_passage(consist, p['speed_kmh']).advance(5)     # load the kernels
    per_step, wall, done = [], 0.0, 0
    for _ in range(case.repeats):
        passage = sim.start_passage(consist, p['speed_kmh'])
        total = case.steps or passage.passage_steps()
        t0 = time.perf_counter()
        while passage.steps < total and not passage.done:
            passage.advance(min(20_000, total - passage.steps), record_every=case.record_every)
        elapsed = time.perf_counter() - t0
        wall += elapsed
        done = passage.steps
        per_step.append(elapsed / max(done, 1) * 1e6)
    return _row(case, per_step, wall, done, sim.integrator.dt, sim.model, 'train')


def run_case(case: Case) -> Dict:
    """Time one case; return the row of ``wheelflat-sim bench --json``."""
    if case.wagons:
        return run_train_case(case)
    from ..solver.simulation import Simulation     # numba only when benchmarking
    sim = Simulation(resolve(case.overrides))
    dt = sim.integrator.dt
    sim.start_passage().advance(5)          # load or compile the kernels
    per_step = []
    wall = 0.0
    for _ in range(case.repeats):
        passage = sim.start_passage()
        t0 = time.perf_counter()
        done = 0
        while done < case.steps:
            passage.advance(min(20_000, case.steps - done), record_every=case.record_every)
            if passage.steps == done:
                break
            done = passage.steps
        elapsed = time.perf_counter() - t0
        wall += elapsed
        per_step.append(elapsed / max(done, 1) * 1e6)
    return _row(case, per_step, wall, case.steps, dt, sim.model, sim.params['vehicle_model'])


def _row(case: Case, per_step: List[float], wall: float, steps: int, dt: float, model,
         vehicle_model: str) -> Dict:
    """Return the result row of a case from its repeats' µs per step."""
    median = statistics.median(per_step)
    return {'case': case.name, 'vehicle_model': vehicle_model,
            'us_per_step': median, 'us_per_step_min': min(per_step),
            'us_per_step_max': max(per_step), 'rtf': dt / (median * 1e-6),
            'n_dofs': model.n_dofs, 'contact_points': int(model.psi.shape[0]),
            'dt_s': dt, 'wall_s': wall, 'steps': steps, 'repeats': case.repeats}


def warm_up(seconds: float = 2.0) -> None:
    """Step the model untimed for a while: the first timed case otherwise runs slow.

    On the virtual machines measured here the first seconds of stepping ran
    about 1.5 times slower than the same case run again (docs/PERFORMANCE.md).
    """
    from ..solver.simulation import Simulation
    sim = Simulation(resolve({}))
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        passage = sim.start_passage()
        while not passage.done and time.perf_counter() < end:
            passage.advance(2000)


def select_cases(quick: bool = False, names: Optional[Sequence[str]] = None) -> List[Case]:
    """Return the standard cases named in ``names`` (None: all), in the standard order.

    Raises UsageError naming ``--case`` for a name that is not a standard case.
    """
    cases = standard_cases(quick)
    if names is None:
        return cases
    known = [c.name for c in cases]
    for name in names:
        if name not in known:
            raise UsageError(f'--case {name!r}: not a case, allowed one of {", ".join(known)}')
    return [c for c in cases if c.name in names]


def run_all(quick: bool = False, names: Optional[Sequence[str]] = None) -> Iterator[Dict]:
    """Return an iterator of the result rows of the cases of select_cases, after a warm-up.

    The names are checked at once; the warm-up and the cases run as it is iterated.
    """
    cases = select_cases(quick, names)

    def rows():
        warm_up(0.5 if quick else 2.0)
        for case in cases:
            yield run_case(case)
    return rows()


#: The table's columns after the case: (header, row key, format).
COLUMNS = (('us/step', 'us_per_step', '.2f'), ('min', 'us_per_step_min', '.2f'),
           ('max', 'us_per_step_max', '.2f'), ('rtf', 'rtf', '.3f'), ('dofs', 'n_dofs', 'd'),
           ('NP', 'contact_points', 'd'), ('dt_s', 'dt_s', '.1e'), ('wall_s', 'wall_s', '.2f'))
#: Width of each number column: its header's or a typical value's, whichever is wider.
NUMBER_WIDTHS = (8, 8, 8, 7, 6, 6, 8, 8)


def case_width(names: Sequence[str]) -> int:
    """Return the width of the case column: the longest of ``names`` (and the header)."""
    return max([len('case'), *(len(n) for n in names)])


def format_row(row: Dict, width: Optional[int] = None) -> str:
    """One human-readable line of the benchmark table; ``width``: of the case column.

    A number wider than its column widens its cell (by as much), so no two
    cells ever run together.
    """
    width = case_width([row['case']]) if width is None else width
    cells = [f"{row['case']:<{width}}"]
    for (_, key, form), size in zip(COLUMNS, NUMBER_WIDTHS):
        cells.append(f'{row[key]:>{size}{form}}')
    return ' '.join(cells)


def header(width: int) -> str:
    """Return the header line of the table whose case column is ``width`` wide."""
    names = [f'{name:>{size}}' for (name, _, _), size in zip(COLUMNS, NUMBER_WIDTHS)]
    return ' '.join([f"{'case':<{width}}", *names])


#: The keys of a ``--json`` line.
JSON_KEYS = ('case', 'vehicle_model', 'us_per_step', 'rtf', 'n_dofs', 'contact_points', 'dt_s',
             'wall_s')


def bench_command(args) -> int:
    """``wheelflat-sim bench``: print the table, or one JSON object per line."""
    cases = select_cases(args.quick, args.case)       # a bad --case: before the header
    rows = run_all(quick=args.quick, names=args.case)
    width = case_width([c.name for c in cases])        # the rows come one by one
    if not args.json:
        print(header(width), flush=True)
    for row in rows:
        if args.json:
            print(json.dumps({k: row[k] for k in JSON_KEYS}), flush=True)
        else:
            print(format_row(row, width), flush=True)
    return 0


def add_bench(subparsers) -> None:
    """Register ``bench``."""
    p = subparsers.add_parser(
        'bench', help='time the solver on the standard cases (one thread)',
        description='Time the solver: the full model at dt 2e-5 s through a flat impact, '
                    "the paper's dt 1e-6 s over 0.56 s, the scaling series in track "
                    'length and contact points, and whole trains of 3 and 20 wagons.  '
                    'Medians over repeats.')
    p.add_argument('--json', action='store_true',
                   help='one JSON object a line: case, us_per_step, rtf, n_dofs, '
                        'contact_points, dt_s, wall_s')
    p.add_argument('--quick', action='store_true',
                   help='fewer repeats and a shorter paper-dt case (a smoke run)')
    p.add_argument('--case', metavar='NAME', action='append',
                   help='time only this case (repeatable; default: every case)')
    p.set_defaults(handler=bench_command)

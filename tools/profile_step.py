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

"""Where the step kernel's time goes, section by section, measured inside the kernel.

Usage: .venv/bin/python tools/profile_step.py [--phase impact|rolling]
           [--record-every N] [--steps N] [--set name=value ...]

The step kernel (solver.newmark.advance) marks its sections with
``# [profile] name`` comments.  This tool compiles a copy of the kernel with
the processor's cycle counter read at each mark (llvm.readcyclecounter,
some 20 cycles a read), runs it on the paper's case, and shares the
measured wall time out by the cycles counted in each section.  Timing the
kernels one by one from outside would miss what inlining and the caches do
to them inside the step.  The phase 'impact' times the 5 ms from 0.1 ms
before the flat meets the rail (the drop, the loss of contact, the impact),
'rolling' 40 ms on the round part of the wheel; each is the best of 5 runs
(this machine's speed varies between runs).
"""

import argparse
import inspect
import math
import re
import time

from llvmlite import ir
import numba
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
import numpy as np

from wheelflat_ros import schema
from wheelflat_ros.solver import newmark
from wheelflat_ros.solver.simulation import Simulation

MARK = re.compile(r'^(\s*)# \[profile\] (.+?)\s*$')


@intrinsic
def _cycles(typingctx):
    """Read the processor's cycle counter."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, 'llvm.readcyclecounter')
        return builder.call(fn, [])
    return types.int64(), codegen


def instrumented_advance():
    """Return (advance with a cycle count per section, the section names).

    The copy takes two more arguments: an int64 array of cycles and one of
    entries, one slot per section (the last slot: before the first mark).
    """
    source = inspect.getsource(newmark.advance.py_func)
    source = source[source.index('def advance'):]
    names, lines = [], []
    for line in source.splitlines():
        found = MARK.match(line)
        if found:
            indent, name = found.groups()
            if name not in names:
                names.append(name)
            k = names.index(name)
            lines.append(f'{indent}_now = _cycles(); _spent[_section] += _now - _start; '
                         f'_start = _now; _section = {k}; _entries[{k}] += 1')
        lines.append(line)
    code = '\n'.join(lines)
    head = 'def advance(model, integ, state, n_steps, x_end, record_every, record_phase, out):'
    if head not in code:
        raise RuntimeError('the step kernel has a new signature: update tools/profile_step.py')
    code = code.replace(head, head[:-2] + ', _spent, _entries):\n'
                        f'    _start = _cycles()\n    _section = {len(names)}', 1)
    code = code.replace('    restore_fp_control(saved_fp)\n    return done, rows',
                        '    _spent[_section] += _cycles() - _start\n'
                        '    restore_fp_control(saved_fp)\n    return done, rows')
    namespace = dict(vars(newmark), _cycles=_cycles)
    exec(compile(code, '<instrumented advance>', 'exec'), namespace)
    return numba.njit(fastmath={'contract'})(namespace['advance']), names


def main():
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--phase', choices=('impact', 'rolling'), default='impact')
    parser.add_argument('--record-every', type=int, default=1, metavar='N',
                        help='record every N-th step (1: as wheelflat-sim run does)')
    parser.add_argument('--steps', type=int, default=None,
                        help='steps to time (default: 250, the 5 ms of the impact; rolling 2000)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    args = parser.parse_args()
    lead_ms = 0.1 if args.phase == 'impact' else 30.0     # before the flat arrives
    if args.steps is None:
        args.steps = 250 if args.phase == 'impact' else 2000
    overrides = {'time_step_s': 2e-5}
    overrides.update(dict(schema.parse_assignment(a) for a in args.set))
    speed = schema.resolve(overrides)['speed_kmh'] / 3.6
    radius = schema.resolve(overrides)['wheel_radius_m']
    overrides['flat_angle_deg'] = math.degrees(lead_ms * 1e-3 * speed / radius)
    sim = Simulation(schema.resolve(overrides))
    advance, names = instrumented_advance()
    spent = np.zeros(len(names) + 1, dtype=np.int64)
    entries = np.zeros(len(names) + 1, dtype=np.int64)
    out = np.zeros((args.steps, newmark.record_width(sim.model)))

    def run():
        passage = sim.start_passage()
        spent[:] = 0
        entries[:] = 0
        t0 = time.perf_counter()
        done, _ = advance(sim.model, sim.integrator, passage.state, args.steps, passage.x_end,
                          args.record_every, 0, out, spent, entries)
        return (time.perf_counter() - t0) / max(done, 1) * 1e6, done

    run()                                   # compile
    best = min((run() + (spent.copy(), entries.copy()) for _ in range(5)),
               key=lambda r: r[0])
    us, done, cycles, counts = best
    dt = sim.integrator.dt
    print(f'{args.phase}: dt = {dt:g} s, {sim.model.n_dofs} unknowns, '
          f'NP = {sim.model.psi.shape[0]}, {done} steps from {lead_ms:g} ms before the '
          f'flat meets the rail, every {args.record_every} recorded: {us:.2f} us/step')
    total = cycles.sum()
    for k, name in enumerate(names):
        print(f'  {name:<40} {us * cycles[k] / total:6.2f} us  '
              f'{counts[k] / max(done, 1):5.2f} per step')


if __name__ == '__main__':
    main()

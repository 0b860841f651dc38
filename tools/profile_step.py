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

"""Where one time step's wall time goes: each kernel of the step timed alone.

Usage: .venv/bin/python tools/profile_step.py [--phase impact|rolling] [--set name=value ...]

Builds a state of the paper's case, either just after a flat impact (the
costliest phase: the whole window can touch) or rolling on the round part
of the wheel, then times every piece the step kernel calls on that state,
each called from a jitted loop as the kernel calls it, as the minimum
over 20 batches (this machine's speed varies between runs).  The pieces do
not add up exactly to the whole step (the step also gathers the condensed
matrix, solves the small Newton system and updates the state).
"""

import argparse
import math
import time

import numba
import numpy as np

from wheelflat_ros import schema
from wheelflat_ros.model.contact import (candidate_range, friction_outputs, nonlinear_forces,
                                         rail_reach, window_geometry)
from wheelflat_ros.solver.newmark import newmark_rhs, SCREEN_MARGIN, window_set
from wheelflat_ros.solver.substructure import solve, solve_work
from wheelflat_ros.solver.simulation import Simulation


_REPEATERS = {}


def _repeater(fn):
    """Return a jitted loop calling ``fn``.

    Timing from Python would also time the boxing of its arguments (some
    8 us for the model tuple), which the step kernel, calling from numba,
    never pays.
    """
    if fn not in _REPEATERS:
        @numba.njit
        def repeat(n, args):
            for _ in range(n):
                fn(*args)
        _REPEATERS[fn] = repeat
    return _REPEATERS[fn]


def best_us(fn, *args, batch=200, batches=20):
    """Return the fastest mean time of one call over ``batches`` batches, in us."""
    repeat = _repeater(fn)
    repeat(1, args)
    best = math.inf
    for _ in range(batches):
        t0 = time.perf_counter()
        repeat(batch, args)
        best = min(best, (time.perf_counter() - t0) / batch * 1e6)
    return best


def main():
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    parser.add_argument('--phase', choices=('impact', 'rolling'), default='impact')
    args = parser.parse_args()
    lead_deg = 2.0 if args.phase == 'impact' else 60.0       # ms before the flat arrives
    overrides = {'flat_angle_deg': math.degrees(lead_deg * 1e-3 * (100 / 3.6) / 0.495)}
    overrides.update(dict(schema.parse_assignment(a) for a in args.set))
    sim = Simulation(schema.resolve(overrides))
    model, integ = sim.model, sim.integrator
    passage = sim.start_passage()
    passage.advance(int(round(0.0021 / integ.dt)))          # just after the impact
    state = passage.state
    n = model.n_dofs
    p = integ.a1 * state.u + integ.a2 * state.v + integ.a3 * state.a
    q = integ.a4 * state.u + integ.a5 * state.v + integ.a6 * state.a
    rhs, u_lin = np.empty(n), np.empty(n)
    sub = integ.sub
    work = solve_work(sub)
    xc = passage.position_m
    beta = state.clock[2] - model.spin * passage.time_s
    dofs, node_first, iq1, void_r, void_s = window_set(model, xc)
    u_s, v_s = state.u[dofs].copy(), state.v[dofs].copy()
    reach = rail_reach(u_s, iq1, iq1, model.element_length)
    k_lo, k_hi = candidate_range(reach + SCREEN_MARGIN, beta, model.nominal_radius,
                                 model.window_half, model.spacing, model.psi.shape[0],
                                 model.ripple, model.flat_zone, model.psi[0], model.psi[-1])
    geo = [np.zeros(model.psi.shape[0]) for _ in range(6)]
    force, jac = np.zeros(dofs.size), np.zeros((dofs.size, dofs.size))
    force_rhs = np.zeros(n)
    force_rhs[dofs] = state.f_nl[dofs]
    epb = model.n_elements // sub.n_bays
    window_bays = [min(node_first // epb, sub.n_bays - 1),
                   min((node_first + iq1 // 2 - 1) // epb, sub.n_bays - 1)]
    rows = [
        ('right-hand side b_n (M p + C q)', best_us(
            newmark_rhs, model.rail_element_mass, model.n_nodes, model.point_mass,
            model.damp_rows, model.damp_row_cols, model.damp_row_data, model.load, p, q, rhs)),
        ('substructured solve A^-1 b_n', best_us(
            solve, sub, rhs, u_lin, work, 0, model.n_sleepers - 2, 0, model.n_sleepers - 1)),
        ('update solve A^-1 P_S F (from the window on)', best_us(
            solve, sub, force_rhs, u_lin, work, *window_bays, model.n_sleepers, -1)),
        (f'window geometry ({k_hi - k_lo + 1} candidate points)', best_us(
            window_geometry, model.table, model.dips, reach + SCREEN_MARGIN,
            model.nominal_radius, model.psi, model.sin_psi, model.cos_psi, beta, model.spin,
            model.kappa, model.hertz_coef, *geo, k_lo, k_hi)),
        ('contact forces + Jacobian (one Newton evaluation)', best_us(
            nonlinear_forces, model, u_s, v_s, node_first, iq1, iq1, xc, geo[0], geo[1],
            geo[2], geo[3], geo[5], model.damping_factor, integ.a4, model.pad_c, void_r,
            void_s, force, jac, k_lo, k_hi)),
        ('friction outputs (recorded steps only)', best_us(
            friction_outputs, model.poly_n, u_s, v_s, node_first, iq1, iq1, xc, model.element_length,
            model.n_elements, geo[0], geo[1], geo[2], geo[3], geo[5], model.exponent,
            model.damping_factor, model.speed, model.spin, geo[4], model.cos_psi,
            model.sin_psi, model.head_height, model.mu, model.slip_scale, k_lo, k_hi)),
    ]

    def whole(every):
        fresh = sim.start_passage()
        fresh.advance(int(round(0.0019 / integ.dt)))
        t0 = time.perf_counter()
        fresh.advance(400, record_every=every)
        return (time.perf_counter() - t0) / 400 * 1e6

    rows.append(('whole step, every step recorded', min(whole(1) for _ in range(7))))
    rows.append(('whole step, every 10th recorded', min(whole(10) for _ in range(7))))
    print(f'{args.phase}: dt = {integ.dt:g} s, {n} unknowns, NP = {model.psi.shape[0]}, '
          f'|S| = {dofs.size}')
    for name, us in rows:
        print(f'{name:<52} {us:7.2f} us')


if __name__ == '__main__':
    main()

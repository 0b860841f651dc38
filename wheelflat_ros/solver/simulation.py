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

"""Passages of the wheel over the track: the one entry point to the solver.

``Simulation(params)`` compiles the model and factors the Newmark matrix
once.  ``start_passage()`` solves the static equilibrium (Eq. 72) at the
start position and returns a :class:`Passage`, whose ``advance(n)`` runs up
to n Newmark steps inside numba with the GIL released and returns their
:class:`~wheelflat_ros.solver.record.Record`.  ``run()`` does a whole
passage for the offline command.  Nothing here imports ROS.
"""

import math
import time
from typing import Any, Callable, Dict, NamedTuple, Optional

import numpy as np

from .fpenv import kept_fp_control
from .integrator import make_integrator
from .record import check_record_size, n_columns, Record, record_sizes
from .static import StaticSolver
from .step import advance, make_work, new_state, State, STATUS_NEWTON_FAILED, STATUS_OK
from ..compat import check_versions
from ..model import irregularity
from ..model.compiled import compile_model, Model
from ..model.contact import pad_forces
from ..model.vehicle import vehicle_of
from ..schema import axle_flat_angles_deg, ParameterError, resolve


class SolverError(RuntimeError):
    """The integration failed (Newton-Raphson or a non-finite state)."""


class RunResult(NamedTuple):
    """One offline passage."""

    params: Dict[str, Any]
    model: Model
    record: Record
    static_contact_force: float      # N, axle 1's
    wall_time_s: float
    steps: int
    dt_s: float
    static_contact_forces: Optional[np.ndarray] = None   # N, each wheel's (None: axle 1 only)


class PassageClock:
    """Where a passage stands: its time, steps and position, and its failures' messages.

    For a class with ``state`` (step.State), ``model``, ``sim``, ``index``
    and ``x_end``: a passage of the wheel (:class:`Passage`) or of a train
    (solver.train).
    """

    @property
    def time_s(self) -> float:
        """Return the simulated time since the start of the passage."""
        return float(self.state.clock[0])

    @property
    def steps(self) -> int:
        """Return the time steps done."""
        return int(self.state.clock[3])

    @property
    def position_m(self) -> float:
        """Return the position of axle 1's wheel centre (a train's first) along the track."""
        return float(self.state.clock[1] + self.model.speed * self.state.clock[0])

    @property
    def done(self) -> bool:
        """Tell whether the next step would take axle 1 past the end position."""
        return self.position_m + self.model.speed * self.sim.integrator.dt > \
            self.x_end + 1e-12

    def _failure(self, status: int) -> str:
        t, res, its = self.state.status[1:4]
        p = self.sim.params
        if status == STATUS_NEWTON_FAILED:
            return (f'Newton-Raphson did not converge at t = {t:.6f} s of passage '
                    f'{self.index}: residual {res:.3g} m after {int(its)} iterations '
                    f"(newton_tolerance_m = {p['newton_tolerance_m']:g}, "
                    f"newton_max_iterations = {p['newton_max_iterations']}); "
                    f'try a smaller time_step_s')
        return (f'the state became non-finite at t = {t:.6f} s of passage {self.index}; '
                f"try a smaller time_step_s (now {p['time_step_s']:g} s)")


class Passage(PassageClock):
    """The mutable state of one passage of the wheel over the track."""

    def __init__(self, sim: 'Simulation', index: int, flat_angles_rad):
        self.sim = sim
        self.model = sim.model
        self.index = index
        self.flat_angles_rad = np.broadcast_to(np.asarray(flat_angles_rad, dtype=float),
                                               (sim.model.n_wheels,)).copy()
        self.flat_angle_rad = float(self.flat_angles_rad[0])
        p = sim.params
        x0 = p['start_position_m']
        u0, forces = sim.static.solve(x0, self.flat_angles_rad)
        self.static_contact_forces = forces
        self.static_contact_force = float(forces[0])
        self.state: State = new_state(sim.model, u0, x0, self.flat_angles_rad)
        self.x_end = p['end_position_m']
        self.static_u = u0
        self._chunk = None

    def advance(self, n_steps: int, record_every: int = 1, record_phase: int = 0,
                friction_every: int = 1) -> Record:
        """Run up to ``n_steps`` steps (fewer at the end); raise SolverError on failure.

        The record holds the steps whose count since the passage start plus
        ``record_phase`` is a multiple of ``record_every``; its arrays are
        fresh copies.  The friction channels are NaN on the rows whose count
        is not a multiple of ``friction_every`` as well (the friction costs a
        fifth of a step: the node needs it at its samples only).
        """
        model = self.sim.model
        if record_every < 1 or friction_every < 1:
            raise ValueError('record_every and friction_every must be at least 1')
        if self._chunk is None or self._chunk.shape[0] < n_steps:
            self._chunk = np.empty((n_steps, n_columns(**record_sizes(model))))
        phase = record_phase % math.lcm(record_every, friction_every)
        with kept_fp_control():         # the register comes back even if the kernel raises
            _, rows = advance(model, self.sim.integrator, self.state, self.sim.work, n_steps,
                              self.x_end, record_every, phase, friction_every, self._chunk)
        status = int(self.state.status[0])
        if status != STATUS_OK:
            raise SolverError(self._failure(status))
        return Record.from_rows(self._chunk[:rows].copy(), **record_sizes(model))


class Simulation:
    """A compiled model, its integrator and static solver, and passages over it.

    ``rail_profile`` is the measured rail profile of ``rail_profile_csv``
    if the caller has read it already (irregularity.read_rail_profile); else
    it is read here.  ``vehicle`` (model.vehicle) replaces the vehicle of
    ``params['vehicle_model']``: the checks build a one-axle wagon so.
    """

    def __init__(self, params: Dict[str, Any], rail_profile=None, vehicle=None):
        check_versions()                # once: a warning if numba & co. are untested
        self.params = resolve(params)
        p = self.params
        if p['vehicle_model'] == 'train':
            raise ParameterError("parameter 'vehicle_model': a train is run by compute.day "
                                 '(the node, wheelflat-sim record and sweep), not by this passage '
                                 'solver; allowed here quarter or wagon')
        if rail_profile is None:
            rail_profile = irregularity.read_rail_profile(p)
        self.vehicle = vehicle_of(p) if vehicle is None else vehicle
        self.model = compile_model(p, rail_profile, self.vehicle)
        self.integrator = make_integrator(self.model, p['time_step_s'],
                                          p['newton_tolerance_m'],
                                          p['newton_max_iterations'])
        self.work = make_work(self.model, self.integrator)     # the step's scratch
        self.static = StaticSolver(self.model, self.vehicle)
        self._rng = np.random.default_rng(p['random_seed'])
        self._passages = 0

    def entry_flat_angles(self) -> np.ndarray:
        """Return each wheel's flat angle for the next passage, fixed or drawn (rad).

        Drawn: one uniform angle per wheel, axle 1 first, from random_seed.
        """
        n = self.model.n_wheels
        if self.params['flat_angle_mode'] == 'random':
            return np.array([self._rng.uniform(0.0, 2.0 * math.pi) for _ in range(n)])
        given = np.radians(axle_flat_angles_deg(self.params))
        return given if given.size == n else np.full(n, given[0])

    def start_passage(self, flat_angle_rad=None) -> Passage:
        """Solve the static equilibrium at the start position; return the new passage.

        ``flat_angle_rad``: one angle for every wheel, one per wheel, or None
        (``entry_flat_angles``).
        """
        if flat_angle_rad is None:
            flat_angle_rad = self.entry_flat_angles()
        passage = Passage(self, self._passages, flat_angle_rad)
        self._passages += 1
        return passage

    def passage_steps(self) -> int:
        """Return the number of time steps of a whole passage."""
        p = self.params
        span = p['end_position_m'] - p['start_position_m']
        return int(math.floor(span / (self.model.speed * self.integrator.dt) + 1e-9))

    def run(self, duration_s: Optional[float] = None,
            progress: Optional[Callable[[int, int], None]] = None,
            chunk_steps: int = 2000) -> RunResult:
        """Run one passage (or ``duration_s`` of it) and record every step.

        Raises ParameterError, before the first step, if the record would
        exceed ``record.MAX_RECORD_BYTES``.
        """
        t0 = time.perf_counter()
        total = self.passage_steps()
        if duration_s is not None:
            total = min(total, int(round(duration_s / self.integrator.dt)))
        check_record_size(self.params, total)
        passage = self.start_passage()
        pieces = []
        done = 0
        while done < total:
            before = passage.steps
            rec = passage.advance(min(chunk_steps, total - done))
            if passage.steps == before:
                break
            pieces.append(rec)
            done += passage.steps - before
            if progress is not None:
                progress(done, total)
        m = self.model
        record = Record.concatenate(pieces) if pieces else Record.from_rows(
            np.empty((0, n_columns(**record_sizes(m)))), **record_sizes(m))
        return RunResult(self.params, self.model, record, passage.static_contact_force,
                         time.perf_counter() - t0, done, self.integrator.dt,
                         passage.static_contact_forces)

    def static_outputs(self, u):
        """Rail displacement at every node and pad forces (compression +) of ``u``."""
        m = self.model
        return u[0:2 * m.n_nodes:2].copy(), pad_forces(m, u, np.zeros_like(u))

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

"""The node's solver worker: passages of the flatted wheel, chunk by chunk onto a queue.

:class:`SolverWorker` is what the node's solver thread runs: it loads the
solver (compiling numba's kernels in a child process at a first start),
builds the :class:`~wheelflat_ros.solver.simulation.Simulation`, runs one
passage after another in chunks of a few ms of simulated time (inside
numba, the GIL released) and puts the sampled chunks
(:func:`~wheelflat_ros.topics.chunks.make_chunk`) on a queue, with their
markers snapshot and, on a passage's last chunk, the site's report.
Parameter changes accepted by the node's gate are taken at the start of a
passage.  It counts into the node's :class:`~.diagnostics.Stats` and logs
through a logger given to it; it looks at the stop flag between chunks.
No rclpy or ROS message import here: it runs without ROS.
"""

import math
import queue
import threading
import time
from typing import Any, Dict, Optional

from . import markers
from .diagnostics import STARTING, Stats
from .. import schema
from ..topics.chunks import Chunk, make_chunk, passage_info, PassageInfo
from ..wayside.sampling import SamplingPlan

#: How often the waiting threads look at the stop flag [s].
POLL_S = 0.05
#: A repeated solver error is logged at most this often (all are counted) [s].
ERROR_REPEAT_S = 10.0
#: Parameters whose change needs no new model (the publishing's own).
NO_REBUILD = frozenset({'real_time_factor', 'marker_rate_hz', 'marker_exaggeration',
                        'report_warn_kn', 'report_error_kn'})


class Cursor:
    """Where the solver thread is: parameters, model, step and passage counters."""

    def __init__(self, active: Dict[str, Any]):
        self.active = active     # the parameter set of the passages being run
        self.sim = None          # the Simulation of ``active`` (None: build it)
        self.step = 1            # continuous number of the next solver step
        self.start_ns = 0        # simulated time at the start of the next passage
        self.index = 0           # number of the next passage


class SolverWorker:
    """The solver thread's work: passages from ``values`` onto the queue ``chunks``.

    ``rail_profile`` is the rail profile read at start-up, ``plan`` the
    node's sampling plan, ``gate`` the node's parameter gate (``take()``: an
    accepted full set once, or None; ``has_news()``), ``stats`` the
    counters, ``stop`` the stop flag (a threading.Event), ``log`` a logger
    (``info``, ``warning``, ``error``).  :meth:`run` runs until ``stop``;
    :meth:`next_passage` runs one passage.
    """

    def __init__(self, values: Dict[str, Any], rail_profile, plan: SamplingPlan, gate,
                 stats: Stats, stop: threading.Event, chunks: 'queue.Queue[Chunk]', log):
        self._values = values
        self._rail_profile = rail_profile
        self.plan = plan
        self._gate = gate
        self._stats = stats
        self._stop = stop
        self._queue = chunks
        self._log = log
        self._columns = [j - 1 for j in values['instrumented_sleepers']]
        self._marker_taken = -math.inf      # wall time of the last markers snapshot
        self._acquisition = None            # sensor_model daq: the chain
        self._reporter = None               # the passage's report
        self._logged: Dict[str, float] = {}     # last log time of each repeated error
        self._pool = None                   # solver_workers: the trains' worker processes
        self._submitted: Dict[int, int] = {}    # train number -> id of the day it is of
        #: Set (one line) when the solver cannot be loaded: the node cannot run.
        self.fatal: Optional[str] = None

    def run(self) -> None:
        """Run passages until the stop flag is set (or the solver cannot be loaded)."""
        # The solver (numba) loads here rather than in the main thread, so
        # that the node is on the graph at once and a signal is handled at
        # once; a broken install ends the node with one line (``fatal``).
        self._fill_kernel_cache()
        if self._stop.is_set():
            return
        try:
            from ..solver import simulation  # noqa: F401
        except Exception as exc:         # an ImportError, or one raised by numba
            self.fatal = f'cannot load the solver: {type(exc).__name__}: {one_line(exc)}'
            return
        cursor = Cursor(dict(self._values))
        try:
            while not self._stop.is_set():
                try:
                    self.next_passage(cursor)
                except Exception as exc:     # a running node keeps running
                    if self._stop.is_set():
                        return
                    self._solver_error(f'solver: {type(exc).__name__}: {one_line(exc)}; '
                                       'rebuilding the model', kind='unexpected')
                    cursor.sim = None
                    self._stop.wait(1.0)
        finally:
            if self._pool is not None:
                self._pool.close()

    def _fill_kernel_cache(self) -> None:
        """At a first start, compile numba's kernels in a child process.

        A compile in this process could not be interrupted, and the
        interpreter's exit waited on the GIL behind it (over 1 s after a
        signal); the child is ended at once on stop.  If it fails, the
        kernels compile here as before, where the error, if any, is reported.
        """
        from .. import kernel_cache
        if kernel_cache.compiled():
            return
        self._log.info('compiling the solver kernels in a child process '
                       '(the first start after an install or an update: a few minutes)')
        failure = kernel_cache.compile_in_child(self._stop, POLL_S)
        if failure is not None and not self._stop.is_set():
            self._log.warning(f'compiling in a child process failed ({failure}); '
                              'compiling in the node instead')

    def next_passage(self, cursor: 'Cursor') -> None:
        """Take a parameter change, build the model if needed, run one passage."""
        self._take_change(cursor)
        if cursor.sim is None:
            cursor.sim = self._build(cursor)
            if cursor.sim is None:
                return
        if cursor.active['vehicle_model'] == 'train':
            self._run_train(cursor)
            return
        passage = self._start_passage(cursor)
        if passage is not None:
            self._run_passage(cursor, passage)

    def _take_change(self, cursor: 'Cursor') -> None:
        """Hand an accepted parameter change to the passage about to start."""
        pending = self._gate.take()
        if pending is None:
            return
        names = schema.changed(cursor.active, pending)
        if not names:
            return
        unit = 'train' if pending['vehicle_model'] == 'train' else 'passage'
        self._log.info(f'{unit} {cursor.index}: applying ' + ', '.join(
            f'{n} = {pending[n]!r} (was {cursor.active[n]!r})' for n in names))
        if any(n not in NO_REBUILD for n in names):
            cursor.sim = None
        elif cursor.sim is not None and hasattr(cursor.sim, 'timetable'):
            cursor.sim.params = pending      # a day of trains reads its thresholds there
        cursor.active = pending

    def _build(self, cursor: 'Cursor'):
        """Build the simulation; on failure log once and wait for a parameter change.

        Under vehicle_model train: the day of trains (compute.day.TrainDay).
        """
        from ..compute.day import TrainDay
        from ..solver.simulation import Simulation
        first = cursor.index == 0 and cursor.step == 1
        unit = 'train' if cursor.active['vehicle_model'] == 'train' else 'passage'
        what = STARTING if first else (f'rebuilding the model for {unit} {cursor.index} '
                                       '(a parameter change)')
        with self._stats.lock:
            self._stats.building = what
            self._stats.build_began = time.monotonic()
        self._log.info('building the model' + (
            ' (the first run on a machine also compiles the numba kernels, minutes)'
            if first else ''))
        try:
            sim = (TrainDay(cursor.active) if cursor.active['vehicle_model'] == 'train'
                   else Simulation(cursor.active, self._rail_profile))
        except Exception as exc:         # a running node keeps running
            sim = None
            self._solver_error(f'cannot build the model: {one_line(exc)}; waiting for a '
                               'parameter change')
        finally:
            with self._stats.lock:
                self._stats.building = ''
                self._stats.built = what
                self._stats.build_ended = time.monotonic()
        if sim is None:
            while not self._stop.wait(0.2):
                if self._gate.has_news():
                    break
            return None
        if self._stop.is_set():          # stopped during the build: nothing more to do
            return None
        if isinstance(sim, TrainDay):
            self._log.info(f'model ready: {sim.sim.model.n_dofs} unknowns, '
                           f'{len(sim.timetable.entries)} trains in the timetable, played '
                           f'from train {cursor.index} on')
        else:
            self._log.info(f'model ready: {sim.model.n_dofs} unknowns, '
                           f'{sim.passage_steps()} steps per passage')
        return sim

    def _start_passage(self, cursor: 'Cursor'):
        """Return the next passage from its static equilibrium, or None (logged)."""
        from ..solver.simulation import SolverError
        try:
            return cursor.sim.start_passage()
        except SolverError as exc:
            self._solver_error(f'passage {cursor.index}: static equilibrium failed: '
                               f'{one_line(exc)}; retrying', kind='static')
            self._stop.wait(1.0)
            return None

    def _run_train(self, cursor: 'Cursor') -> None:
        """Run the next train of the day and the quiet track after it onto the queue.

        A solver error ends the train (logged); the next starts after the
        steps already published, so the grid and /clock stay continuous.
        """
        from ..solver.simulation import SolverError
        day = cursor.sim
        if self._acquisition is None:    # one chain, running on across trains (_run_passage)
            self._acquisition = day.acquisition(self.plan)
        day.position = (cursor.step, cursor.start_ns, cursor.index)
        records = None
        if cursor.active['solver_workers']:
            records = self._from_workers(cursor, day)
            if records is None:          # stopped, or the train failed in its worker
                return
            cursor.step, cursor.start_ns = day.position[:2]
        first_step = cursor.step
        try:
            for chunk in day.chunks(self.plan, trains=1, acquisition=self._acquisition,
                                    records=records):
                cursor.step += chunk.steps
                self._count(chunk)
                self._put(chunk)
                if self._stop.is_set():
                    return
        except SolverError as exc:
            self._solver_error(f'train {cursor.index}: {one_line(exc)}; starting the next '
                               'train', kind='solver')
            elapsed = (cursor.step - first_step) * self.plan.dt
            cursor.start_ns += int(round(elapsed * 1e9))
            cursor.index += 1
            return
        cursor.step, cursor.start_ns, cursor.index = day.position

    def _from_workers(self, cursor: 'Cursor', day):
        """Return records(k, first step) of the next train from the worker processes.

        Keeps ``solver_workers`` + 1 trains submitted ahead (with the first steps
        they will have if on time).  While the next is not computed and the
        publisher is about to run dry, the site's quiet track goes on, in
        whole samples (so the train's record grid stays the same), and the
        train is late: logged and counted for /diagnostics.  The day's first
        train is waited for (the workers load their model first): nothing is
        published before it.  Returns None
        when stopped or when the train failed in its worker (logged).
        """
        from ..compute.day import compute_train, from_worker
        from ..compute.pool import JobFailed, make_pool
        from ..topics.chunks import quiet_chunks
        from ..solver.record import record_sizes
        workers = cursor.active['solver_workers']
        if self._pool is None:
            self._pool = make_pool(workers, compute_train,
                                   cursor.active['dask_scheduler_address'])
        for number, owner in list(self._submitted.items()):
            if owner != id(day) or number < cursor.index:    # a rebuilt day's, or done
                self._pool.cancel(number)
                del self._submitted[number]
        step = day.train_first_step(cursor.index, cursor.step)
        for number in range(cursor.index, cursor.index + workers + 1):  # one more queued
            if number not in self._submitted:
                self._pool.submit(number, (day.params, number, step, self.plan))
                self._submitted[number] = id(day)
            step += day.passage_steps(number) + day.headway_steps(number)
        k = cursor.index
        columns = [j - 1 for j in day.params['instrumented_sleepers']]
        quiet_steps = self.plan.sample_step * max(1, self.plan.chunk_steps
                                                  // self.plan.sample_step)
        late = 0
        while True:
            try:
                output = self._pool.result(k, timeout=POLL_S)
                break
            except TimeoutError:
                pass
            except JobFailed as exc:
                del self._submitted[k]
                self._solver_error(f'train {k}: {one_line(exc)}; starting the next train',
                                   kind='solver')
                cursor.index += 1
                return None
            if self._stop.is_set():
                return None
            if self._queue.qsize() > 1 or cursor.step == 1:
                continue                 # the day starts with its first train, when ready
            step, start_ns, _ = day.position
            info = self._late_info(day, k, start_ns)
            for chunk in quiet_chunks(self.plan, info, record_sizes(day.sim.model), step,
                                      quiet_steps, columns, self._acquisition):
                self._put(chunk)
            day.position = (step + quiet_steps,
                            start_ns + int(round(quiet_steps * self.plan.dt * 1e9)), k)
            late += quiet_steps
        del self._submitted[k]
        if late:
            delay = late * self.plan.dt
            self._log.warning(f'train {k} late by {delay:.3f} s: the worker processes '
                              'are behind the timetable; the quiet track went on')
            with self._stats.lock:
                self._stats.trains_late += 1
                self._stats.train_delay_s = delay
                self._stats.late = f'train {k} late by {delay:.3f} s'
        return lambda number, first_step: from_worker(output)

    @staticmethod
    def _late_info(day, k: int, start_ns: int):
        """Return the PassageInfo of the quiet track while train ``k`` is awaited."""
        from ..topics.chunks import train_info
        train = day.timetable.train(k)
        return train_info(k, start_ns, day.params, day.sim.model, train.consist,
                          train.speed_kmh, train.headway_s)

    def _passage_info(self, cursor: 'Cursor', passage) -> PassageInfo:
        return passage_info(cursor.index, cursor.start_ns, cursor.active, cursor.sim.model,
                            passage.flat_angle_rad, passage.flat_angles_rad)

    def _run_passage(self, cursor: 'Cursor', passage) -> None:
        """Run ``passage`` chunk by chunk onto the queue; a solver error ends it."""
        from ..solver.simulation import SolverError
        from ..wayside.report import PassageReporter
        info = self._passage_info(cursor, passage)
        self._reporter = PassageReporter(cursor.active, cursor.sim.model,
                                         passage.static_contact_forces)
        if self._acquisition is None:
            # its settings are read-only: one chain, its filters running on
            # across passages and model rebuilds, as a site's acquisition unit
            from ..wayside.acquisition import acquisition_for
            self._acquisition = acquisition_for(cursor.active, cursor.sim.model,
                                                self.plan.rate_hz, self._columns)
        first_step = cursor.step
        last_t = 0.0                     # passage time at the end of the last good chunk
        failed = False
        try:
            while not self._stop.is_set() and not passage.done:
                chunk = self._advance(passage, info, first_step, cursor.active)
                if chunk is None:
                    break
                cursor.step += chunk.steps
                last_t = passage.time_s
                self._count(chunk)
                self._put(chunk)
        except SolverError as exc:
            failed = True
            # Throttled: a scenario that fails every passage would flood the log.
            self._solver_error(f'passage {cursor.index}: {one_line(exc)}; starting the next '
                               'passage', kind='solver')
        finally:
            # Simulated time goes on from the last step computed (published),
            # and a passage that published anything keeps its index.
            cursor.start_ns += int(round(last_t * 1e9))
            if cursor.step != first_step:
                cursor.index += 1
        if failed and cursor.step == first_step and not self._stop.is_set():
            # The first step already failed (the schema rules out passages
            # without a step): back off instead of spinning on the scenario.
            self._stop.wait(1.0)

    def _advance(self, passage, info: PassageInfo, first_step: int,
                 values: Dict[str, Any]):
        """Advance one chunk; return it sampled, or None if no step was made.

        Only the steps on the sample and /clock grids are recorded (the
        solver skips the outputs of the others); the grid is continuous
        across passages: passage step p is the node's step first_step + p - 1.
        """
        plan = self.plan
        began = time.perf_counter()
        done_before = passage.steps
        record = passage.advance(plan.chunk_steps, record_every=plan.record_step,
                                 friction_every=plan.sample_step,
                                 record_phase=first_step - 1)
        wall = time.perf_counter() - began
        done = passage.steps - done_before
        if done == 0:
            return None
        chunk = make_chunk(record, first_step, info, plan, self._columns, passage.done, wall,
                           done, self._acquisition)
        chunk.markers = self._marker_shapes(passage, info, values)
        self._reporter.add(record, chunk)
        if passage.done:
            chunk.report = self._reporter.reports()
        return chunk

    def _marker_shapes(self, passage, info: PassageInfo, values: Dict[str, Any]):
        """Return (stamp, markers.Shapes) of the state when track/markers is due, else None."""
        rate = values['marker_rate_hz']
        now = time.monotonic()
        if not rate or now - self._marker_taken < 1.0 / rate:
            return None
        self._marker_taken = now
        snap = markers.passage_snapshot(passage, info.start_ns)
        return snap.stamp_ns, markers.shapes(passage.sim.model, snap,
                                             values['marker_exaggeration'])

    def _count(self, chunk: Chunk) -> None:
        with self._stats.lock:
            stats = self._stats
            stats.steps += chunk.steps
            stats.solver_wall_s += chunk.solver_wall_s
            stats.newton_sum += chunk.newton_sum
            stats.newton_max = max(stats.newton_max, chunk.newton_max)

    def _solver_error(self, message: str, kind: Optional[str] = None) -> None:
        """Log one line and count it; a repeated ``kind`` at most every 10 s."""
        if self._stop.is_set():
            return                       # shutting down: the logger's ROS may be gone
        now = time.monotonic()
        if kind is None or now - self._logged.get(kind, -math.inf) >= ERROR_REPEAT_S:
            self._log.error(message)
            if kind is not None:
                self._logged[kind] = now
        with self._stats.lock:
            self._stats.solver_errors += 1
            self._stats.last_error = message

    def _put(self, chunk) -> None:
        while not self._stop.is_set():
            try:
                self._queue.put(chunk, timeout=POLL_S)
                return
            except queue.Full:
                continue


def one_line(exc: BaseException) -> str:
    """Return an exception's text on one line (its type's name if it has none)."""
    text = ' '.join(str(exc).split())
    return text or type(exc).__name__

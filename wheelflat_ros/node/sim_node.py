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

"""The ROS 2 node ``track_sim``: passages of the flatted wheel, in simulated time.

Three threads share the work:

* the solver thread builds the :class:`~wheelflat_ros.solver.simulation.Simulation`,
  runs one passage after another in chunks of a few ms of simulated time
  (inside numba, the GIL released) and puts the sampled chunks on a bounded
  queue; parameter changes are taken at the start of a passage;
* the publisher thread takes the chunks in order and publishes every sample
  at the wall-clock time that holds ``real_time_factor`` (as soon as possible
  when behind, never dropping one);
* the main thread spins the executor: parameter services and the 1 Hz
  /diagnostics timer.

``main`` is the console script ``track_sim`` (also ``python -m
wheelflat_ros.node.track_sim``).  See docs/NODE.md.
"""

import contextlib
import math
import os
import queue
import re
import signal
import sys
import tempfile
import threading
import time
from typing import Any, Dict, List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from . import publishing, ros_params
from .. import schema
from ..schema import NODE_NAME, ParameterError

#: Chunks buffered between the solver and the publisher.
QUEUE_CHUNKS = 16
#: Behind schedule by more than this, the publisher restarts its schedule
#: from now instead of bursting to catch up.
MAX_LAG_S = 0.1
#: The target real-time factor counts as held above this fraction of it.
RTF_HELD = 0.95
#: Exit code of a start-up error (bad parameters or command line).
EXIT_USAGE = 2
#: How often the waiting threads look at the stop flag [s].
POLL_S = 0.05
#: A repeated solver error is logged at most this often (all are counted) [s].
ERROR_REPEAT_S = 10.0


class _Stats:
    """Counters the solver and publisher threads update and /diagnostics reads."""

    def __init__(self):
        self.lock = threading.Lock()
        self.steps = 0
        self.solver_wall_s = 0.0
        self.newton_sum = 0.0
        self.newton_max = 0          # since the last diagnostics
        self.solver_errors = 0
        self.last_error = ''
        self.samples = 0
        self.published_ns = 0
        self.passages_done = 0
        self.passage = -1
        self.scenario = 'starting: building the model'
        self.rtf = None
        self.lag_s = 0.0
        self.restarts = 0            # schedule restarts after falling behind

    def snapshot(self) -> Dict[str, Any]:
        with self.lock:
            snap = dict(vars(self))
            self.newton_max = 0
        del snap['lock']
        return snap


class _Cursor:
    """Where the solver thread is: parameters, model, step and passage counters."""

    def __init__(self, active: Dict[str, Any]):
        self.active = active     # the parameter set of the passages being run
        self.sim = None          # the Simulation of ``active`` (None: build it)
        self.step = 1            # continuous number of the next solver step
        self.start_ns = 0        # simulated time at the start of the next passage
        self.index = 0           # number of the next passage


class TrackSimNode(Node):
    """The node: ROS parameters from the schema, topics, and the two worker threads.

    Construct it (``argv`` only names the sources of bad start-up values in
    messages), add it to an executor, call :meth:`start`; :meth:`stop` ends
    the threads.  Raises ParameterError for bad start-up parameters.
    """

    def __init__(self, argv: Optional[Sequence[str]] = None, **kwargs):
        kwargs.setdefault('automatically_declare_parameters_from_overrides', False)
        super().__init__(NODE_NAME, **kwargs)
        try:
            # rclpy keeps what rcl matched to this node (params files, -p) here.
            overrides = dict(getattr(self, '_parameter_overrides', {}))
            values = ros_params.startup_values(overrides, ros_params.source_namer(argv))
        except ParameterError:
            self.destroy_node()
            raise
        self._warn_unmatched_files(argv, overrides)
        for spec in schema.PARAMETERS:
            self.declare_parameter(*ros_params.declaration(spec, values[spec.name]),
                                   ignore_override=True)
        self._values = values
        self._gate = ros_params.ParameterGate(values)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.plan = publishing.sampling_plan(values)
        self._columns = [j - 1 for j in values['instrumented_sleepers']]
        self._topics = publishing.TopicPublishers(self, self.plan,
                                                  values['instrumented_sleepers'],
                                                  values['publish_clock'])
        self._diagnostics = self.create_publisher(DiagnosticArray,
                                                  publishing.TOPIC_DIAGNOSTICS, 10)
        self._queue: 'queue.Queue[publishing.Chunk]' = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._stop = threading.Event()
        self._threads: List[threading.Thread] = []
        self._stats = _Stats()
        self._logged: Dict[str, float] = {}     # last log time of each repeated error
        self._built_once = False
        self._last_diag = (time.monotonic(), self._stats.snapshot())
        self._diag_timer = self.create_timer(
            1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        plan = self.plan
        note = '' if plan.exact else (
            f' (sample_rate_hz = {plan.requested_hz:g} is not 1/(k*time_step_s) for an '
            'integer k: the nearest is used)')
        self.get_logger().info(
            f'publishing one solver step in {plan.sample_step}: {plan.rate_hz:g} Hz of '
            f'simulated time{note}; /clock every {plan.clock_step} steps'
            f"{'' if values['publish_clock'] else ' (off)'}; real_time_factor "
            f"{values['real_time_factor']:g}")

    def _warn_unmatched_files(self, argv, overrides) -> None:
        """Say so when no params file applies to this node (rcl ignores it silently)."""
        files = ros_params.params_files(argv or [])
        rules = ros_params.param_assignments(argv or [])
        if files and not any(n in schema.BY_NAME and n not in rules for n in overrides):
            self.get_logger().warning(
                f"no parameter of {', '.join(files)} applies to "
                f'{self.get_fully_qualified_name()}: a params file applies through the '
                f"key '{self.get_fully_qualified_name()}', '/**' or, without a namespace, "
                f"'{self.get_name()}'")

    # -- lifecycle ------------------------------------------------------------

    def start(self) -> None:
        """Start the solver and publisher threads."""
        if self._threads:
            return
        self._threads = [
            threading.Thread(target=self._solver_loop, name='track_sim-solver', daemon=True),
            threading.Thread(target=self._publisher_loop, name='track_sim-publisher',
                             daemon=True)]
        for thread in self._threads:
            thread.start()

    def stop(self, timeout: float = 0.5) -> bool:
        """Stop the threads; True if they all ended within ``timeout`` seconds.

        The solver thread may be inside a chunk (milliseconds) or, at start-up,
        compiling the model; it is a daemon thread and never holds up exit.
        """
        self._stop.set()
        deadline = time.monotonic() + timeout
        for thread in self._threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        return not any(thread.is_alive() for thread in self._threads)

    @property
    def values(self) -> Dict[str, Any]:
        """Return the start-up parameter set (resolved)."""
        return dict(self._values)

    # -- parameters -------------------------------------------------------------

    def set_parameters_atomically(self, parameter_list):
        """Check against the schema first, for its reasons and type conversions."""
        gate = getattr(self, '_gate', None)
        if gate is None:
            return super().set_parameters_atomically(parameter_list)
        converted, _, reason = gate.check(parameter_list)
        if converted is None:
            return SetParametersResult(successful=False, reason=reason)
        return super().set_parameters_atomically(converted)

    def set_parameters(self, parameter_list):
        """Set each parameter on its own, as rclpy does, through the schema check."""
        return [self.set_parameters_atomically([param]) for param in parameter_list]

    def _on_set_parameters(self, params) -> SetParametersResult:
        converted, values, reason = self._gate.check(params)
        if converted is None:
            return SetParametersResult(successful=False, reason=reason)
        names = [n for n in self._gate.commit(values) if n in schema.BY_NAME]
        if names:
            self.get_logger().info(
                'accepted ' + ', '.join(f'{n} = {values[n]!r}' for n in names)
                + '; takes effect at the start of the next passage')
        return SetParametersResult(successful=True)

    # -- solver thread ----------------------------------------------------------

    def _solver_loop(self) -> None:
        cursor = _Cursor(dict(self._values))
        while not self._stop.is_set():
            try:
                self._passage(cursor)
            except Exception as exc:     # a running node keeps running
                self._solver_error(f'solver: {type(exc).__name__}: {_one_line(exc)}; '
                                   'rebuilding the model', kind='unexpected')
                cursor.sim = None
                self._stop.wait(1.0)

    def _passage(self, cursor: '_Cursor') -> None:
        """Take a parameter change, build the model if needed, run one passage."""
        # Imported here, so that a bad command line is refused (and a signal
        # handled) without waiting for numba to load; main() loads it first.
        from ..solver.simulation import SolverError
        index = cursor.index
        pending = self._gate.take()
        if pending is not None:
            names = schema.changed(cursor.active, pending)
            if names:
                self.get_logger().info(f'passage {index}: applying ' + ', '.join(
                    f'{n} = {pending[n]!r} (was {cursor.active[n]!r})' for n in names))
                if any(n != 'real_time_factor' for n in names):
                    cursor.sim = None
                cursor.active = pending
        active = cursor.active
        if cursor.sim is None:
            cursor.sim = self._build(active)
            if cursor.sim is None:
                return
        sim = cursor.sim
        try:
            passage = sim.start_passage()
        except SolverError as exc:
            self._solver_error(f'passage {index}: static equilibrium failed: '
                               f'{_one_line(exc)}; retrying', kind='static')
            self._stop.wait(1.0)
            return
        info = publishing.PassageInfo(
            index=index, start_ns=cursor.start_ns, speed_mps=sim.model.speed,
            spin_rad_s=sim.model.spin, gravity_mps2=active['gravity_mps2'],
            flat_entry_angle=passage.flat_angle_rad, rtf=active['real_time_factor'],
            scenario=_scenario(index, active, passage.flat_angle_rad))
        last_t = 0.0
        steps_before = cursor.step
        # only the steps on the sample and /clock grids are recorded (the
        # solver skips the outputs of the others); the grid is continuous
        # across passages: passage step p is the node's step steps_before + p - 1
        stride = self.plan.record_step
        failed = False
        try:
            while not self._stop.is_set() and not passage.done:
                began = time.perf_counter()
                done_before = passage.steps
                record = passage.advance(self.plan.chunk_steps, record_every=stride,
                                         record_phase=steps_before - 1)
                wall = time.perf_counter() - began
                done = passage.steps - done_before
                if done == 0:
                    break
                chunk = publishing.make_chunk(record, steps_before, info, self.plan,
                                              self._columns, passage.done, wall, done)
                cursor.step += done
                last_t = passage.time_s
                with self._stats.lock:
                    stats = self._stats
                    stats.steps += chunk.steps
                    stats.solver_wall_s += wall
                    stats.newton_sum += chunk.newton_sum
                    stats.newton_max = max(stats.newton_max, chunk.newton_max)
                self._put(chunk)
        except SolverError as exc:
            failed = True
            # Throttled: a scenario that fails every passage would flood the log.
            self._solver_error(f'passage {index}: {_one_line(exc)}; starting the next '
                               'passage', kind='solver')
        finally:
            # Simulated time goes on from the last step computed (published),
            # and a passage that published anything keeps its index.
            cursor.start_ns += int(round(last_t * 1e9))
            if cursor.step != steps_before:
                cursor.index += 1
        if failed and cursor.step == steps_before and not self._stop.is_set():
            # The first step already failed (the schema rules out passages
            # without a step): back off instead of spinning on the scenario.
            self._stop.wait(1.0)

    def _build(self, values: Dict[str, Any]):
        """Build the simulation; on failure log once and wait for a parameter change."""
        from ..solver.simulation import Simulation
        self.get_logger().info('building the model' + (
            '' if self._built_once else
            ' (the first run on a machine also compiles the numba kernels, 10-20 s)'))
        try:
            sim = Simulation(values)
        except Exception as exc:         # a running node keeps running
            self._solver_error(f'cannot build the model: {_one_line(exc)}; waiting for a '
                               'parameter change')
            while not self._stop.wait(0.2):
                if self._gate.has_news():
                    break
            return None
        self._built_once = True
        self.get_logger().info(f'model ready: {sim.model.n_dofs} unknowns, '
                               f'{sim.passage_steps()} steps per passage')
        return sim

    def _solver_error(self, message: str, kind: Optional[str] = None) -> None:
        """Log one line and count it; a repeated ``kind`` at most every 10 s."""
        now = time.monotonic()
        if kind is None or now - self._logged.get(kind, -math.inf) >= ERROR_REPEAT_S:
            self.get_logger().error(message)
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

    # -- publisher thread ---------------------------------------------------------

    def _publisher_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._publish_chunks()
            except Exception as exc:     # a running node keeps running
                if self._stop.is_set() or not self.context.ok():
                    return
                self.get_logger().error(
                    f'publisher: {type(exc).__name__}: {_one_line(exc)}; going on with '
                    'the next chunk', throttle_duration_sec=10.0)

    def _publish_chunks(self) -> None:
        topics = self._topics
        stats = self._stats
        anchor_wall = anchor_ns = None
        rtf = None
        while not self._stop.is_set():
            try:
                chunk = self._queue.get(timeout=POLL_S)
            except queue.Empty:
                continue
            if chunk.info.rtf != rtf:
                rtf = chunk.info.rtf
                anchor_wall = None
            with stats.lock:
                stats.passage = chunk.info.index
                stats.scenario = chunk.info.scenario
                stats.rtf = rtf
            clock, stamps = chunk.clock, chunk.stamps
            ci = si = 0
            lag = 0.0
            restarts = 0
            last_ns = None
            while ci < len(clock) or si < len(stamps):
                is_tick = ci < len(clock) and (si >= len(stamps) or clock[ci] <= stamps[si])
                ns = clock[ci] if is_tick else stamps[si]
                if rtf > 0.0:
                    now = time.monotonic()
                    if anchor_wall is None:
                        anchor_wall, anchor_ns = now, ns
                    due = anchor_wall + (ns - anchor_ns) * 1e-9 / rtf
                    lag = max(0.0, now - due)
                    if due > now:
                        if self._stop.wait(due - now):
                            return
                    elif lag > MAX_LAG_S:
                        anchor_wall, anchor_ns = now, ns
                        restarts += 1
                if is_tick:
                    topics.publish_clock(ns)
                    ci += 1
                else:
                    topics.publish_sample(chunk, si)
                    si += 1
                last_ns = ns
            with stats.lock:
                stats.samples += len(stamps)
                if last_ns is not None:
                    stats.published_ns = last_ns
                stats.passages_done += int(chunk.final)
                stats.lag_s = lag
                stats.restarts += restarts

    # -- diagnostics ---------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        snap = self._stats.snapshot()
        (before_wall, before), self._last_diag = self._last_diag, (now, snap)
        window = max(now - before_wall, 1e-9)
        achieved = (snap['published_ns'] - before['published_ns']) * 1e-9 / window
        steps = snap['steps'] - before['steps']
        solver_wall = snap['solver_wall_s'] - before['solver_wall_s']
        us_per_step = solver_wall / steps * 1e6 if steps else float('nan')
        newton_mean = (snap['newton_sum'] - before['newton_sum']) / steps if steps \
            else float('nan')
        solver_rtf = steps * self.plan.dt / solver_wall if solver_wall > 0 else float('nan')
        target = snap['rtf'] if snap['rtf'] is not None else self._values['real_time_factor']
        errors = snap['solver_errors'] - before['solver_errors']
        level = DiagnosticStatus.OK
        if target > 0.0 and achieved < RTF_HELD * target:
            level = DiagnosticStatus.WARN
            message = (f'real-time factor {achieved:.3g} below the target {target:g} '
                       f'(solver {us_per_step:.1f} us/step for a {self.plan.dt * 1e6:g} us '
                       'step)' if steps else f'real-time factor {achieved:.3g} below the '
                       f'target {target:g}: {snap["scenario"]}')
        elif target > 0.0:
            message = f'holding real-time factor {target:g}'
        else:
            message = f'running as fast as possible: real-time factor {achieved:.3g}'
        if errors:
            level = DiagnosticStatus.WARN
            message = f'{message}; solver error: {snap["last_error"]}'
        values = [
            ('real_time_factor_target', target),
            ('real_time_factor_achieved', achieved),
            ('solver_real_time_factor', solver_rtf),
            ('solver_us_per_step', us_per_step),
            ('time_step_us', self.plan.dt * 1e6),
            ('newton_iterations_mean', newton_mean),
            ('newton_iterations_max', snap['newton_max']),
            ('samples_published', snap['samples']),
            ('sample_rate_hz', self.plan.rate_hz),
            ('passages_done', snap['passages_done']),
            ('passage_index', snap['passage']),
            ('simulated_time_s', snap['published_ns'] * 1e-9),
            ('publish_lag_s', snap['lag_s']),
            ('schedule_restarts', snap['restarts']),
            ('queue_chunks', self._queue.qsize()),
            ('solver_errors', snap['solver_errors']),
            ('scenario', snap['scenario']),
        ]
        self._diagnostics.publish(publishing.diagnostics(
            f'{self.get_fully_qualified_name().lstrip("/")}: simulation', level, message,
            values, snap['published_ns']))


def _scenario(index: int, p: Dict[str, Any], angle_rad: float) -> str:
    return (f"passage {index}: {p['speed_kmh']:g} km/h, flat {p['flat_length_mm']:g} mm "
            f'entering at {math.degrees(angle_rad):.1f} deg '
            f"({p['flat_angle_mode']}), {p['contact_model']} contact, "
            f"x {p['start_position_m']:g} -> {p['end_position_m']:g} m")


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split())
    return text or type(exc).__name__


def _rcl_message(exc: BaseException) -> str:
    """Return an rcl error as one readable line (without the C source locations)."""
    text = re.sub(r',? at (/\S+|\S+\.c):\d+', '', _one_line(exc))
    return text.replace('failed to initialize rcl: ', '')


@contextlib.contextmanager
def _stderr_held():
    """Hold what C code writes to stderr; replay it unless the block raises.

    rcl logs its own line when it rejects the command line; the node prints
    one clear line instead.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not failed:
                held.seek(0)
                data = held.read()
                if data:
                    os.write(2, data)


def _fail(message: str) -> int:
    print(f"{NODE_NAME}: error: {' '.join(message.split())}", file=sys.stderr, flush=True)
    return EXIT_USAGE


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the node until SIGINT or SIGTERM (then exit 0); return 2 on a start-up error."""
    argv = list(sys.argv if args is None else args)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(argv, stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(argv: List[str], stop: threading.Event) -> int:
    try:
        ros_params.check_params_files(argv)
        with _stderr_held():
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except ParameterError as exc:
        return _fail(str(exc))
    except Exception as exc:             # rcl's RCLError: bad command line
        return _fail(_rcl_message(exc))
    try:
        node = TrackSimNode(argv=argv)
    except ParameterError as exc:
        rclpy.try_shutdown()
        return _fail(str(exc))
    except Exception as exc:             # e.g. an invalid remap
        rclpy.try_shutdown()
        return _fail(_rcl_message(exc))
    try:
        # numba and the solver load here (~1 s), so that a broken install
        # ends the process with one line instead of leaving a node without
        # a solver.
        from ..solver import simulation  # noqa: F401
    except Exception as exc:             # an ImportError, or one raised by numba
        node.destroy_node()
        rclpy.try_shutdown()
        _fail(f'cannot load the solver: {type(exc).__name__}: {_one_line(exc)}')
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.start()
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=POLL_S)
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    finally:
        node.stop(timeout=0.5)
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown(timeout_sec=0.1)
        rclpy.try_shutdown()
    # ROS is shut down and the node has left the graph.  Leave now: the
    # interpreter's own teardown (numba's, mostly) takes another ~0.3 s, and
    # a solver thread still compiling at start-up would not stop at all.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == '__main__':
    sys.exit(main())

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

"""The node ``track_sim``: passages of the flatted wheel, in simulated time.

Three threads share the work:

* the solver thread runs the ROS-free :class:`~.worker.SolverWorker`: it
  loads the solver, builds the
  :class:`~wheelflat_ros.solver.simulation.Simulation`, runs one passage
  after another in chunks of a few ms of simulated time (inside numba, the
  GIL released) and puts the sampled chunks on a bounded queue; parameter
  changes are taken at the start of a passage;
* the publisher thread takes the chunks in order and publishes every sample
  at the wall-clock time that holds ``real_time_factor`` (:mod:`.pacing`: as
  soon as possible when behind, never dropping one);
* the main thread spins the executor: parameter services and the 1 Hz
  /diagnostics timer (its figures from :mod:`.diagnostics`).

Both worker threads are daemon threads.  The solver thread looks at the
stop flag between chunks; a first start's compile runs in a child process
it ends at once, and the solver's import or a model build is ended by an
exception raised in the thread (see :meth:`TrackSimNode.stop` and
docs/NODE.md, "Shutdown").
"""

import math
import queue
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from visualization_msgs.msg import MarkerArray

from . import command_line, diagnostics, markers, publishing, ros_params
from .diagnostics import Stats
from .pacing import instants, Schedule
from .worker import one_line, POLL_S, SolverWorker
from .. import schema
from ..compat import raise_in_thread
from ..model import irregularity
from ..schema import NODE_NAME, ParameterError
from ..topics import passage_log
from ..topics.catalogue import FRAME_TRACK, TOPIC_DIAGNOSTICS, TOPIC_REPORT, topic_set
from ..topics.chunks import Chunk
from ..wayside.sampling import sampling_plan

#: Chunks buffered between the solver and the publisher.
QUEUE_CHUNKS = 16
#: Exit status when the solver cannot be loaded at all (a broken install).
EXIT_NO_SOLVER = 1


def startup_line(values: Dict[str, Any]) -> str:
    """Return the start-up log's scenario line: vehicle, sensors, the rail, the passage."""
    return (f"vehicle_model {values['vehicle_model']}, sensor_model "
            f"{values['sensor_model']}, {schema.rail_description(values)}; "
            f'{passage_log.headline(values)}, {values["n_sleepers"]} sleepers')


class TrackSimNode(Node):
    """The node: ROS parameters from the schema, topics, and the two worker threads.

    Construct it (``argv``, the process's command line, names the sources of
    bad start-up values in messages and is checked for unknown names), add
    it to an executor, call :meth:`start`; :meth:`stop` ends the threads.
    Raises ParameterError for bad start-up parameters (the node destroyed).
    """

    def __init__(self, argv: Optional[Sequence[str]] = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            values = self._declare_parameters(argv, kwargs)
            # read once, here: rail_profile_csv is read-only, and a file is
            # never read again while the node runs
            self._rail_profile = irregularity.read_rail_profile(values)
        except ParameterError:
            self.destroy_node()
            raise
        self._values = values
        self._gate = ros_params.ParameterGate(values)
        # Public rclpy hooks: the pre-set callback converts (ROS's type
        # rules) and checks against the schema, the on-set one refuses with
        # the schema's reason or accepts (ros_params.Refusal says why both).
        self.add_pre_set_parameters_callback(self._pre_set_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # one log line per request, however many parameters it sets
        self._accepted = ros_params.AcceptedLog(self.get_logger())
        ros_params.guard_parameter_services(self, self._accepted)

        self.plan = sampling_plan(values)
        self._topics = publishing.TopicPublishers(self, self.plan, topic_set(values),
                                                  values['publish_clock'])
        self._diagnostics = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        self._markers = self.create_publisher(MarkerArray, markers.TOPIC_MARKERS, 2)
        self._marker_bytes = markers.MarkerBytes(FRAME_TRACK)
        self._report = self.create_publisher(DiagnosticArray, TOPIC_REPORT,
                                             publishing.report_qos())
        self._queue: 'queue.Queue[Chunk]' = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._stop = threading.Event()
        self._threads: List[threading.Thread] = []
        self._tally: Optional[passage_log.PassageTally] = None   # the publisher's
        self._passage_logged = -math.inf     # wall time of the last passage line
        self._passages_not_logged = 0
        self._solver_region = threading.Lock()   # guards _in_solver and _interrupted
        self._in_solver = True
        self._interrupted = False
        self._stats = Stats()
        self._worker = SolverWorker(values, self._rail_profile, self.plan, self._gate,
                                    self._stats, self._stop, self._queue, self.get_logger())
        self._last_diag = (time.monotonic(), self._stats.snapshot())
        self._diag_timer = self.create_timer(
            1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._log_plan(values)

    def _declare_parameters(self, argv, kwargs) -> Dict[str, Any]:
        """Declare every schema parameter; return the validated start-up set.

        rclpy resolves each value from the overrides (params files, ``-p``,
        ``parameter_overrides``) at declaration.  They are declared first
        with dynamic typing, so that a value of any type arrives and gets the
        schema's one-line error; then again with their descriptors.
        """
        given = self._override_sources(argv, kwargs)
        unknown = [n for n in given if n not in schema.BY_NAME and not ros_params.is_ros_own(n)]
        if unknown:
            raise ParameterError(f'{given[unknown[0]]}: {schema.unknown_parameter(unknown[0])}; '
                                 f'{schema.TABLE_HINT}')
        untyped = ParameterDescriptor(dynamic_typing=True)
        resolved = {}
        for spec in schema.PARAMETERS:
            default = ros_params.to_ros(spec, spec.default).value if spec.default != [] \
                else None
            resolved[spec.name] = self.declare_parameter(spec.name, default, untyped)
            self.undeclare_parameter(spec.name)
        values = ros_params.startup_values(
            resolved, lambda name: given.get(name, 'parameter override'))
        declarations = [ros_params.declaration(spec, values[spec.name])
                        for spec in schema.PARAMETERS]
        # rclpy declares an empty list by its type only, without a value, and
        # its get_parameters service answers nothing for a request that names
        # one (`ros2 param dump` of the node came back empty).  So an empty
        # list is declared writable, given its typed empty value (before the
        # change callbacks exist), and then its own descriptor (read-only for
        # the parameters that are): rclpy's public set_descriptor.
        empty = [spec for spec in schema.PARAMETERS
                 if spec.type in ('int_list', 'float_list') and not values[spec.name]]
        final = {spec.name: ros_params.descriptor(spec) for spec in empty}
        self.declare_parameters('', [
            (name, value, ParameterDescriptor(description=desc.description))
            if name in final else (name, value, desc) for name, value, desc in declarations],
            ignore_override=True)
        if empty:
            self.set_parameters([ros_params.to_ros(spec, []) for spec in empty])
            for spec in empty:
                final[spec.name].type = ros_params.ROS_TYPES[spec.type].value
                self.set_descriptor(spec.name, final[spec.name])
        self._warn_unmatched_files(argv, kwargs, given)
        return values

    def _override_sources(self, argv, kwargs) -> Dict[str, str]:
        """Where each override of this node comes from (command_line, the adapter)."""
        line = list(argv or []) + ['--ros-args'] + list(kwargs.get('cli_args') or [])
        given = command_line.sources(line, self.get_fully_qualified_name())
        for param in kwargs.get('parameter_overrides') or []:
            given[param.name] = 'parameter override'
        return given

    def _warn_unmatched_files(self, argv, kwargs, given: Dict[str, str]) -> None:
        """Say so when no params file applies to this node (rcl ignores it silently)."""
        files = command_line.params_files(list(argv or []) + ['--ros-args']
                                          + list(kwargs.get('cli_args') or []))
        if files and not any(source.startswith('params file') for source in given.values()):
            fqn = self.get_fully_qualified_name()
            self.get_logger().warning(
                f"no parameter of {', '.join(files)} applies to {fqn}: a params file applies "
                f"through the key '{fqn}', '/**' or, without a namespace, '{self.get_name()}'")

    def _log_plan(self, values: Dict[str, Any]) -> None:
        self.get_logger().info(startup_line(values))
        plan = self.plan
        note = '' if plan.exact else (
            f' (sample_rate_hz = {plan.requested_hz:g} is not 1/(k*time_step_s) for an '
            'integer k: the nearest is used)')
        self.get_logger().info(
            f'publishing one solver step in {plan.sample_step}: {plan.rate_hz:g} Hz of '
            f'simulated time{note}; /clock every {plan.clock_step} steps'
            f"{'' if values['publish_clock'] else ' (off)'}; real_time_factor "
            f"{values['real_time_factor']:g}")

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

        The publisher ends within POLL_S.  The solver thread ends at the end
        of its chunk (milliseconds), or at once when it waits for a child
        compiling the kernels.  If it has not ended after 2 POLL_S, it is
        inside the solver's import or a model build (a second or so, which
        it does not look at the flag during): it is then made to raise
        :class:`_Stopped` at its next Python instruction
        (:func:`~wheelflat_ros.compat.raise_in_thread`), which ends it once the native call it is
        in returns.  It is a daemon thread, so a process that exits does not
        wait for it; it touches nothing of ROS once stopped.
        """
        self._stop.set()
        deadline = time.monotonic() + timeout
        for thread in self._threads:
            thread.join(max(0.0, min(deadline, time.monotonic() + 2 * POLL_S)
                            - time.monotonic()))
        self._interrupt_solver()
        while any(thread.is_alive() for thread in self._threads) \
                and time.monotonic() < deadline:
            for thread in self._threads:
                thread.join(max(0.0, min(deadline, time.monotonic() + POLL_S)
                                - time.monotonic()))
            self._interrupt_solver()             # again, if the last one was dropped
        return not any(thread.is_alive() for thread in self._threads)

    def _interrupt_solver(self) -> None:
        """Raise _Stopped in the solver thread while it is in its loop: once, or again if dropped.

        An asynchronous exception that lands while the thread runs a Python
        callback of a native library (llvmlite calls one when numba loads a
        cached kernel) cannot leave the callback: CPython hands it to
        ``sys.unraisablehook`` and the native call goes on.
        :func:`_drop_stopped` keeps that quiet and notes it, and it is raised
        again here.
        """
        with self._solver_region:
            solver = self._threads[0] if self._threads else None
            if _DROPPED.is_set():
                _DROPPED.clear()
                self._interrupted = False
            if self._in_solver and not self._interrupted and solver is not None \
                    and solver.is_alive():
                _watch_unraisable()
                self._interrupted = raise_in_thread(solver, _Stopped)

    @property
    def values(self) -> Dict[str, Any]:
        """Return the start-up parameter set (resolved)."""
        return dict(self._values)

    @property
    def fatal(self) -> Optional[str]:
        """Return why the node cannot run (the solver cannot be loaded: one line), or None."""
        return self._worker.fatal

    # -- parameters -------------------------------------------------------------

    def _pre_set_parameters(self, params: List[RosParameter]) -> List[RosParameter]:
        """Convert a change to the declared types, or stand in a refusal for it."""
        converted, _, reason = self._gate.check(params)
        if converted is not None:
            return converted
        stand_in = self.get_parameter('real_time_factor')
        return [ros_params.Refusal(stand_in, reason)]

    def _on_set_parameters(self, params: List[RosParameter]) -> SetParametersResult:
        refusal = next((p for p in params if isinstance(p, ros_params.Refusal)), None)
        if refusal is not None:
            return SetParametersResult(successful=False, reason=refusal.reason)
        converted, values, reason = self._gate.check(params)
        if converted is None:
            return SetParametersResult(successful=False, reason=reason)
        names = [n for n in self._gate.commit(values) if n in schema.BY_NAME]
        if names:
            self._accepted.add(names, values)
        return SetParametersResult(successful=True)

    # -- solver thread ----------------------------------------------------------

    def _solver_loop(self) -> None:
        # stop() may raise _Stopped in this thread while _in_solver holds;
        # the flag falls under the lock, so none is raised after it, and one
        # raised before is delivered by the calls after the inner block at
        # the latest (CPython checks for it after every call).
        try:
            try:
                self._worker.run()
            finally:
                with self._solver_region:
                    self._in_solver = False
            time.sleep(0)
        except _Stopped:
            pass

    # -- publisher thread ---------------------------------------------------------

    def _publisher_loop(self) -> None:
        schedule = Schedule()
        while not self._stop.is_set():
            try:
                chunk = self._queue.get(timeout=POLL_S)
            except queue.Empty:
                continue
            try:
                self._publish_chunk(chunk, schedule)
            except Exception as exc:     # a running node keeps running
                if self._stop.is_set() or not self.context.ok():
                    return
                self.get_logger().error(
                    f'publisher: {type(exc).__name__}: {one_line(exc)}; going on with '
                    'the next chunk', throttle_duration_sec=10.0)

    def _publish_chunk(self, chunk: Chunk, schedule: Schedule) -> None:
        """Publish the ticks and samples of ``chunk``, each when it is due."""
        schedule.set_rtf(chunk.info.rtf)
        with self._stats.lock:
            self._stats.passage = chunk.info.index
            self._stats.scenario = chunk.info.scenario
            self._stats.rtf = chunk.info.rtf
        restarts = schedule.restarts
        last_ns = None
        began = time.monotonic()
        for ns, is_tick, i in instants(chunk):
            wait = schedule.wait_s(ns, time.monotonic())
            if wait > 0.0 and self._stop.wait(wait):
                return
            if is_tick:
                self._topics.publish_clock(ns)
            else:
                self._topics.publish_sample(chunk, i)
            last_ns = ns
        with self._stats.lock:
            stats = self._stats
            stats.samples += chunk.n_samples
            if last_ns is not None:
                stats.published_ns = last_ns
            stats.passages_done += int(chunk.final)
            stats.lag_s = schedule.lag_s
            stats.restarts += schedule.restarts - restarts
        if chunk.report is not None:
            self._report.publish(publishing.report_array(chunk.report, chunk.info,
                                                         last_ns))
        if chunk.markers is not None:
            stamp_ns, shapes = chunk.markers
            self._markers.publish(self._marker_bytes.pack(shapes, stamp_ns))
        self._log_passage(chunk, began, time.monotonic())

    def _log_passage(self, chunk: Chunk, began: float, ended: float) -> None:
        """Add a published chunk to its passage's tally; log the passage after its last."""
        if chunk.quiet:                  # the track between trains: no passage
            return
        tally = self._tally
        if tally is None or tally.index != chunk.info.index:
            tally = passage_log.PassageTally(chunk.info.index, 1 + len(chunk.axles))
            self._tally = tally
        tally.add(chunk, began, ended)
        if not chunk.final:
            return
        self._tally = None
        if ended - self._passage_logged < passage_log.LOG_EVERY_S:
            self._passages_not_logged += 1
            return
        self.get_logger().info(tally.line(chunk.info.headline, self.plan.rate_hz,
                                          self._passages_not_logged))
        self._passage_logged = ended
        self._passages_not_logged = 0

    # -- diagnostics ---------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        snap = self._stats.snapshot()
        (before_wall, before), self._last_diag = self._last_diag, (now, snap)
        dt = self.plan.dt
        figures = diagnostics.rates(snap, before, max(now - before_wall, 1e-9), dt,
                                    self._values['real_time_factor'])
        level, message = diagnostics.level(snap, before, (before_wall, now), figures, dt)
        values = diagnostics.status_values(snap, figures, dt, self.plan.rate_hz,
                                           self._queue.qsize())
        self._diagnostics.publish(publishing.diagnostics(
            f'{self.get_fully_qualified_name().lstrip("/")}: simulation',
            publishing.STATUS_LEVELS[level], message, values, snap['published_ns']))


class _Stopped(BaseException):
    """Raised in the solver thread by stop() to end an import or a model build.

    A BaseException, so that no library's ``except Exception`` takes it.
    """


#: Set when a _Stopped was dropped (it landed in a native library's callback).
_DROPPED = threading.Event()
_hooked = []


def _drop_stopped(unraisable, previous) -> None:
    """sys.unraisablehook: note a dropped _Stopped without printing it; pass on the rest."""
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, _Stopped):
        _DROPPED.set()
        return
    previous(unraisable)


def _watch_unraisable() -> None:
    """Install :func:`_drop_stopped` once per process (before a _Stopped is first raised)."""
    if not _hooked:
        _hooked.append(True)
        previous = sys.unraisablehook
        sys.unraisablehook = lambda unraisable: _drop_stopped(unraisable, previous)

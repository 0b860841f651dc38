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

"""The node's /diagnostics figures: counters, their rates over a window, a level.

The solver and publisher threads count into one :class:`Stats`; the 1 Hz
diagnostics timer takes a :meth:`Stats.snapshot` and compares it with the
one before: :func:`rates` gives the window's per-second figures,
:func:`level` its level ('OK' or 'WARN') and message, :func:`status_values`
the key/value pairs of the status.  The node (:mod:`.sim_node`) builds the
DiagnosticArray from them.  No ROS import here.
"""

import math
import threading
import time
from typing import Any, Dict, List, Tuple

#: The target real-time factor counts as held above this fraction of it.
RTF_HELD = 0.95
#: What /diagnostics says while the first model is built.
STARTING = ('starting: loading the solver and building the model (the first start on a '
            'machine also compiles the numba kernels)')


class Stats:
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
        self.scenario = STARTING
        self.rtf = None
        self.lag_s = 0.0
        self.restarts = 0            # schedule restarts after falling behind
        self.building = STARTING     # what the solver thread builds ('' when running)
        self.build_began = time.monotonic()
        self.built = ''              # what it built last
        self.build_ended = -math.inf  # monotonic time the last build ended
        self.trains_late = 0         # trains that started late (solver_workers behind)
        self.train_delay_s = 0.0     # the last late train's delay, s of quiet track added
        self.late = ''               # which train was late and by how much

    def snapshot(self) -> Dict[str, Any]:
        """Return every counter by name; ``newton_max`` starts again from 0."""
        with self.lock:
            snap = dict(vars(self))
            self.newton_max = 0
        del snap['lock']
        return snap


def rates(snap, before, window: float, dt: float, rtf_default: float) -> Dict[str, float]:
    """Return the per-second figures of the last diagnostics window.

    ``snap`` and ``before`` are the snapshots at its end and its start,
    ``window`` its wall seconds, ``dt`` the solver time step, and
    ``rtf_default`` the target before any chunk was published.
    """
    steps = snap['steps'] - before['steps']
    solver_wall = snap['solver_wall_s'] - before['solver_wall_s']
    nan = float('nan')
    return {
        'target': snap['rtf'] if snap['rtf'] is not None else rtf_default,
        'achieved': (snap['published_ns'] - before['published_ns']) * 1e-9 / window,
        'steps': steps,
        'us_per_step': solver_wall / steps * 1e6 if steps else nan,
        'newton_mean': (snap['newton_sum'] - before['newton_sum']) / steps if steps
        else nan,
        'solver_rtf': steps * dt / solver_wall if solver_wall > 0 else nan,
    }


def level(snap, before, window, figures, dt: float) -> Tuple[str, str]:
    """Level and message: OK, or WARN for a missed target or a solver error.

    ``window`` is the (start, end) monotonic wall time of the snapshots
    ``before`` and ``snap``, ``figures`` their :func:`rates`.  While the model
    is being built (at start-up: loading the solver and maybe compiling it;
    later, after a parameter change) nothing is published: a target missed
    only by the build's share of the window is that phase, not a slow solver.
    """
    target, achieved = figures['target'], figures['achieved']
    missed = target > 0.0 and achieved < RTF_HELD * target
    build, build_s = build_in(snap, window)
    running_s = max(window[1] - window[0] - build_s, 1e-9)
    explained = missed and build and \
        achieved * (window[1] - window[0]) / running_s >= RTF_HELD * target
    name = 'OK'
    if snap['samples'] == 0:
        message = snap['building'] or 'starting: model ready, waiting for the first samples'
    elif explained:
        message = (f'{build}: nothing is published while the model builds (real-time '
                   f'factor {achieved:.3g} over the last second)')
    elif missed:
        name = 'WARN'
        message = (f'real-time factor {achieved:.3g} below the target {target:g} '
                   f'(solver {figures["us_per_step"]:.1f} us/step for a '
                   f'{dt * 1e6:g} us step)' if figures['steps'] else
                   f'real-time factor {achieved:.3g} below the target {target:g}: '
                   f'{snap["scenario"]}')
    elif target > 0.0:
        message = f'holding real-time factor {target:g}'
    else:
        message = f'running as fast as possible: real-time factor {achieved:.3g}'
    if snap['solver_errors'] - before['solver_errors']:
        name = 'WARN'
        message = f'{message}; solver error: {snap["last_error"]}'
    if snap['trains_late'] - before['trains_late']:
        name = 'WARN'
        message = f'{message}; {snap["late"]}'
    return name, message


def build_in(snap, window) -> tuple:
    """Return (what was built, seconds of building) within the wall-time ``window``."""
    start, end = window
    if snap['building']:
        return snap['building'], max(0.0, end - max(start, snap['build_began']))
    if snap['build_ended'] > start:
        return snap['built'], snap['build_ended'] - max(start, snap['build_began'])
    return '', 0.0


def status_values(snap, figures, dt: float, rate_hz: float,
                  queue_chunks: int) -> List[Tuple[str, Any]]:
    """Return the key/value pairs of the node's status, in the order published."""
    return [
        ('real_time_factor_target', figures['target']),
        ('real_time_factor_achieved', figures['achieved']),
        ('solver_real_time_factor', figures['solver_rtf']),
        ('solver_us_per_step', figures['us_per_step']),
        ('time_step_us', dt * 1e6),
        ('newton_iterations_mean', figures['newton_mean']),
        ('newton_iterations_max', snap['newton_max']),
        ('samples_published', snap['samples']),
        ('sample_rate_hz', rate_hz),
        ('passages_done', snap['passages_done']),
        ('passage_index', snap['passage']),
        ('simulated_time_s', snap['published_ns'] * 1e-9),
        ('publish_lag_s', snap['lag_s']),
        ('schedule_restarts', snap['restarts']),
        ('queue_chunks', queue_chunks),
        ('solver_errors', snap['solver_errors']),
        ('trains_late', snap['trains_late']),
        ('train_delay_s', snap['train_delay_s']),
        ('scenario', snap['scenario']),
    ]

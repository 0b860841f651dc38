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

"""The node's solver worker without ROS: passages, chunks on its queue, changes, stop.

The worker runs in a thread of this process as the node's solver thread
runs it, with a stand-in for the node's parameter gate (the same ``take``
and ``has_news``) and a logger that keeps its lines; nothing here imports
rclpy.  The passages are short (0.4 m at 100 km/h: three chunks of 5 ms)
and the queue holds one chunk, so the worker is held inside a passage while
the test commits a change.
"""

import queue
import subprocess
import sys
import threading
import time

import pytest

from wheelflat_ros import schema
from wheelflat_ros.model import irregularity
from wheelflat_ros.node.diagnostics import Stats
from wheelflat_ros.node.worker import SolverWorker
from wheelflat_ros.wayside.sampling import sampling_plan

#: Three chunks a passage, 5 kHz samples, as fast as possible.
OVERRIDES = {
    'start_position_m': 5.2,
    'end_position_m': 5.6,
    'sample_rate_hz': 5000.0,
    'real_time_factor': 0.0,
}
#: The first run may compile the numba kernels (in a child process).
TIMEOUT_S = 600.0


class Gate:
    """The node's parameter gate as the worker sees it: an accepted set, taken once."""

    def __init__(self, values):
        self._lock = threading.Lock()
        self._pending = dict(values)
        self._news = False

    def commit(self, updates):
        with self._lock:
            self._pending = schema.resolve(updates, base=self._pending)
            self._news = True

    def has_news(self):
        with self._lock:
            return self._news

    def take(self):
        with self._lock:
            if not self._news:
                return None
            self._news = False
            return dict(self._pending)


class Log:
    """A logger that keeps every line."""

    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(('info', text))

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


class Running:
    """A worker running in a thread, its chunks taken one at a time."""

    def __init__(self, overrides):
        self.values = schema.resolve(overrides)
        self.plan = sampling_plan(self.values)
        self.gate = Gate(self.values)
        self.stats = Stats()
        self.stop = threading.Event()
        self.chunks = queue.Queue(maxsize=1)
        self.log = Log()
        self.worker = SolverWorker(self.values, irregularity.read_rail_profile(self.values),
                                   self.plan, self.gate, self.stats, self.stop, self.chunks,
                                   self.log)
        self.thread = threading.Thread(target=self.worker.run, daemon=True)
        self.thread.start()

    def next(self, timeout=TIMEOUT_S):
        return self.chunks.get(timeout=timeout)

    def first_of_a_passage(self):
        """Take chunks until the first one of a passage after the next."""
        before, chunk = self.next(), self.next()
        while not before.final:
            before, chunk = chunk, self.next()
        return chunk

    def builds(self):
        """Return how many times the worker built a model so far."""
        return sum(text.startswith('building the model') for _, text in self.log.lines)

    def until_passage(self, index):
        """Take chunks until the first one of passage ``index``; return all taken."""
        taken = []
        while not taken or taken[-1].info.index < index:
            taken.append(self.next())
        return taken

    def end(self):
        self.stop.set()
        self.thread.join(5.0)
        return not self.thread.is_alive()


@pytest.fixture(scope='module')
def running():
    run = Running(OVERRIDES)
    yield run
    run.end()


def test_the_worker_imports_no_ros():
    probe = ('import sys; import wheelflat_ros.node.worker; '
             "print(sorted(m for m in sys.modules if m.split('.')[0] in "
             "('rclpy', 'rcl_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs', "
             "'diagnostic_msgs', 'visualization_msgs', 'rosgraph_msgs')))")
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]'


def test_a_passage_is_its_chunks_on_the_queue(running):
    chunks = running.until_passage(1)
    first, second = chunks[:-1], chunks[-1]
    assert [c.info.index for c in first] == [0] * len(first)
    assert len(first) == 3 and [c.final for c in first] == [False, False, True]
    assert first[-1].report is not None and all(c.report is None for c in first[:-1])
    assert first[0].markers is not None      # the first chunk's state is drawn
    steps = sum(c.steps for c in first)
    assert steps == pytest.approx(0.4 / (100 / 3.6) / running.plan.dt, abs=1)
    # one sample grid, from step 1 of the first passage on across passages
    dt_ns = round(running.plan.dt * 1e9)
    stamps = [ns for c in chunks for ns in c.stamps]
    step_ns = running.plan.sample_step * dt_ns
    assert {b - a for a, b in zip(stamps, stamps[1:])} == {step_ns}
    assert all(ns % step_ns == 0 for ns in stamps)
    # the next passage starts where the last step of this one ended
    assert second.info.start_ns == steps * dt_ns
    assert [c.info.rtf for c in chunks] == [0.0] * len(chunks)
    with running.stats.lock:
        assert running.stats.steps >= steps
        assert running.stats.building == '' and running.stats.solver_errors == 0
    assert running.worker.fatal is None
    assert any(text.startswith('model ready: ') for _, text in running.log.lines)


def test_a_change_is_taken_at_the_next_passage_start(running):
    # Held inside a passage: its first chunk taken, at most its second on
    # the queue and its third waiting to be put.
    chunk = running.first_of_a_passage()
    now = chunk.info.index
    assert not chunk.final and chunk.info.rtf == 0.0
    builds = running.builds()
    running.gate.commit({'real_time_factor': 2.0})
    rest = running.until_passage(now + 1)
    assert [(c.info.index, c.info.rtf) for c in rest[:-1]] == [(now, 0.0)] * 2
    assert rest[-1].info.index == now + 1 and rest[-1].info.rtf == 2.0
    assert ('info', f'passage {now + 1}: applying real_time_factor = 2.0 (was 0.0)') \
        in running.log.lines
    assert running.builds() == builds
    # real_time_factor needs no new model; speed_kmh does, at the next passage
    running.gate.commit({'speed_kmh': 80.0})
    later = running.until_passage(now + 2)
    assert len(later) == 3 and running.builds() == builds + 1
    assert all(c.info.speed_mps == pytest.approx(100 / 3.6) for c in later[:-1])
    assert later[-1].info.speed_mps == pytest.approx(80 / 3.6)
    with running.stats.lock:
        assert running.stats.built == f'rebuilding the model for passage {now + 2} ' \
            '(a parameter change)'


def test_stop_ends_the_worker(running):
    assert running.thread.is_alive()
    running.stop.set()
    # the worker may wait on a full queue: it looks at the flag between tries
    began = time.monotonic()
    running.thread.join(5.0)
    assert not running.thread.is_alive()
    assert time.monotonic() - began < 5.0
    steps = running.stats.steps
    time.sleep(0.2)
    assert running.stats.steps == steps


def test_a_change_under_trains_is_taken_at_the_next_train(tmp_path):
    """A day of trains: the log names the train a change applies from; a new model if needed."""
    (tmp_path / 'one.yaml').write_text(
        'vehicles:\n  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    run = Running({'vehicle_model': 'train', 'train_file': str(tmp_path / 'one.yaml'),
                   'train_headway_s': 0.01, 'real_time_factor': 0.0, 'speed_kmh': 160.0})
    try:
        first = run.next()
        now = first.info.index
        builds = run.builds()
        run.gate.commit({'report_warn_kn': 150.0})
        rest = run.until_passage(now + 1)
        assert ('info', f'train {now + 1}: applying report_warn_kn = 150.0 (was 350.0)') \
            in run.log.lines
        assert run.builds() == builds
        run.gate.commit({'speed_kmh': 150.0})
        later = run.until_passage(rest[-1].info.index + 1)
        assert run.builds() == builds + 1
        assert ('info', f'train {later[-1].info.index}: applying speed_kmh = 150.0 (was '
                '160.0)') in run.log.lines
        assert later[-1].info.speed_mps == pytest.approx(150 / 3.6)
    finally:
        assert run.end()

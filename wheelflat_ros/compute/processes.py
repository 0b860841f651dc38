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

"""Long-lived worker processes: :class:`ProcessPool` and the body of its workers.

The processes come from multiprocessing's forkserver, not ``fork``: the
node has threads, and a fork copies only the forking one.  A worker keeps
what its task caches between jobs (a built model, compiled kernels).
"""

import atexit
import collections
import logging
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import threading

from .. import compat
from .errors import one_line
from .jobs import JobPool

#: A job whose worker process died this many times fails.
MAX_DEATHS = 3
#: Worker processes that end before they are ready this many times in a row break the pool.
MAX_START_FAILURES = 3
#: Seconds ``close()`` waits for a killed worker process.
CLOSE_GRACE_S = 5.0

_log = logging.getLogger(__name__)


def serve_jobs(conn, task: bytes) -> None:
    """Compute the jobs that come over ``conn`` one at a time, until it closes.

    The body of a ProcessPool's worker process; ``task`` is the pickled
    task.  Its parent is the forkserver.  First of all, while the server
    cannot end yet (this process holds a copy of its lifeline), it has the
    kernel end it with the server (``compat.end_with_parent``), then drops
    that copy (``compat.release_forkserver_lifeline``): the server ends when
    the pool's process does, even by SIGKILL, and this process with it.
    Ctrl-C in a terminal is the pool's process's to handle, not this one's.
    Replies: ``('ready',)`` once the task is loaded (or ``('broken',
    reason)``), then per job ``('ok', result)`` or ``('failed', reason)``.
    """
    compat.end_with_parent(os.getppid())
    compat.release_forkserver_lifeline()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        task = pickle.loads(task)
    except Exception as exc:                    # its module does not import here
        _reply(conn, pickle.dumps(('broken', f'cannot load the task: {one_line(exc)}')))
        return
    if not _reply(conn, pickle.dumps(('ready',))):
        return
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):             # the pool closed, or its process ended
            return
        if not _reply(conn, _computed(task, data)):
            return


def _computed(task, data: bytes) -> bytes:
    """Return the pickled reply to the pickled job ``data``."""
    try:
        return pickle.dumps(('ok', task(pickle.loads(data))), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:                    # the task raised, or its result does not pickle
        return pickle.dumps(('failed', one_line(exc)))


def _reply(conn, data: bytes) -> bool:
    """Send ``data`` to the pool; False if the pool is gone."""
    try:
        conn.send_bytes(data)
    except OSError:
        return False
    return True


class _Worker:
    """One worker process, the pool's end of its pipe, and the ticket it computes."""

    def __init__(self, process, conn):
        self.process = process
        self.conn = conn
        self.ticket = None          # the ticket handed to it, until its reply
        self.ready = False          # it has loaded the task
        self.broken = ''            # why it could not load the task


class ProcessPool(JobPool):
    """Compute the jobs in ``workers`` long-lived processes, one job each at a time.

    The forkserver imports this module and the task's once
    (``set_forkserver_preload``, if this process has not started the server
    yet), so that a new worker is a fork of an interpreter that has them.
    Each worker takes its jobs over a pipe of its own; a job is handed to
    an idle worker in submission order (a job is meant to be small, a
    parameter set: one larger than the pipe's buffer is written while the
    worker reads it).  A monitor thread does all the talking to the
    workers: it hands out the jobs, reads the results and notices a worker
    that died (EOF on its pipe, its exit code set), which it replaces,
    handing the job out again before the others; a job whose worker died
    MAX_DEATHS times fails.  A task that raises fails its job only; the
    worker goes on.  A process that cannot load the task breaks the pool:
    every waiting and later job fails with the reason.
    """

    def __init__(self, workers: int, task):
        if workers < 1:
            raise ValueError(f'a ProcessPool needs 1 worker or more, not {workers}')
        super().__init__()
        self._task = pickle.dumps(task)         # by reference: a lambda fails here
        self._context = multiprocessing.get_context('forkserver')
        module = getattr(task, '__module__', None)
        self._context.set_forkserver_preload(
            ['__main__', __name__] + ([module] if isinstance(module, str) else []))
        self._queue = collections.deque()       # tickets waiting for a worker, in order
        self._payloads = {}                     # ticket -> pickled job, until its outcome
        self._deaths = {}                       # ticket -> how often its worker died
        self._workers = []
        self._start_failures = 0
        self._broken = ''                       # why no job can be computed
        self._monitor = None
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        try:
            for _ in range(workers):
                self._add_worker()
        except BaseException:
            self.close()
            raise
        self._monitor = threading.Thread(target=self._watch, name='ProcessPool monitor',
                                         daemon=True)
        self._monitor.start()
        atexit.register(self.close)             # before multiprocessing ends the workers

    def worker_pids(self) -> list:
        """Return the process ids of the worker processes."""
        with self._lock:
            return [worker.process.pid for worker in self._workers]

    def _prepare(self, job):
        return pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)

    def _enqueue(self, ticket, payload):
        if self._broken:
            self._finish(ticket, False, self._broken)
            return
        self._queue.append(ticket)
        self._payloads[ticket] = payload
        self._wake()

    def _drop(self, ticket):
        if ticket in self._queue:
            self._queue.remove(ticket)
        self._payloads.pop(ticket, None)
        self._deaths.pop(ticket, None)
        return None

    def _wake(self):
        """Have the monitor look again (its wait ends)."""
        try:
            os.write(self._wake_w, b'.')
        except OSError:                         # full: it will look anyway
            pass

    def _add_worker(self) -> bool:
        """Start a worker process; False if the pool closed meanwhile."""
        ours, theirs = self._context.Pipe()
        process = self._context.Process(target=serve_jobs, args=(theirs, self._task),
                                        name='ProcessPool worker', daemon=True)
        try:
            process.start()
        except BaseException:
            ours.close()
            raise
        finally:
            theirs.close()
        worker = _Worker(process, ours)
        with self._lock:
            if not self._closed:
                self._workers.append(worker)
                return True
        ours.close()
        _reap(process, kill=True)
        return False

    def _watch(self):
        try:
            while self._turn():
                pass
        except Exception as exc:                # a fault here must not leave callers waiting
            _log.exception('the ProcessPool monitor failed')
            self._break(f'the pool monitor failed: {one_line(exc)}', running_too=True)

    def _turn(self) -> bool:
        """Hand out jobs, wait for a reply or a death, and deal with it; False once closed."""
        with self._lock:
            if self._closed:
                return False
            sends = []
            for worker in self._workers:
                if worker.ready and worker.ticket is None and self._queue:
                    worker.ticket = self._queue.popleft()
                    sends.append((worker, self._payloads[worker.ticket]))
            workers = list(self._workers)
        for worker, payload in sends:
            try:
                worker.conn.send_bytes(payload)
            except OSError:                     # it died: its pipe and exit code tell
                pass
        watched = [self._wake_r] + [w.conn for w in workers] + [w.process.sentinel
                                                                for w in workers]
        ready = multiprocessing.connection.wait(watched)
        if self._wake_r in ready:
            os.read(self._wake_r, 4096)
        for worker in workers:
            if worker.conn in ready:
                self._receive(worker)
            elif worker.process.sentinel in ready:
                self._bury(worker)
        return True

    def _receive(self, worker):
        """Take a worker's reply (ready, broken, a job's outcome), or bury it at EOF."""
        try:
            data = worker.conn.recv_bytes()
        except (EOFError, OSError):
            self._bury(worker)
            return
        try:
            reply = pickle.loads(data)
        except Exception as exc:                # a result this process cannot unpickle
            reply = ('failed', f'cannot read the result: {one_line(exc)}')
        del data
        if reply[0] == 'ready':
            with self._lock:
                worker.ready = True
                self._start_failures = 0
            return
        if reply[0] == 'broken':
            worker.broken = reply[1]
            return
        with self._lock:
            ticket, worker.ticket = worker.ticket, None
            self._payloads.pop(ticket, None)
            self._deaths.pop(ticket, None)
        if ticket is not None:
            self._finish(ticket, reply[0] == 'ok', reply[1])

    def _bury(self, worker):
        """Reap a dead worker, hand its job out again (or fail it), and replace the worker."""
        worker.conn.close()
        code = _reap(worker.process)
        failed = broken = ''
        with self._lock:
            if worker in self._workers:
                self._workers.remove(worker)
            if self._closed:
                return
            ticket, worker.ticket = worker.ticket, None
            if ticket is not None and ticket in self._job_of:
                deaths = self._deaths[ticket] = self._deaths.get(ticket, 0) + 1
                if deaths < MAX_DEATHS:
                    self._queue.appendleft(ticket)
                else:
                    failed = (f'worker process died {deaths} times computing job '
                              f'{self._job_of[ticket]} (last exit code {code})')
                    self._payloads.pop(ticket, None)
                    self._deaths.pop(ticket, None)
            if not worker.ready:
                self._start_failures += 1
            if worker.broken:
                broken = worker.broken
            elif self._start_failures >= MAX_START_FAILURES:
                broken = (f'{self._start_failures} worker processes ended before they were '
                          f'ready (last exit code {code})')
        if not broken:
            broken = self._replace()
        if failed:
            self._finish(ticket, False, failed)
        if broken:
            self._break(f'cannot start a worker process: {broken}')

    def _replace(self) -> str:
        """Start a worker in place of a dead one; return why it cannot start, or ''."""
        try:
            added = self._add_worker()
        except Exception as exc:                # the forkserver cannot start
            return one_line(exc)
        if added:
            with self._lock:
                self._restarts += 1
        return ''

    def _break(self, reason: str, running_too: bool = False):
        """Fail the waiting jobs (and the computing ones) and every later one with ``reason``."""
        with self._lock:
            self._broken = reason
            tickets = list(self._queue)
            self._queue.clear()
            if running_too:
                for worker in self._workers:
                    if worker.ticket is not None:
                        tickets.append(worker.ticket)
                        worker.ticket = None
            for ticket in tickets:
                self._payloads.pop(ticket, None)
                self._deaths.pop(ticket, None)
        for ticket in tickets:
            self._finish(ticket, False, reason)

    def _shutdown(self):
        atexit.unregister(self.close)
        self._wake()
        with self._lock:
            workers = list(self._workers)
        for worker in workers:                  # first, so that no read or write waits
            _kill(worker.process)
        if self._monitor is not None:
            self._monitor.join()
        with self._lock:
            workers, self._workers = self._workers, []
        for worker in workers:
            worker.conn.close()
            _reap(worker.process, kill=True)
        os.close(self._wake_r)
        os.close(self._wake_w)


def _kill(process) -> None:
    """Send SIGKILL to a worker process if it still runs."""
    try:
        process.kill()
    except (ValueError, OSError):               # closed or gone already
        pass


def _reap(process, kill: bool = False):
    """Wait for a worker process to end (killed if asked or if it lingers): its exit code."""
    if kill:
        _kill(process)
    try:
        process.join(CLOSE_GRACE_S if kill else 1.0)
        if process.exitcode is None:
            process.kill()
            process.join(CLOSE_GRACE_S)
        code = process.exitcode
        process.close()
    except ValueError:                          # closed already
        return None
    return code

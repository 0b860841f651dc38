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

"""Pools that compute jobs: one thread, long-lived worker processes, or Dask.

A job is one call ``task(job) -> result``: ``task`` a module-level function
(a worker process or a Dask worker imports it by name), the job and its
result picklable (for the processes and Dask).  :func:`make_pool` picks the
pool; every pool has the API of :class:`~.jobs.JobPool`, thread-safe:
``submit``, ``done``, ``result``, ``pending``, ``restarts``, ``cancel``,
``close``.  :class:`ThreadPool` computes in one background thread,
:class:`~.processes.ProcessPool` in N worker processes,
:class:`DaskPool` on a Dask scheduler.  A worker may keep what is expensive
to build (a model, compiled kernels) between jobs, in its task's module:
the pool does not need to know.
"""

import collections
import functools
import threading
import time

from .. import compat
from .errors import JobFailed, one_line
from .jobs import JobPool
from .processes import ProcessPool
from .scheduler import CONNECT_TIMEOUT_S, connect

__all__ = ['DaskPool', 'JobFailed', 'JobPool', 'ProcessPool', 'ThreadPool', 'make_pool']

#: Seconds ``close()`` waits for a ThreadPool's thread.
CLOSE_GRACE_S = 5.0
#: Seconds between two asks to a ThreadPool's running job to stop.
STOP_AGAIN_S = 0.5


# -- one thread ------------------------------------------------------------------

class _Stopped(BaseException):
    """Raised in a ThreadPool's thread by ``close()``: end the running job.

    A BaseException, so that no ``except Exception`` of the task takes it.
    """


class ThreadPool(JobPool):
    """Compute the jobs one at a time in one background thread, in submission order.

    ``close()`` ends a running job by raising an exception in the thread
    (``compat.raise_in_thread``): it is raised at the thread's next Python
    instruction, so a native call finishes first, and asked again every
    STOP_AGAIN_S seconds (a native library's Python callback can drop it).
    After CLOSE_GRACE_S the thread, a daemon, is left to end on its own.
    """

    def __init__(self, task):
        super().__init__()
        self._task = task
        self._queue = collections.deque()       # (ticket, job), in submission order
        self._running = None                    # the ticket whose task runs
        self._thread = threading.Thread(target=self._serve, name='ThreadPool worker',
                                        daemon=True)
        self._thread.start()

    def _enqueue(self, ticket, job):
        self._queue.append((ticket, job))
        self._lock.notify_all()

    def _drop(self, ticket):
        for entry in self._queue:
            if entry[0] == ticket:
                self._queue.remove(entry)
                break
        return None

    def _serve(self):
        try:
            while True:
                with self._lock:
                    self._lock.wait_for(lambda: self._queue or self._closed)
                    if self._closed:
                        return
                    ticket, job = self._queue.popleft()
                    self._running = ticket
                self._compute(ticket, job)
        except _Stopped:                        # close() ended the running job
            pass

    def _compute(self, ticket, job):
        try:
            ok, value = True, self._task(job)
        except _Stopped:
            raise
        except BaseException as exc:            # whatever the task raised fails its job
            ok, value = False, one_line(exc)
        finally:
            with self._lock:
                self._running = None
        self._finish(ticket, ok, value)

    def _shutdown(self):
        deadline = time.monotonic() + CLOSE_GRACE_S
        asked, asked_at = None, 0.0
        while self._thread.is_alive() and time.monotonic() < deadline:
            with self._lock:
                self._lock.notify_all()
                again = time.monotonic() - asked_at >= STOP_AGAIN_S
                if self._running is not None and (self._running != asked or again):
                    compat.raise_in_thread(self._thread, _Stopped)
                    asked, asked_at = self._running, time.monotonic()
            self._thread.join(0.05)


# -- Dask ------------------------------------------------------------------------

class DaskPool(JobPool):
    """Compute the jobs on the Dask scheduler at ``address``.

    The client connects as the sweep's does (:func:`~.scheduler.connect`:
    ``timeout_s``, one-line :class:`~.errors.EngineError`); each job is
    ``client.submit(task, job, pure=False, retries=2)``, so a job whose
    worker died or whose task raised is tried twice more before it fails.
    The scheduler picks the workers and the order and replaces dead workers
    (``restarts`` stays 0).  Each result is fetched into this process as it
    completes, and the cluster's copy released.  The workers must import
    the task's module.
    """

    def __init__(self, address: str, task, timeout_s: float = CONNECT_TIMEOUT_S):
        super().__init__()
        self._task = task
        self._timeout_s = timeout_s
        self._futures = {}                      # ticket -> future, until it completes
        self._client = connect(address, timeout_s)

    def _enqueue(self, ticket, job):
        future = self._client.submit(self._task, job, pure=False, retries=2)
        self._futures[ticket] = future
        future.add_done_callback(functools.partial(self._collect, ticket))

    def _collect(self, ticket, future):
        """Fetch a completed future's result (in Dask's callback thread)."""
        with self._lock:
            if self._futures.pop(ticket, None) is None:
                return                          # cancelled, or the pool closed
        try:
            ok, value = True, future.result()
        except BaseException as exc:            # the task raised, its workers died, cancelled
            ok, value = False, one_line(exc)
        finally:
            future.release()
        self._finish(ticket, ok, value)

    def _drop(self, ticket):
        future = self._futures.pop(ticket, None)
        return None if future is None else functools.partial(_cancel_future, future)

    def _shutdown(self):
        with self._lock:
            futures = list(self._futures.values())
            self._futures.clear()
        try:
            if futures:
                self._client.cancel(futures, force=True)
            self._client.close(timeout=self._timeout_s)
        except Exception:                       # closing is best effort
            pass


def _cancel_future(future) -> None:
    try:
        future.cancel()
    except Exception:                           # cancelling is best effort
        pass


def make_pool(workers: int, task, scheduler_address: str = '') -> JobPool:
    """Return the pool that computes ``task``'s jobs.

    ``scheduler_address``: a :class:`DaskPool` on that scheduler; else
    ``workers`` 0: a :class:`ThreadPool`, N ≥ 1: a :class:`ProcessPool` of N
    processes.
    """
    if scheduler_address:
        return DaskPool(scheduler_address, task)
    if workers < 0:
        raise ValueError(f'workers: 0 (one thread) or more (processes), not {workers}')
    if workers == 0:
        return ThreadPool(task)
    return ProcessPool(workers, task)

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

"""The API of every pool: :class:`JobPool` and the bookkeeping of its jobs.

A job is one call ``task(job) -> result``.  Every method may be called
from any thread: ``submit(job_id, job)``; ``done()``, the ids of the jobs
finished since the last call (with a result or failed);
``result(job_id, timeout)``, the result, handed over once, or
:class:`~.errors.JobFailed` with the reason on one line, or
``TimeoutError``; ``pending()``; ``restarts``; ``cancel(job_id)``;
``close()`` (also by ``with``).  An implementation fills in how a job is
started, dropped and how the workers end (``_enqueue``, ``_drop``,
``_shutdown``) and reports each outcome with ``_finish``.
"""

import itertools
import threading

from .errors import JobFailed


class JobPool:
    """The API of every pool: jobs in, ids out when done, each result taken once.

    A job id is any hashable value, unique among the jobs not yet taken
    (by ``result``) or cancelled.  Each submission has a ticket of its own
    inside, so that a cancelled job's late result never answers a later job
    of the same id.
    """

    def __init__(self):
        self._lock = threading.Condition()      # over an RLock: the hooks may finish jobs
        self._serials = itertools.count()
        self._ticket_of = {}        # job id -> the ticket of its live submission
        self._job_of = {}           # ticket -> job id, while the submission is live
        self._outcomes = {}         # ticket -> (True, result) or (False, reason)
        self._finished = []         # (ticket, job id) finished since the last done()
        self._restarts = 0
        self._closed = False
        self._shut = threading.Event()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def submit(self, job_id, job) -> None:
        """Queue ``job`` under ``job_id``.

        Raises ValueError if that id is live already, RuntimeError once the
        pool is closed, and what pickling raises for a job that does not
        pickle (for the processes).
        """
        payload = self._prepare(job)
        with self._lock:
            if self._closed:
                raise RuntimeError('the pool is closed')
            if job_id in self._ticket_of:
                raise ValueError(f'job {job_id!r} is submitted already')
            ticket = next(self._serials)
            self._ticket_of[job_id] = ticket
            self._job_of[ticket] = job_id
            self._enqueue(ticket, payload)

    def done(self) -> list:
        """Return the ids of the jobs finished since the last call, in the order they finished."""
        with self._lock:
            finished, self._finished = self._finished, []
        return [job_id for _, job_id in finished]

    def pending(self) -> int:
        """Return how many jobs are submitted and not finished (queued or computing)."""
        with self._lock:
            return sum(1 for ticket in self._job_of if ticket not in self._outcomes)

    @property
    def restarts(self) -> int:
        """Return how many worker processes were replaced so far."""
        with self._lock:
            return self._restarts

    def result(self, job_id, timeout: float = None):
        """Return the result of ``job_id`` once it is finished, and forget the job.

        Raises :class:`JobFailed` (the reason, one line) for a job that
        failed or that the pool closed on, ``TimeoutError`` when it is not
        finished within ``timeout`` seconds (None: wait), KeyError for an id
        that is not live (never submitted, cancelled, or its result taken).
        """
        with self._lock:
            ticket = self._ticket_of.get(job_id)
            if ticket is None:
                raise KeyError(f'no job {job_id!r}: never submitted, cancelled or taken')

            def settled():
                return (ticket in self._outcomes or self._closed
                        or self._ticket_of.get(job_id) != ticket)

            if not self._lock.wait_for(settled, timeout):
                raise TimeoutError(f'job {job_id} is not finished after {timeout:g} s')
            if self._ticket_of.get(job_id) != ticket:
                raise KeyError(f'job {job_id!r} was cancelled')
            if ticket not in self._outcomes:
                raise JobFailed(f'the pool closed before job {job_id} finished')
            ok, value = self._outcomes.pop(ticket)
            del self._ticket_of[job_id], self._job_of[ticket]
        if ok:
            return value
        raise JobFailed(value)

    def cancel(self, job_id) -> bool:
        """Forget ``job_id``: drop it if it waits, discard its result if it computes.

        Returns whether the id was live.  A cancelled job is not reported
        by ``done()`` and its id may be submitted again at once.
        """
        with self._lock:
            ticket = self._ticket_of.pop(job_id, None)
            if ticket is None:
                return False
            del self._job_of[ticket]
            self._outcomes.pop(ticket, None)
            self._finished = [entry for entry in self._finished if entry[0] != ticket]
            then = self._drop(ticket)
            self._lock.notify_all()
        if then is not None:
            then()
        return True

    def close(self) -> None:
        """End the workers (a running job is abandoned) and the threads; idempotent.

        A job not finished by then fails (``result`` raises JobFailed); a
        finished one's result can still be taken.
        """
        with self._lock:
            closing = not self._closed
            self._closed = True
            self._lock.notify_all()
        if not closing:
            self._shut.wait()
            return
        try:
            self._shutdown()
        finally:
            self._shut.set()

    # -- for the implementations -------------------------------------------------

    def _finish(self, ticket, ok: bool, value) -> None:
        """Keep a ticket's outcome, unless the job was cancelled meanwhile."""
        with self._lock:
            job_id = self._job_of.get(ticket)
            if job_id is None or ticket in self._outcomes:
                return
            self._outcomes[ticket] = (ok, value)
            self._finished.append((ticket, job_id))
            self._lock.notify_all()

    def _prepare(self, job):
        """Return what ``_enqueue`` takes for ``job`` (called without the lock)."""
        return job

    def _enqueue(self, ticket, payload) -> None:
        """Start or queue a new ticket (called with the lock held)."""
        raise NotImplementedError

    def _drop(self, ticket):
        """Forget a cancelled ticket (lock held); return a callable to run after it, or None."""
        raise NotImplementedError

    def _shutdown(self) -> None:
        """End the workers and the threads (the pool is closed already)."""
        raise NotImplementedError

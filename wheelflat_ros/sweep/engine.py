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

"""Where the cases run: Dask distributed, or in this process.

:class:`DaskEngine` starts an embedded ``LocalCluster`` of N worker
processes of one thread each on this machine, or connects to a running
scheduler (``dask scheduler``, dask-jobqueue, dask-kubernetes) at an
address, with a short timeout so that an unreachable scheduler is one error
and not a hang (:func:`wheelflat_ros.compute.scheduler.connect`, which the
node's pool uses too).  The workers must import this package (installed, or on
their PYTHONPATH) and see the sweep directory at the same path (a shared
file system on a cluster): each writes its cases there.
:class:`SerialEngine` (``--workers 0``) runs them one after another in
this process, without Dask.

Both yield each case's result as it completes; a case that raised in the
worker (it could not write its directory) or a worker that died yields a
result with status ``'lost'`` and no case directory, so a rerun retries it.
"""

import logging
from typing import Callable, Dict, Iterable, Iterator, Tuple

from .cases import one_line, run_case
from ..compute.scheduler import connect, CONNECT_TIMEOUT_S, EngineError

__all__ = ['CONNECT_TIMEOUT_S', 'DaskEngine', 'EngineError', 'SerialEngine', 'kernels_cached',
           'warm_kernels']

Task = Tuple[str, str, dict, int, bool]     # root, case id, params, passages, bags[, compress]


def kernels_cached() -> bool:
    """Tell whether numba's on-disk cache holds the solver's kernels."""
    from .. import kernel_cache
    root = kernel_cache.PACKAGE
    kernel_cache.sync(root)
    return any(kernel_cache.cache_dir(root / 'solver').glob('*.nbi'))


def warm_kernels(params: dict, say: Callable[[str], None]) -> None:
    """Compile the kernels once here if the cache is cold, before any worker starts."""
    if kernels_cached():
        return
    say('compiling the solver kernels into the on-disk cache once (a few minutes)')
    if params['vehicle_model'] == 'train':
        from ..compute.day import TrainDay
        TrainDay(dict(params)).start(0).advance(1)
        return
    from ..solver.simulation import Simulation
    Simulation(dict(params)).start_passage().advance(1)


class SerialEngine:
    """Run the cases one after another in this process."""

    description = 'this process (--workers 0)'

    def __init__(self, runner: Callable = run_case):
        self.runner = runner
        self.stopped = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, tasks: Iterable[Task]) -> Iterator[Dict]:
        """Yield the result of each task in turn."""
        for task in tasks:
            if self.stopped:
                return
            try:
                result = self.runner(*task)
            except Exception as exc:          # the case could not write its directory
                result = {'case_id': task[1], 'status': 'lost', 'error': one_line(exc),
                          'wall_s': 0.0}
            yield result

    def cancel(self) -> None:
        """Run no more tasks."""
        self.stopped = True


class DaskEngine:
    """Run the cases on Dask: an embedded LocalCluster or a scheduler at ``address``."""

    def __init__(self, workers: int = 1, address: str = None,
                 timeout_s: float = CONNECT_TIMEOUT_S, runner: Callable = run_case):
        self.workers = workers
        self.address = address
        self.timeout_s = timeout_s
        self.runner = runner
        self.cluster = None
        self.client = None
        self.futures = []

    @property
    def description(self) -> str:
        """Say where the cases run."""
        if self.address:
            return f'the Dask scheduler at {self.address}'
        return f'a Dask LocalCluster of {self.workers} worker processes'

    def __enter__(self):
        if self.address:
            self.client = connect(self.address, self.timeout_s)     # EngineError, one line
            return self
        from distributed import Client, LocalCluster
        try:
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None,
                                        silence_logs=logging.ERROR)
            self.client = Client(self.cluster, timeout=self.timeout_s)
        except BaseException as exc:
            self.close()
            if isinstance(exc, Exception):
                raise EngineError(one_line(exc)) from None
            raise
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        """Close the client and the embedded cluster (idempotent)."""
        if self.client is not None:
            try:
                self.client.close(timeout=self.timeout_s)
            except Exception:                   # closing is best effort
                pass
            self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=10)
            except Exception:                   # closing is best effort
                pass
            self.cluster = None

    def idle(self) -> bool:
        """Tell whether the cluster has no worker (yet): the cases would wait for one."""
        try:
            return not self.client.scheduler_info().get('workers')
        except Exception:                       # asking is best effort
            return False

    def run(self, tasks: Iterable[Task]) -> Iterator[Dict]:
        """Submit every task and yield the results as they complete."""
        from distributed import as_completed
        tasks = list(tasks)
        self.futures = [self.client.submit(self.runner, *task, pure=False) for task in tasks]
        ids = {f.key: task[1] for f, task in zip(self.futures, tasks)}
        for future in as_completed(self.futures):
            try:
                yield future.result()
            except Exception as exc:          # the worker died, or the case could not write
                yield {'case_id': ids.get(future.key, '?'), 'status': 'lost',
                       'error': one_line(exc), 'wall_s': 0.0}
            finally:
                future.release()

    def cancel(self) -> None:
        """Cancel the cases not yet done."""
        if self.client is not None and self.futures:
            try:
                self.client.cancel(self.futures, force=True)
            except Exception:                   # cancelling is best effort
                pass

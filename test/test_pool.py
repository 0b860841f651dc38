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

"""The pools of wheelflat_ros.compute: one thread, worker processes, Dask.

Each test runs its pool on the tasks of ``pool_tasks`` (numpy only, no
solver): for ThreadPool, ProcessPool(1) and ProcessPool(2) the results
equal the direct call bit for bit, jobs are handed out in submission
order, a raising task fails its job only, cancel drops a waiting job and
discards a running one's result, close ends the workers; for the
processes, a killed worker is replaced and its job still computed, a job
that always kills its worker fails after three deaths, a task the workers
cannot import fails every job, and the workers end when the pool's process
is killed.  DaskPool runs on a LocalCluster.  No
test asserts a timing: the waits are bounds.
"""

import logging
import os
import select
import signal
import subprocess
import sys
import threading
import types

from harness import child_env, ROOT, wait_for
import numpy as np
from pool_tasks import call
import pytest
from wheelflat_ros.compute.errors import EngineError
from wheelflat_ros.compute.pool import DaskPool, JobFailed, ProcessPool, ThreadPool, make_pool

#: Seconds a test waits at most for a result or an event (a bound, not a timing).
WAIT_S = 60.0


@pytest.fixture(params=[0, 1, 2], ids=['thread', '1 process', '2 processes'])
def workers(request):
    return request.param


@pytest.fixture(params=[1, 2], ids=['1 process', '2 processes'])
def processes(request):
    return request.param


def _alive(pid):
    """Whether ``pid`` runs (not gone, not a zombie waiting for its reaper)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def _started(log):
    """Return the names the gated jobs wrote to ``log``, in order."""
    return log.read_text(encoding='utf-8').split('\n')[:-1] if log.exists() else []


def _gated(name, log, gate):
    return ('gated', {'name': name, 'log': str(log), 'gate': str(gate)})


def test_make_pool_picks_the_pool():
    with make_pool(0, call) as thread, make_pool(2, call) as processes:
        assert type(thread) is ThreadPool and type(processes) is ProcessPool
        assert len(processes.worker_pids()) == 2
    with pytest.raises(ValueError):
        make_pool(-1, call)


def test_results_equal_the_direct_call_bit_for_bit(workers):
    jobs = {f'noise {seed}': ('noise', (seed, 1_000_000 + seed)) for seed in range(3)}
    jobs['square'] = ('square', 12)
    with make_pool(workers, call) as pool:
        for job_id, job in jobs.items():
            pool.submit(job_id, job)
        for job_id, job in jobs.items():
            got, expected = pool.result(job_id, timeout=WAIT_S), call(job)
            if isinstance(expected, np.ndarray):
                assert got.dtype == expected.dtype and np.array_equal(got, expected), job_id
            else:
                assert got == expected == 144
        assert sorted(pool.done()) == sorted(jobs) and pool.done() == []
        assert pool.pending() == 0 and pool.restarts == 0
        with pytest.raises(KeyError):
            pool.result('square')               # handed over once
        with pytest.raises(ValueError):
            pool.submit('twice', ('square', 1))
            pool.submit('twice', ('square', 2))


def test_jobs_are_handed_out_in_submission_order(workers, tmp_path):
    """Every worker held by a gate; freeing one worker at a time starts the next job in line."""
    held = max(workers, 1)
    names = [f'job {k}' for k in range(held + 3)]
    log = tmp_path / 'started'
    with make_pool(workers, call) as pool:
        for name in names:
            pool.submit(name, _gated(name, log, tmp_path / name))
        wait_for(lambda: len(_started(log)) >= held, WAIT_S, 'the first jobs to start')
        assert sorted(_started(log)) == names[:held]
        for k, name in enumerate(names):
            (tmp_path / name).touch()
            assert pool.result(name, timeout=WAIT_S) == name
            if k + held < len(names):
                wait_for(lambda: len(_started(log)) > k + held, WAIT_S, 'the next job to start')
                assert _started(log)[k + held:] == [names[k + held]], _started(log)
        assert _started(log)[held:] == names[held:]


def test_a_raising_task_fails_its_job_only(workers):
    with make_pool(workers, call) as pool:
        pids = pool.worker_pids() if workers else []
        pool.submit('bad', ('square', -2))
        pool.submit('good', ('square', 3))
        with pytest.raises(JobFailed) as failed:
            pool.result('bad', timeout=WAIT_S)
        assert str(failed.value) == 'ValueError: cannot square -2: negative'
        assert pool.result('good', timeout=WAIT_S) == 9
        pool.submit('after', ('square', 4))
        assert pool.result('after', timeout=WAIT_S) == 16
        assert pool.restarts == 0
        assert (pool.worker_pids() if workers else []) == pids


def test_a_worker_killed_mid_job_is_replaced(processes, tmp_path):
    """The job goes to the replacement first, before the jobs that waited."""
    marker, log, gate = tmp_path / 'killed', tmp_path / 'started', tmp_path / 'gate'
    held = [f'held {k}' for k in range(processes - 1)]    # the other workers are busy
    with make_pool(processes, call) as pool:
        before = pool.worker_pids()
        pool.submit('victim', ('die_once', str(marker)))
        for name in held:
            pool.submit(name, _gated(name, log, gate))
        pool.submit('next', ('square', 7))
        survivor = pool.result('victim', timeout=WAIT_S)
        assert pool.result('next', timeout=WAIT_S) == 49
        gate.touch()
        for name in held:
            assert pool.result(name, timeout=WAIT_S) == name
        assert pool.done() == ['victim', 'next'] + held
        killed = int(marker.read_text(encoding='utf-8'))
        assert killed in before and survivor != killed and not _alive(killed)
        assert pool.restarts == 1
        after = pool.worker_pids()
        assert len(after) == processes and killed not in after and survivor in after


def test_a_job_that_always_kills_its_worker_fails_after_3_deaths(processes):
    with make_pool(processes, call) as pool:
        pool.submit('doomed', ('die', None))
        with pytest.raises(JobFailed) as failed:
            pool.result('doomed', timeout=WAIT_S)
        assert str(failed.value) == ('worker process died 3 times computing job doomed '
                                     f'(last exit code {-signal.SIGKILL})')
        assert pool.restarts == 3 and len(pool.worker_pids()) == processes
        pool.submit('after', ('square', 5))
        assert pool.result('after', timeout=WAIT_S) == 25


def test_a_task_the_workers_cannot_import_fails_every_job(monkeypatch):
    """A task whose module is in this process only: no worker starts, each job fails (one line)."""
    module = types.ModuleType('only_in_the_test_process')

    def task(job):
        return job

    task.__module__, task.__qualname__ = module.__name__, 'task'
    module.task = task
    monkeypatch.setitem(sys.modules, module.__name__, module)
    with ProcessPool(1, task) as pool:
        for job_id in ('first', 'second'):
            pool.submit(job_id, job_id)
            with pytest.raises(JobFailed) as failed:
                pool.result(job_id, timeout=WAIT_S)
            assert str(failed.value) == (
                'cannot start a worker process: cannot load the task: ModuleNotFoundError: '
                "No module named 'only_in_the_test_process'")
        assert pool.restarts == 0 and pool.worker_pids() == []


def test_cancel_drops_a_waiting_job_and_discards_a_running_one(workers, tmp_path):
    held = max(workers, 1)
    names = [f'held {k}' for k in range(held)]
    log, gate = tmp_path / 'started', tmp_path / 'gate'
    with make_pool(workers, call) as pool:
        for name in names + ['waiting']:
            pool.submit(name, _gated(name, log, gate))
        wait_for(lambda: len(_started(log)) >= held, WAIT_S, 'the held jobs to start')
        assert pool.pending() == held + 1
        assert pool.cancel('waiting') and pool.cancel('held 0')
        assert not pool.cancel('waiting') and not pool.cancel('never submitted')
        assert pool.pending() == held - 1
        with pytest.raises(KeyError):
            pool.result('held 0')
        gate.touch()
        for name in names[1:]:
            assert pool.result(name, timeout=WAIT_S) == name
        # the id is free again, and the cancelled job's late result does not answer it
        pool.submit('held 0', ('square', 6))
        assert pool.result('held 0', timeout=WAIT_S) == 36
        assert sorted(pool.done()) == sorted(names)
        assert 'waiting' not in _started(log)


def test_close_ends_the_workers_and_threads(workers, tmp_path):
    """Close with every worker in a long job and one job waiting: all gone, both jobs failed."""
    before = set(threading.enumerate())
    held = [f'long {k}' for k in range(max(workers, 1))]
    pool = make_pool(workers, call)
    pids = pool.worker_pids() if workers else []
    for name in held:
        pool.submit(name, ('started_then_sleep', (str(tmp_path / name), 600)))
    pool.submit('waiting', ('square', 2))
    wait_for(lambda: all((tmp_path / name).exists() for name in held), WAIT_S,
             'the long jobs to start')
    pool.close()
    assert [t.name for t in threading.enumerate() if t not in before] == []
    assert [pid for pid in pids if _alive(pid)] == []
    pool.close()                                # idempotent
    for job_id in held + ['waiting']:
        with pytest.raises(JobFailed, match='closed'):
            pool.result(job_id, timeout=WAIT_S)
    with pytest.raises(RuntimeError):
        pool.submit('late', ('square', 3))


#: The pool's process: a ProcessPool(2), one worker busy, the other asked for the
#: forkserver's pid; prints the workers' and the server's pids, then sleeps.
POOL_PROCESS = r"""
import pathlib, sys, time
from pool_tasks import call
from wheelflat_ros.compute.pool import ProcessPool
pool = ProcessPool(2, call)
started = pathlib.Path(sys.argv[1])
pool.submit('busy', ('started_then_sleep', (str(started), 600)))
while not started.exists():
    time.sleep(0.01)
pool.submit('pids', ('pids', None))
_, server = pool.result('pids', timeout=60)
print(*pool.worker_pids(), server, flush=True)
time.sleep(600)
"""


@pytest.mark.skipif(not sys.platform.startswith('linux') or not os.path.exists('/proc/self'),
                    reason='PR_SET_PDEATHSIG is Linux')
def test_the_workers_end_when_the_pool_process_is_killed(tmp_path):
    path = os.pathsep.join([ROOT, os.path.join(ROOT, 'test')])
    env = child_env({'PYTHONPATH': path + os.pathsep + os.environ.get('PYTHONPATH', '')})
    parent = subprocess.Popen([sys.executable, '-c', POOL_PROCESS, str(tmp_path / 'started')],
                              env=env, stdout=subprocess.PIPE, text=True)
    pids = []
    try:
        readable, _, _ = select.select([parent.stdout], [], [], WAIT_S)
        assert readable, 'the pool process printed no pids'
        pids = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(pids) == 3 and all(_alive(pid) for pid in pids), pids
        parent.kill()
        parent.wait(WAIT_S)
        wait_for(lambda: not any(_alive(pid) for pid in pids), 10.0,
                 lambda: f'the workers and the forkserver to end: alive '
                         f'{[pid for pid in pids if _alive(pid)]} of {pids}')
    finally:
        parent.kill()
        parent.wait()
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


# -- Dask ------------------------------------------------------------------------

@pytest.fixture(scope='module')
def scheduler():
    """Start a LocalCluster of one worker process; yield its scheduler's address."""
    distributed = pytest.importorskip('distributed')
    cluster = distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1,
                                       dashboard_address=None, silence_logs=logging.CRITICAL)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_dask_pool_results_failures_and_cancel(scheduler):
    jobs = {'noise': ('noise', (7, 300_000)), 'square': ('square', 11)}
    with make_pool(0, call, scheduler_address=scheduler) as pool:
        assert type(pool) is DaskPool
        for job_id, job in jobs.items():
            pool.submit(job_id, job)
        pool.submit('bad', ('square', -2))
        assert np.array_equal(pool.result('noise', timeout=WAIT_S), call(jobs['noise']))
        assert pool.result('square', timeout=WAIT_S) == 121
        with pytest.raises(JobFailed) as failed:
            pool.result('bad', timeout=WAIT_S)
        assert str(failed.value) == 'ValueError: cannot square -2: negative'
        pool.submit('cancelled', ('sleep', 1.0))
        assert pool.cancel('cancelled')
        pool.submit('last', ('square', 2))
        assert pool.result('last', timeout=WAIT_S) == 4
        assert sorted(pool.done()) == sorted(list(jobs) + ['bad', 'last'])
        assert pool.pending() == 0 and pool.restarts == 0


def test_an_unreachable_scheduler_is_one_line():
    """As the sweep's --scheduler (test_sweep.py::test_unreachable_scheduler), one line."""
    with pytest.raises(EngineError) as failed:
        DaskPool('tcp://127.0.0.1:9', call, timeout_s=1.0)
    text = str(failed.value)
    assert text and '\n' not in text and '127.0.0.1:9' in text, text

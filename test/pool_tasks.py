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

"""Tasks for test_pool.py: module-level, so that a worker process imports them by name.

One task, :func:`call`, runs the function a job names: ``(name, arg)``.
This module imports numpy only (no solver), so a worker starts at once.
"""

import os
import pathlib
import signal
import time

import numpy as np


def call(job):
    """Run the function of this module that ``job`` names: ``(name, argument)``."""
    name, arg = job
    return TASKS[name](arg)


def square(x):
    """Return ``x`` squared; ValueError (over two lines) for a negative ``x``."""
    if x < 0:
        raise ValueError(f'cannot square {x}:\n  negative')
    return x * x


def noise(job):
    """Return ``n`` normal samples of the generator seeded with ``seed``: ``(seed, n)``."""
    seed, n = job
    return np.random.default_rng(seed).standard_normal(n)


def gated(job):
    """Note ``name`` in the log file, wait until the gate file exists, return ``name``."""
    with open(job['log'], 'a', encoding='utf-8') as log:
        log.write(job['name'] + '\n')
    gate = pathlib.Path(job['gate'])
    for _ in range(60_000):                         # 10 min at most
        if gate.exists():
            return job['name']
        time.sleep(0.01)
    raise TimeoutError(f'no gate {gate}')


def sleep(seconds):
    """Sleep ``seconds`` in short naps (a thread can be stopped between two); return them."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.01)
    return seconds


def started_then_sleep(job):
    """Write this process's id to the file ``job[0]``, then sleep ``job[1]`` seconds."""
    path, seconds = job
    pathlib.Path(path).write_text(str(os.getpid()), encoding='utf-8')
    return sleep(seconds)


def pids(_):
    """Return this process's id and its parent's."""
    return os.getpid(), os.getppid()


def die_once(marker):
    """Kill this process the first time (writing its id to ``marker``); then return its id."""
    path = pathlib.Path(marker)
    if not path.exists():
        path.write_text(str(os.getpid()), encoding='utf-8')
        os.kill(os.getpid(), signal.SIGKILL)
    return os.getpid()


def die(_):
    """Kill this process, every time."""
    os.kill(os.getpid(), signal.SIGKILL)


TASKS = {f.__name__: f for f in (square, noise, gated, sleep, started_then_sleep, pids,
                                 die_once, die)}

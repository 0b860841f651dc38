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

"""Trains computed in worker processes (compute.day.compute_train): the same, bit for bit."""

import os
import signal
import time

import numpy as np
import pytest

from wheelflat_ros.compute.day import compute_train, from_worker, TrainDay
from wheelflat_ros.compute.pool import make_pool
from wheelflat_ros.schema import defaults, resolve
from wheelflat_ros.topics.report import statuses_for
from wheelflat_ros.wayside.sampling import sampling_plan

CHANNELS = ('stamps', 'clock', 'pad_force', 'rail_shear_force', 'contact_force',
            'wheel_position', 'wheel_slots')


@pytest.fixture(scope='module')
def params(tmp_path_factory):
    root = tmp_path_factory.mktemp('workers')
    (root / 'two.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n'
        '  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 80, 0, 0]}\n')
    return resolve(dict(defaults('wagon'), vehicle_model='train',
                        train_file=str(root / 'two.yaml'), train_headway_s=0.1))


def day_chunks(params, records=None, trains=2):
    plan = sampling_plan(params)
    day = TrainDay(params)
    return plan, list(day.chunks(plan, trains=trains, records=records))


def assert_same(ours, theirs):
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        for name in CHANNELS:
            left, right = getattr(a, name), getattr(b, name)
            if left is None or right is None:
                assert left is None and right is None
            else:
                np.testing.assert_array_equal(np.asarray(left), np.asarray(right))
        assert (a.final, a.quiet, a.steps) == (b.final, b.quiet, b.steps)
        assert (a.report is None) == (b.report is None)
        if a.report is not None:
            assert statuses_for(a.report, 0) == statuses_for(b.report, 0)


def test_a_train_computed_in_a_worker_is_the_thread_s_to_the_last_bit(params):
    plan, here = day_chunks(params)
    with make_pool(1, compute_train) as pool:
        def records(k, first_step):
            pool.submit(k, (params, k, first_step, plan))
            return from_worker(pool.result(k, timeout=600))
        _, there = day_chunks(params, records)
    assert_same(there, here)
    assert sum(c.report is not None for c in here) == 2


def test_a_worker_killed_mid_train_is_replaced_and_the_train_computed_again(params):
    plan, here = day_chunks(params, trains=1)
    with make_pool(1, compute_train) as pool:
        pool.submit('warm', (params, 0, 1, plan))     # the worker builds its model once
        pool.result('warm', timeout=600)
        pid = pool.worker_pids()[0]

        def records(k, first_step):
            pool.submit(k, (params, k, first_step, plan))
            time.sleep(0.3)                       # the train is being computed
            os.kill(pid, signal.SIGKILL)
            return from_worker(pool.result(k, timeout=600))
        _, there = day_chunks(params, records, trains=1)
        assert pool.restarts == 1 and pool.worker_pids()[0] != pid
    assert_same(there, here)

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

"""The quiet track between trains (topics.chunks.quiet_chunks): the grid, and what a DAQ adds."""

import numpy as np
import pytest
from scipy.signal import sosfilt

from wheelflat_ros.schema import defaults, resolve
from wheelflat_ros.solver.record import record_sizes
from wheelflat_ros.solver.simulation import Simulation
from wheelflat_ros.topics.chunks import passage_info, quiet_chunks
from wheelflat_ros.wayside.acquisition import acquisition_for
from wheelflat_ros.wayside.sampling import sampling_plan

START_NS = 7_000_000_000            # the quiet span starts where a train ended


@pytest.fixture(scope='module')
def wagon_model():
    return Simulation(resolve(dict(defaults('wagon'), sensor_model='daq'))).model


def quiet(model, sensor_model, first_step, n_steps, chain=None):
    p = resolve(dict(defaults('wagon'), sensor_model=sensor_model))
    plan = sampling_plan(p)
    columns = [j - 1 for j in p['instrumented_sleepers']]
    if chain is None:
        chain = acquisition_for(p, model, plan.rate_hz, columns)
    info = passage_info(3, START_NS, p, model, 0.0)
    chunks = list(quiet_chunks(plan, info, record_sizes(model), first_step, n_steps, columns,
                               chain))
    return plan, chain, chunks


def test_the_quiet_track_continues_the_sample_and_clock_grids(wagon_model):
    """Samples and /clock ticks every k-th step from the span's start; no chunk ends a passage."""
    first_step, n_steps = 12_345, 21_000
    plan, _, chunks = quiet(wagon_model, 'ideal', first_step, n_steps)
    stamps = np.concatenate([c.stamps for c in chunks])
    clock = np.concatenate([c.clock for c in chunks])
    steps = np.arange(first_step, first_step + n_steps)      # the span's solver steps
    at = START_NS + np.rint((steps - first_step + 1) * plan.dt * 1e9).astype(np.int64)
    np.testing.assert_array_equal(stamps, at[steps % plan.sample_step == 0])
    np.testing.assert_array_equal(clock, at[steps % plan.clock_step == 0])
    assert len(chunks) > 1 and not any(c.final for c in chunks)
    assert all(c.quiet for c in chunks)
    assert sum(c.steps for c in chunks) == n_steps


def test_an_ideal_site_reads_zeros_between_trains(wagon_model):
    _, _, chunks = quiet(wagon_model, 'ideal', 1, 8000)
    for chunk in chunks:
        assert not np.any(chunk.pad_force) and not np.any(chunk.rail_shear_force)
        assert not np.any(chunk.rail_acceleration)


def test_a_daq_reads_its_offsets_and_its_filtered_noise(wagon_model):
    """Each load cell: mean its drawn offset, spread the noise through the anti-alias filter.

    The expected standard deviation is worked out apart from the chain:
    sigma = density sqrt(fs / 2) per solver step, times the root of the
    filter's noise gain (the sum of its squared impulse response), in
    quadrature with the ADC's LSB / sqrt(12).  4000 nearly independent
    samples a channel give the spread to about 1 % (1 / sqrt(2 N)); 10 %
    leaves room for the samples' correlation through the filter.
    """
    plan, chain, chunks = quiet(wagon_model, 'daq', 1, 40_000)
    cells = np.concatenate([np.asarray(c.pad_force, dtype=float).reshape(c.n_samples, -1)
                            for c in chunks])
    cols = chain.columns['load_cell']
    impulse = np.zeros(20_000)
    impulse[0] = 1.0
    gain = np.sum(sosfilt(chain._antialias.sos, impulse) ** 2)
    lsb = 2.0 * chain.full_scale[cols] / 2 ** chain.bits
    expected = np.sqrt(chain.sigma[cols] ** 2 * gain + lsb ** 2 / 12.0)
    n = cells.shape[0]
    assert n == 40_000 // plan.sample_step
    np.testing.assert_allclose(cells.std(axis=0), expected, rtol=0.10)
    assert np.all(np.abs(cells.mean(axis=0) - chain.offset[cols]) < 5 * expected / np.sqrt(n)
                  + lsb)
    assert np.ptp(chain.offset[cols]) > 10 * expected.max() / np.sqrt(n)   # offsets differ


def test_the_chain_runs_on_across_spans(wagon_model):
    """Two quiet spans one after the other through one chain read as one span: bit for bit."""
    _, chain, first = quiet(wagon_model, 'daq', 1, 6000)
    _, _, second = quiet(wagon_model, 'daq', 6001, 4000, chain)
    _, _, whole = quiet(wagon_model, 'daq', 1, 10_000)
    split = np.concatenate([c.pad_force for c in first + second])
    np.testing.assert_array_equal(split, np.concatenate([c.pad_force for c in whole]))

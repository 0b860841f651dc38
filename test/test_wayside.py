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

"""The measuring site: the shear bridges, the acquisition chain and the site's report."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal

from wheelflat_ros import schema
from wheelflat_ros.model.compiled import to_scipy
from wheelflat_ros.solver.simulation import Simulation
from wheelflat_ros.topics.chunks import make_chunk, passage_info
from wheelflat_ros.wayside import acquisition, sampling
from wheelflat_ros.wayside.report import level_of, PassageReporter

FS = 20_000.0                     # the solver's rate at the default dt
RATE = 2000.0


# -- the shear bridges ------------------------------------------------------------------

@pytest.mark.parametrize('bay', [10, 9])    # a crib centre on a node, inside an element
def test_two_bridges_differ_by_the_pad_force_less_the_rails_inertia(bay):
    """S_b - S_a = F_pad - sum of the rail's inertia forces M a between the bridges.

    The rail's nodal equations (no wheel between the bridges, no rail damping,
    no axial force) telescope: the beam's nodal forces of the elements
    inside cancel, those of the two elements at the bridges are their shears
    EI w'''.  A bridge on a node reads the mean of its two elements, so half
    that node's inertia counts.  Exact up to round-off and the Newton
    tolerance (1e-11 m on the contact unknowns only): 1e-6 of the pad forces.
    """
    params = schema.resolve({'elements_per_bay': bay})
    sim = Simulation(params)
    model = sim.model
    passage = sim.start_passage()
    mass = to_scipy(model.mass)
    x_nodes = np.arange(model.n_nodes) * model.element_length
    checked = 0
    for steps in (4000, 4000, 1):              # quiet, at the impact (x 16.3 m), just after
        record = passage.advance(steps)
        row = record.rows[-1:]
        one = record.__class__.from_rows(row, **record.sizes)
        inertia_w = (mass @ passage.state.a)[0:2 * model.n_nodes:2]   # the rail's w rows
        x_wheel = one.wheel_position[0]
        scale = np.abs(one.pad_force).max()
        for b in range(len(model.bridge_x) - 1):
            xa, xb = model.bridge_x[b], model.bridge_x[b + 1]
            if xa - model.window_half <= x_wheel <= xb + model.window_half:
                continue                # the contact window's forces reach in
            tol = 1e-9 * model.element_length
            weight = np.where((x_nodes > xa + tol) & (x_nodes < xb - tol), 1.0, 0.0)
            weight[np.abs(x_nodes - xa) <= tol] = 0.5
            weight[np.abs(x_nodes - xb) <= tol] = 0.5
            j = params['shear_bridge_cribs'][b]            # sleeper j + 1 between cribs j, j+1
            lhs = one.rail_shear_force[0, b + 1] - one.rail_shear_force[0, b]
            rhs = one.pad_force[0, j] - weight @ inertia_w
            assert abs(lhs - rhs) <= 1e-6 * scale, (b, lhs, rhs)
            checked += 1
    assert checked >= 20
    # the inertia is not negligible at the impact: the check could tell it
    assert np.abs(inertia_w).max() > 1e-3 * scale


@pytest.mark.parametrize('speed_kmh, flat_mm', [(60.0, 60.0), (100.0, 80.0), (140.0, 40.0)])
def test_the_rails_inertia_from_accelerometers_closes_the_under_reading(speed_kmh, flat_mm):
    """P = S_a - S_b + F_j - m a (the segment's equilibrium) reads the impact's contact force.

    Exact values at every solver step, an accelerometer at each bridge and
    each instrumented sleeper: the rail's inertia between two bridges is
    rho A times the integral of the acceleration over the segment, here by
    Simpson's rule on its three accelerometers (upwards positive, so the
    inertia is subtracted).  The corrected peak is the contact force's
    within 8 % (measured 0.4-5 %: the rule's error on an acceleration
    concentrated under the wheel), where the detector's own
    S_a - S_b + F_j reads 30-35 % low.
    """
    spacing = schema.defaults()['sleeper_spacing_m']
    sleepers = [(j - 1) * spacing for j in range(27, 37)]
    cribs = [(c - 0.5) * spacing for c in range(26, 37)]
    sim = Simulation({'speed_kmh': speed_kmh, 'flat_length_mm': flat_mm,
                      'flat_angle_deg': 200.0,
                      'rail_accelerometer_positions_m': sleepers + cribs})
    result = sim.run()
    record, p = result.record, sim.params
    from wheelflat_ros.wayside.report import segments, site_of
    x, force = record.wheel_position, record.contact_force
    cells = record.pad_force[:, [j - 1 for j in p['instrumented_sleepers']]]
    shear, accel = record.rail_shear_force, record.rail_acceleration
    mass = p['rail_density_kg_m3'] * p['rail_area_m2']
    plain, corrected = np.full(x.shape, np.nan), np.full(x.shape, np.nan)
    segs = segments(site_of(p, result.model))
    for xa, xb, a, b, j in segs:
        inside = (x >= xa) & (x < xb)
        plain[inside] = shear[inside, a] - shear[inside, b] + cells[inside, j]
        mean = (accel[inside, 10 + a] + 4.0 * accel[inside, j] + accel[inside, 10 + b]) / 6.0
        corrected[inside] = plain[inside] - mass * (xb - xa) * mean
    zone = (x >= segs[0][0]) & (x < segs[-1][1])
    truth = force[zone].max()
    assert np.nanmax(corrected) == pytest.approx(truth, rel=0.08)
    assert np.nanmax(plain) < 0.75 * truth


def test_a_bridge_reads_about_half_the_load_either_side_of_a_passing_wheel():
    """A round wheel over crib 30: the shear there turns from about -P/2 to +P/2.

    A beam on discrete supports with the load one to two pad spacings' tenths
    away: each side carries a little under half (0.40-0.46 here, the nearest
    pads take the rest); within the contact patch (a few mm) the sign change
    is smooth.
    """
    sim = Simulation(schema.resolve({'flat_length_mm': 0.0, 'start_position_m': 15.8,
                                     'end_position_m': 16.3}))
    record = sim.start_passage().advance(10_000)
    k = list(sim.params['shear_bridge_cribs']).index(30)        # crib 30: x 16.03325
    distance = record.wheel_position - 16.03325
    near = (np.abs(distance) > 0.04) & (np.abs(distance) < 0.11)
    ratio = record.rail_shear_force[near, k] / record.contact_force[near]
    assert np.all(np.sign(ratio) == np.sign(distance[near]))
    assert 0.38 < np.abs(ratio).min() and np.abs(ratio).max() < 0.5


# -- the acquisition chain ---------------------------------------------------------------

def daq_params(**over):
    """Return the defaults with the chain made exact unless ``over`` says otherwise."""
    exact = {}
    for _, prefix, force in acquisition.KINDS:
        names = schema.sensor_parameter_names(prefix, force)
        exact.update({names['gain']: 0.0, names['bandwidth']: 0.0, names['offset']: 0.0,
                      names['noise']: 0.0,
                      names['range']: 1e3})        # 32 bits: lsb 4.7e-4 N or m/s^2
    exact.update(sensor_model='daq', daq_adc_bits=32)
    exact.update(over)
    return schema.resolve(exact)


def load_cell_chain(params, n_channels=1):
    """Return an Acquisition of ``n_channels`` load cells (nothing else) and its feeder."""
    model = SimpleNamespace(bridge_elements=np.zeros((0, 2)), n_wheels=1,
                            accelerometer_x=np.zeros(0))
    chain = acquisition.Acquisition(params, model, RATE, list(range(n_channels)))

    def record(values):
        values = np.asarray(values, dtype=float).reshape(len(values), -1)
        n = values.shape[0]
        empty = np.zeros((n, 0))
        axleboxes = np.zeros((n, 1, 4))        # every_wheel('vehicle_acceleration')
        return SimpleNamespace(pad_force=values, rail_shear_force=empty,
                               rail_acceleration=empty, every_wheel=lambda name: axleboxes)

    return chain, record


def test_ideal_adds_no_chain():
    params = schema.resolve({})
    assert acquisition.acquisition_for(params, None, RATE, []) is None
    assert sampling.sampling_plan(params).record_step == 10
    assert sampling.sampling_plan(daq_params()).record_step == 1


@pytest.mark.parametrize('f_hz', [100.0, 500.0, 800.0, 1000.0, 1500.0, 3000.0])
def test_the_antialias_filter_attenuates_as_designed(f_hz):
    """A tone's steady amplitude through the chain is |H(f)| of the designed Butterworth.

    Against the digital filter's own response (sosfreqz): 1e-4, the error of
    fitting the amplitude over 0.2 s after a 0.3 s settling; against the
    analogue prototype 1/sqrt(1 + (f/fc)^16) at the bilinear transform's
    warped frequency: 1e-3.
    """
    params = daq_params()
    chain, record = load_cell_chain(params)
    t = np.arange(1, int(0.5 * FS) + 1) / FS
    x = 1e3 * np.sin(2 * np.pi * f_hz * t)
    parts = [chain.measure(record(part), np.arange(len(part)))['load_cell'][0]
             for part in np.array_split(x, 7)]
    out = 1e-3 * np.concatenate(parts)[:, 0]
    late = t > 0.3
    basis = np.column_stack((np.sin(2 * np.pi * f_hz * t[late]), np.cos(2 * np.pi * f_hz
                                                                          * t[late])))
    amplitude = np.hypot(*np.linalg.lstsq(basis, out[late], rcond=None)[0])
    sos = acquisition.antialias_filter(params, RATE, FS)
    _, h = signal.sosfreqz(sos, worN=[f_hz], fs=FS)
    assert amplitude == pytest.approx(abs(h[0]), rel=1e-4, abs=1e-6)
    fc = 0.4 * RATE
    warped = np.tan(np.pi * f_hz / FS) / np.tan(np.pi * fc / FS)
    assert amplitude == pytest.approx(1.0 / math.sqrt(1.0 + warped ** 16), rel=1e-3, abs=1e-6)


def test_a_chirp_is_attenuated_above_the_cutoff():
    """A slow chirp 50 Hz -> 5 kHz: its envelope follows |H| of the frequency just passed.

    The filter's group delay (a few ms near the cut-off, 1.24 kHz/s sweep)
    lags the envelope by some Hz: the envelope over 10 Hz about f lies
    within |H| over [f - 30 Hz, f + 10 Hz], 3 % either way.
    """
    params = daq_params()
    chain, record = load_cell_chain(params)
    t = np.arange(1, int(4.0 * FS) + 1) / FS
    f0, f1 = 50.0, 5000.0
    x = 1e3 * signal.chirp(t, f0, t[-1], f1)
    out = 1e-3 * chain.measure(record(x), np.arange(len(x)))['load_cell'][0][:, 0]
    sos = acquisition.antialias_filter(params, RATE, FS)
    inst = f0 + (f1 - f0) * t / t[-1]
    for f in (200.0, 600.0, 800.0, 900.0, 1200.0):
        envelope = np.abs(out[np.abs(inst - f) < 5.0]).max()
        _, h = signal.sosfreqz(sos, worN=np.linspace(f - 30.0, f + 10.0, 81), fs=FS)
        assert 0.97 * np.abs(h).min() - 2e-4 <= envelope <= 1.03 * np.abs(h).max() + 2e-4, f
    high = inst > 2000.0
    assert np.abs(out[high]).max() < 1e-3             # 8th order: 64 dB down at 2.5 fc


def test_decimated_impact_peaks_are_what_the_filter_predicts():
    """A 1 ms half-sine impact: the chain's samples are the filtered pulse at the samples.

    The prediction filters the whole pulse at once (scipy), the chain in
    uneven chunks; the 2 kHz samples of the filtered pulse fall short of
    its top by what the 800 Hz filter does to a 1 ms pulse.
    """
    params = daq_params()
    t = np.arange(1, 2001) / FS
    pulse = np.where(np.abs(t - 0.05) < 0.0005, np.cos(np.pi * (t - 0.05) / 0.001), 0.0)
    pulse = 100e3 + 300e3 * pulse
    sos = acquisition.antialias_filter(params, RATE, FS)
    zi = signal.sosfilt_zi(sos) * pulse[0]
    predicted = signal.sosfilt(sos, pulse, zi=zi)[0]
    for phase in range(10):
        chain, record = load_cell_chain(params)
        picks = np.arange(phase, len(t), 10)
        out, held = [], []
        start = 0
        for stop in (333, 1000, 1001, 2000):
            part = np.arange(start, stop)
            got, peak = chain.measure(record(pulse[part]),
                                      np.nonzero(np.isin(part, picks))[0])['load_cell']
            out.append(got[:, 0])
            held.append(peak[:, 0])
            start = stop
        out, held = np.concatenate(out), np.concatenate(held)
        np.testing.assert_allclose(out, predicted[picks], rtol=0, atol=1e-3)   # lsb 4.7e-4
        assert out.max() < 0.9 * pulse.max()               # the filter flattens the top
        # the peak-hold of each interval: the largest value since the previous sample
        assert held.max() == pytest.approx(pulse.max(), abs=1e-3)
        expected = [pulse[(picks[i - 1] + 1 if i else 0):picks[i] + 1].max()
                    for i in range(len(picks))]
        np.testing.assert_allclose(held, expected, rtol=0, atol=1e-3)


def test_noise_has_the_set_density_and_the_seed_fixes_it():
    """Zero input: the samples' variance is D^2 (fs/2) sum h^2 plus the ADC's lsb^2/12.

    20 000 nearly independent samples (the filter's memory is a few of
    them): the variance's relative standard error is sqrt(2/N) = 1 %, so
    5 % is five of them.
    """
    density = 2.0
    params = daq_params(load_cell_noise_n_rthz=density, daq_adc_bits=16,
                        load_cell_range_kn=250.0)
    n = int(10.0 * FS)
    picks = np.arange(9, n, 10)

    def samples(p):
        chain, record = load_cell_chain(p, n_channels=2)
        return chain.measure(record(np.zeros((n, 2))), picks)['load_cell'][0]

    out = samples(params)
    sos = acquisition.antialias_filter(params, RATE, FS)
    impulse = signal.sosfilt(sos, np.r_[1.0, np.zeros(20_000)])
    lsb = 2 * 250e3 / 2 ** 16
    expected = density ** 2 * FS / 2 * np.sum(impulse ** 2) + lsb ** 2 / 12
    for column in out.T:
        assert column.var() == pytest.approx(expected, rel=0.05)
    assert abs(np.corrcoef(out.T)[0, 1]) < 0.05            # each channel its own noise
    np.testing.assert_array_equal(samples(params), out)
    other = samples(daq_params(load_cell_noise_n_rthz=density, daq_adc_bits=16,
                               load_cell_range_kn=250.0, sensor_seed=8))
    assert not np.array_equal(other, out)


def test_the_adc_quantises_and_clips_at_its_range():
    x = np.array([-300.0, -100.0, -0.3, 0.26, 99.99, 100.0, 300.0])
    out = acquisition.quantise(x, 100.0, 8)                 # lsb 0.78125
    lsb = 200.0 / 256
    np.testing.assert_allclose(out, [-100.0, -100.0, 0.0, 0.0, 100.0 - lsb, 100.0 - lsb,
                                     100.0 - lsb])
    assert np.all(np.abs(acquisition.quantise(np.linspace(-50, 50, 999), 100.0, 8)
                         - np.linspace(-50, 50, 999)) <= lsb / 2 + 1e-12)


def test_gain_and_offset_errors_are_drawn_within_their_tolerances():
    params = daq_params(load_cell_gain_error=0.02, load_cell_offset_kn=1.0)
    chain, record = load_cell_chain(params, n_channels=50)
    cells = chain.columns['load_cell']
    gain, offset = chain.gain[cells], chain.offset[cells]
    assert np.all(np.abs(gain - 1.0) <= 0.02) and np.ptp(gain) > 0.02
    assert np.all(np.abs(offset) <= 1e3) and np.ptp(offset) > 1e3
    out = chain.measure(record(np.full((2000, 50), 50e3)), np.arange(1999, 2000))
    np.testing.assert_allclose(out['load_cell'][0][0], 50e3 * gain + offset,
                               rtol=0, atol=1e-3)                       # lsb 4.7e-4 N


# -- the passage: the site's report -----------------------------------------------------

def passage_report(params):
    """Run one passage as the node does; return (reports, chunks, record of every step)."""
    sim = Simulation(params)
    plan = sampling.sampling_plan(params)._replace(record_step=1)
    columns = [j - 1 for j in params['instrumented_sleepers']]
    chain = acquisition.acquisition_for(params, sim.model, plan.rate_hz, columns)
    passage = sim.start_passage()
    info = passage_info(0, 0, params, sim.model, passage.flat_angle_rad,
                        passage.flat_angles_rad)
    reporter = PassageReporter(params, sim.model, passage.static_contact_forces)
    chunks, records = [], []
    while not passage.done:
        record = passage.advance(2000)
        chunk = make_chunk(record, 1, info, plan, columns, passage.done, 0.0, 0, chain)
        reporter.add(record, chunk)
        chunks.append(chunk)
        records.append(record)
    return reporter.reports(), chunks, records


@pytest.fixture(scope='module')
def daq_passage():
    return passage_report(schema.resolve({'sensor_model': 'daq'}))


def test_the_peak_hold_finds_the_impact_within_5_percent(daq_passage):
    """At the default 2 kHz the peak-hold of the load cells finds the pads' peak.

    The truth is the record's pad force at every solver step; the peak-hold
    channel reads it through the default chain (gain errors of 1 %, noise
    2 N/sqrt(Hz), 16 bits): within 5 %, where the picked samples miss it.
    """
    _, chunks, records = daq_passage
    columns = [j - 1 for j in schema.resolve({})['instrumented_sleepers']]
    truth = np.concatenate([r.pad_force[:, columns] for r in records]).max()
    held = np.concatenate([c.pad_force_peak for c in chunks]).max()
    assert held == pytest.approx(truth, rel=0.05)
    picked = np.concatenate([np.asarray(r.pad_force)[9::10][:, columns] for r in records])
    assert picked.max() < held


def test_the_report_of_the_papers_case(daq_passage):
    """Speed, nominal and peak load, impact position against the run's own truth.

    The speed from two bridges 5.4 m apart, crossing instants interpolated
    between 0.5 ms samples: 0.5 %.  The nominal load against the static
    wheel load: 2 % (the chain's 1-2 % gain errors).  The impact on the
    circumference against the flat's angle at the first bridge: 5 degrees,
    three sample spacings (13.9 mm = 1.6 deg each): the anti-alias filter
    delays the 1 ms impact by about one sample more than the slow shear
    crossings the speed and the reference instant come from.  The truth's peak is the
    record's largest contact force in the zone.  The detector's peak is lower
    than the contact force's: the rail's inertia between the bridges takes
    part of a 1 ms impact, and the filter flattens it (docs/OUTPUTS.md).
    """
    (report,), _, records = daq_passage
    force = np.concatenate([r.contact_force for r in records])
    x = np.concatenate([r.wheel_position for r in records])
    zone = (x >= 13.85925) & (x < 19.29425)
    assert report.truth_peak_load_kn == pytest.approx(force[zone].max() / 1e3, rel=1e-12)
    assert report.speed_kmh == pytest.approx(100.0, rel=0.005)
    assert report.mean_load_kn == pytest.approx(report.truth_mean_load_kn, rel=0.02)
    assert abs((report.impact_circumference_deg - report.truth_impact_circumference_deg
                + 180.0) % 360.0 - 180.0) < 5.0
    assert report.impact_position_m == pytest.approx(report.truth_impact_position_m, abs=0.03)
    assert 0.5 * report.truth_peak_load_kn < report.peak_load_kn < report.truth_peak_load_kn
    assert report.dynamic_ratio == pytest.approx(report.peak_load_kn / report.mean_load_kn)
    assert report.level == level_of(report.peak_load_kn, 350.0, 400.0)


def test_a_round_wheel_is_reported_at_its_static_load():
    """No flat, exact channels: the detector's loads are the contact force within 1 %."""
    (report,), _, _ = passage_report(schema.resolve({'flat_length_mm': 0.0}))
    assert report.level == 'OK'
    assert report.mean_load_kn == pytest.approx(report.truth_mean_load_kn, rel=0.01)
    assert report.peak_load_kn == pytest.approx(report.truth_peak_load_kn, rel=0.01)
    assert report.dynamic_ratio == pytest.approx(1.0, abs=0.02)


def test_the_levels_switch_at_the_thresholds():
    assert [level_of(v, 350.0, 400.0) for v in (349.99, 350.0, 399.99, 400.0, 1e4)] == \
        ['OK', 'WARN', 'WARN', 'ERROR', 'ERROR']
    with pytest.raises(schema.ParameterError, match='report_error_kn'):
        schema.resolve({'report_warn_kn': 300.0, 'report_error_kn': 250.0})


def test_the_compiled_filter_is_scipys():
    """sos_filter is the transposed direct form II of scipy.signal.sosfilt, state included."""
    sos = acquisition.antialias_filter(schema.resolve({}), RATE, FS)
    rng = np.random.default_rng(3)
    x, zi = rng.normal(size=(500, 7)), rng.normal(size=(sos.shape[0], 2, 7))
    expected, zf = signal.sosfilt(sos, x, axis=0, zi=zi)
    got, state = x.copy(), zi.copy()
    acquisition.sos_filter(sos, got, state)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(state, zf, rtol=1e-12, atol=1e-12)


def test_each_wagon_wheel_gets_its_report():
    """The wagon with a flat on axle 3: four reports, axle 3's the largest peak."""
    params = schema.resolve({'vehicle_model': 'wagon', 'axle_flat_lengths_mm': [0, 0, 100, 0]})
    reports, _, _ = passage_report(params)
    assert [r.axle for r in reports] == [1, 2, 3, 4]
    assert all(r.level for r in reports)
    peaks = [r.peak_load_kn for r in reports]
    assert max(range(4), key=peaks.__getitem__) == 2
    for r in reports:
        assert r.speed_kmh == pytest.approx(100.0, rel=0.005)
        assert r.mean_load_kn == pytest.approx(r.truth_mean_load_kn, rel=0.02)
    for k in (0, 1, 3):                                  # the round wheels: near their load
        assert reports[k].dynamic_ratio < 1.3


def test_picked_samples_alias_what_the_chain_removes():
    """A 1.5 kHz tone: picked at 2 kHz it shows as 500 Hz at full amplitude; the chain cuts it.

    Impact content above the Nyquist frequency folds onto lower ones in
    picked samples.  Through the chain it is down by |H(1.5 kHz)| of the
    designed filter (-44 dB), within 1e-3 of the input's amplitude.
    """
    params = daq_params()
    chain, record = load_cell_chain(params)
    t = np.arange(1, int(0.5 * FS) + 1) / FS
    x = 1e3 * np.sin(2 * np.pi * 1500.0 * t)
    picks = np.arange(9, len(t), 10)
    late = t[picks] > 0.2
    alias = np.column_stack((np.sin(2 * np.pi * 500.0 * t[picks][late]),
                             np.cos(2 * np.pi * 500.0 * t[picks][late])))

    def amplitude(samples):
        return np.hypot(*np.linalg.lstsq(alias, samples[late], rcond=None)[0])

    assert amplitude(x[picks]) == pytest.approx(1e3, rel=1e-9)      # ideal: folded whole
    measured = chain.measure(record(x), picks)['load_cell'][0][:, 0]
    _, h = signal.sosfreqz(acquisition.antialias_filter(params, RATE, FS), worN=[1500.0],
                           fs=FS)
    assert amplitude(measured) == pytest.approx(1e3 * abs(h[0]), abs=1.0)
    assert abs(h[0]) < 0.01

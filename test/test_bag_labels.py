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

"""The labels in the bags: ``site/passage_report`` and ``/diagnostics`` in every recorded bag.

``wheelflat-sim record`` writes, at the end of each passage, the site's
report (the node's message, topics.report's fields) and one /diagnostics
status; their values are those of the passage's ``site_report`` in
summary.json, but for the truth's peak, which the node (and so the bag)
takes over the steps it records: every step with ``sensor_model: daq``,
the samples' grid with ``ideal``.  ``record-live`` subscribes to the report
by default.
"""

import numpy as np
import pytest
from wheelflat_ros import bags
from wheelflat_ros.bags.live import default_topics
from wheelflat_ros.commands.main import main
from wheelflat_ros.topics import report as statuses

#: A site the passage from sleeper 11 crosses: sleeper 12 between the bridges of cribs 11, 12.
SITE = ['end_position_m=6.5', 'instrumented_sleepers=12', 'shear_bridge_cribs=11,12',
        'rail_accelerometer_positions_m=6.0']
#: The truth of the steps recorded: summary.json's is of every step.
GRID_TRUTH = ('truth_peak_load_kN', 'truth_impact_position_m', 'truth_impact_circumference_deg')


def _summaries(settings, passages):
    from wheelflat_ros.analysis.summary import run_summary
    from wheelflat_ros.commands.common import resolve_params
    from wheelflat_ros.solver.simulation import Simulation
    sim = Simulation(resolve_params(None, settings))
    return [run_summary(sim.run()) for _ in range(passages)]


def _entry_values(entry, passage, sample_phase=0.0):
    """Return a summary's site_report entry as its status carries it (keys in order, as text)."""
    values = {k: statuses.value_text(v) for k, v in entry.items()
              if k not in ('level', 'message')}
    return {'passage': str(passage), **values, 'sample_phase': statuses.value_text(sample_phase)}


def _phase_of_passage(data, k):
    """Return passage k's sample phase from its samples: stamp less passage time, on the grid."""
    state = data['/wheel/state']
    first = int(np.flatnonzero(np.asarray(state['passage_index']) == k)[0])
    start_ns = int(state['stamp_ns'][first]) - round(float(state['passage_time'][first]) * 1e9)
    dt_ns, sample_ns = 50_000, int(state['stamp_ns'][1] - state['stamp_ns'][0])
    steps, per_sample = round(start_ns / dt_ns), sample_ns // dt_ns
    return (steps % per_sample) / per_sample


@pytest.fixture(scope='module', params=['ideal', 'daq'])
def recorded(request, tmp_path_factory):
    """``record --passages 2`` over the site, and the summaries of the same two passages."""
    settings = SITE + [f'sensor_model={request.param}']
    out = tmp_path_factory.mktemp('bag') / 'bag'
    argv = ['record', '--quiet', '--passages', '2', '--out', str(out)]
    for text in settings:
        argv += ['--set', text]
    assert main(argv) == 0
    return request.param, bags.read(str(out)), _summaries(settings, 2)


def test_the_bag_holds_one_report_per_passage_equal_to_the_summary(recorded):
    """One DiagnosticArray per passage on /site/passage_report: the summary's site_report."""
    sensors, data, summaries = recorded
    report = data['/site/passage_report']
    assert len(report['status']) == 2
    samples = data['/wheel/contact_force']['stamp_ns']
    for k, (statuses_k, summary) in enumerate(zip(report['status'], summaries)):
        (entry,) = summary['site_report']
        (status,) = statuses_k
        assert entry['level'] == 'OK'                     # the site measured the wheel
        assert (status['level'], status['name'], status['hardware_id']) == \
            (statuses.OK, 'wheel impact load detector: axle 1', 'wheelflat_ros')
        values = status['values']
        assert values['passage'] == str(k)
        if k == 0:          # the first passage: the summary's samples and truth exactly
            want = _entry_values(entry, 0)
            if sensors == 'ideal':
                for key in GRID_TRUTH:
                    assert abs(float(values[key]) / float(want[key]) - 1.0) < 0.01, key
                    values[key] = want[key]
            else:
                assert status['message'] == entry['message']
            assert values == want
        else:               # a later one: its truth (its samples are on the node's grid)
            for key in ('truth_speed_kmh', 'truth_mean_load_kN', 'axle'):
                assert values[key] == statuses.value_text(entry[key]), key
            assert values['sample_phase'] == statuses.value_text(_phase_of_passage(data, k))
    # stamped at the passage's last sample, received then
    ends = [int(report['stamp_ns'][0]), int(report['stamp_ns'][1])]
    assert ends[0] in set(samples.tolist()) and ends[1] == int(samples[-1])
    assert report['receive_ns'].tolist() == ends


def test_the_bag_holds_a_diagnostics_status_per_passage(recorded):
    """/diagnostics: one OK status per passage with its counts, at the report's instant."""
    _, data, _ = recorded
    diagnostics = data['/diagnostics']
    assert diagnostics['stamp_ns'].tolist() == data['/site/passage_report']['stamp_ns'].tolist()
    samples = len(data['/wheel/contact_force']['stamp_ns'])
    done = []
    for k, (status,) in enumerate(diagnostics['status']):
        assert status['level'] == statuses.OK and status['name'] == 'track_sim: simulation'
        values = status['values']
        assert (values['passage_index'], values['passages_done']) == (str(k), str(k + 1))
        done.append(int(values['passage_samples']))
    assert sum(done) == samples == int(diagnostics['status'][1][0]['values']['samples_published'])


def test_record_live_subscribes_to_the_report_by_default():
    """record-live's default topics end with the site's report."""
    assert default_topics(1)[-1] == '/site/passage_report'
    assert default_topics(4)[-1] == '/site/passage_report'

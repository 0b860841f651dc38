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

"""A sweep over trains: each case K trains of a day, a row per train and per wheel.

One case of two one-wagon trains at 100 km/h (an empty wagon, then a loaded
one with an 80 mm flat on axle 2), each followed by 0.3 s of quiet track, swept with bags; its
tables are checked against the timetable's files, its bag against the same
day written by ``wheelflat-sim record`` and against its own summary.  A
quarter-model sweep's wheel table against its case table.
"""

import json

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pyarrow.parquet as pq
import pytest

from wheelflat_ros import schema
from wheelflat_ros.commands.main import main
from wheelflat_ros.sweep import load_cases, store

HEADWAY_S = 0.3
TRAIN = ['--set', 'vehicle_model=train', '--set', 'report_warn_kn=250']


def _reports(bag_dir):
    """Return the site/passage_report messages of a bag, each as [(name, level, values)]."""
    out = []
    with open(next(bag_dir.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/site/passage_report']):
            out.append([(s.name, s.level, {kv.key: kv.value for kv in s.values})
                        for s in msg.status])
    return out


@pytest.fixture(scope='module')
def train_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp('train_sweep')
    (root / 'sound.yaml').write_text(
        'vehicles:\n  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (root / 'flatted.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0],\n'
        '     axle_flat_angles_deg: [0, 45, 0, 0]}\n')
    (root / 'day.yaml').write_text(
        'seed: 5\ntrains:\n'
        f'  - {{consist: sound.yaml, speed_kmh: 100, headway_s: {HEADWAY_S}}}\n'
        f'  - {{consist: flatted.yaml, speed_kmh: 100, headway_s: {HEADWAY_S},\n'
        '     flat_angles: file}\n')
    day = ['--set', f"timetable_file={root / 'day.yaml'}"]
    out = root / 'sweep'
    assert main(['sweep', '--out', str(out), '--workers', '0', '--passages', '2', '--bags',
                 '--grid', 'sensor_model=ideal'] + TRAIN + day) == 0
    assert main(['record', '--out', str(root / 'record'), '--passages', '2']
                + TRAIN + day) == 0
    return root


def _case(root):
    (case,) = (root / 'sweep' / 'cases').iterdir()
    return case


def test_a_train_case_has_a_row_per_train_with_its_report(train_sweep):
    """cases.parquet: one row per train, its level, worst wheel and labels from the files."""
    rows = load_cases(str(train_sweep / 'sweep')).to_pylist()
    assert [(r['passage'], r['train'], r['status']) for r in rows] == [(0, 0, 'ok'), (1, 1, 'ok')]
    sound, flatted = rows
    assert (sound['cars'], sound['axle_count'], sound['flatted_wheels']) == (1, 4, 0)
    assert (flatted['flatted_wheels'], flatted['longest_flat_mm']) == (1, 80.0)
    assert sound['report_level'] == 'OK' and flatted['report_level'] == 'WARN'
    assert (flatted['report_worst_car'], flatted['report_worst_axle']) == (1, 2)
    assert flatted['report_worst_peak_load_kN'] >= 250.0
    assert all(r['speed_kmh'] == 100.0 and r['vehicle_model'] == 'train' for r in rows)
    # the truth's peaks: the flat's impact over the whole passage, above the detector's
    assert flatted['peak_contact_force_kN'] > flatted['report_worst_peak_load_kN']
    assert sound['peak_contact_force_kN'] < 1.5 * 28.8         # the empty wagon's wheel load
    assert [k for k in rows[0] if k.startswith('peak_pad_force_kN_')] == [
        f'peak_pad_force_kN_{j}' for j in range(27, 37)]


def test_the_wheel_table_labels_every_wheel_from_the_timetable(train_sweep):
    """wheels.parquet: a row per wheel of each train, its car, axle, flat, angle and load."""
    wheels = pq.read_table(train_sweep / 'sweep' / store.WHEELS).to_pylist()
    assert [(w['train'], w['car'], w['axle'], w['axle_in_train']) for w in wheels] == [
        (k, 1, a, a) for k in (0, 1) for a in range(1, 5)]
    flats = {(w['train'], w['axle']): w['flat_length_mm'] for w in wheels}
    assert flats == {**{(k, a): 0.0 for k in (0, 1) for a in range(1, 5)}, (1, 2): 80.0}
    flat = next(w for w in wheels if w['flat_length_mm'] > 0)
    assert flat['flat_angle_deg'] == 45.0 and flat['flat_shape'] == 'chord'
    radius = schema.defaults()['wheel_radius_m']
    np.testing.assert_allclose(flat['flat_depth_mm'], 1e3 * radius * (1 - np.sqrt(
        1 - (0.08 / (2 * radius)) ** 2)), rtol=1e-12)          # Eq. 31
    assert {w['load'] for w in wheels if w['train'] == 0} == {'empty'}
    assert {w['load'] for w in wheels if w['train'] == 1} == {'loaded'}
    loaded = [w['static_load_kN'] for w in wheels if w['train'] == 1]
    np.testing.assert_allclose(loaded, 99.9933, rtol=1e-4)     # g (m1..m4), as the wagon
    assert all(w['report_level'] in ('OK', 'WARN') for w in wheels)
    assert flat['report_level'] == 'WARN' and flat['report_truth_peak_load_kN'] > 0
    assert sum(w['report_level'] == 'WARN' for w in wheels) == 1


def test_the_summary_is_the_report_of_the_bag_and_of_record(train_sweep):
    """The case's bag holds the reports its summary gives, and `record` writes the same day."""
    case = _case(train_sweep)
    summaries = json.loads((case / store.SUMMARY).read_text())
    swept = _reports(case / store.BAG)
    assert swept == _reports(train_sweep / 'record')
    assert len(swept) == 2
    for summary, statuses in zip(summaries, swept):
        name, level, values = statuses[0]
        assert name.endswith(f"train {summary['train']}")
        # the statuses write 6 significant digits: within 5e-6 of the summary's numbers
        assert float(values['worst_peak_load_kN']) == pytest.approx(
            summary['report']['worst_peak_load_kN'], rel=5e-6)
        for wheel, (_, _, keys) in zip(summary['wheels'], statuses[1:]):
            assert float(keys['peak_load_kN']) == pytest.approx(wheel['peak_load_kN'], rel=5e-6)
            assert (int(keys['car']), int(keys['axle'])) == (wheel['car'], wheel['axle'])
    case_json = json.loads((case / store.CASE_FILE).read_text())
    assert case_json['flat_angles_deg'][1] == [0.0, 45.0, 0.0, 0.0]


def test_a_bad_train_file_in_a_grid_is_one_line_and_nothing_is_written(tmp_path, capsys):
    """A grid over train_file: a file that does not parse is named with its line."""
    (tmp_path / 'good.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (tmp_path / 'bad.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0]}\n')
    out = tmp_path / 'out'
    grid = f"train_file={tmp_path / 'good.yaml'},{tmp_path / 'bad.yaml'}"
    assert main(['sweep', '--out', str(out), '--workers', '0', '--grid', grid,
                 '--set', 'vehicle_model=train']) == 2
    err = capsys.readouterr().err.strip()
    assert '\n' not in err and 'bad.yaml' in err and 'line 2' in err
    assert not out.exists()


def test_a_vehicle_sweep_has_a_wheel_row_per_passage_and_axle(tmp_path):
    """wheels.parquet of a quarter sweep: its one wheel's report, as cases.parquet says it."""
    out = tmp_path / 'out'
    assert main(['sweep', '--out', str(out), '--workers', '0', '--passages', '2',
                 '--grid', 'speed_kmh=60,90', '--set', 'flat_length_mm=40']) == 0
    cases = load_cases(str(out)).to_pylist()
    wheels = pq.read_table(out / store.WHEELS).to_pylist()
    assert len(wheels) == len(cases) == 4
    for case, wheel in zip(cases, wheels):
        assert (wheel['case_id'], wheel['passage'], wheel['axle']) == (
            case['case_id'], case['passage'], 1)
        assert wheel['flat_angle_deg'] == case['flat_angle_deg']
        assert wheel['flat_length_mm'] == 40.0 and wheel['speed_kmh'] == case['speed_kmh']
        assert wheel['report_level'] == case['report_level']
        assert wheel['report_peak_load_kN'] == case['report_peak_load_kN']
        assert wheel['peak_contact_force_kN'] == case['peak_contact_force_kN']


def test_the_first_train_delay_sets_the_sample_phase(tmp_path):
    """first_train_delay_s: quiet track before the first train, which then starts between samples.

    0.75 ms at 2 kHz is one and a half sample intervals: the train's first
    step falls midway between two samples (sample_phase 0.5), and its bag
    begins with one sample of quiet track.
    """
    (tmp_path / 'one.yaml').write_text(
        'vehicles:\n  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    out = tmp_path / 'out'
    assert main(['sweep', '--out', str(out), '--workers', '0', '--bags',
                 '--grid', 'first_train_delay_s=0,0.00075', '--set', 'vehicle_model=train',
                 '--set', f"train_file={tmp_path / 'one.yaml'}", '--set',
                 'train_headway_s=0']) == 0
    rows = {r['first_train_delay_s']: r for r in load_cases(str(out)).to_pylist()}
    assert (rows[0.0]['sample_phase'], rows[0.0]['first_step']) == (0.0, 1)
    assert rows[0.00075]['sample_phase'] == 0.5 and rows[0.00075]['first_step'] == 16
    wheels = pq.read_table(out / store.WHEELS).to_pylist()
    assert {w['sample_phase'] for w in wheels} == {0.0, 0.5}
    for delay, row in rows.items():
        with open(next((out / 'cases' / row['case_id'] / store.BAG).glob('*.mcap')),
                  'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            first = {}
            for _, channel, message, _ in reader.iter_decoded_messages(
                    topics=['/track/sleepers', '/wheel/contact_force']):
                first.setdefault(channel.topic, message.log_time)
        quiet = first['/wheel/contact_force'] - first['/track/sleepers']
        assert quiet == (500_000 if delay else 0)    # one quiet sample ahead of the train
        (train_status,) = [s for s in _reports(out / 'cases' / row['case_id'] / store.BAG)[0]
                           if s[0].endswith('train 0')]
        assert train_status[2]['sample_phase'] == ('0.5' if delay else '0')


def test_the_detected_peak_does_not_depend_on_the_sample_phase(tmp_path):
    """The site's peak from the peak-hold channels: the same train at two phases within 5 %.

    An 80 mm flat at 100 km/h through the daq chain, its train starting on
    a sample and 0.4 of an interval after one.  From the published samples
    alone the two peaks were 279 and 311 kN (11 % apart); each interval's
    held values bound the load at every instant of it, so the peak is the
    impact's whichever instants are sampled (measured 373 and 379 kN).
    """
    (tmp_path / 'f.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0],\n'
        '     axle_flat_angles_deg: [0, 30, 0, 0]}\n')
    out = tmp_path / 'out'
    assert main(['sweep', '--out', str(out), '--workers', '0', '--grid',
                 'first_train_delay_s=0,0.0002', '--set', 'vehicle_model=train', '--set',
                 f"train_file={tmp_path / 'f.yaml'}", '--set', 'train_headway_s=0', '--set',
                 'sensor_model=daq']) == 0
    flat = [w for w in pq.read_table(out / store.WHEELS).to_pylist() if w['flat_length_mm']]
    assert sorted(w['sample_phase'] for w in flat) == [0.0, 0.4]
    peaks = [w['report_peak_load_kN'] for w in flat]
    assert max(peaks) == pytest.approx(min(peaks), rel=0.05)
    assert all(w['report_peak_load_kN'] < w['report_truth_peak_load_kN'] for w in flat)

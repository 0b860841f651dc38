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

"""The detector benchmark's dataset: ``wheelflat-sim dataset`` with the small preset.

The small preset runs once in this process (4 trains); its tables are
checked against the train files it wrote and against the draws, its split
by train, a rerun resumes and a larger one extends it; bad input is one
line with nothing written.
"""

import json

import pyarrow.parquet as pq
import pytest

from wheelflat_ros.benchmark import dataset as ds
from wheelflat_ros.benchmark.presets import draw_trains, PRESETS
from wheelflat_ros.commands.main import main
from wheelflat_ros.schema.consist import read_consist
from wheelflat_ros.sweep import store

PREFIX = 'wheelflat-sim: error:'


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp('dataset') / 'small'
    assert main(['dataset', '--out', str(out), '--workers', '0', '--quiet']) == 0
    return out


def _rows(path):
    return pq.read_table(path).to_pylist()


def test_every_wheel_of_every_train_is_a_row_labelled_from_its_train_file(small):
    """wheels.parquet: each train's wheels in order, flats, angles and loads as its file says."""
    trains = _rows(small / ds.TRAIN_TABLE)
    wheels = _rows(small / ds.WHEEL_TABLE)
    assert [t['train'] for t in trains] == list(range(PRESETS['small'].trains))
    assert all(t['status'] == 'ok' for t in trains)
    for train in trains:
        consist = read_consist(str(small / train['train_file']))
        mine = [w for w in wheels if w['train'] == train['train']]
        assert [(w['car'], w['axle']) for w in mine] == [
            (v.index + 1, a + 1) for v in consist.vehicles for a in range(4)]
        for w in mine:
            vehicle = consist.vehicles[w['car'] - 1]
            assert w['flat_length_mm'] == vehicle.axle_flat_lengths_mm[w['axle'] - 1]
            assert w['flat_angle_deg'] == vehicle.axle_flat_angles_deg[w['axle'] - 1]
            assert w['load'] == vehicle.load
            assert w['flat_shape'] == (vehicle.flat_shapes[0] if w['flat_length_mm'] else '')
            assert w['speed_kmh'] == train['speed_kmh']
            assert w['sensor_model'] == 'daq' and w['report_level'] in ('OK', 'WARN', 'ERROR')
        assert len(mine) == train['axle_count']


def test_the_labels_are_the_draws(small):
    """The tables hold what the preset's draws gave: speeds, tracks, seeds, phases, splits."""
    drawn = draw_trains(PRESETS['small'], 1, PRESETS['small'].trains)
    for train, row in zip(drawn, _rows(small / ds.TRAIN_TABLE)):
        assert row['speed_kmh'] == train.params['speed_kmh']
        assert row['track_class'] == train.track_class and row['split'] == train.split
        assert row['sensor_seed'] == train.params['sensor_seed']
        rate = train.params['sample_rate_hz']
        step = round(1 / (rate * 5e-5))                      # solver steps per sample
        lead = round(train.params['first_train_delay_s'] / 5e-5)
        assert row['sample_phase'] == pytest.approx((lead % step) / step)
    spec = ds.read_spec(str(small))
    assert spec['format'] == ds.FORMAT and spec['seed'] == 1 and spec['trains'] == 4
    assert spec['preset']['name'] == 'small'


def test_the_split_is_by_train(small):
    """No train has wheels in both splits; each wheel's split is its train's."""
    splits = {}
    for w in _rows(small / ds.WHEEL_TABLE):
        splits.setdefault(w['train'], set()).add(w['split'])
    assert all(len(s) == 1 for s in splits.values())
    by_train = {t['train']: t['split'] for t in _rows(small / ds.TRAIN_TABLE)}
    assert {k: s.pop() for k, s in splits.items()} == by_train


def test_each_train_has_its_compressed_bag_with_its_report(small):
    """cases/<id>/bag: zstd MCAP chunks, the site report of the train in it."""
    from mcap.reader import make_reader
    for train in _rows(small / ds.TRAIN_TABLE):
        bag = small / store.CASES / train['case_id'] / store.BAG
        with open(next(bag.glob('*.mcap')), 'rb') as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
            topics = {ch.topic for ch in summary.channels.values()}
        assert {'/site/passage_report', '/track/shear_bridges_peak',
                '/train/wheel_slots'} <= topics
        case = json.loads((small / store.CASES / train['case_id'] / store.SUMMARY).read_text())
        assert case['train'] == 0 and case['report']['level'] == train['report_level']


def test_a_rerun_resumes_and_more_trains_extend(small, tmp_path, capsys):
    """The same command runs nothing; --trains 5 runs one more, the first four unchanged."""
    before = _rows(small / ds.WHEEL_TABLE)
    assert main(['dataset', '--out', str(small), '--workers', '0', '--quiet']) == 0
    assert '0 to run, 4 finished before' in capsys.readouterr().out
    assert main(['dataset', '--out', str(small), '--workers', '0', '--quiet',
                 '--trains', '5']) == 0
    assert '1 to run, 4 finished before' in capsys.readouterr().out
    after = _rows(small / ds.WHEEL_TABLE)
    assert after[:len(before)] == before and {w['train'] for w in after} == set(range(5))
    for argv, named in ((['--trains', '3'], '--trains 5'), (['--seed', '2'], 'seed'),
                        (['--preset', 'standard', '--trains', '5'], 'preset')):
        assert main(['dataset', '--out', str(small), '--workers', '0'] + argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(PREFIX) and named in err and '\n' not in err


@pytest.mark.parametrize('argv, named', [
    (['--trains', '0'], '--trains'),
    (['--trains', 'x'], '--trains'),
    (['--seed', '-1'], '--seed'),
    (['--preset', 'huge'], 'huge'),
    (['--workers', '-2'], '--workers'),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, named):
    out = tmp_path / 'out'
    assert main(['dataset', '--out', str(out)] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(PREFIX) and named in err and '\n' not in err
    assert not out.exists()


def test_a_directory_with_other_files_is_refused(tmp_path, capsys):
    (tmp_path / 'notes.txt').write_text('mine\n')
    assert main(['dataset', '--out', str(tmp_path), '--workers', '0']) == 2
    err = capsys.readouterr().err.strip()
    assert 'holds no dataset' in err and '\n' not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['notes.txt']


def test_the_draws_of_more_trains_begin_with_those_of_fewer():
    """Train i is drawn from (seed, i) alone: a larger dataset extends a smaller one."""
    assert draw_trains(PRESETS['standard'], 3, 5) == draw_trains(PRESETS['standard'], 3, 9)[:5]
    assert draw_trains(PRESETS['standard'], 3, 5) != draw_trains(PRESETS['standard'], 4, 5)

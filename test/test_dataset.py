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

The small preset runs once in this process (6 trains); its tables are
checked against the train files it wrote and against the draws, its split
by train, the baseline detectors score it and the scorer takes their
detections, a rerun resumes and a larger one extends it (on a copy); bad
input is one line with nothing written.
"""

import json
import os
import pathlib
import shutil

import numpy as np
import pandas as pd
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


@pytest.fixture
def original(small):
    """Return the small dataset, for a test that copies it before it changes it."""
    return small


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
    assert spec['format'] == ds.FORMAT and spec['seed'] == 1 and spec['trains'] == 6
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


def test_wild_scores_each_wheel_by_the_site_report_s_peak(small, tmp_path):
    """The wild detector scores every wheel once, by the report's peak load [kN]."""
    out = tmp_path / 'wild.csv'
    assert main(['detect', str(small), '--detector', 'wild', '--out', str(out)]) == 0
    got = pd.read_csv(out)
    wheels = pd.read_parquet(small / ds.WHEEL_TABLE)
    assert list(got.columns) == ['train', 'car', 'axle', 'score'] and len(got) == len(wheels)
    both = got.merge(wheels, on=['train', 'car', 'axle'], validate='one_to_one')
    np.testing.assert_allclose(both['score'], both['report_peak_load_kN'], rtol=1e-8)


def test_accel_outlier_scores_every_wheel_and_the_scorer_takes_it(small, tmp_path, capsys):
    """The accel-outlier detector, then score: a finite score per wheel, the test split."""
    out = tmp_path / 'accel.csv'
    assert main(['detect', str(small), '--detector', 'accel-outlier', '--out', str(out),
                 '--workers', '2']) == 0
    got = pd.read_csv(out)
    assert len(got) == len(pd.read_parquet(small / ds.WHEEL_TABLE))
    assert np.all(np.isfinite(got['score'])) and np.all(got['score'] >= 0.0)
    capsys.readouterr()
    assert main(['score', str(small), str(out), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    test_wheels = sum(1 for w in _rows(small / ds.WHEEL_TABLE) if w['split'] == 'test')
    assert summary['wheels'] == test_wheels


@pytest.mark.parametrize('argv, named', [
    (['/nonexistent/dataset', '--detector', 'wild', '--out', 'x.csv'], '/nonexistent'),
    (['DIR', '--detector', 'nope', '--out', 'x.csv'], 'nope'),
    (['DIR', '--detector', 'wild', '--out', '/nonexistent/dir/x.csv'], '--out'),
])
def test_detect_refuses_bad_input_in_one_line(small, capsys, argv, named):
    argv = [str(small) if a == 'DIR' else a for a in argv]
    assert main(['detect'] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(PREFIX) and named in err and '\n' not in err


def test_a_rerun_resumes_and_more_trains_extend(original, tmp_path, capsys):
    """The same command runs nothing; --trains 7 runs one more, the first six unchanged."""
    small = tmp_path / 'copy'
    shutil.copytree(original, small, symlinks=True)
    before = _rows(small / ds.WHEEL_TABLE)
    assert main(['dataset', '--out', str(small), '--workers', '0', '--quiet']) == 0
    assert '0 to run, 6 finished before' in capsys.readouterr().out
    assert main(['dataset', '--out', str(small), '--workers', '0', '--quiet',
                 '--trains', '7']) == 0
    assert '1 to run, 6 finished before' in capsys.readouterr().out
    after = _rows(small / ds.WHEEL_TABLE)
    assert after[:len(before)] == before and {w['train'] for w in after} == set(range(7))
    for argv, named in ((['--trains', '3'], '--trains 7'), (['--seed', '2'], 'seed'),
                        (['--preset', 'standard', '--trains', '7'], 'preset')):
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


def test_the_autoregressive_features_recover_a_known_process():
    """accel_features: the AR coefficients of z_t = 0.5 z_t-1 - 0.3 z_t-2 + e, within 0.03.

    20 000 samples: the least-squares estimates' standard error is about
    1/sqrt(n) = 0.007, so 0.03 is four of them.  An impulse train added to
    the same noise raises the crest factor and the kurtosis.
    """
    from wheelflat_ros.benchmark.detectors import accel_features, FEATURES
    rng = np.random.default_rng(3)
    e = rng.standard_normal(20_000)
    z = np.zeros_like(e)
    for t in range(2, z.size):
        z[t] = 0.5 * z[t - 1] - 0.3 * z[t - 2] + e[t]
    f = dict(zip(FEATURES, accel_features(100.0 * z, 80.0)))
    assert [f['ar_1'], f['ar_2'], f['ar_3'], f['ar_4']] == pytest.approx(
        [0.5, -0.3, 0.0, 0.0], abs=0.03)
    assert f['log_speed'] == pytest.approx(np.log(80.0))
    struck = 100.0 * z.copy()
    struck[::2000] += 3000.0
    g = dict(zip(FEATURES, accel_features(struck, 80.0)))
    assert g['log_crest'] > f['log_crest'] + 1.0 and g['log_kurtosis'] > f['log_kurtosis'] + 1.0
    assert np.all(np.isnan(accel_features(z[:10], 80.0)))      # too short: no features


def test_the_benchmark_tables_are_written_from_a_scored_dataset(small, tmp_path):
    """tools/benchmark_report.py fills docs/BENCHMARK.md's regions from the scores (a copy)."""
    import subprocess
    import sys
    root = pathlib.Path(__file__).resolve().parents[1]
    for name in ('wild', 'wild-inertia', 'accel-outlier'):
        csv = tmp_path / f'{name}.csv'
        assert main(['detect', str(small), '--detector', name, '--out', str(csv)]) == 0
        assert main(['score', str(small), str(csv), '--split', 'all', '--out',
                     str(small / 'scores' / name)] + (['--thresholds'] if name == 'wild'
                                                      else [])) == 0
    doc = tmp_path / 'BENCHMARK.md'
    shutil.copy(root / 'docs' / 'BENCHMARK.md', doc)
    subprocess.run([sys.executable, str(root / 'tools' / 'benchmark_report.py'), str(small),
                    '--doc', str(doc)], check=True, capture_output=True)
    text = doc.read_text()
    wild = json.loads((small / 'scores' / 'wild' / 'score.json').read_text())
    assert f"| `wild` | {wild['roc_auc']:.3f} |" in text
    trains = len(_rows(small / ds.TRAIN_TABLE))
    assert '| trains | ' in text and f' | {trains} |\n' in text
    assert text.count('(run `make benchmark` to fill this table)') == 0


def test_the_dataset_card_s_snippet_runs(small, tmp_path):
    """BENCHMARK.md's "Loading it" code runs, in a fresh interpreter, on the small dataset."""
    import re
    import subprocess
    import sys
    root = pathlib.Path(__file__).resolve().parents[1]
    text = (root / 'docs' / 'BENCHMARK.md').read_text()
    section = text.split('\n### Loading it\n', 1)[1].split('\n### ', 1)[0]
    (snippet,) = re.findall(r'```python\n(.*?)```', section, flags=re.S)
    (tmp_path / 'results').mkdir()
    (tmp_path / 'results' / 'benchmark').symlink_to(small)
    done = subprocess.run([sys.executable, '-c', snippet], cwd=str(tmp_path),
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, 'PYTHONPATH': str(root)})
    assert done.returncode == 0, done.stderr
    assert 'report_truth_peak_load_kN' in done.stdout


def test_wild_inertia_puts_back_the_rails_inertia_between_the_bridges(small, tmp_path):
    """inertia_peak: S_a - S_b + F_j - m L a_j of the segment holding the wheel, its peak.

    A made-up bag of three samples over two segments: the peak by hand.  And
    on the small dataset the detector scores every wheel, finitely.
    """
    from wheelflat_ros.benchmark.bag_wheels import TrainBag
    from wheelflat_ros.benchmark.detectors import inertia_peak
    bag = TrainBag(stamp_ns=np.arange(3), accel=np.array([[0.0, 0.0], [10.0, 0.0], [0.0, -5.0]]),
                   shear=np.array([[5e4, -5e4, 0.0], [6e4, -6e4, 0.0], [0.0, 4e4, -4e4]]),
                   cells=np.array([[1e4, 0.0], [2e4, 0.0], [0.0, 1e4]]), wheels={})
    segs = [(0.0, 1.0, 0, 1, 0), (1.0, 2.0, 1, 2, 1)]
    rows, positions = np.array([0, 1, 2]), np.array([0.2, 0.6, 1.5])
    # segment 1: 110 kN, 140 kN - 100 kg/m x 1 m x 10 m/s^2; segment 2: 90 kN + 0.5 kN
    assert inertia_peak(bag, rows, positions, segs, 100.0, [0, 1]) == pytest.approx(139.0)
    assert np.isnan(inertia_peak(bag, rows, positions + 5.0, segs, 100.0, [0, 1]))
    out = tmp_path / 'inertia.csv'
    assert main(['detect', str(small), '--detector', 'wild-inertia', '--out', str(out)]) == 0
    got = pd.read_csv(out)
    assert len(got) == len(pd.read_parquet(small / ds.WHEEL_TABLE))
    assert np.all(np.isfinite(got['score'])) and got['score'].min() > 0.0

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

"""The scorer of wheel-flat detectors: its numbers by hand, its refusals, the command.

The datasets are small synthetic ``wheels.parquet`` files written with
pandas (no simulation).  The hand case: 200 sound wheels scored 0 … 199
(so 1 % false alarms is 2 wheels) and seven flatted wheels at known
scores, lengths and speeds, every flat-length bin and speed band and
their edges among them; beside them a train split whose wheels must not
count.
"""

import json
import os
import re
import subprocess
import sys

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from sklearn.metrics import roc_curve
from wheelflat_ros import schema
from wheelflat_ros.analysis import scoring
from wheelflat_ros.commands.main import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PREFIX = 'wheelflat-sim: error:'

#: The flatted wheels of the hand case: (flat length mm, speed km/h, score).
FLATTED = [(10.0, 40.0, 50.0),      # 0-20, 40-70: below the threshold
           (15.0, 69.9, 197.5),     # 0-20, 40-70: the threshold itself (alarms)
           (30.0, 70.0, 198.0),     # 20-40, 70-100: ties a sound wheel, alarms
           (40.0, 100.0, 300.0),    # 20-40 (upper edge), 100-130 (lower edge)
           (50.0, 129.0, 197.0),    # 40-60, 100-130: ties the sound 197, below
           (80.0, 130.0, 500.0),    # 60-100, 130-160
           (100.0, 160.0, 1000.0)]  # 60-100 (upper edge), 130-160 (closed at 160)
N_SOUND = 200
#: The train split: two trains, sound and flatted, that no test score may reach.
TRAIN_SPLIT_TRAINS = (101, 102)


def wheel_rows(lengths, speeds, first_train=1, split='test'):
    """Return rows of four-axle cars of four cars a train, one per (length, speed)."""
    rows = []
    for i, (length, speed) in enumerate(zip(lengths, speeds)):
        rows.append({'train': first_train + i // 16, 'car': 1 + (i % 16) // 4,
                     'axle': 1 + i % 4, 'axle_in_train': 1 + i % 16,
                     'flat_length_mm': float(length),
                     'flat_shape': 'chord' if length > 0 else '',
                     'speed_kmh': float(speed), 'load': 'loaded' if i % 2 else 'empty',
                     'split': split, 'report_level': 'OK', 'report_peak_load_kN': 100.0})
    return rows


def hand_wheels():
    """Return the hand case: the test split (sound, then flatted) and a train split."""
    sound_speeds = [45.0 + 30.0 * (k % 4) for k in range(N_SOUND)]   # 50 per band
    lengths = [0.0] * N_SOUND + [f[0] for f in FLATTED]
    speeds = sound_speeds + [f[1] for f in FLATTED]
    test = wheel_rows(lengths, speeds)
    train = wheel_rows([0.0] * 24 + [60.0] * 8, [90.0] * 32, TRAIN_SPLIT_TRAINS[0], 'train')
    return pd.DataFrame(test + train)


def hand_scores(wheels):
    """Return the hand case's scores: the sound wheel k scores k, the flatted as FLATTED."""
    test = wheels[wheels['split'] == 'test']
    scores = list(range(N_SOUND)) + [f[2] for f in FLATTED]
    return pd.DataFrame({'train': test['train'], 'car': test['car'], 'axle': test['axle'],
                         'score': np.array(scores, dtype=float)})


def write_dataset(folder, wheels):
    folder.mkdir(parents=True, exist_ok=True)
    wheels.to_parquet(folder / 'wheels.parquet', index=False)
    return str(folder)


def write_csv(path, detections):
    detections.to_csv(path, index=False)
    return str(path)


@pytest.fixture
def hand(tmp_path):
    """Write the hand case: return (dataset dir, detections csv, wheels, detections)."""
    wheels = hand_wheels()
    detections = hand_scores(wheels)
    return (write_dataset(tmp_path / 'data', wheels),
            write_csv(tmp_path / 'det.csv', detections), wheels, detections)


def scored(wheels, scores, split='test', rate=0.01, thresholds=None):
    test = wheels if split == 'all' else wheels[wheels['split'] == split]
    detections = pd.DataFrame({'train': test['train'], 'car': test['car'],
                               'axle': test['axle'], 'score': scores(test)})
    return scoring.score_table(scoring.match(wheels, detections, split), rate, thresholds)


def by(summary, key, name):
    return {row[name]: row for row in summary[key]}


# -- the numbers ---------------------------------------------------------------

def test_a_perfect_detector():
    s = scored(hand_wheels(), lambda w: w['flat_length_mm'])
    assert s['roc_auc'] == 1.0
    assert s['detection_rate'] == 1.0 and s['detected'] == len(FLATTED)
    assert s['threshold'] == 10.0           # the shortest flat: no sound wheel alarms
    assert s['false_alarms'] == 0
    assert all(b['detection_rate'] == 1.0 for b in s['by_flat_length'])


def test_a_constant_detector_alarms_no_wheel():
    """All scores tie: any threshold at a score alarms every sound wheel, so none is chosen."""
    s = scored(hand_wheels(), lambda w: np.full(len(w), 3.0))
    assert s['roc_auc'] == 0.5
    assert s['threshold'] is None           # above every score
    assert s['detection_rate'] == 0.0 and s['detected'] == 0 and s['false_alarms'] == 0
    assert 'above every score' in '\n'.join(scoring.summary_lines(s))


def test_a_reversed_detector():
    s = scored(hand_wheels(), lambda w: -w['flat_length_mm'])
    assert s['roc_auc'] == 0.0
    assert s['threshold'] is None and s['detection_rate'] == 0.0


def test_the_false_alarm_threshold_by_hand():
    s = scored(hand_wheels(), lambda w: hand_scores(w)['score'].to_numpy())
    assert (s['wheels'], s['flatted'], s['sound']) == (N_SOUND + 7, 7, N_SOUND)
    # 1 % of 200 sound wheels: 2 may alarm.  At 197 three do (197, 198, 199); the
    # next score up, the flatted 197.5, lets two through: the threshold.
    assert s['threshold'] == 197.5
    assert s['false_alarms'] == 2 and s['achieved_false_alarm_rate'] == 0.01
    assert s['detected'] == 5 and s['detection_rate'] == 5 / 7
    bins = by(s, 'by_flat_length', 'bin')
    assert list(bins) == ['0-20', '20-40', '40-60', '60-100']      # no flat above 100
    counts = [(b['wheels'], b['detected']) for b in bins.values()]
    assert counts == [(2, 1), (2, 2), (1, 0), (2, 2)]
    assert bins['40-60']['detection_rate'] == 0.0 and bins['0-20']['detection_rate'] == 0.5
    bands = by(s, 'by_speed', 'band')
    assert list(bands) == ['40-70', '70-100', '100-130', '130-160']
    counts = [(b['flatted'], b['detected']) for b in bands.values()]
    assert counts == [(2, 1), (1, 1), (2, 1), (2, 2)]
    # the sound 198 is at 105 km/h, the sound 199 at 135 km/h
    counts = [(b['sound'], b['false_alarms']) for b in bands.values()]
    assert counts == [(50, 0), (50, 0), (50, 1), (50, 1)]
    assert bands['130-160']['false_alarm_rate'] == 1 / 50


def test_a_stricter_rate_moves_the_threshold():
    """At 0.5 % of 200 one sound wheel may alarm: the threshold is the sound 199."""
    s = scored(hand_wheels(), lambda w: hand_scores(w)['score'].to_numpy(), rate=0.005)
    assert s['threshold'] == 199.0 and s['false_alarms'] == 1
    assert s['detected'] == 3                   # 300, 500, 1000


def test_the_threshold_is_the_roc_curves_point():
    """The rule agrees with scikit-learn's ROC curve: the lowest threshold with fpr <= r."""
    wheels = hand_wheels()
    test = wheels[wheels['split'] == 'test']
    scores = hand_scores(wheels)['score'].to_numpy()
    fpr, _, thresholds = roc_curve(test['flat_length_mm'] > 0, scores, drop_intermediate=False)
    for rate in (0.005, 0.01, 0.02, 0.1, 0.5):
        expected = thresholds[np.flatnonzero(fpr <= rate + 1e-12)[-1]]
        assert scoring.threshold_at(scores[:N_SOUND], scores, rate) == expected, rate


def test_an_empty_bin_has_no_rate_and_a_long_flat_its_own_bin():
    wheels = pd.DataFrame(wheel_rows([0.0] * 10 + [15.0, 120.0], [50.0] * 12))
    s = scored(wheels, lambda w: w['flat_length_mm'])
    bins = by(s, 'by_flat_length', 'bin')
    assert list(bins) == ['0-20', '20-40', '40-60', '60-100', '>100']
    assert bins['20-40']['wheels'] == 0 and bins['20-40']['detection_rate'] is None
    assert bins['>100']['wheels'] == 1 and bins['>100']['high_mm'] is None
    assert by(s, 'by_speed', 'band')['70-100']['detection_rate'] is None


def test_one_class_has_no_auc():
    s = scored(pd.DataFrame(wheel_rows([0.0] * 8, [50.0] * 8)), lambda w: np.arange(len(w)))
    assert s['roc_auc'] is None and s['detection_rate'] is None and s['flatted'] == 0


def test_the_confusion_table_by_hand():
    s = scored(hand_wheels(), lambda w: hand_scores(w)['score'].to_numpy(),
               thresholds=(198.0, 500.0))
    c = s['confusion']
    assert (c['warn'], c['error'], c['levels']) == (198.0, 500.0, ['OK', 'WARN', 'ERROR'])
    table = {r['truth']: (r['OK'], r['WARN'], r['ERROR']) for r in c['rows']}
    assert table == {'sound': (198, 2, 0),          # 0..197 OK, 198 and 199 WARN
                     '0-20': (2, 0, 0),             # 50, 197.5
                     '20-40': (0, 2, 0),            # 198 (from warn), 300
                     '40-60': (1, 0, 0),            # 197
                     '60-100': (0, 0, 2)}           # 500 (from error), 1000
    assert [r['wheels'] for r in c['rows']] == [200, 2, 2, 1, 2]
    assert scored(hand_wheels(), lambda w: w['flat_length_mm'])['confusion'] is None


def test_the_split_filter():
    wheels = hand_wheels()
    test = scored(wheels, lambda w: w['flat_length_mm'])
    train = scored(wheels, lambda w: w['flat_length_mm'], split='train')
    every = scored(wheels, lambda w: w['flat_length_mm'], split='all')
    assert (test['wheels'], train['wheels'], every['wheels']) == (207, 32, 239)
    assert (train['flatted'], train['sound']) == (8, 24)
    assert by(train, 'by_flat_length', 'bin')['40-60']['wheels'] == 8


def test_match_leaves_out_the_wheels_of_the_other_split():
    """A detector scores every wheel: the training split's detections are not scored."""
    wheels = hand_wheels()
    detections = hand_scores(wheels)
    extra = pd.DataFrame({'train': [TRAIN_SPLIT_TRAINS[0]], 'car': [1], 'axle': [2],
                          'score': [1.0]})
    alone = scoring.match(wheels, detections, 'test')
    more = scoring.match(wheels, pd.concat([detections, extra]), 'test')
    pd.testing.assert_frame_equal(more, alone)
    assert TRAIN_SPLIT_TRAINS[0] not in set(more['train'])


def test_match_takes_the_detections_score_over_a_column_of_the_wheels():
    wheels = hand_wheels().assign(score=-1.0, flatted=False)
    matched = scoring.match(wheels, hand_scores(wheels), 'test')
    assert matched['score'].tolist() == hand_scores(wheels)['score'].tolist()
    assert matched['flatted'].sum() == len(FLATTED)


def test_match_refuses_a_detections_table_that_gives_a_wheel_twice():
    wheels = hand_wheels()
    detections = hand_scores(wheels)
    with pytest.raises(scoring.ScoringError, match='give train 1 car 1 axle 3 twice'):
        scoring.match(wheels, pd.concat([detections, detections.iloc[[2]]]), 'test')


def test_read_detections_keeps_the_lines_and_ignores_other_columns(tmp_path):
    path = tmp_path / 'd.csv'
    path.write_text('axle,train,car,score,note\n1,5,2,0.5,x\n2, 5,2,1e3,\n')
    d = scoring.read_detections(str(path))
    assert d['train'].tolist() == [5, 5] and d['score'].tolist() == [0.5, 1000.0]
    assert d['line'].tolist() == [2, 3] and 'note' not in d
    path.write_bytes(b'\xef\xbb\xbftrain,car,axle,score\n1,1,1,2.5\n')    # a byte-order mark
    assert scoring.read_detections(str(path))['train'].tolist() == [1]


# -- the command ---------------------------------------------------------------

def run_main(capsys, argv):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err.splitlines()


def bad_detections(tmp_path, wheels, kind):
    """Return the path of a detections CSV that is bad as ``kind`` says."""
    d = hand_scores(wheels)
    path = tmp_path / f'{kind}.csv'
    if kind == 'missing_column':
        return write_csv(path, d.drop(columns=['score']))
    if kind in ('nan_score', 'inf_score', 'text_score'):
        text = d.to_csv(index=False).splitlines()
        fields = text[5].split(',')                 # line 6 of the file
        fields[3] = {'nan_score': 'nan', 'inf_score': 'inf', 'text_score': 'high'}[kind]
        text[5] = ','.join(fields)
        path.write_text('\n'.join(text) + '\n')
        return str(path)
    if kind == 'float_train':
        d = d.astype({'train': float})
        d.loc[d.index[3], 'train'] = 1.5
        return write_csv(path, d)
    if kind == 'unknown_wheel':
        extra = pd.DataFrame({'train': [77, 78], 'car': [1, 1], 'axle': [3, 3],
                              'score': [1.0, 2.0]})
        return write_csv(path, pd.concat([d, extra]))
    if kind == 'missing_wheel':
        return write_csv(path, d.drop(index=d.index[[10, 11, 12]]))
    if kind == 'duplicate':
        return write_csv(path, pd.concat([d, d.iloc[[4]]]))
    if kind == 'not_csv':
        path.write_bytes(b'\x89PNG\r\n\x1a\n\x00\x00\xff\xfe' * 20)
        return str(path)
    if kind == 'missing_file':
        return str(tmp_path / 'nowhere.csv')
    raise AssertionError(kind)


BAD_DETECTIONS = [
    ('missing_column', 'no column score; required: train, car, axle, score'),
    ('nan_score', "line 6: score 'nan' is not a finite number"),
    ('inf_score', "line 6: score 'inf' is not a finite number"),
    ('text_score', "line 6: score 'high' is not a finite number"),
    ('float_train', "line 5: train '1.5' is not a whole number"),
    ('unknown_wheel', '2 detections of no wheel of the dataset: the first is '
                      'train 77 car 1 axle 3'),
    ('missing_wheel', "3 wheels of split 'test' of the dataset have no detection: the first is "
                      'train 1 car 3 axle 3'),
    ('duplicate', 'train 1 car 2 axle 1 is given twice (lines 6, 209)'),
    ('not_csv', 'cannot be read as CSV'),
    ('missing_file', 'cannot be read as CSV: No such file or directory'),
]


def check_refused(capsys, tmp_path, argv, named):
    out = tmp_path / 'out' / 'score'
    before = sorted(p.name for p in tmp_path.iterdir())
    status, stdout, err = run_main(capsys, ['score', *argv, '--out', str(out)])
    assert status == 2, err
    assert len(err) == 1, err
    assert err[0].startswith(PREFIX) and named in err[0], err
    assert stdout == ''
    assert not (tmp_path / 'out').exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize('kind, named', BAD_DETECTIONS, ids=[k for k, _ in BAD_DETECTIONS])
def test_bad_detections_are_refused(capsys, tmp_path, kind, named):
    wheels = hand_wheels()
    data = write_dataset(tmp_path / 'data', wheels)
    check_refused(capsys, tmp_path, [data, bad_detections(tmp_path, wheels, kind)], named)


BAD_OPTIONS = [
    (['--false-alarm-rate', '0'], "--false-alarm-rate: got '0', allowed a number between 0 "
                                  'and 1'),
    (['--false-alarm-rate', '1'], "--false-alarm-rate: got '1'"),
    (['--false-alarm-rate', '-0.1'], "--false-alarm-rate: got '-0.1'"),
    (['--false-alarm-rate', 'nan'], "--false-alarm-rate: got 'nan'"),
    (['--false-alarm-rate', 'often'], "--false-alarm-rate: got 'often'"),
    (['--thresholds', '400,350'], "--thresholds: got '400,350', allowed WARN,ERROR"),
    (['--thresholds', '350,350'], "--thresholds: got '350,350'"),
    (['--thresholds', '350'], "--thresholds: got '350'"),
    (['--thresholds', '0,400'], "--thresholds: got '0,400'"),
    (['--thresholds', '350,400,450'], "--thresholds: got '350,400,450'"),
    (['--thresholds', 'warn,error'], "--thresholds: got 'warn,error'"),
    (['--split', 'validation'], "argument --split: invalid choice: 'validation'"),
]


@pytest.mark.parametrize('extra, named', BAD_OPTIONS, ids=[' '.join(a) for a, _ in BAD_OPTIONS])
def test_bad_options_are_refused(capsys, tmp_path, hand, extra, named):
    data, csv, _, _ = hand
    check_refused(capsys, tmp_path, [data, csv, *extra], named)


def test_a_bad_dataset_is_refused(capsys, tmp_path, hand):
    _, csv, wheels, _ = hand
    check_refused(capsys, tmp_path, [str(tmp_path / 'none'), csv], 'is not a directory')
    (tmp_path / 'empty').mkdir()
    check_refused(capsys, tmp_path, [str(tmp_path / 'empty'), csv], 'has no wheels.parquet')
    (tmp_path / 'broken').mkdir()
    (tmp_path / 'broken' / 'wheels.parquet').write_text('not parquet\n')
    check_refused(capsys, tmp_path, [str(tmp_path / 'broken'), csv], 'cannot read wheels.parquet')
    nosplit = write_dataset(tmp_path / 'nosplit', wheels.drop(columns=['split']))
    check_refused(capsys, tmp_path, [nosplit, csv], 'no column split; required: train, car')


def test_the_command_prints_and_writes_the_same_json(tmp_path, hand):
    data, csv, _, _ = hand
    out = tmp_path / 'results' / 'score'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, '-m', 'wheelflat_ros.commands', 'score', data, csv,
                           '--json', '--out', str(out), '--thresholds', '198,500'],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ''
    printed = json.loads(proc.stdout)
    assert sorted(os.listdir(out)) == ['detection_rate.png', 'roc.png', 'score.json']
    assert [n for n in os.listdir(out.parent) if n != out.name] == []      # no staging left
    with open(out / 'score.json', encoding='utf-8') as stream:
        assert json.load(stream) == printed
    assert printed['split'] == 'test' and printed['threshold'] == 197.5
    assert printed['confusion']['rows'][0] == {'truth': 'sound', 'wheels': 200, 'OK': 198,
                                               'WARN': 2, 'ERROR': 0}
    for name in scoring.FIGURES:
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        image = matplotlib.image.imread(out / name)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 400
        assert image.std() > 0                  # something is drawn


def test_the_text_summary(capsys, hand):
    data, csv, _, _ = hand
    status, stdout, err = run_main(capsys, ['score', data, csv])
    assert status == 0 and err == []
    assert 'ROC AUC' in stdout and 'score >= 197.5' in stdout
    assert '71.4 % (5 of 7 flatted wheels)' in stdout
    assert 'alarm levels' not in stdout             # only with --thresholds
    status, stdout, _ = run_main(capsys, ['score', data, csv, '--thresholds'])
    warn, error = schema.defaults()['report_warn_kn'], schema.defaults()['report_error_kn']
    assert status == 0
    assert f'alarm levels (OK below {warn:g}, WARN from {warn:g}, ERROR from {error:g})' in stdout


def test_the_json_summary_of_the_train_split(capsys, hand):
    data, _, wheels, _ = hand
    train = wheels[wheels['split'] == 'train']
    csv = write_csv(os.path.join(os.path.dirname(data), 'train.csv'),
                    train[['train', 'car', 'axle']].assign(score=train['flat_length_mm']))
    status, stdout, _ = run_main(capsys, ['score', data, csv, '--split', 'train', '--json',
                                          '--false-alarm-rate', '0.05'])
    assert status == 0
    s = json.loads(stdout)
    assert (s['split'], s['wheels'], s['false_alarm_rate']) == ('train', 32, 0.05)
    assert s['roc_auc'] == 1.0 and s['confusion'] is None


def test_figures_of_one_class_are_drawn(tmp_path):
    wheels = pd.DataFrame(wheel_rows([0.0] * 8, [50.0] * 8))
    detections = wheels[['train', 'car', 'axle']].assign(score=1.0)
    matched = scoring.match(wheels, detections, 'test')
    names = scoring.write_figures(matched, scoring.score_table(matched), str(tmp_path))
    assert sorted(names) == sorted(os.listdir(tmp_path)) == ['detection_rate.png', 'roc.png']


# -- docs/BENCHMARK.md -----------------------------------------------------------

def benchmark_section():
    with open(os.path.join(ROOT, 'docs', 'BENCHMARK.md'), encoding='utf-8') as stream:
        text = stream.read()
    return text.split('\n## Scoring a detector\n', 1)[1].split('\n## ', 1)[0]


def test_the_documented_snippet_runs(tmp_path):
    """The pandas code of BENCHMARK.md runs, in a fresh interpreter, on a synthetic dataset."""
    wheels = hand_wheels()
    wheels['report_peak_load_kN'] = (100.0 + 3.0 * wheels['flat_length_mm']).astype(object)
    wheels.loc[wheels.index[5], 'report_peak_load_kN'] = None      # a wheel not measured
    write_dataset(tmp_path / 'results' / 'benchmark', wheels)
    snippets = re.findall(r'```python\n(.*?)```', benchmark_section(), flags=re.S)
    assert len(snippets) == 1
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    done = subprocess.run([sys.executable, '-c', snippets[0]], cwd=str(tmp_path), env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert 'AUC 1.0 threshold 130.0 detection rate 1.0' in done.stdout
    assert '60-100' in done.stdout and '130-160' in done.stdout


def test_the_documented_keys_are_the_summarys():
    """Every key of score.json is in BENCHMARK.md's table of keys, and no other."""
    table = benchmark_section().split('with these keys:', 1)[1].split('\n\n', 2)[1]
    documented = set()
    for line in table.splitlines()[2:]:
        documented |= set(re.findall(r'`(\w+)`', line.split('|')[1]))
    s = scored(hand_wheels(), lambda w: w['flat_length_mm'])
    assert documented == set(s) | {'dataset', 'detections', 'split'}

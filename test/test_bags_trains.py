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

"""A day at the site in a bag: ``wheelflat-sim record`` under vehicle_model train.

Two one-wagon trains (the second with an 80 mm flat), each followed by
0.3 s of quiet track, read back with the independent MCAP reader.
"""

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

from wheelflat_ros.commands.main import main
from wheelflat_ros.schema import ParameterError, resolve

HEADWAY_S = 0.3
SAMPLE_NS = 500_000                     # 2 kHz
WHEEL_TOPICS = ('/wheel/contact_force', '/axle_4/state', '/train/wheel_slots')


@pytest.fixture(scope='module')
def day(tmp_path_factory):
    root = tmp_path_factory.mktemp('day')
    (root / 'sound.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    (root / 'flatted.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 80, 0, 0]}\n')
    (root / 'day.yaml').write_text(
        'seed: 5\ntrains:\n'
        f'  - {{consist: sound.yaml, speed_kmh: 100, headway_s: {HEADWAY_S}}}\n'
        f'  - {{consist: flatted.yaml, speed_kmh: 100, headway_s: {HEADWAY_S}}}\n')
    out = root / 'bag'
    assert main(['record', '--out', str(out), '--passages', '2', '--set',
                 'vehicle_model=train', '--set', f"timetable_file={root / 'day.yaml'}",
                 '--set', 'report_warn_kn=250']) == 0
    messages = {}
    with open(next(out.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return messages


def stamps(messages, topic):
    return np.array([ns for ns, _ in messages[topic]], dtype=np.int64)


def test_each_train_is_reported_per_wheel_and_as_a_train(day):
    """Per train: a train status at the worst level, then car 1's four axles."""
    reports = [msg for _, msg in day['/site/passage_report']]
    assert len(reports) == 2
    for number, report in enumerate(reports):
        names = [s.name for s in report.status]
        assert names == [f'wheel impact load detector: train {number}'] + [
            f'wheel impact load detector: car 1 axle {a}' for a in range(1, 5)]
        values = [dict((kv.key, kv.value) for kv in s.values) for s in report.status]
        assert all(v['train'] == str(number) for v in values)
        assert report.status[0].level == max(s.level for s in report.status[1:])
    flatted = reports[1].status
    assert flatted[0].level == 1 and flatted[2].level == 1       # WARN at car 1 axle 2
    assert 'car 1 axle 2' in flatted[0].message
    assert all(s.level == 0 for s in reports[0].status)


def test_the_quiet_track_lies_between_the_trains_with_the_site_only(day):
    """The site's topics run on at the sample rate; the wheels' fall silent between trains."""
    site = stamps(day, '/track/sleepers')
    assert np.all(np.diff(site) == SAMPLE_NS)
    clock = stamps(day, '/clock')
    assert np.all(np.diff(clock) == np.diff(clock)[0])          # /clock runs on
    wheels = stamps(day, '/wheel/contact_force')
    gap = np.diff(wheels)
    quiet = int(round(HEADWAY_S * 1e9 / SAMPLE_NS))
    assert sorted(gap)[-1] == (quiet + 1) * SAMPLE_NS           # one silent span of 0.3 s
    assert site.size == wheels.size + 2 * quiet                 # and one after the last train
    for topic in WHEEL_TOPICS:
        np.testing.assert_array_equal(stamps(day, topic), wheels)
    silent = (site > wheels[np.argmax(gap)]) & (site < wheels[np.argmax(gap) + 1])
    loads = np.array([msg.effort for ns, msg in day['/track/sleepers']])
    assert silent.sum() == quiet and not np.any(loads[silent])  # ideal sensors: zeros


def test_the_wheel_slots_say_which_wheel_each_slot_holds(day):
    """train/wheel_slots: slot k's axle in the train, car, axle, flat and static load."""
    first = [msg for _, msg in day['/train/wheel_slots']][0]
    names = list(first.name)
    assert names[:5] == ['slot_1/axle_in_train', 'slot_1/car', 'slot_1/axle',
                         'slot_1/flat_length_mm', 'slot_1/static_load_n']
    labels = np.array([msg.position for _, msg in day['/train/wheel_slots']]).reshape(
        -1, len(names) // 5, 5)
    held = labels[:, :, 0] > 0
    assert set(np.unique(labels[:, :, 0][held])) == {1.0, 2.0, 3.0, 4.0}
    assert np.all(labels[:, :, 1][held] == 1.0)
    np.testing.assert_allclose(labels[:, :, 4][held], 99_993.3, rtol=1e-4)  # g (m1..m4)
    flats = labels[:, :, 3][held]
    assert set(np.unique(flats)) == {0.0, 80.0}                 # the second train's flat
    assert np.all(flats[labels[:, :, 2][held] != 2.0] == 0.0)


def test_run_does_not_run_trains(tmp_path, capsys):
    """The run command says in one line that it does not run trains; nothing written."""
    train = ['--set', 'vehicle_model=train', '--set', f'train_file={tmp_path / "t.yaml"}']
    (tmp_path / 't.yaml').write_text(
        'vehicles:\n  - {type: wagon, axle_flat_lengths_mm: [0, 0, 0, 0]}\n')
    assert main(['run', '--out', str(tmp_path / 'run')] + train) == 2
    err = capsys.readouterr().err.strip()
    assert "parameter 'vehicle_model'" in err and 'record' in err and '\n' not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['t.yaml']


@pytest.mark.parametrize('changes, named', [
    ({'vehicle_model': 'train'}, 'vehicle_model'),
    ({'train_file': 'a.yaml'}, 'train_file'),
    ({'vehicle_model': 'train', 'train_file': 'a.yaml', 'n_sleepers': 300}, 'n_sleepers'),
    ({'vehicle_model': 'train', 'train_file': 'a.yaml', 'voided_sleepers': [3]},
     'voided_sleepers'),
    ({'vehicle_model': 'train', 'train_file': 'a.yaml', 'axle_flat_lengths_mm': [0, 80, 0, 0]},
     'axle_flat_lengths_mm'),
])
def test_a_train_set_that_cannot_run_is_one_line(changes, named):
    with pytest.raises(ParameterError) as caught:
        resolve(changes)
    assert f"parameter '{named}'" in str(caught.value) and '\n' not in str(caught.value)

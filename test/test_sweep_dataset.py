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

"""The sweep directory as a dataset: modes, names, the site report's columns, growth, the lock.

The sweeps here run in this process (``--workers 0``) on passages that
cross a small measuring site near the start (one load cell between two
shear bridges), so that the detector reports every case.  The snippet of
docs/DATASETS.md runs in a fresh interpreter against one of them.
"""

import json
import os
import re
import signal
import stat
import subprocess
import sys

import pytest
from harness import child_env, wait_for
from wheelflat_ros.commands.main import main
from wheelflat_ros.sweep import load_cases, rows, store, table as tables
import yaml

PREFIX = 'wheelflat-sim: error:'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
#: A site the passage from sleeper 11 crosses: sleeper 12 between the bridges of cribs 11, 12.
SITE = ['end_position_m=6.5', 'instrumented_sleepers=12', 'shear_bridge_cribs=11,12',
        'rail_accelerometer_positions_m=6.0']
GRID = ['speed_kmh=30,60', 'flat_length_mm=20,40']


def _argv(out, grid=GRID, settings=SITE, *extra):
    argv = ['sweep', '--out', str(out), '--quiet', '--workers', '0']
    for text in grid:
        argv += ['--grid', text]
    for text in settings:
        argv += ['--set', text]
    return argv + list(extra)


@pytest.fixture(scope='module')
def site_sweep(tmp_path_factory):
    """2 speeds x 2 flat lengths over the site, in results/sweep1 of a fresh folder."""
    out = tmp_path_factory.mktemp('dataset') / 'results' / 'sweep1'
    assert main(_argv(out)) == 0
    return out


# -- the table's columns ---------------------------------------------------------

def test_table_names_each_case_and_links_it(site_sweep):
    """case_name is the swept values; by_name/<case_name> links to the case's directory."""
    rows = load_cases(str(site_sweep)).to_pylist()
    names = {row['case_name'] for row in rows}
    assert names == {f'speed_kmh={v},flat_length_mm={f}' for v in (30, 60) for f in (20, 40)}
    assert sorted(os.listdir(site_sweep / 'by_name')) == sorted(names)
    for row in rows:
        link = site_sweep / 'by_name' / row['case_name']
        assert os.readlink(link) == os.path.join('..', 'cases', row['case_id'])
        summary = json.loads((link / 'summary.json').read_text())
        assert summary['speed_kmh'] == row['speed_kmh']
        assert summary['flat_length_mm'] == row['flat_length_mm']
    header = (site_sweep / 'cases.csv').read_text().splitlines()[0].split(',')
    assert header[:5] == ['"case_id"', '"passage"', '"status"', '"error"', '"case_name"']


def test_table_has_the_sensor_model_and_the_site_report(site_sweep):
    """sensor_model, vehicle_model, and the site report's entry (detector and truth) per row."""
    for row in load_cases(str(site_sweep)).to_pylist():
        assert (row['sensor_model'], row['vehicle_model']) == ('ideal', 'quarter')
        cid = row['case_id']
        (entry,) = json.loads((site_sweep / 'cases' / cid / 'summary.json').read_text())[
            'site_report']
        assert entry['level'] == 'OK' and entry['samples'] > 0      # the site measured it
        assert row['report_axle'] == 1 and row['report_level'] == 'OK'
        for key in tables.REPORT_KEYS:
            assert row[f'report_{key}'] == entry[key], key
        for key in tables.REPORT_AXLE_KEYS:
            assert row[f'report_{key}_1'] == entry[key], key


def test_report_columns_of_a_wagon_follow_its_hardest_hit_wheel():
    """Four wheels: the summarising columns are the highest measured peak's; one set per axle."""
    def entry(axle, level, peak):
        base = {key: float(axle) for key in tables.REPORT_KEYS}
        return dict(base, axle=axle, level=level, peak_load_kN=peak, message='')
    entries = [entry(1, 'OK', 110.0), entry(2, 'WARN', 190.0), entry(3, '', None),
               entry(4, 'OK', 120.0)]
    columns = tables.report_columns(entries)
    assert (columns['report_axle'], columns['report_level']) == (2, 'WARN')
    assert columns['report_peak_load_kN'] == 190.0 and columns['report_truth_speed_kmh'] == 2.0
    assert [columns[f'report_level_{k}'] for k in range(1, 5)] == ['OK', 'WARN', '', 'OK']
    assert columns['report_peak_load_kN_3'] is None
    nothing = tables.report_columns([entry(1, '', None)])
    assert nothing['report_level'] == '' and nothing['report_peak_load_kN'] is None


def test_link_names_are_file_names():
    """A path value's slashes become _, a leading dot too; the name stays readable."""
    assert tables.link_name('rail_profile_csv=/data/a b.csv') == 'rail_profile_csv=_data_a_b.csv'
    assert tables.link_name('.x=1') == '_.x=1'
    assert rows.case_name({'speed_kmh': 80.0, 'flat_length_mm': 0.1, 'flat_only': True},
                          ['speed_kmh', 'flat_length_mm', 'flat_only']) == \
        'speed_kmh=80,flat_length_mm=0.1,flat_only=true'


# -- DATASETS.md's snippet -------------------------------------------------------------------

def _loading_snippets():
    """Return the python code blocks of docs/DATASETS.md's section 'Loading it'."""
    with open(os.path.join(ROOT, 'docs', 'DATASETS.md'), encoding='utf-8') as stream:
        text = stream.read()
    section = text.split('\n## Loading it\n', 1)[1].split('\n## ', 1)[0]
    return re.findall(r'```python\n(.*?)```', section, flags=re.S)


def test_the_documented_snippet_runs_on_a_sweep(site_sweep):
    """The pandas code of DATASETS.md runs, in a fresh interpreter, on a real sweep directory."""
    snippets = _loading_snippets()
    assert snippets, 'no python block under "## Loading it"'
    folder = site_sweep.parent.parent              # the snippet reads results/sweep1
    for code in snippets:
        done = subprocess.run([sys.executable, '-c', code], cwd=str(folder), env=child_env(),
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert 'speed_kmh=30,flat_length_mm=20' in done.stdout     # the labels it prints
        assert 'speed_kmh' in done.stdout and 'flat_length_mm' in done.stdout


# -- modes ----------------------------------------------------------------------------------

def test_every_file_follows_the_umask(tmp_path):
    """Under umask 027: files 0640 and directories 0750, the table and sweep.yaml included."""
    out = tmp_path / 'masked'
    old = os.umask(0o027)
    try:
        assert main(_argv(out, ['speed_kmh=30'])) == 0
    finally:
        os.umask(old)
    modes = {}
    for folder, dirs, files in os.walk(out):
        for name in dirs + files:
            path = os.path.join(folder, name)
            info = os.lstat(path)
            if not stat.S_ISLNK(info.st_mode):
                modes[os.path.relpath(path, out)] = (stat.S_ISDIR(info.st_mode),
                                                     stat.S_IMODE(info.st_mode))
    assert {'cases.parquet', 'cases.csv', 'sweep.yaml', 'cases'} <= set(modes)
    wrong = {name: oct(mode) for name, (is_dir, mode) in modes.items()
             if mode != (0o750 if is_dir else 0o640)}
    assert not wrong


def test_profile_file_follows_the_umask(tmp_path):
    """``profile`` writes its CSV with the umask's mode too (the same staged write)."""
    old = os.umask(0o027)
    try:
        assert main(['profile', '--set', 'rail_psd=fra4', '--out', str(tmp_path / 'p.csv')]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / 'p.csv').st_mode) == 0o640


# -- extending a sweep ----------------------------------------------------------------------

def test_a_grid_that_contains_the_old_one_extends_it(tmp_path, capsys):
    """2 speeds, then 3: one new case runs, the table has 3 rows, sweep.yaml the new grid."""
    out = tmp_path / 'grow'
    assert main(_argv(out, ['speed_kmh=30,60'])) == 0
    first = {n: os.stat(out / 'cases' / n).st_mtime_ns for n in os.listdir(out / 'cases')}
    created = yaml.safe_load((out / 'sweep.yaml').read_text())['created']
    capsys.readouterr()
    assert main(_argv(out, ['speed_kmh=30,60,90'])) == 0
    printed = capsys.readouterr().out
    assert re.search(r'cases run +1 \(1 ok, 0 failed\), 2 skipped', printed), printed
    after = os.listdir(out / 'cases')
    assert len(after) == 3 and {n: os.stat(out / 'cases' / n).st_mtime_ns for n in first} == first
    table = load_cases(str(out))
    assert table.num_rows == 3
    assert sorted(table.column('speed_kmh').to_pylist()) == [30.0, 60.0, 90.0]
    spec = yaml.safe_load((out / 'sweep.yaml').read_text())
    assert spec['grid'] == {'speed_kmh': [30.0, 60.0, 90.0]} and spec['cases'] == 3
    assert spec['created'] == created
    assert sorted(os.listdir(out / 'by_name')) == ['speed_kmh=30', 'speed_kmh=60',
                                                   'speed_kmh=90']


@pytest.mark.parametrize('grid, settings, why', [
    (['speed_kmh=30,90'], SITE, 'speed_kmh lacks 60'),
    (['speed_kmh=30,60', 'flat_length_mm=20,40'], SITE, 'another set of swept parameters'),
    (['speed_kmh=30,60'], SITE + ['flat_length_mm=40'], 'another base'),
])
def test_a_grid_that_does_not_contain_the_old_one_is_refused(
        tmp_path, capsys, grid, settings, why):
    """Not a superset: exit 2, one line saying what differs, DIR untouched."""
    out = tmp_path / 'kept'
    assert main(_argv(out, ['speed_kmh=30,60'])) == 0
    before = {os.path.join(d, n): os.stat(os.path.join(d, n)).st_mtime_ns
              for d, _, names in os.walk(out) for n in names}
    capsys.readouterr()
    assert main(_argv(out, grid, settings)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'holds a different sweep' in err[0] and why in err[0], err
    assert {os.path.join(d, n): os.stat(os.path.join(d, n)).st_mtime_ns
            for d, _, names in os.walk(out) for n in names} == before


# -- files named by parameters --------------------------------------------------------------

def test_files_named_by_the_grid_are_checked_before_anything(tmp_path, capsys):
    """rail_profile_csv values that cannot be read: exit 2, one line, nothing written."""
    bad = tmp_path / 'bad.csv'
    bad.write_text('x_m,dz_mm\n0,0\n')
    for values in ('/dev/zero', f'{bad}', f'{tmp_path / "missing.csv"}',
                   f'/etc/hostname,{bad}'):
        out = tmp_path / 'never'
        assert main(_argv(out, [f'rail_profile_csv={values}'])) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f'{PREFIX} --grid case rail_profile_csv=')
        assert "parameter 'rail_profile_csv'" in err[0], err
        assert not out.exists()


# -- one sweep at a time ----------------------------------------------------------------------

def test_a_second_sweep_into_a_running_one_is_refused(tmp_path):
    """Sweep A is stopped mid-way (SIGSTOP); sweep B into its DIR: one line naming A, exit 2.

    A then goes on and finishes every case, none lost or failed, and lets go of the lock.
    """
    out = tmp_path / 'shared'
    grid = ['speed_kmh=20,25,30,35', 'flat_length_mm=20,40']
    argv = [os.path.join(BIN, 'wheelflat-sim')] + _argv(out, grid)
    first = subprocess.Popen(argv, env=child_env(), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    cases = out / 'cases'
    try:
        def one_finished():
            assert first.poll() is None, 'sweep A ended before it finished a case'
            return cases.is_dir() and [n for n in os.listdir(cases) if n[0] != '.']
        wait_for(one_finished, 120.0, f'a finished case in {cases}', interval=0.02)
        first.send_signal(signal.SIGSTOP)
        second = subprocess.run(argv, env=child_env(), capture_output=True, text=True,
                                timeout=120)
        first.send_signal(signal.SIGCONT)
        stdout, stderr = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.send_signal(signal.SIGCONT)
            first.kill()
            first.wait()
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert lines == [f'{PREFIX} {out}: another sweep is running in it (pid {first.pid})']
    assert second.stdout == ''
    assert first.returncode == 0, stderr
    assert re.search(r'cases run +8 \(8 ok, 0 failed\), 0 skipped', stdout), stdout
    assert load_cases(str(out)).num_rows == 8
    assert not os.path.exists(out / store.LOCK)


def test_the_lock_is_taken_once_and_given_back(tmp_path):
    """SweepLock: a second holder is Busy with the first's pid; after release it is free."""
    with store.SweepLock(str(tmp_path)):
        assert (tmp_path / store.LOCK).read_text().strip() == str(os.getpid())
        probe = subprocess.run(
            [sys.executable, '-c', 'import sys\nfrom wheelflat_ros.sweep import store\n'
             'try:\n    store.SweepLock(sys.argv[1]).__enter__()\n'
             'except store.Busy as exc:\n    print(exc.pid)\n', str(tmp_path)],
            env=child_env(), capture_output=True, text=True, timeout=60)
        assert probe.stdout.strip() == str(os.getpid()), probe.stderr
    assert not (tmp_path / store.LOCK).exists()
    with store.SweepLock(str(tmp_path)):
        pass

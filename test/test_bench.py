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

"""The benchmark: what its cases time, and what ``wheelflat-sim bench`` reports.

No timing is asserted: only that the timed spans contain what the bench
says they do, and the shape and consistency of its report.
"""

import json
import math
import re

import pytest
from wheelflat_ros.analysis.summary import IMPACT_FACTOR
from wheelflat_ros.commands import bench
from wheelflat_ros.commands.main import main
from wheelflat_ros.schema import resolve
from wheelflat_ros.solver import precompile
from wheelflat_ros.solver.simulation import Simulation


def test_the_full_model_span_crosses_a_flat_impact():
    # The docstring's promise: the timed steps include the drop, the loss of
    # contact and the impact.  The same steps, run untimed, must show them.
    case = {c.name: c for c in bench.standard_cases()}['full_dt2e-5']
    sim = Simulation(resolve(case.overrides))
    passage = sim.start_passage()
    static = passage.static_contact_force
    record = passage.advance(case.steps)
    force = record.contact_force
    assert len(force) == case.steps                     # the passage is long enough
    lost = (force == 0.0).nonzero()[0]
    assert lost.size and force[:lost[0]].min() > 0.0    # in contact, then lost
    assert record.t[lost[0]] - record.t[0] < 2e-3       # within the first 2 ms
    assert force[lost[-1]:].max() > IMPACT_FACTOR * static   # then the impact


def test_run_case_row_and_table_line():
    row = bench.run_case(bench.Case('tiny', {'time_step_s': 2e-5}, 20, 2))
    assert row['case'] == 'tiny' and row['n_dofs'] == 970 and row['contact_points'] == 1001
    assert row['steps'] == 20 and row['repeats'] == 2
    assert row['us_per_step_min'] <= row['us_per_step'] <= row['us_per_step_max']
    assert row['rtf'] == pytest.approx(2e-5 / (row['us_per_step'] * 1e-6))
    line = bench.format_row(row)
    assert line.split()[0] == 'tiny' and len(line.split()) == len(bench.header(4).split())


def column_ends(line):
    """Return the index after each whitespace-separated cell of ``line``."""
    return [m.end() for m in re.finditer(r'\S+', line)]


def test_a_train_case_times_a_train_in_its_slots():
    """A train case runs the train solver: the section's unknowns and three wagon slots."""
    consist = bench.bench_consist(20, resolve({'vehicle_model': 'wagon'}))
    assert len(consist.vehicles) == 20 and consist.axle_count == 80
    row = bench.run_case(bench.Case('t', {'vehicle_model': 'wagon'}, 200, 1, wagons=2))
    # 631 rail nodes (2 unknowns each), 64 sleepers of 4 masses, 3 slots of 14
    assert row['vehicle_model'] == 'train' and row['n_dofs'] == 2 * 631 + 4 * 64 + 3 * 14
    assert row['steps'] == 200 and row['us_per_step'] > 0.0
    names = [c.name for c in bench.standard_cases()]
    assert names[-2:] == ['train_3', 'train_20']


def test_the_table_keeps_its_columns_at_long_case_names(capsys, monkeypatch):
    """The case column is as wide as the longest case name: every column lines up."""
    def fake_row(case):
        return {'case': case.name, 'vehicle_model': 'quarter', 'us_per_step': 1234.5,
                'us_per_step_min': 1200.25, 'us_per_step_max': 1300.0, 'rtf': 0.0405,
                'n_dofs': 970, 'contact_points': 1001, 'dt_s': 2e-5, 'wall_s': 12.5,
                'steps': 4000, 'repeats': 5}
    monkeypatch.setattr(bench, 'run_case', fake_row)
    monkeypatch.setattr(bench, 'warm_up', lambda seconds: None)
    long_name = 'full_dt2e-5_2kHz_samples'
    assert len(long_name) > 22           # longer than the old fixed column
    status = main(['bench', '--case', 'wagon', '--case', long_name, '--case', 'sleepers_41'])
    lines = capsys.readouterr().out.splitlines()
    assert status == 0 and len(lines) == 4
    head = column_ends(lines[0])
    # the number columns end where their headers end, in every row
    for line in lines[1:]:
        assert column_ends(line)[1:] == head[1:], '\n'.join(lines)
        assert line.index(' ') < head[1] - 8        # the case name does not run into them


def test_bench_json_of_chosen_cases(capsys):
    status = main(['bench', '--json', '--quick', '--case', 'sleepers_81',
                   '--case', 'sleepers_41'])
    out, err = capsys.readouterr()
    assert status == 0 and err == ''
    rows = [json.loads(line) for line in out.splitlines()]
    assert [r['case'] for r in rows] == ['sleepers_41', 'sleepers_81']   # standard order
    for row in rows:
        assert tuple(row) == bench.JSON_KEYS
        assert row['vehicle_model'] == 'quarter'
        numbers = [row[k] for k in bench.JSON_KEYS if k not in ('case', 'vehicle_model')]
        assert all(math.isfinite(v) and v > 0 for v in numbers), row
        assert row['dt_s'] == 2e-5 and row['contact_points'] == 1001
        assert row['rtf'] == pytest.approx(row['dt_s'] / (row['us_per_step'] * 1e-6))
    assert rows[1]['n_dofs'] > rows[0]['n_dofs'] == 970    # twice the track


def test_bench_unknown_case_is_one_line(capsys):
    assert main(['bench', '--case', 'full']) == 2
    out, err = capsys.readouterr()
    assert out == ''
    assert len(err.splitlines()) == 1
    assert "--case 'full'" in err and 'full_dt2e-5' in err


def test_precompile_loads_every_kernel_and_says_so(capsys):
    # make's set-up runs it once; here the cache is warm, so it only loads
    # the kernels, and must still take its steps and report on one line.
    precompile.main([])
    out = capsys.readouterr().out
    assert out.startswith('wheelflat_ros: solver kernels ready in ') and out.count('\n') == 1

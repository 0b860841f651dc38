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

"""The benchmark's cases and its report (no timing is asserted)."""


from wheelflat_ros import bench
from wheelflat_ros.cli import main
from wheelflat_ros.solver import precompile


def test_standard_cases_cover_the_issue():
    cases = {c.name: c for c in bench.standard_cases()}
    assert cases['full_dt2e-5'].overrides['time_step_s'] == 2e-5
    assert cases['paper_dt1e-6_0.56s'].overrides['time_step_s'] == 1e-6
    assert cases['paper_dt1e-6_0.56s'].steps == 560_000
    assert {f'sleepers_{n}' for n in (41, 81, 161, 321)} <= set(cases)
    assert all(c.repeats >= 5 for c in cases.values() if c.repeats > 1)
    # every case records every step, as the offline run does, but the one that
    # records the node's default 2 kHz samples (every 25th step at dt 2e-5 s)
    node = cases.pop('full_dt2e-5_2kHz_samples')
    assert node.record_every == 25 and node.overrides == cases['full_dt2e-5'].overrides
    assert all(c.record_every == 1 for c in cases.values())


def test_run_case_reports_the_json_keys(capsys):
    row = bench.run_case(bench.Case('tiny', {'time_step_s': 2e-5}, 20, 2))
    assert row['case'] == 'tiny' and row['n_dofs'] == 970 and row['contact_points'] == 1001
    assert row['dt_s'] == 2e-5 and row['us_per_step'] > 0 and row['rtf'] > 0
    line = bench.format_row(row)
    assert line.startswith('tiny') and len(line.split()) == len(bench.HEADER.split())


def test_bench_is_a_subcommand():
    assert main(['bench', '--help']) == 0


def test_precompile_loads_every_kernel_and_says_so(capsys):
    # make's set-up runs it once; here the cache is warm, so it only loads
    # the kernels, and must still take its steps and report on one line.
    precompile.main()
    out = capsys.readouterr().out
    assert out.startswith('wheelflat_ros: solver kernels ready in ') and out.count('\n') == 1

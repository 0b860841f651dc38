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

"""Write the benchmark's tables into docs/BENCHMARK.md from a scored dataset.

Usage: .venv/bin/python tools/benchmark_report.py DIR [--doc docs/BENCHMARK.md]

DIR is a dataset (``wheelflat-sim dataset``) whose baselines were scored
into ``DIR/scores/<detector>/score.json`` (``make benchmark`` does both).
The tables replace what lies between ``<!-- benchmark:NAME -->`` and
``<!-- /benchmark:NAME -->`` in the document: ``balance`` (the dataset's
classes), ``baselines`` (each detector's numbers on the test split),
``wild-bias`` (the site detector's peak against the truth, by speed) and
``wild-confusion`` (its alarm levels against the truth; scored with
``--thresholds``).
"""

import argparse
import json
import os
import re
import sys

import numpy as np
import pandas as pd

BINS = ((0.0, 20.0), (20.0, 40.0), (40.0, 60.0), (60.0, 100.0))
BANDS = ((40.0, 70.0), (70.0, 100.0), (100.0, 130.0), (130.0, 160.0 + 1e-9))


def _pct(value) -> str:
    return '–' if value is None or (isinstance(value, float) and np.isnan(value)) \
        else f'{100.0 * value:.1f} %'


def balance_table(wheels: pd.DataFrame, trains: pd.DataFrame) -> str:
    """Return the markdown table of the dataset's classes, by split."""
    lines = ['| | train split | test split | all |', '| --- | --- | --- | --- |']

    def row(name, fn):
        cells = [fn(wheels[wheels.split == s], trains[trains.split == s])
                 for s in ('train', 'test')] + [fn(wheels, trains)]
        lines.append(f'| {name} | ' + ' | '.join(str(c) for c in cells) + ' |')

    row('trains', lambda w, t: len(t))
    row('wheels', lambda w, t: len(w))
    row('sound wheels', lambda w, t: int((w.flat_length_mm == 0).sum()))
    row('flatted wheels', lambda w, t: int((w.flat_length_mm > 0).sum()))
    for lo, hi in BINS:
        row(f'flats ({lo:g}, {hi:g}] mm',
            lambda w, t, lo=lo, hi=hi: int(((w.flat_length_mm > lo)
                                            & (w.flat_length_mm <= hi)).sum()))
    row('of them rounded', lambda w, t: int(((w.flat_length_mm > 0)
                                             & (w.flat_shape == 'rounded')).sum()))
    row('loaded wheels', lambda w, t: int((w.load == 'loaded').sum()))
    for name in sorted(trains.track_class.unique()):
        row(f'trains on {name}', lambda w, t, name=name: int((t.track_class == name).sum()))
    return '\n'.join(lines)


def baselines_table(scores: dict) -> str:
    """Return the markdown table of each detector's numbers (score.json of the test split)."""
    head = ['detector', 'ROC AUC', 'detection at 1 % false alarms']
    head += [f'({lo:g}, {hi:g}] mm' for lo, hi in BINS]
    head += ['[40, 70) km/h', '[70, 100)', '[100, 130)', '[130, 160]']
    lines = ['| ' + ' | '.join(head) + ' |', '| ' + ' | '.join('---' for _ in head) + ' |']
    for name, s in scores.items():
        bins = {b['bin']: b['detection_rate'] for b in s['by_flat_length']}
        bands = [b['detection_rate'] for b in s['by_speed']][:4]
        cells = [f'`{name}`', f"{s['roc_auc']:.3f}" if s['roc_auc'] is not None else '–',
                 _pct(s['detection_rate'])]
        cells += [_pct(v) for v in list(bins.values())[:4]]
        cells += [_pct(v) for v in bands]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def confusion_table(score: dict) -> str:
    """Return the markdown table of the alarm levels by truth (score.json's ``confusion``)."""
    c = score['confusion']
    lines = [f"| truth | wheels | OK (< {c['warn']:g} kN) | WARN | ERROR (>= {c['error']:g} kN) |",
             '| --- | --- | --- | --- | --- |']
    for row in c['rows']:
        name = row['truth'] if row['truth'] == 'sound' else f"flat {row['truth']} mm"
        lines.append(f"| {name} | {row['wheels']} | {row['OK']} | {row['WARN']} | "
                     f"{row['ERROR']} |")
    return '\n'.join(lines)


def wild_bias_table(wheels: pd.DataFrame) -> str:
    """Return the site detector's peak against the truth's, by speed band (median, 10-90 %)."""
    lines = ['| speed [km/h] | flatted wheels | peak / truth, median | 10–90 % | sound wheels '
             '| peak / truth, median |', '| --- | --- | --- | --- | --- | --- |']
    ratio = wheels.report_peak_load_kN / wheels.report_truth_peak_load_kN
    for lo, hi in BANDS:
        band = (wheels.speed_kmh >= lo) & (wheels.speed_kmh < hi)
        flat = ratio[band & (wheels.flat_length_mm > 0)].dropna()
        sound = ratio[band & (wheels.flat_length_mm == 0)].dropna()
        spread = (f'{np.quantile(flat, 0.1):.2f}–{np.quantile(flat, 0.9):.2f}'
                  if len(flat) else '–')
        lines.append(f'| [{lo:g}, {min(hi, 160):g}{"]" if hi > 160 else ")"} | {len(flat)} | '
                     f'{np.median(flat) if len(flat) else float("nan"):.2f} | {spread} | '
                     f'{len(sound)} | {np.median(sound) if len(sound) else float("nan"):.2f} |')
    return '\n'.join(lines)


def replace_region(text: str, name: str, body: str) -> str:
    """Return ``text`` with the region ``name`` holding ``body``; raise if it has none."""
    pattern = re.compile(rf'(<!-- benchmark:{re.escape(name)} -->\n).*?(<!-- /benchmark:'
                         rf'{re.escape(name)} -->)', re.S)
    if not pattern.search(text):
        raise SystemExit(f'no region benchmark:{name} in the document')
    return pattern.sub(lambda m: m.group(1) + body + '\n' + m.group(2), text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('dir')
    parser.add_argument('--doc', default=os.path.join(os.path.dirname(__file__), '..', 'docs',
                                                      'BENCHMARK.md'))
    args = parser.parse_args(argv)
    wheels = pd.read_parquet(os.path.join(args.dir, 'wheels.parquet'))
    trains = pd.read_parquet(os.path.join(args.dir, 'trains.parquet'))
    scores = {}
    for name in ('wild', 'wild-inertia', 'accel-outlier'):
        path = os.path.join(args.dir, 'scores', name, 'score.json')
        with open(path, encoding='utf-8') as stream:
            scores[name] = json.load(stream)
    with open(args.doc, encoding='utf-8') as stream:
        text = stream.read()
    text = replace_region(text, 'balance', balance_table(wheels, trains))
    text = replace_region(text, 'baselines', baselines_table(scores))
    text = replace_region(text, 'wild-bias', wild_bias_table(wheels))
    text = replace_region(text, 'wild-confusion', confusion_table(scores['wild']))
    with open(args.doc, 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(f'{args.doc}: the benchmark tables rewritten from {args.dir}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

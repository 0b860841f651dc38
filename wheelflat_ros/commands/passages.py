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

"""Which passages of a bag ``wheelflat-sim plot`` draws: complete, partial, identical.

* A passage is **complete** when its samples cover the whole run: its first
  sample within 1.5 sample periods of the passage's start and its last within
  1.5 periods of the run's end (the bag's params.yaml: ``passage_steps`` x
  dt; without params.yaml, the latest end of any passage in the bag).  The
  first and last passages of a live recording are usually **partial**.
* Two complete passages are **identical** when they hold the same number of
  samples and every channel (the contact forces and axlebox accelerations of
  every axle, the pad forces, the site's sensors, ``/wheel/state``'s speed
  and entry angle) agrees to float noise (:data:`RTOL` of its largest
  value): the bag's parameters and the passage's are then the same.  One set
  of figures stands for a group of identical passages; the index says which.
"""

import math
from typing import Any, Dict, List, NamedTuple, Optional

import numpy as np

#: Float noise: channels agreeing to this fraction of their largest |value| are equal.
RTOL = 1e-9


class PassageInfo(NamedTuple):
    """One passage of the bag and what ``plot`` does with it."""

    passage: int
    rows: np.ndarray            # its rows in the samples
    complete: bool
    drawn_as: Optional[int]     # the passage whose set stands for it; None: not drawn


def expected_end_s(params: Optional[Dict[str, Any]]) -> Optional[float]:
    """Return ``passage_time`` of a whole passage's last step, from ``params`` (or None)."""
    if not params:
        return None
    speed = float(params['speed_kmh']) / 3.6
    span = float(params['end_position_m']) - float(params['start_position_m'])
    dt = float(params['time_step_s'])
    return math.floor(span / (speed * dt) + 1e-9) * dt


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape:
        return False
    scale = float(np.max(np.abs(a))) if a.size else 0.0
    return bool(np.allclose(a, b, rtol=0.0, atol=RTOL * max(scale, 1e-30)))


def classify(samples) -> List[PassageInfo]:
    """Return a :class:`PassageInfo` per passage of ``samples`` (commands.plot.Samples)."""
    period = samples.period_s
    rows = {p: np.nonzero(samples.passage_index == p)[0] for p in samples.passages}
    end = expected_end_s(samples.params)
    if end is None:
        end = max(float(samples.passage_time[r[-1]]) for r in rows.values())
    complete = {p: bool(samples.passage_time[r[0]] <= 1.5 * period
                        and samples.passage_time[r[-1]] >= end - 1.5 * period)
                for p, r in rows.items()}
    if not any(complete.values()):      # no whole passage: draw the distinct partial ones
        candidates = list(rows)
    else:
        candidates = [p for p in rows if complete[p]]
    drawn: List[int] = []
    drawn_as: Dict[int, int] = {}
    for p in candidates:
        twin = next((q for q in drawn if all(_same(c[rows[q]], c[rows[p]])
                                             for c in samples.channels())), None)
        if twin is None:
            drawn.append(p)
        drawn_as[p] = p if twin is None else twin
    return [PassageInfo(p, rows[p], complete[p], drawn_as.get(p)) for p in rows]


def index_text(infos: List[PassageInfo], samples, folder: str) -> str:
    """Return index.txt: one line per passage, what it is and where its figures are."""
    lines = [f'# bag {samples.name!r}: {len(infos)} passage(s); sets of figures: '
             f'{len({i.drawn_as for i in infos if i.drawn_as is not None})}',
             '# passage  samples  passage_time [s]     coverage  figures']
    for i in infos:
        t = samples.passage_time[i.rows]
        where = ('not drawn (partial)' if i.drawn_as is None else
                 folder.format(i.drawn_as) + '/' + ('' if i.drawn_as == i.passage else
                                                    f' (identical to passage {i.drawn_as})'))
        lines.append(f'{i.passage:>9}  {len(i.rows):>7}  {t[0]:8.4f} - {t[-1]:8.4f}  '
                     f"{'complete' if i.complete else 'partial ':>9}  {where}")
    return '\n'.join(lines) + '\n'

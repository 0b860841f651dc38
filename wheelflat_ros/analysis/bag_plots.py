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

"""The figures ``wheelflat-sim plot`` adds for a bag: the site's sensors and the overview.

* :func:`plot_site_sensors`: the shear force of each crib's shear bridge
  (``track/shear_bridges``) and the rail-foot accelerometers
  (``track/rail_accel_k``) of one passage, when the bag has them;
* :func:`plot_overview`: one point per passage of the bag, its peak contact
  force (per axle) and its peak pad force, partial passages (first or last
  of a live bag, cut by the start or the end of the recording) drawn hollow
  and named.
"""

import textwrap
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .plots import _figure, _line, _save, _sleeper_colours, Series

SHEAR = 'site_shear_bridges.png'
RAIL_ACCEL = 'site_rail_accelerometers.png'
OVERVIEW = 'overview.png'
#: Characters per line of the overview's note under its title (the figure is 9 in wide).
NOTE_WIDTH = 100


class SiteSeries(NamedTuple):
    """The site's sensors of one passage, SI units, on the passage's time axis."""

    t: np.ndarray
    shear_force: Optional[np.ndarray]       # N, (n, len(cribs)); None: not in the bag
    cribs: Tuple[int, ...]                  # 1-based crib of each shear column
    rail_acceleration: Optional[np.ndarray]     # m/s^2, (n, k) minus g; None: not in the bag
    rail_accel_topics: Tuple[str, ...]      # the topic of each column


class PassagePeak(NamedTuple):
    """One passage in the overview."""

    passage: int
    complete: bool
    contact_force_n: Tuple[float, ...]      # per axle, axle 1 first
    pad_force_n: float


def site_names(site: Optional[SiteSeries]) -> List[str]:
    """Return the names :func:`plot_site_sensors` writes for ``site``."""
    if site is None:
        return []
    return ([SHEAR] if site.shear_force is not None else []) + (
        [RAIL_ACCEL] if site.rail_acceleration is not None else [])


def plot_site_sensors(site: Optional[SiteSeries], like: Series, out_dir: str) -> List[str]:
    """Draw the site's sensors of ``site`` (titles' source line: ``like``'s); return paths."""
    paths = []
    if site is None:
        return paths
    if site.shear_force is not None:
        fig, axes = _figure(1, 'Site: shear force in the rail at the cribs (shear bridges, '
                            "EI w''')", like, SHEAR, width=10.5)
        colours = _sleeper_colours(len(site.cribs))
        for k, (crib, colour) in enumerate(zip(site.cribs, colours)):
            _line(axes[0], site.t, site.shear_force[:, k] / 1e3, 'shear force [kN]', '',
                  label=f'crib {crib}', color=colour)
        axes[0].legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small',
                       borderaxespad=0.0)
        paths.append(_save(fig, out_dir, SHEAR))
    if site.rail_acceleration is not None:
        n = site.rail_acceleration.shape[1]
        fig, axes = _figure(n, 'Site: rail-foot accelerations (up +, g taken off)', like,
                            RAIL_ACCEL)
        for k, (ax, topic) in enumerate(zip(axes, site.rail_accel_topics)):
            _line(ax, site.t, site.rail_acceleration[:, k], 'acceleration [m/s$^2$]', topic)
        paths.append(_save(fig, out_dir, RAIL_ACCEL))
    return paths


def plot_overview(peaks: Sequence[PassagePeak], title: str, note: str, out_dir: str) -> str:
    """Draw the overview of every passage of a bag; return its path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    note = '\n'.join(textwrap.fill(line, NOTE_WIDTH) for line in note.split('\n') if line)
    fig = Figure(figsize=(9.0, 6.4 + 0.22 * note.count('\n')), layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle('\n'.join(line for line in (title, note) if line))
    ax_force, ax_pad = fig.subplots(2, 1, sharex=True)
    x = np.array([p.passage for p in peaks])
    whole = np.array([p.complete for p in peaks], dtype=bool)
    n_axles = max(len(p.contact_force_n) for p in peaks)
    for a in range(n_axles):
        y = np.array([p.contact_force_n[a] / 1e3 if a < len(p.contact_force_n) else np.nan
                      for p in peaks])
        colour = f'C{a}'
        label = f'axle {a + 1}' if n_axles > 1 else 'contact force'
        ax_force.plot(x[whole], y[whole], 'o', color=colour, label=label)
        ax_force.plot(x[~whole], y[~whole], 'o', mfc='none', color=colour,
                      label=f'{label}, partial passage' if (~whole).any() else None)
    pad = np.array([p.pad_force_n / 1e3 for p in peaks])
    ax_pad.plot(x[whole], pad[whole], 's', color='C4', label='largest pad force')
    if (~whole).any():
        ax_pad.plot(x[~whole], pad[~whole], 's', mfc='none', color='C4',
                    label='partial passage (not covering the whole run)')
    for ax in (ax_force, ax_pad):
        for p, y in zip(x[~whole], pad[~whole]):
            ax.axvspan(p - 0.4, p + 0.4, color='0.85', zorder=0)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize='small', loc='lower right')
    for p in x[~whole]:
        ax_force.annotate('partial', (p, 1.0), xycoords=('data', 'axes fraction'),
                          ha='center', va='top', fontsize='small', color='0.3')
    ax_force.set_ylabel('peak contact force [kN]')
    ax_force.set_title('peak contact force per passage', loc='left', fontsize='medium')
    ax_pad.set_ylabel('peak pad force [kN]')
    ax_pad.set_title('peak pad force per passage (instrumented sleepers)', loc='left',
                     fontsize='medium')
    ax_pad.set_xlabel('passage (passage_index)')
    ax_pad.set_xticks(x if len(x) <= 30 else x[::max(1, len(x) // 30)])
    return _save(fig, out_dir, OVERVIEW)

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

"""PNG figures of a run, after figures 10-13 of the paper.

Drawn with matplotlib's Agg canvas directly (no pyplot, no display).  The
zoom windows are clipped to the run; a zoom panel without samples (a run
shorter than the window's start) is left out.
"""

import os
from typing import Any, List, Mapping, Optional, Tuple

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from .spectra import amplitude_spectrum, PEAK_MIN_HZ, spectrum_peak
from ..solver.record import Record

FIG10 = 'fig10_contact_force.png'
FIG11 = 'fig11_pad_forces.png'
FIG12 = 'fig12_accelerations.png'
FIG13 = 'fig13_spectra.png'
FIGURES = (FIG10, FIG11, FIG12, FIG13)

FIG10_ZOOM_S = (0.385, 0.400)
FIG12_ZOOM_S = (0.39, 0.40)
SPECTRUM_MAX_HZ = 3000.0
DPI = 120


def _figure(n_rows: int, title: str):
    fig = Figure(figsize=(9.0, 1.0 + 2.6 * n_rows), layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    return fig, fig.subplots(n_rows, 1, squeeze=False)[:, 0]


def _zoom(t: np.ndarray, window: Tuple[float, float]) -> Optional[np.ndarray]:
    """Return the mask of the samples in ``window``, or None if fewer than two."""
    mask = (t >= window[0]) & (t <= window[1])
    return mask if np.count_nonzero(mask) >= 2 else None


def _zoom_title(what: str, t: np.ndarray, window: Tuple[float, float]) -> str:
    clipped = t[0] > window[0] or t[-1] < window[1] - 0.5 * (t[-1] - t[-2])
    return (f'{what}zoom {window[0]:.3f}-{window[1]:.3f} s'
            + (' (clipped to the run)' if clipped else ''))


def _line(ax, t, y, ylabel: str, title: str, **kw) -> None:
    ax.plot(t, y, lw=0.8, **kw)
    if len(t) > 1:
        ax.set_xlim(t[0], t[-1])
    ax.set_xlabel('time [s]')
    ax.set_ylabel(ylabel)
    ax.set_title(title, loc='left', fontsize='medium')
    ax.grid(True, lw=0.3)


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=DPI)
    return path


def plot_contact_force(record: Record, out_dir: str) -> str:
    """Fig. 10: the contact force over the run and in the zoom window."""
    t, force = record.t, record.contact_force / 1e3
    zoom = _zoom(t, FIG10_ZOOM_S)
    fig, axes = _figure(1 if zoom is None else 2, 'Fig. 10: wheel-rail contact force')
    _line(axes[0], t, force, 'contact force [kN]', 'whole run')
    if zoom is not None:
        _line(axes[1], t[zoom], force[zoom], 'contact force [kN]',
              _zoom_title('', t[zoom], FIG10_ZOOM_S), marker='.', ms=2)
    return _save(fig, out_dir, FIG10)


def plot_pad_forces(record: Record, sleepers, out_dir: str) -> str:
    """Fig. 11: the pad forces of the instrumented (1-based) ``sleepers``."""
    fig, axes = _figure(1, 'Fig. 11: rail-pad forces of the instrumented sleepers')
    ax = axes[0]
    n = record.pad_force.shape[1]
    sleepers = [j for j in sleepers if 1 <= j <= n]
    for j in sleepers:
        _line(ax, record.t, record.pad_force[:, j - 1] / 1e3,
              'pad force [kN] (compression +)', '', label=f'sleeper {j}')
    if sleepers:
        ax.legend(ncol=5, fontsize='small')
    else:
        ax.text(0.5, 0.5, 'no instrumented sleepers', ha='center', transform=ax.transAxes)
    return _save(fig, out_dir, FIG11)


def plot_accelerations(record: Record, out_dir: str) -> str:
    """Fig. 12: axlebox (m_bg2) acceleration, its zoom, bogie (m_bg3) and body (m_bg4)."""
    t, acc = record.t, record.vehicle_acceleration
    zoom = _zoom(t, FIG12_ZOOM_S)
    panels = [(t, acc[:, 1], 'axlebox m_bg2, whole run')]
    if zoom is not None:
        panels.append((t[zoom], acc[zoom, 1],
                       _zoom_title('axlebox m_bg2, ', t[zoom], FIG12_ZOOM_S)))
    panels += [(t, acc[:, 2], 'bogie m_bg3'), (t, acc[:, 3], 'car body m_bg4')]
    fig, axes = _figure(len(panels), 'Fig. 12: vertical accelerations (up +)')
    for ax, (x, y, title) in zip(axes, panels):
        _line(ax, x, y, 'acceleration [m/s$^2$]', title)
    return _save(fig, out_dir, FIG12)


def plot_spectra(record: Record, dt_s: float, out_dir: str) -> str:
    """Fig. 13: amplitude spectra of the contact force and the axlebox acceleration."""
    fig, axes = _figure(2, 'Fig. 13: amplitude spectra (single-sided DFT, mean removed)')
    signals = [(record.contact_force / 1e3, 'contact force amplitude [kN]', 'contact force'),
               (record.axlebox_acceleration, 'acceleration amplitude [m/s$^2$]',
                'axlebox m_bg2 acceleration')]
    for ax, (signal, ylabel, title) in zip(axes, signals):
        freq, amp = amplitude_spectrum(signal, dt_s)
        band = freq <= SPECTRUM_MAX_HZ
        ax.plot(freq[band], amp[band], lw=0.8)
        f_peak, a_peak = spectrum_peak(signal, dt_s, PEAK_MIN_HZ)   # as in the summary
        if f_peak is not None and f_peak <= SPECTRUM_MAX_HZ:
            ax.plot([f_peak], [a_peak], 'o', ms=4, color='C3',
                    label=f'peak above {PEAK_MIN_HZ:g} Hz: {f_peak:.1f} Hz')
            ax.legend(fontsize='small')
        ax.set_xlim(0.0, SPECTRUM_MAX_HZ)
        ax.set_xlabel('frequency [Hz]')
        ax.set_ylabel(ylabel)
        ax.set_title(title, loc='left', fontsize='medium')
        ax.grid(True, lw=0.3)
    return _save(fig, out_dir, FIG13)


def write_plots(record: Record, params: Mapping[str, Any], out_dir: str) -> List[str]:
    """Write the four figures into ``out_dir``; return their paths."""
    return [plot_contact_force(record, out_dir),
            plot_pad_forces(record, params['instrumented_sleepers'], out_dir),
            plot_accelerations(record, out_dir),
            plot_spectra(record, params['time_step_s'], out_dir)]

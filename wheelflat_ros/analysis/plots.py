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
figures are drawn from plain arrays, a :class:`Series` per axle:
:func:`write_plots` makes them from a solver record (``wheelflat-sim
run``, every step), :mod:`wheelflat_ros.commands.plot` from a bag's samples
(``wheelflat-sim plot``).  Figs. 10 and 12 zoom on one window,
:data:`ZOOM_S`, clipped to the data; a zoom panel without samples (data
shorter than the window's start) is left out, and so is a panel whose data
the series lacks (None), named in the title.  A wagon gets Figs. 10, 12 and
13 once per axle (:func:`axle_name`: axle 1's under the plain names, as
its topics are unnumbered), Fig. 11 (the track's) once.
"""

import os
from typing import Any, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from .spectra import envelope_peak, envelope_segment, PEAK_MIN_HZ, rotation_hz, welch_psd
from ..solver.record import Record

FIG10 = 'fig10_contact_force.png'
FIG11 = 'fig11_pad_forces.png'
FIG12 = 'fig12_accelerations.png'
FIG13 = 'fig13_spectra.png'
FIGURES = (FIG10, FIG11, FIG12, FIG13)
#: The figures drawn once per axle (Fig. 11 is the track's).
AXLE_FIGURES = (FIG10, FIG12, FIG13)

#: The zoom window of Figs. 10 and 12 [s]: the paper's Fig. 10 window, around
#: the fourth impact and its loss of contact (0.388-0.398 s).
ZOOM_S = (0.385, 0.400)
SPECTRUM_MAX_HZ = 3000.0
DPI = 120
#: Fig. 11's note on the pads' negative forces.
TENSION_NOTE = ('pad force < 0: tension, the rail bent by an impact lifts here and pulls the '
                "sleeper up through the pad;\nthe model's pads are linear springs and carry it "
                "(a real pad only up to its fastening's clamping force)")
VOIDED_NOTE = '; the pads of voided_sleepers {} (with a gap) carry none'


class Series(NamedTuple):
    """The plain arrays the four figures are drawn from: SI units, one row per sample."""

    t: np.ndarray                       # s, the time axis
    contact_force: np.ndarray           # N
    pad_force: np.ndarray               # N, (n, len(sleepers))
    sleepers: Tuple[int, ...]           # 1-based sleeper number of each pad_force column
    axlebox_acceleration: np.ndarray    # m/s^2, m_bg2 (relative to the static equilibrium)
    bogie_acceleration: Optional[np.ndarray]    # m/s^2, m_bg3; None: not in the data
    body_acceleration: Optional[np.ndarray]     # m/s^2, m_bg4; None: not in the data
    dt_s: float                         # s, sample period (the spectra's)
    source: str = ''                    # a line under every figure's title ('' for a run)
    notes: Optional[Mapping[str, str]] = None   # per figure file name: a line more
    absent: str = 'not in the data'     # why a panel whose data is None is left out
    rotation_hz: Optional[float] = None     # Hz, the wheel's f_rot = V / (2 pi R)
    axle: int = 1                       # the axle (1-based) of the contact and vehicle data
    axles: int = 1                      # how many axles the vehicle has
    voided: Tuple[int, ...] = ()        # sleepers whose pads carry no tension


def axle_name(name: str, axle: int) -> str:
    """Return the file name of figure ``name`` for ``axle``: axle 1's is ``name``."""
    return name if axle == 1 else name.replace('.png', f'_axle{axle}.png')


def figure_names(axles: int = 1) -> List[str]:
    """Return the names of the figures of a vehicle of ``axles`` axles, Fig. 10 first."""
    names = [FIG10, FIG11, FIG12, FIG13]
    for k in range(2, axles + 1):
        names += [axle_name(name, k) for name in AXLE_FIGURES]
    return names


def record_series(record: Record, params: Mapping[str, Any], axle: int = 1,
                  axles: int = 1) -> Series:
    """Return the :class:`Series` of a solver record (``run``: every step, dt the step)."""
    n = record.pad_force.shape[1]
    sleepers = tuple(j for j in params['instrumented_sleepers'] if 1 <= j <= n)
    acc = record.vehicle_acceleration
    return Series(t=record.t, contact_force=record.contact_force,
                  pad_force=record.pad_force[:, [j - 1 for j in sleepers]],
                  sleepers=sleepers, axlebox_acceleration=acc[:, 1],
                  bogie_acceleration=acc[:, 2], body_acceleration=acc[:, 3],
                  dt_s=params['time_step_s'], rotation_hz=rotation_hz(params),
                  axle=axle, axles=axles, voided=tuple(params.get('voided_sleepers') or ()))


def _figure(n_rows: int, title: str, series: Series, name: str, width: float = 9.0):
    if series.axles > 1 and name in AXLE_FIGURES:
        title += f', axle {series.axle} of {series.axles}'
    extra = (series.source, (series.notes or {}).get(name, ''))
    text = '\n'.join([title] + [line for line in extra if line])
    fig = Figure(figsize=(width, 1.0 + 2.6 * n_rows + 0.22 * text.count('\n')),
                 layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle(text)
    return fig, fig.subplots(n_rows, 1, squeeze=False)[:, 0]


def _zoom(t: np.ndarray, window: Tuple[float, float]) -> Optional[np.ndarray]:
    """Return the mask of the samples in ``window``, or None if fewer than two."""
    mask = (t >= window[0]) & (t <= window[1])
    return mask if np.count_nonzero(mask) >= 2 else None


def _zoom_title(what: str, t: np.ndarray, window: Tuple[float, float]) -> str:
    """Return the zoom panel's title; ``t`` the whole run's times, to tell a window beyond it."""
    half_step = 0.5 * (t[1] - t[0])
    clipped = window[0] < t[0] - half_step or window[1] > t[-1] + half_step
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


def plot_contact_force(series: Series, out_dir: str) -> str:
    """Fig. 10: the contact force over the run and in the zoom window :data:`ZOOM_S`."""
    t, force = series.t, series.contact_force / 1e3
    zoom = _zoom(t, ZOOM_S)
    fig, axes = _figure(1 if zoom is None else 2, 'Fig. 10: wheel-rail contact force',
                        series, FIG10)
    _line(axes[0], t, force, 'contact force [kN]', 'whole run')
    if zoom is not None:
        _line(axes[1], t[zoom], force[zoom], 'contact force [kN]',
              _zoom_title('', t, ZOOM_S), marker='.', ms=2)
    return _save(fig, out_dir, axle_name(FIG10, series.axle))


def _sleeper_colours(n: int):
    if n <= 10:
        return [f'C{k}' for k in range(n)]
    from matplotlib import colormaps
    cmap = colormaps['turbo']
    return [cmap(0.05 + 0.9 * k / (n - 1)) for k in range(n)]


def plot_pad_forces(series: Series, out_dir: str) -> str:
    """Fig. 11: the pad forces of every instrumented sleeper (``series.sleepers``).

    The legend stands right of the axes; a note under the title says what
    a negative (tensile) pad force is and whether the model's pads carry it.
    """
    voided = [j for j in series.voided if j in series.sleepers]
    note = TENSION_NOTE + (VOIDED_NOTE.format(', '.join(map(str, voided))) if voided else '')
    notes = dict(series.notes or {})
    notes[FIG11] = '\n'.join(line for line in (notes.get(FIG11, ''), note) if line)
    fig, axes = _figure(1, f'Fig. 11: rail-pad forces of the {len(series.sleepers)} '
                        'instrumented sleepers', series._replace(notes=notes), FIG11, width=10.5)
    ax = axes[0]
    for k, (j, colour) in enumerate(zip(series.sleepers, _sleeper_colours(len(series.sleepers)))):
        _line(ax, series.t, series.pad_force[:, k] / 1e3,
              'pad force [kN] (compression +, tension -)', '', label=f'sleeper {j}', color=colour)
    if series.sleepers:
        ax.axhline(0.0, color='k', lw=0.6)
        ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small',
                  ncol=1 + (len(series.sleepers) - 1) // 20, borderaxespad=0.0)
    else:
        ax.text(0.5, 0.5, 'no instrumented sleepers', ha='center', transform=ax.transAxes)
    return _save(fig, out_dir, FIG11)


def plot_accelerations(series: Series, out_dir: str) -> str:
    """Fig. 12: axlebox (m_bg2) acceleration, its zoom (:data:`ZOOM_S`), bogie and body.

    The bogie (m_bg3) and body (m_bg4) panels are left out when the series
    lacks them (a bag); the title then says so.
    """
    t, axlebox = series.t, series.axlebox_acceleration
    zoom = _zoom(t, ZOOM_S)
    panels: List[Tuple[Any, Any, str]] = [(t, axlebox, 'axlebox m_bg2, whole run')]
    if zoom is not None:
        panels.append((t[zoom], axlebox[zoom],
                       _zoom_title('axlebox m_bg2, ', t, ZOOM_S)))
    chain = [(t, series.bogie_acceleration, 'bogie m_bg3'),
             (t, series.body_acceleration, 'car body m_bg4')]
    panels += [p for p in chain if p[1] is not None]
    missing = [title for _, y, title in chain if y is None]
    notes = dict(series.notes or {})
    if missing:
        notes[FIG12] = '\n'.join(line for line in (
            notes.get(FIG12, ''), f"{' and '.join(missing)} left out: {series.absent}") if line)
    fig, axes = _figure(len(panels), 'Fig. 12: vertical accelerations (up +)',
                        series._replace(notes=notes), FIG12)
    for ax, (x, y, title) in zip(axes, panels):
        _line(ax, x, y, 'acceleration [m/s$^2$]', title)
    return _save(fig, out_dir, axle_name(FIG12, series.axle))


#: Rotation orders drawn each up to this one, then every tenth only.
ORDERS_EACH = 20


def _orders(ax, rotation: Optional[float], low: float, top: float) -> None:
    """Mark the wheel's rotation orders k f_rot in [low, top] as light lines.

    Each order up to :data:`ORDERS_EACH`, then every tenth (on log axes the
    higher orders would fill the panel).
    """
    if not rotation:
        return
    first = True
    for k in range(max(1, int(np.ceil(low / rotation))), int(top / rotation) + 1):
        if k > ORDERS_EACH and k % 10:
            continue
        ax.axvline(k * rotation, color='C2', lw=0.6, alpha=0.35,
                   label=(f'rotation orders k f$_{{rot}}$ (k ≤ {ORDERS_EACH}, then every '
                          f'10th), f$_{{rot}}$ = V/(2πR) = {rotation:.2f} Hz')
                   if first else None)
        first = False


def spectra_note(series: Series) -> str:
    """Return Fig. 13's lines on how the PSD was taken (segment, averages, resolution)."""
    n, dt = len(series.t), series.dt_s
    segment = envelope_segment(n, dt, series.rotation_hz)
    averages = max(1, (n - segment) // max(1, segment // 2) + 1)
    what = ('one wheel revolution' if series.rotation_hz and segment < n
            else 'the whole run (shorter than a revolution)' if series.rotation_hz
            else 'the whole run')
    return (f'Welch, Hann segments of {segment * dt * 1e3:.1f} ms = {what} '
            f'(run {n * dt:.3f} s), 50 % overlap, {averages} averaged;\n'
            f'resolution {1.0 / (segment * dt):.2f} Hz: the comb of rotation orders of the '
            'impacts merges into its envelope')


def plot_spectra(series: Series, out_dir: str) -> str:
    """Fig. 13: PSDs of the contact force and the axlebox acceleration, log-log.

    Up to 3 kHz, or to the Nyquist frequency ``1 / (2 dt)`` when it is lower;
    the envelope's peak from :data:`~.spectra.PEAK_MIN_HZ` up
    (:func:`~.spectra.envelope_peak`, the summary's ``*_psd_peak_hz``) named.
    """
    dt_s = series.dt_s
    top = min(SPECTRUM_MAX_HZ, 0.5 / dt_s)
    notes = dict(series.notes or {})
    notes[FIG13] = '\n'.join(line for line in (spectra_note(series), notes.get(FIG13, ''))
                             if line)
    fig, axes = _figure(2, 'Fig. 13: power spectral densities (mean removed)',
                        series._replace(notes=notes), FIG13)
    signals = [(series.contact_force / 1e3, 'PSD [kN$^2$/Hz]', 'contact force'),
               (series.axlebox_acceleration, 'PSD [(m/s$^2$)$^2$/Hz]',
                'axlebox m_bg2 acceleration')]
    segment = envelope_segment(len(series.t), dt_s, series.rotation_hz)
    for ax, (signal, ylabel, title) in zip(axes, signals):
        _psd_panel(ax, signal, dt_s, segment, series.rotation_hz, top)
        ax.set_ylabel(ylabel)
        ax.set_title(title, loc='left', fontsize='medium')
    return _save(fig, out_dir, axle_name(FIG13, series.axle))


def _psd_panel(ax, signal, dt_s: float, segment: int, rotation: Optional[float],
               top: float) -> None:
    freq, psd = welch_psd(signal, dt_s, segment)
    keep = (freq > 0) & (freq <= top)
    if not keep.any() or not psd[keep].max() > 0.0:
        ax.text(0.5, 0.5, 'too few samples for a spectrum' if not keep.any() else
                'a constant signal: no spectrum', ha='center', transform=ax.transAxes)
        return
    low = 0.5 * freq[keep][0]
    ax.loglog(freq[keep], psd[keep], color='C0', lw=1.4,
              label=f'PSD, segments of {segment * dt_s * 1e3:.1f} ms')
    _orders(ax, rotation, low, top)
    f_peak, p_peak, _ = envelope_peak(signal, dt_s, rotation, PEAK_MIN_HZ)   # as the summary
    if f_peak is not None and f_peak <= top:
        ax.plot([f_peak], [p_peak], 'o', ms=6, color='C3',
                label=f'envelope peak above {PEAK_MIN_HZ:g} Hz: {f_peak:.0f} Hz')
    ax.set_xlim(low, top)
    ax.set_xlabel('frequency [Hz]')
    ax.grid(True, lw=0.3)
    ax.legend(fontsize='small', loc='lower center')


def draw_figures(series: Series, out_dir: str, pads: bool = True) -> List[str]:
    """Write the figures of ``series`` into ``out_dir``; return their paths.

    ``pads``: Fig. 11 too (a wagon's axles after the first leave it out).
    """
    paths = [plot_contact_force(series, out_dir)]
    if pads:
        paths.append(plot_pad_forces(series, out_dir))
    return paths + [plot_accelerations(series, out_dir), plot_spectra(series, out_dir)]


def draw_axles(axles: Sequence[Series], out_dir: str) -> List[str]:
    """Write the figures of every axle's series (axle 1 first) into ``out_dir``."""
    paths: List[str] = []
    for k, series in enumerate(axles):
        paths += draw_figures(series, out_dir, pads=k == 0)
    return paths


def write_plots(record: Record, params: Mapping[str, Any], out_dir: str) -> List[str]:
    """Write the figures of a run's record, every axle's, into ``out_dir``; return their paths."""
    n = record.n_wheels
    return draw_axles([record_series(record.axle(k), params, k, n) if n > 1
                       else record_series(record, params) for k in range(1, n + 1)], out_dir)

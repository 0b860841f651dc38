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

"""PNG figures of a parameter sweep (``wheelflat-sim plot DIR`` on a sweep directory).

The table of the sweep (``DIR/cases.parquet``, docs/DATASETS.md) becomes
plain arrays in :func:`sweep_curves`, a pure function; the figures are drawn
from those (matplotlib's Agg canvas, as :mod:`wheelflat_ros.analysis.plots`):

* :data:`FIG_CONTACT`: peak contact force against speed;
* :data:`FIG_PAD`: peak rail-pad force, the largest over all sleepers,
  against speed;
* :data:`FIG_FACTOR`: the dynamic factor (peak / static contact force) as a
  map over speed and flat length, values written in the cells; drawn only
  when both were swept with two values or more.

The curves: one per flat length (the ``flat_length_mm`` label: the chord
length, or the arc length of a rounded flat) and per combination of the
values of the other swept parameters, except those that only repeat one
scenario (:data:`REPLICATES`: the seeds and the entry angle) and the
passages of a case.  Over those the figures show the mean, with the min-max
band; the map shows the mean.  One map panel per combination of the other
swept parameters.  Failed rows (``status`` not ``'ok'``) are left out; the
titles count the failed cases.
"""

import math
import os
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from .plots import DPI

#: The file that makes a directory a sweep directory, and its format tag.
SWEEP_FILE = 'sweep.yaml'
SWEEP_FORMAT = 'wheelflat_ros sweep 1'
#: The table of the cases the figures are drawn from.
TABLE_FILE = 'cases.parquet'
FIG_CONTACT = 'sweep_peak_contact_force.png'
FIG_PAD = 'sweep_peak_pad_force.png'
FIG_FACTOR = 'sweep_dynamic_factor.png'
SWEEP_FIGURES = (FIG_CONTACT, FIG_PAD, FIG_FACTOR)
#: Swept parameters that repeat one scenario: averaged over, with a min-max band.
REPLICATES = ('random_seed', 'flat_angle_deg', 'flat_angle_mode', 'rail_psd_seed')
#: Swept parameters that are the flat length (the label flat_length_mm holds them).
LENGTHS = ('flat_length_mm', 'rounded_flat_length_mm')
#: Columns the figures need, besides ``peak_pad_force_kN_<j>``.
NEEDED = ('case_id', 'status', 'speed_kmh', 'flat_length_mm', 'peak_contact_force_kN',
          'static_contact_force_kN')
NUMBERS = ('speed_kmh', 'flat_length_mm', 'peak_contact_force_kN', 'static_contact_force_kN')
PAD_PREFIX = 'peak_pad_force_kN_'
LINES = ('-', '--', ':', '-.')
MARKERS = ('o', 's', '^', 'D', 'v')


class SweepError(ValueError):
    """A sweep directory or table the figures cannot be drawn from (one line)."""


class Band(NamedTuple):
    """Mean, min and max over the rows of each point of a curve."""

    mean: np.ndarray
    min: np.ndarray
    max: np.ndarray


class Curve(NamedTuple):
    """One curve against speed: a flat length and the other swept values."""

    label: str
    flat_length_mm: float
    others: Tuple[Tuple[str, Any], ...]     # (name, value) of the other swept parameters
    speed_kmh: np.ndarray                   # sorted, the x of the points
    rows: np.ndarray                        # int, ok rows averaged into each point
    contact_kN: Band                        # peak contact force
    pad_kN: Band                            # peak pad force, the largest over the sleepers
    factor: Band                            # peak / static contact force


class FactorMap(NamedTuple):
    """Dynamic factor (mean over the rows of a cell) over flat length x speed."""

    label: str                              # the other swept values ('' if none)
    speed_kmh: np.ndarray                   # the columns
    flat_length_mm: np.ndarray              # the rows
    factor: np.ndarray                      # (lengths, speeds); NaN: no ok row


class SweepData(NamedTuple):
    """What the three figures are drawn from."""

    curves: List[Curve]
    maps: List[FactorMap]                   # empty: not drawn, see map_note
    map_note: str                           # why the map is not drawn ('' if it is)
    cases: int                              # distinct case_id in the table
    failed: int                             # cases with a row that is not ok
    ok_rows: int
    averaged: Tuple[str, ...]               # what the bands run over (names, 'passage')
    static_kN: Optional[float]              # the static contact force if one for all rows


def _key(value: Any) -> Tuple[int, float, str]:
    """Sort numbers by value, before anything else by its text."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return (0, float(value), '')
    return (1, 0.0, str(value))


def _hashable(value: Any) -> Any:
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _text(value: Any) -> str:
    return f'{value:g}' if _key(value)[0] == 0 else str(value)


def _check_columns(table: Mapping[str, Sequence], grid: Mapping[str, Sequence]) -> List[str]:
    """Raise SweepError for a missing column; return the pad columns in sleeper order."""
    swept = [name for name in grid if name not in NEEDED]
    missing = [c for c in list(NEEDED) + swept if c not in table]
    pads = sorted((c for c in table if c.startswith(PAD_PREFIX)
                   and c[len(PAD_PREFIX):].isdigit()), key=lambda c: int(c[len(PAD_PREFIX):]))
    if not pads:
        missing.append(PAD_PREFIX + '<j>')
    if missing:
        raise SweepError(f"the table has no column {', '.join(missing)}")
    lengths = {len(v) for v in table.values()}
    if len(lengths) > 1:
        raise SweepError('the columns of the table differ in length')
    return pads


def _numbers(table: Mapping[str, Sequence], name: str, ok: np.ndarray,
             case_ids: np.ndarray) -> np.ndarray:
    """Return column ``name`` of the ok rows as floats; SweepError for a gap."""
    try:
        values = np.array([np.nan if v is None else float(v) for v in table[name]])[ok]
    except (TypeError, ValueError):
        raise SweepError(f'column {name} is not numbers') from None
    bad = ~np.isfinite(values)
    if bad.any():
        raise SweepError(f'column {name} has no finite value in the ok row(s) of case '
                         f'{case_ids[ok][bad][0]}')
    return values


def _map_note(grid: Mapping[str, Sequence]) -> str:
    def counted(name):
        return len(set(_hashable(v) for v in grid.get(name) or []))
    lengths = [n for n in LENGTHS if counted(n) >= 2]
    if counted('speed_kmh') >= 2 and lengths:
        return ''
    return ('dynamic-factor map not drawn: it needs speed_kmh and the flat length '
            '(flat_length_mm or rounded_flat_length_mm) both swept with 2 values or more; '
            f"swept: {', '.join(f'{n} ({counted(n)})' for n in grid) or 'nothing'}")


def _band(values: np.ndarray, groups: List[np.ndarray]) -> Band:
    return Band(np.array([values[g].mean() for g in groups]),
                np.array([values[g].min() for g in groups]),
                np.array([values[g].max() for g in groups]))


def _curve(others, length, rows, speed, contact, pad, factor) -> Curve:
    speeds = np.array(sorted(set(speed[rows].tolist())))
    groups = [rows[speed[rows] == s] for s in speeds]
    label = ', '.join([f'L = {length:g} mm'] + [f'{n} = {_text(v)}' for n, v in others])
    return Curve(label=label, flat_length_mm=float(length), others=others, speed_kmh=speeds,
                 rows=np.array([len(g) for g in groups]), contact_kN=_band(contact, groups),
                 pad_kN=_band(pad, groups), factor=_band(factor, groups))


def _maps(curves: List[Curve]) -> List[FactorMap]:
    combos: Dict[Any, List[Curve]] = {}
    for c in curves:
        combos.setdefault(c.others, []).append(c)
    maps = []
    for others, group in combos.items():
        speeds = np.array(sorted(set(np.concatenate([c.speed_kmh for c in group]).tolist())))
        lengths = np.array(sorted(c.flat_length_mm for c in group))
        factor = np.full((len(lengths), len(speeds)), np.nan)
        for c in group:
            i = int(np.searchsorted(lengths, c.flat_length_mm))
            factor[i, np.searchsorted(speeds, c.speed_kmh)] = c.factor.mean
        maps.append(FactorMap(label=', '.join(f'{n} = {_text(v)}' for n, v in others),
                              speed_kmh=speeds, flat_length_mm=lengths, factor=factor))
    return maps


def sweep_curves(table: Mapping[str, Sequence], grid: Mapping[str, Sequence],
                 passages: int = 1) -> SweepData:
    """Return the curves and maps of a sweep's table (see the module's rules).

    ``table`` maps each column name to its values, one per row (as
    ``pyarrow.Table.to_pydict`` gives); ``grid`` is sweep.yaml's
    ``{name: [values]}``.  Raises SweepError for a table without the needed
    columns or without a row that is ok.
    """
    pads = _check_columns(table, grid)
    case_ids = np.array([str(c) for c in table['case_id']], dtype=object)
    ok = np.array([s == 'ok' for s in table['status']], dtype=bool)
    failed = len(set(case_ids[~ok].tolist()))
    if not ok.any():
        raise SweepError(f'no case finished ok ({failed} failed of {len(set(case_ids))})')
    speed, length, contact, static = (_numbers(table, n, ok, case_ids) for n in NUMBERS)
    pad_rows = np.column_stack([np.array([np.nan if v is None else float(v)
                                          for v in table[c]])[ok] for c in pads])
    if np.isnan(pad_rows).all(axis=1).any():
        raise SweepError(f'no {PAD_PREFIX}<j> value in an ok row of case '
                         f'{case_ids[ok][np.isnan(pad_rows).all(axis=1)][0]}')
    pad = np.nanmax(pad_rows, axis=1)
    factor = contact / static
    names = [n for n in grid if n != 'speed_kmh' and n not in LENGTHS and n not in REPLICATES]
    columns = {n: [_hashable(v) for v, keep in zip(table[n], ok) if keep] for n in names}
    groups: Dict[Tuple, List[int]] = {}
    for i in range(len(speed)):
        key = (tuple((n, columns[n][i]) for n in names), float(length[i]))
        groups.setdefault(key, []).append(i)
    order = sorted(groups, key=lambda k: ([_key(v) for _, v in k[0]], k[1]))
    curves = [_curve(k[0], k[1], np.array(groups[k]), speed, contact, pad, factor)
              for k in order]
    note = _map_note(grid)
    averaged = tuple(n for n in grid if n in REPLICATES and len(grid[n] or []) > 1)
    if passages > 1:
        averaged += ('passage',)
    one_static = bool(np.ptp(static) <= 1e-9 * abs(static.mean()))    # summation noise
    return SweepData(curves=curves, maps=[] if note else _maps(curves), map_note=note,
                     cases=len(set(case_ids.tolist())), failed=failed,
                     ok_rows=int(ok.sum()), averaged=averaged,
                     static_kN=float(static.mean()) if one_static else None)


# -- reading a sweep directory ----------------------------------------------------------------

def read_sweep(path: str) -> Tuple[Dict[str, Any], Dict[str, list]]:
    """Return ``(sweep.yaml, the table as {column: values})`` of the sweep directory ``path``.

    Raises SweepError for a sweep.yaml that is not a sweep's, and a missing
    or unreadable cases.parquet.
    """
    import yaml
    try:
        with open(os.path.join(path, SWEEP_FILE), encoding='utf-8') as stream:
            meta = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as exc:
        raise SweepError(f'{SWEEP_FILE}: cannot be read ({_reason(exc)})') from None
    if not isinstance(meta, dict) or meta.get('format') != SWEEP_FORMAT:
        raise SweepError(f'{SWEEP_FILE}: not a sweep of this version (format '
                         f"{meta.get('format') if isinstance(meta, dict) else None!r}, "
                         f'expected {SWEEP_FORMAT!r})')
    grid = meta.get('grid')
    if not isinstance(grid, dict) or not all(isinstance(v, list) for v in grid.values()):
        raise SweepError(f'{SWEEP_FILE}: its grid is not a mapping of names to lists of values')
    table = os.path.join(path, TABLE_FILE)
    if not os.path.isfile(table):
        raise SweepError(f'no {TABLE_FILE} in the sweep directory (the table is written '
                         'when the sweep ends: run the sweep again to finish it)')
    import pyarrow
    import pyarrow.parquet as pq
    try:
        return meta, pq.read_table(table).to_pydict()
    except (OSError, pyarrow.ArrowException) as exc:
        raise SweepError(f'{TABLE_FILE}: cannot be read ({_reason(exc)})') from None


def _reason(exc: BaseException) -> str:
    text = getattr(exc, 'strerror', None) or str(exc) or type(exc).__name__
    return ' '.join(text.split())


# -- the figures ------------------------------------------------------------------------------

def _title(what: str, name: str, data: SweepData, averaged: str) -> str:
    first = f'sweep {name!r}: {data.cases} cases, {data.failed} failed (left out)'
    if data.averaged:
        first += f"; {averaged.format(', '.join(data.averaged))}"
    return f'{what}\n{first}'


def _figure(title: str, n_rows: int = 1, height: float = 5.0):
    fig = Figure(figsize=(9.0, 1.0 + height * n_rows), layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    return fig, fig.subplots(n_rows, 1, squeeze=False)[:, 0]


def _against_speed(data: SweepData, band: str, ylabel: str, title: str, name: str,
                   static: bool):
    fig, (ax,) = _figure(_title(title, name, data, 'points: mean over {}, band: min-max'))
    lengths = sorted({c.flat_length_mm for c in data.curves})
    combos = list(dict.fromkeys(c.others for c in data.curves))
    for c in data.curves:
        values: Band = getattr(c, band)
        colour = f'C{lengths.index(c.flat_length_mm) % 10}'     # a colour per flat length,
        k = combos.index(c.others)                              # a line per other values
        ax.plot(c.speed_kmh, values.mean, color=colour, ls=LINES[k % len(LINES)],
                marker=MARKERS[k % len(MARKERS)], ms=4, lw=1.0, label=c.label)
        if np.any(values.max > values.min):
            ax.fill_between(c.speed_kmh, values.min, values.max, color=colour, alpha=0.2, lw=0)
    if static and data.static_kN is not None:
        ax.axhline(data.static_kN, color='0.4', ls='--', lw=0.8,
                   label=f'static {data.static_kN:.2f} kN')
    ax.set_xlabel('speed [km/h]')
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize='small', ncol=1 if len(data.curves) <= 8 else 2)
    return fig


def plot_contact(data: SweepData, name: str, out_dir: str) -> str:
    """Peak contact force against speed, one curve per flat length (and other values)."""
    fig = _against_speed(data, 'contact_kN', 'peak contact force [kN]',
                         'Peak wheel-rail contact force against speed', name, True)
    return _save(fig, out_dir, FIG_CONTACT)


def plot_pad(data: SweepData, name: str, out_dir: str) -> str:
    """Peak rail-pad force (largest over the sleepers) against speed."""
    fig = _against_speed(data, 'pad_kN', 'peak pad force, largest sleeper [kN]',
                         'Peak rail-pad force (the largest over all sleepers) against speed',
                         name, False)
    return _save(fig, out_dir, FIG_PAD)


def plot_factor(data: SweepData, name: str, out_dir: str) -> Optional[str]:
    """Dynamic-factor map over speed x flat length; None (nothing drawn) if no map."""
    if not data.maps:
        return None
    values = np.concatenate([m.factor.ravel() for m in data.maps])
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    if not high > low:
        low, high = low - 0.05, high + 0.05
    title = _title('Dynamic factor: peak / static contact force', name, data,
                   'cells: mean over {}')
    fig, axes = _figure(title, len(data.maps), 4.0)
    for ax, m in zip(axes, data.maps):
        mesh = ax.pcolormesh(np.arange(len(m.speed_kmh) + 1) - 0.5,
                             np.arange(len(m.flat_length_mm) + 1) - 0.5,
                             np.ma.masked_invalid(m.factor), vmin=low, vmax=high,
                             cmap='viridis', shading='flat')
        for (i, j), v in np.ndenumerate(m.factor):
            dark = not math.isnan(v) and (v - low) / (high - low) < 0.6   # viridis: dark low
            ax.text(j, i, 'n/a' if math.isnan(v) else f'{v:.2f}', ha='center', va='center',
                    fontsize='small', color='white' if dark else 'black')
        ax.set_xticks(range(len(m.speed_kmh)), [f'{s:g}' for s in m.speed_kmh])
        ax.set_yticks(range(len(m.flat_length_mm)), [f'{x:g}' for x in m.flat_length_mm])
        ax.set_xlabel('speed [km/h]')
        ax.set_ylabel('flat length [mm]')
        if m.label:
            ax.set_title(m.label, loc='left', fontsize='medium')
        fig.colorbar(mesh, ax=ax, label='peak / static contact force')
    return _save(fig, out_dir, FIG_FACTOR)


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=DPI)
    return path


def draw_sweep_figures(data: SweepData, name: str, out_dir: str) -> List[str]:
    """Write the sweep's figures into ``out_dir``; return their paths (the map if drawn)."""
    paths = [plot_contact(data, name, out_dir), plot_pad(data, name, out_dir)]
    factor = plot_factor(data, name, out_dir)
    return paths + ([factor] if factor else [])

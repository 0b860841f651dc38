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

"""The site's wheel impact load report: what a detector makes of the measured channels.

The detector sees only the published samples of its sensors (exact with
``sensor_model: ideal``, through the acquisition chain with ``daq``):

* **the wheel load.**  Between two neighbouring shear bridges at x_a < x_b
  with one instrumented sleeper j between them, the rail's equilibrium
  (dS/dx = q - rho A w_tt with S = EI w''') gives the load of the one wheel
  in that segment as  P = S_a - S_b + F_j - (rail inertia).  The detector
  drops the inertia term, which it cannot measure: that is part of its
  error.  A sample counts for the wheel whose centre is in such a segment
  (the axle counters' job: the wheels' positions gate the samples).
* **the speed**, from the instants the wheel crosses the first and the last
  bridge: the shear there changes sign, from about -P/2 to +P/2, as the
  load passes over it (interpolated between samples).
* **the nominal load**, the median of P over the zone (robust to the
  impacts), **the peak load** and the **dynamic ratio** peak / nominal.
  With ``sensor_model: daq`` the peak is that of the peak-hold channels
  (each bridge's and load cell's value of largest magnitude over the
  sample interval, taken before the anti-alias filter): P from them,
  S_a - S_b + F_j of each interval's held values, bounds every instant's
  load of the interval, so the peak no longer depends on where the
  samples fall (the sample phase) nor is flattened by the filter.  With
  ``ideal`` sensors it is the largest of the samples;
* **where the impact is**: along the track from the speed and the
  crossing times, and on the wheel's circumference as the rotation from
  the point in contact at the first bridge (with the nominal radius).
* **the level**, against the thresholds: OK below ``report_warn_kn``, WARN
  from it, ERROR from ``report_error_kn``.

Beside each number the ground truth from the model (the exact contact
force over the same zone, the train speed, the static wheel load, the
flat's angle) so that a user sees the detector's error.  No ROS import.
"""

import math
from types import SimpleNamespace
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

LEVELS = ('OK', 'WARN', 'ERROR')


class Site(NamedTuple):
    """Where the detector's sensors are."""

    bridge_x: np.ndarray       # (B,) m, ascending
    cell_x: np.ndarray         # (C,) m of each instrumented sleeper (load cell)
    wheel_radius: float        # nominal, m


class WheelReport(NamedTuple):
    """One wheel's passage over the site, as the detector reports it and as it was."""

    axle: int
    level: str                 # OK, WARN, ERROR; '' when the wheel was not measured
    speed_kmh: float
    mean_load_kn: float
    peak_load_kn: float
    dynamic_ratio: float
    impact_position_m: float
    impact_circumference_deg: float
    samples: int               # samples that measured the load
    truth_speed_kmh: float
    truth_mean_load_kn: float
    truth_peak_load_kn: float
    truth_impact_position_m: float
    truth_impact_circumference_deg: float

    def key_values(self):
        """Return the numbers as (key, value) pairs, as diagnostic_msgs/KeyValue takes them.

        The keys are the fields' names with kN spelt so (``peak_load_kN``).
        """
        return [(name.replace('_kn', '_kN'), _plain(getattr(self, name)))
                for name in self._fields if name != 'level']

    def line(self) -> str:
        """Return the report in one line."""
        if not self.level:
            return f'axle {self.axle}: not measured (no usable bridge segment)'
        return (f'axle {self.axle}: peak {self.peak_load_kn:.1f} kN (truth '
                f'{self.truth_peak_load_kn:.1f}), nominal {self.mean_load_kn:.1f} kN, '
                f'ratio {self.dynamic_ratio:.2f}, {self.speed_kmh:.1f} km/h, '
                f'{self.level}')


def _plain(value):
    """Return a number as a Python int or float (numpy's scalars print their type)."""
    return int(value) if isinstance(value, (int, np.integer)) else float(value)


def level_of(peak_kn: float, warn_kn: float, error_kn: float) -> str:
    """Return the alarm level of a peak wheel load against the thresholds."""
    if peak_kn >= error_kn:
        return 'ERROR'
    if peak_kn >= warn_kn:
        return 'WARN'
    return 'OK'


def segments(site: Site) -> List[tuple]:
    """Return the usable bridge segments: (x_a, x_b, bridge a, bridge b, load cell j).

    A segment is two neighbouring bridges with exactly one sleeper, an
    instrumented one, between them.
    """
    out = []
    for a in range(len(site.bridge_x) - 1):
        xa, xb = site.bridge_x[a], site.bridge_x[a + 1]
        inside = np.nonzero((site.cell_x > xa) & (site.cell_x < xb))[0]
        if inside.size == 1:
            out.append((xa, xb, a, a + 1, int(inside[0])))
    return out


def _crossing(t, shear, x, xb, half_width) -> Optional[float]:
    """Return the instant the shear at a bridge turns from - to + as the wheel passes it."""
    near = np.nonzero(np.abs(x - xb) < half_width)[0]
    for i in near:
        if i > 0 and shear[i - 1] < 0.0 <= shear[i]:
            s0, s1 = shear[i - 1], shear[i]
            return t[i - 1] + (t[i] - t[i - 1]) * (-s0) / (s1 - s0)
    return None


def wheel_report(axle: int, t, x, shear, cells, site: Site, thresholds, truth,
                 shear_peak=None, cells_peak=None) -> WheelReport:
    """Return the report of one wheel from its samples.

    ``t`` (n,) s, ``x`` (n,) m the wheel's position (the gate), ``shear``
    (n, B) N, ``cells`` (n, C) N, and the peak-hold values of each sample
    interval ``shear_peak`` and ``cells_peak`` of the same shapes (None
    without: the peak is then the samples'); ``thresholds`` (warn, error) kN;
    ``truth``: dict of ``speed_mps``, ``static_load_n`` and, at the
    solver's recorded steps, ``x_full`` (the wheel's position),
    ``contact_force_full`` (the exact contact force) and ``flat_angle_full``
    (rad).
    """
    segs = segments(site)
    truth_speed = truth['speed_mps']
    ff = truth['contact_force_full']
    load = segment_loads(x, shear, cells, segs)
    held = load if shear_peak is None else segment_loads(x, shear_peak, cells_peak, segs)
    measured = np.isfinite(load)
    nan = math.nan
    if not segs or not measured.any():
        return WheelReport(axle, '', nan, nan, nan, nan, nan, nan, 0, 3.6 * truth_speed,
                           1e-3 * truth['static_load_n'], nan, nan, nan)
    zone = (segs[0][0], segs[-1][1])
    half = 0.5 * float(np.min(np.diff(site.bridge_x)))
    first, last = segs[0][2], segs[-1][3]
    t_first = _crossing(t, shear[:, first], x, site.bridge_x[first], half)
    t_last = _crossing(t, shear[:, last], x, site.bridge_x[last], half)
    speed = (site.bridge_x[last] - site.bridge_x[first]) / (t_last - t_first) \
        if t_first is not None and t_last is not None and t_last > t_first else nan
    k = int(np.nanargmax(held))
    peak = float(held[k])
    mean = float(np.median(load[measured]))
    at = site.bridge_x[first] + speed * (t[k] - t_first) if math.isfinite(speed) else nan
    circumference = 2.0 * math.pi * site.wheel_radius
    angle = (360.0 * (at - site.bridge_x[first]) / circumference) % 360.0 \
        if math.isfinite(at) else nan
    # the truth over the same zone: the exact force at every step while the wheel is in it
    in_zone = (truth['x_full'] >= zone[0]) & (truth['x_full'] < zone[1])
    truth_peak = float(ff[in_zone].max()) if in_zone.any() else nan
    truth_at = float(truth['x_full'][in_zone][np.argmax(ff[in_zone])]) if in_zone.any() else nan
    cross = np.nonzero(truth['x_full'] >= site.bridge_x[first])[0]
    truth_angle = (math.degrees(truth['flat_angle_full'][cross[0]]) % 360.0
                   if cross.size else nan)
    ratio = peak / mean if mean > 0.0 else nan
    warn, error = thresholds
    return WheelReport(
        axle=axle, level=level_of(1e-3 * peak, warn, error), speed_kmh=3.6 * speed,
        mean_load_kn=1e-3 * mean, peak_load_kn=1e-3 * peak, dynamic_ratio=ratio,
        impact_position_m=at, impact_circumference_deg=angle, samples=int(measured.sum()),
        truth_speed_kmh=3.6 * truth_speed, truth_mean_load_kn=1e-3 * truth['static_load_n'],
        truth_peak_load_kn=1e-3 * truth_peak, truth_impact_position_m=truth_at,
        truth_impact_circumference_deg=truth_angle)


def segment_loads(x, shear, cells, segs) -> np.ndarray:
    """Return the wheel load P = S_a - S_b + F_j of each sample in a segment, NaN elsewhere."""
    load = np.full(np.shape(x), np.nan)
    for xa, xb, a, b, j in segs:
        inside = (x >= xa) & (x < xb)
        load[inside] = shear[inside, a] - shear[inside, b] + cells[inside, j]
    return load


def as_rows(values, n: int) -> np.ndarray:
    """Return a chunk's channel as an (n, width) float array, also for a chunk of no sample."""
    a = np.asarray(values, dtype=np.float64)
    if n:
        return a.reshape(n, -1)
    return a.reshape(0, a.shape[-1] if a.ndim >= 2 else 0)


def chunk_peaks(chunk, n: int):
    """Return a chunk's peak-hold shear and load-cell values as (n, B), (n, C), or (None, None)."""
    shear = getattr(chunk, 'rail_shear_force_peak', None)
    cells = getattr(chunk, 'pad_force_peak', None)
    if shear is None or cells is None:
        return None, None
    return as_rows(shear, n), as_rows(cells, n)


def worst_level(reports: Sequence[WheelReport]) -> str:
    """Return the highest level among ``reports`` ('' if none was measured)."""
    levels = [r.level for r in reports if r.level]
    return max(levels, key=LEVELS.index) if levels else ''


def site_of(params, model) -> Site:
    """Return the detector's :class:`Site` of a resolved parameter set and its model."""
    cells = np.array([(j - 1) * params['sleeper_spacing_m']
                      for j in params['instrumented_sleepers']], dtype=np.float64)
    return Site(bridge_x=np.asarray(model.bridge_x), cell_x=cells,
                wheel_radius=params['wheel_radius_m'])


class PassageReporter:
    """Collects one passage's samples and truth; :meth:`reports` gives the site's report.

    Fed chunk by chunk with :meth:`add`: the record of the recorded steps
    (the truth) and the chunk of published samples made from it (what the
    detector sees: its bridges and load cells, measured or exact).
    """

    def __init__(self, params, model, static_forces):
        self.site = site_of(params, model)
        self.thresholds = (params['report_warn_kn'], params['report_error_kn'])
        self.static = np.atleast_1d(np.asarray(static_forces, dtype=np.float64))
        self.speed = model.speed
        self._samples = []       # per chunk: t (m,), x (m, W), shear (m, B), cells (m, C)
        self._peaks = []         # per chunk: the peak-hold shear and cells, or None
        self._truth = []         # per chunk: x, contact force, flat angle (n, W)

    def add(self, record, chunk) -> None:
        """Add one chunk: ``record`` its recorded steps, ``chunk`` its samples."""
        wheels = [chunk.wheel_position] + [axle['wheel_position'] for axle in chunk.axles]
        n = chunk.n_samples
        shear = as_rows(chunk.rail_shear_force, n)
        self._samples.append((np.asarray(chunk.t, dtype=np.float64),
                              np.column_stack(wheels) if n else np.empty((0, len(wheels))),
                              shear,
                              as_rows(chunk.pad_force, n)))
        self._peaks.append(chunk_peaks(chunk, n))
        self._truth.append(tuple(record.every_wheel(name).copy()
                                 for name in ('wheel_position', 'contact_force',
                                              'flat_angle')))

    def reports(self) -> List[WheelReport]:
        """Return the report of every wheel of the passage, axle 1 first."""
        t, x, shear, cells = (np.concatenate(parts) for parts in zip(*self._samples))
        x_full, force, angle = (np.concatenate(parts) for parts in zip(*self._truth))
        peaks = joined_peaks(self._peaks)
        out = []
        for w in range(x.shape[1]):
            truth = dict(speed_mps=self.speed, static_load_n=float(self.static[w]),
                         x_full=x_full[:, w], contact_force_full=force[:, w],
                         flat_angle_full=angle[:, w])
            out.append(wheel_report(w + 1, t, x[:, w], shear, cells, self.site,
                                    self.thresholds, truth, *peaks))
        return out


def joined_peaks(peaks) -> tuple:
    """Return the chunks' peak-hold values joined, or (None, None) if a chunk had none."""
    if not peaks or any(shear is None for shear, _ in peaks):
        return None, None
    return tuple(np.concatenate(parts) for parts in zip(*peaks))


def run_report(params, model, record, static_forces, sample_step: int) -> List[WheelReport]:
    """Return the site's report of one offline passage from its record of every step.

    The detector sees the samples the node would publish (every
    ``sample_step``-th step from the passage's first), through a fresh
    acquisition chain under ``sensor_model: daq``.
    """
    from .acquisition import acquisition_for
    from .channels import measured_channels, picked_channels
    columns = [j - 1 for j in params['instrumented_sleepers']]
    rate_hz = 1.0 / (sample_step * params['time_step_s'])
    chain = acquisition_for(params, model, rate_hz, columns)
    pick = np.nonzero((np.arange(record.n_samples) + 1) % sample_step == 0)[0]
    channels = picked_channels(record, pick, columns)
    if chain is not None:
        measured_channels(channels, chain.measure(record, pick))
    samples = SimpleNamespace(n_samples=pick.size, **channels)
    reporter = PassageReporter(params, model, static_forces)
    reporter.add(record, samples)
    return reporter.reports()


def summary_entries(reports: Sequence[WheelReport]) -> List[dict]:
    """Return the reports as the offline summary's ``site_report``: one dict per wheel."""
    return [dict([('level', r.level), ('message', r.line())]
                 + [(k, None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in r.key_values()]) for r in reports]

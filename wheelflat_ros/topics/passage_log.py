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

"""One log line per passage: what its published samples said.

The publisher thread adds every chunk it has published to a
:class:`PassageTally`; after the passage's last chunk the node logs
:meth:`PassageTally.line`, at most one every :data:`LOG_EVERY_S` of wall
time (short passages are counted and named in the next line).  The figures
are those of the published samples, as a subscriber saw them: the peak is
the largest sample, not the solver's largest step (at 2 kHz a sample can
miss an impact's top by tens of kN), and the loss of contact is the number
of samples without contact times the sample period.  The site's report
(wayside.report, on the passage's last chunk) adds its worst level and its
largest measured peak load.  No ROS import here.
"""

import math
from typing import Optional

import numpy as np

from .. import schema
from ..wayside.report import worst_level
from ..wayside.train_report import TrainReport

#: Wall seconds between two passage lines at least.
LOG_EVERY_S = 2.0


class PassageTally:
    """The published samples of one passage, reduced as they come."""

    def __init__(self, index: int, n_axles: int):
        self.index = index
        self.samples = 0
        self.peak_n = [-math.inf] * n_axles        # largest contact force per axle
        self.peak_x = [math.nan] * n_axles         # the wheel's x at that sample
        self.lost = [0] * n_axles                  # samples without contact per axle
        self.first_ns: Optional[int] = None
        self.last_ns: Optional[int] = None
        self.first_wall: Optional[float] = None
        self.last_wall: Optional[float] = None
        self.report = None                         # the site's report (wayside.report)

    def add(self, chunk, wall_began: float, wall_ended: float) -> None:
        """Take a chunk published between the two wall times (time.monotonic)."""
        if chunk.report is not None:
            self.report = chunk.report
        if not chunk.stamps:
            return
        wheels = [{'contact_force': chunk.contact_force,
                   'wheel_position': chunk.wheel_position}] + list(chunk.axles)
        for axle, channels in enumerate(wheels):
            force = np.asarray(channels['contact_force'], dtype=float)
            i = int(np.argmax(force))
            if force[i] > self.peak_n[axle]:
                self.peak_n[axle] = float(force[i])
                self.peak_x[axle] = float(channels['wheel_position'][i])
            self.lost[axle] += int(np.count_nonzero(force <= 0.0))
        self.samples += len(chunk.stamps)
        if self.first_ns is None:
            self.first_ns, self.first_wall = chunk.stamps[0], wall_began
        self.last_ns, self.last_wall = chunk.stamps[-1], wall_ended

    def line(self, headline: str, sample_rate_hz: float, not_logged: int = 0) -> str:
        """Return the passage's one line; ``headline``: :func:`headline` of its parameters."""
        n_axles = len(self.peak_n)
        words = [f'passage {self.index}: {headline}']
        if self.samples == 0:
            return words[0] + ': no sample published'
        if isinstance(self.report, TrainReport):
            # a train's wheel slots hold many wheels, on the rail and off it: its report
            # says what the site saw of each
            words = [f'train {self.index}: {headline}', report_words(self.report)]
            return self._ending(words, not_logged)
        axle = int(np.argmax(self.peak_n))
        where = f' on axle {axle + 1}' if n_axles > 1 else ''
        words.append(f'peak contact force {self.peak_n[axle] / 1e3:.1f} kN{where} at x '
                     f'{self.peak_x[axle]:.3f} m (largest of the {sample_rate_hz:g} Hz samples)')
        lost = [n / sample_rate_hz * 1e3 for n in self.lost]
        if any(lost):
            words.append('contact lost ' + ', '.join(
                f'{ms:.1f} ms' + (f' (axle {k + 1})' if n_axles > 1 else '')
                for k, ms in enumerate(lost) if ms))
        else:
            words.append('no loss of contact')
        if self.report is not None:
            words.append(report_words(self.report))
        return self._ending(words, not_logged)

    def _ending(self, words, not_logged: int) -> str:
        """Join the words of the line and add the real-time factor and the lines not shown."""
        rtf = self.real_time_factor()
        if rtf is not None:
            words.append(f'real-time factor {significant(rtf)}')
        text = '; '.join(words)
        if not_logged:
            text += (f' ({not_logged} passage{"s" if not_logged > 1 else ""} '
                     'since the last line not shown)')
        return text

    def real_time_factor(self) -> Optional[float]:
        """Return the simulated time published per wall second, None if too short to tell."""
        if self.first_ns is None or self.last_wall is None:
            return None
        wall = self.last_wall - self.first_wall
        if wall <= 0.0 or self.last_ns == self.first_ns:
            return None
        return (self.last_ns - self.first_ns) * 1e-9 / wall


def significant(value: float, digits: int = 3) -> str:
    """Return ``value`` with ``digits`` significant digits: 0.00123, 0.500, 12.3, 1234.

    A real-time factor spans decades (0.001 for a long track, 5 for a short
    one), so a fixed number of decimals would print some as 0.00.
    """
    if not math.isfinite(value) or abs(value) >= 10 ** digits:
        return f'{value:.0f}'
    return f'{value:#.{digits}g}'.rstrip('.')


def report_words(reports) -> str:
    """Return the site's report in a few words: its worst level, the largest peak."""
    if isinstance(reports, TrainReport):
        if not reports.measured:
            return 'site report: not measured'
        return (f'site report {reports.level} (peak load {reports.worst_peak_load_kn:.1f} kN '
                f'on car {reports.worst_car} axle {reports.worst_axle}; {reports.measured} of '
                f'{reports.axle_count} wheels measured at {reports.speed_kmh:.1f} km/h)')
    measured = [r for r in reports if r.level]
    if not measured:
        return 'site report: not measured'
    top = max(measured, key=lambda r: r.peak_load_kn)
    axle = f' on axle {top.axle}' if len(reports) > 1 else ''
    return (f'site report {worst_level(reports)} (peak load {top.peak_load_kn:.1f} kN{axle}, '
            f'ratio {top.dynamic_ratio:.2f})')


def headline(params) -> str:
    """Return a passage's speed and flats in words: '100 km/h, chord flat 100 mm on axle 3'."""
    lengths = schema.axle_flat_lengths_m(params)
    flatted = [(k + 1, 1e3 * length) for k, length in enumerate(lengths) if length > 0.0]
    speed = f"{params['speed_kmh']:g} km/h"
    if not flatted:
        return speed + ', round wheel' + ('s' if len(lengths) > 1 else '')
    return f"{speed}, {params['flat_shape']} flat " + ', '.join(
        f'{mm:g} mm' + (f' on axle {k}' if len(lengths) > 1 else '') for k, mm in flatted)

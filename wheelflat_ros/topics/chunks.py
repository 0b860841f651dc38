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

"""The chunks of samples: what one solver chunk gives the publishers and the bag writer.

:func:`make_chunk` picks, from a solver record, the samples and the
/clock ticks of the site's sample grid
(:class:`~wheelflat_ros.wayside.sampling.SamplingPlan`), the site's
channels at those samples (:mod:`wheelflat_ros.wayside.channels`, measured
through the acquisition chain with ``sensor_model: daq``) and the stamps
in integer nanoseconds of simulated time; a :class:`Chunk` holds them with
the :class:`PassageInfo` its passage's messages share;
:func:`quiet_chunks` gives the site's samples between two trains (the track
at rest through the same acquisition chain).  Nothing here computes
physics.  No ROS import here.
"""

import math
from typing import NamedTuple, Sequence

import numpy as np

from . import passage_log
from .. import schema
from ..solver.record import n_columns, Record
from ..wayside.channels import measured_channels, picked_channels, RECORD_CHANNELS
from ..wayside.sampling import SamplingPlan


class PassageInfo(NamedTuple):
    """What the messages of one passage share."""

    index: int               # passage number since the node started
    start_ns: int            # simulated time at the start of the passage
    speed_mps: float         # V
    spin_rad_s: float        # wheel spin V / R0
    gravity_mps2: float      # g, added to the axlebox acceleration (REP 145)
    flat_entry_angle: float  # rad
    rtf: float               # real_time_factor to hold while publishing it
    scenario: str            # one line for /diagnostics
    flat_entry_angles: tuple = ()  # rad, every wheel's, axle 1 first (empty: one wheel)
    headline: str = ''       # speed and flats in words (passage_log.headline)
    sample_phase: float = 0.0    # where its first step falls between two samples, [0, 1)

    def entry_angle(self, axle: int) -> float:
        """Return the flat entry angle of ``axle`` (1-based) [rad]."""
        if axle == 1 or not self.flat_entry_angles:
            return self.flat_entry_angle
        return self.flat_entry_angles[axle - 1]


#: The node's own fields of a chunk, besides the record's channels.
CHUNK_FIELDS = (
    'info',             # PassageInfo
    'final',            # the last chunk of its passage
    'stamps',           # ns of each sample (list of int)
    'clock',            # ns of each /clock tick (list of int)
    'steps',            # solver steps the chunk advanced (recorded or not)
    'solver_wall_s',    # wall time the solver took for them
    'newton_sum',       # Newton-Raphson iterations summed over the recorded steps
    'newton_max',       # and their maximum
    'markers',          # (stamp ns, markers.Shapes) of the state at its end, or None
    'axles',            # per axle 2..n: {wheel channel: column} (empty for one wheel)
    'pad_force_peak',   # daq: peak-hold of the load cells per sample interval, else None
    'rail_shear_force_peak',   # daq: and of the shear bridges
    'report',           # the last chunk of a passage: the site's report (wayside.report)
    'quiet',            # the track between two trains (quiet_chunks): no wheel near the site
    'wheel_slots',      # a train's: (samples, W x len(SLOT_LABELS)) labels of each wheel slot
)
#: What ``train/wheel_slots`` says of each wheel slot of a train (0 for an empty slot).
SLOT_LABELS = ('axle_in_train', 'car', 'axle', 'flat_length_mm', 'static_load_n')


class Chunk:
    """The samples and /clock ticks of one solver chunk, ready to publish.

    Holds, for every sample, each channel of the solver's record under the
    record's own name (``t``, ``contact_force``, ... ``pad_force``: lists for
    the scalar channels, arrays with one row per sample for the others; the
    wheel channels are axle 1's), and the node's own fields
    :data:`CHUNK_FIELDS`; ``axles`` holds the wheel channels
    (:data:`~wheelflat_ros.wayside.channels.WHEEL_CHANNELS`) of axles 2.. in the same form.
    """

    __slots__ = CHUNK_FIELDS + tuple(name for name, _ in RECORD_CHANNELS)

    def __init__(self, **fields):
        for name in self.__slots__:
            setattr(self, name, fields[name])

    @property
    def n_samples(self) -> int:
        """Return the number of samples in the chunk."""
        return len(self.stamps)


def sample_phase_at(start_ns: int, params) -> float:
    """Return where a passage starting at ``start_ns`` falls between two samples, in [0, 1).

    0: its first step is on the sample grid's; the fraction of the sample
    interval since the last sample otherwise (the node's grid runs on from
    its first step across passages and trains).
    """
    from ..wayside.sampling import sampling_plan
    plan = sampling_plan(params)
    steps = int(round(start_ns / (plan.dt * 1e9)))
    return (steps % plan.sample_step) / plan.sample_step


def passage_info(index: int, start_ns: int, params, model, flat_angle_rad: float,
                 flat_angles_rad: Sequence[float] = ()) -> PassageInfo:
    """Return the :class:`PassageInfo` of passage ``index`` of a model built from ``params``.

    ``flat_angle_rad`` is axle 1's flat entry angle, ``flat_angles_rad``
    every wheel's, axle 1 first (the passage's ``flat_angles_rad``).
    """
    return PassageInfo(
        index=index, start_ns=start_ns, speed_mps=model.speed, spin_rad_s=model.spin,
        gravity_mps2=params['gravity_mps2'], flat_entry_angle=flat_angle_rad,
        rtf=params['real_time_factor'], scenario=scenario_line(index, params, flat_angle_rad),
        flat_entry_angles=tuple(float(a) for a in flat_angles_rad),
        headline=passage_log.headline(params), sample_phase=sample_phase_at(start_ns, params))


def train_info(index: int, start_ns: int, params, model, consist, speed_kmh: float,
               headway_s: float) -> PassageInfo:
    """Return the :class:`PassageInfo` of train ``index`` (its number in the day)."""
    flats = [f'car {v.index + 1} axle {a + 1} {length:g} mm'
             for v in consist.vehicles for a, length in enumerate(v.axle_flat_lengths_mm)
             if length > 0.0]
    scenario = (f'train {index}: {len(consist.vehicles)} cars, {consist.axle_count} axles, '
                f"{speed_kmh:g} km/h, {'flats ' + ', '.join(flats) if flats else 'no flat'}; "
                f'{headway_s:g} s of quiet track after it')
    return PassageInfo(index=index, start_ns=start_ns, speed_mps=model.speed,
                       spin_rad_s=model.spin, gravity_mps2=params['gravity_mps2'],
                       flat_entry_angle=0.0, rtf=params['real_time_factor'],
                       scenario=scenario, headline=scenario.partition(': ')[2],
                       sample_phase=sample_phase_at(start_ns, params))


def scenario_line(index: int, p, angle_rad: float) -> str:
    """Return the one-line description of a passage (/diagnostics' ``scenario``)."""
    return (f"passage {index}: {p['speed_kmh']:g} km/h, {p['flat_shape']} flat "
            f"{1e3 * schema.flat_length_m(p):g} mm "
            f'entering at {math.degrees(angle_rad):.1f} deg '
            f"({p['flat_angle_mode']}), {p['contact_model']} contact, "
            f"x {p['start_position_m']:g} -> {p['end_position_m']:g} m")


def make_chunk(record, passage_first_step: int, info: PassageInfo, plan: SamplingPlan,
               sleepers: Sequence[int], final: bool, solver_wall_s: float,
               solver_steps: int, acquisition=None, wheel_slots=None) -> Chunk:
    """Pick the samples and clock ticks of ``record``.

    ``record`` holds the solver steps on the grid of ``plan.record_step``;
    ``passage_first_step`` is the continuous number of the passage's first
    step, so a row at passage time t is step passage_first_step + t / dt - 1;
    ``solver_steps`` counts all the steps the chunk advanced; ``sleepers``
    are the 0-based columns of the instrumented sleepers.  The Newton
    statistics are those of the recorded steps.  With an ``acquisition``
    (:class:`wheelflat_ros.wayside.acquisition.Acquisition`, fed every
    solver step) the measured channels are its output
    (:func:`~wheelflat_ros.wayside.channels.measured_channels`).  A train's
    ``wheel_slots`` (one row of :data:`SLOT_LABELS` per slot, per record
    row) are picked with the samples.
    """
    n = record.n_samples
    steps = passage_first_step + np.rint(record.t / plan.dt).astype(np.int64) - 1
    pick = np.nonzero(steps % plan.sample_step == 0)[0]
    ticks = np.nonzero(steps % plan.clock_step == 0)[0]
    stamps_ns = info.start_ns + np.rint(record.t * 1e9).astype(np.int64)
    iterations = record.newton_iterations
    channels = picked_channels(record, pick, sleepers)
    channels.update(pad_force_peak=None, rail_shear_force_peak=None)
    if acquisition is not None:
        measured_channels(channels, acquisition.measure(record, pick))
    return Chunk(
        info=info, final=final, stamps=stamps_ns[pick].tolist(),
        clock=stamps_ns[ticks].tolist(), steps=solver_steps, solver_wall_s=solver_wall_s,
        newton_sum=float(iterations.sum()) if n else 0.0,
        newton_max=int(iterations.max()) if n else 0, markers=None, report=None,
        quiet=False, wheel_slots=None if wheel_slots is None else wheel_slots[pick],
        **channels)


def quiet_chunks(plan: SamplingPlan, info: PassageInfo, sizes: dict, first_step: int,
                 n_steps: int, sleepers: Sequence[int], acquisition=None):
    """Yield the chunks of the site between two trains: the track at rest for ``n_steps``.

    The solver is not run: every channel of the quiet track is zero (no
    wheel near the site, the rail at rest), so what the site records is its
    acquisition chain's (``sensor_model: daq``: each channel's offset and
    noise through its filters and ADC, the same chain as the trains' so its
    filters and noise run on; ``ideal``: zeros).  ``first_step`` is the
    continuous number of the span's first solver step, ``info.start_ns`` its
    start; the steps are those of the record grid, in chunks of
    ``plan.chunk_steps``, so the samples and /clock ticks continue the
    grid.  The wheel channels are zeros too: a publisher leaves the wheels'
    topics out between trains.  No chunk is ``final`` (that ends a
    passage).  ``sizes``: the record's
    (:func:`~wheelflat_ros.solver.record.record_sizes` of the model).
    """
    done = 0
    while done < n_steps:
        count = min(plan.chunk_steps, n_steps - done)
        steps = np.arange(done + 1, done + count + 1)          # since the span's start
        steps = steps[(first_step - 1 + steps) % plan.record_step == 0]
        rows = np.zeros((steps.size, n_columns(**sizes)))
        record = Record.from_rows(rows, **sizes)
        record.t[:] = steps * plan.dt
        done += count
        chunk = make_chunk(record, first_step, info, plan, sleepers, False, 0.0, count,
                           acquisition)
        chunk.quiet = True
        yield chunk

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

"""The rail's running surface as the contact kernels read it: the tabulated unevenness.

The unevenness Delta Z(x) of the rail (model.irregularity: a measured
profile, a spectrum, defects) is evaluated once, when the model is
compiled, at the nodes of a uniform grid over the track, with its first two
derivatives.  The step kernel then reads it back per window point as the
cubic Hermite interpolant of the node values and slopes, whose derivative
is used as the slope, so that the penetration (Eq. 32) and its rate
(Eq. 34) see one consistent surface.  Its error is at most
h^4 max|Delta Z''''| / 384 for the value, and the grid step h is chosen
from the shortest wavelength present (:func:`grid_step`), so that it is
far below a micrometre.  The second derivative (for the rail radius of
Eq. 41, single-point Hertz model only) is interpolated linearly.

With no unevenness the table is two zero nodes and ``RailSurface.on`` is
0: the kernels then skip the look-up entirely.
"""

import math
from typing import NamedTuple

import numba
import numpy as np

from . import irregularity

#: Grid steps per shortest wavelength of the unevenness, and the step's bounds.
STEPS_PER_WAVELENGTH = 64
FINEST_STEP_M = 5e-5
COARSEST_STEP_M = 2e-3
#: Grid cells per block of the upper-bound table ``top``.
BLOCK_CELLS = 64


class RailSurface(NamedTuple):
    """Delta Z of the rail on a uniform grid x_j = x0 + j h (all in metres)."""

    on: int                  # 1 if there is any unevenness
    x0: float
    step: float              # h
    inv_step: float          # 1 / h
    dz: np.ndarray           # Delta Z(x_j)
    slope: np.ndarray        # d Delta Z / dx at x_j
    curvature: np.ndarray    # d^2 Delta Z / dx^2 at x_j
    top: np.ndarray          # per block of cells: an upper bound of the interpolant
    bend: np.ndarray         # per block of cells: the interpolant's largest d^2/dx^2, >= 0


def grid_step(shortest_wavelength_m: float) -> float:
    """Grid step for an unevenness whose shortest wavelength is given [m]."""
    step = shortest_wavelength_m / STEPS_PER_WAVELENGTH
    return min(max(step, FINEST_STEP_M), COARSEST_STEP_M)


def smooth_rail() -> RailSurface:
    """Return the surface of a rail without unevenness."""
    zeros = np.zeros(2)
    return RailSurface(0, 0.0, 1.0, 1.0, zeros, zeros.copy(), zeros.copy(), np.zeros(1),
                       np.zeros(1))


def surface_grid(params, measured=None) -> np.ndarray:
    """Return the nodes x_j [m] of the table over the rail [0, L] (``grid_step``)."""
    track = irregularity.track_length_m(params)
    step = grid_step(irregularity.finest_wavelength_m(params, measured))
    return np.linspace(0.0, track, int(math.ceil(track / step)) + 1)


def rail_surface(params, measured=None) -> RailSurface:
    """Tabulate the rail unevenness of the parameters over the rail [0, L]."""
    if not irregularity.has_rail_unevenness(params):
        return smooth_rail()
    x = surface_grid(params, measured)
    step = x[1] - x[0]
    dz, slope, curvature = (np.ascontiguousarray(a, dtype=float)
                            for a in irregularity.rail_unevenness(params, x, measured))
    return RailSurface(1, 0.0, step, 1.0 / step, dz, slope, curvature,
                       block_tops(dz, slope, step), block_bends(dz, slope, step))


def section_fade(ramp, x):
    """Return the fade w(x) of the unevenness under a train and its first two derivatives.

    ``ramp`` = (entry start, entry end, exit start, exit end) [m]: w is 0
    outside the section, 1 on it and sin^2 over each ramp, as a wheel's
    support weight is (solver.support), so that the unevenness comes in
    with the rail.
    """
    x = np.asarray(x, dtype=float)
    w, w1, w2 = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
    w[(x >= ramp[1]) & (x <= ramp[2])] = 1.0
    for start, end, sign in ((ramp[0], ramp[1], 1.0), (ramp[3], ramp[2], -1.0)):
        length = abs(end - start)
        xi = sign * (x - start) / length
        on = (xi > 0.0) & (xi < 1.0)
        arg = np.pi * xi[on]
        w[on] = np.sin(0.5 * arg) ** 2
        w1[on] = sign * 0.5 * np.pi / length * np.sin(arg)
        w2[on] = 0.5 * (np.pi / length) ** 2 * np.cos(arg)
    return w, w1, w2


def faded_surface(surface: RailSurface, ramp) -> RailSurface:
    """Return ``surface`` with its unevenness faded in and out over the ramps (trains).

    Delta Z becomes w Delta Z (:func:`section_fade`), its slope and
    curvature by the product rule; a smooth rail stays smooth.
    """
    if not surface.on:
        return surface
    x = surface.x0 + surface.step * np.arange(surface.dz.shape[0])
    w, w1, w2 = section_fade(ramp, x)
    dz = np.ascontiguousarray(w * surface.dz)
    slope = np.ascontiguousarray(w1 * surface.dz + w * surface.slope)
    curvature = np.ascontiguousarray(w2 * surface.dz + 2.0 * w1 * surface.slope
                                     + w * surface.curvature)
    return surface._replace(dz=dz, slope=slope, curvature=curvature,
                            top=block_tops(dz, slope, surface.step),
                            bend=block_bends(dz, slope, surface.step))


def _by_block(per_cell):
    """Largest value of each block of BLOCK_CELLS cells."""
    pad = (-per_cell.shape[0]) % BLOCK_CELLS
    padded = np.append(per_cell, np.full(pad, -np.inf))
    return padded.reshape(-1, BLOCK_CELLS).max(axis=1)


def block_tops(dz, slope, step):
    """Upper bound of the interpolant over each block of BLOCK_CELLS cells.

    On a cell the cubic Hermite interpolant is y0 h00 + y1 h01 + h (m0 h10
    + m1 h11) with h00 + h01 = 1 and |h10|, |h11| <= 4/27, so it stays
    below max(y0, y1) + (4/27) h (|m0| + |m1|).
    """
    cell = (np.maximum(dz[:-1], dz[1:])
            + (4.0 / 27.0) * step * (np.abs(slope[:-1]) + np.abs(slope[1:])))
    return _by_block(cell)


def block_bends(dz, slope, step):
    """Bound the interpolant's second derivative from above (or 0) over each block.

    On a cell the interpolant is y0 + t (m0 + t (c2 + t c3)) with t in
    [0, 1] (``unevenness_at``); its second derivative (2 c2 + 6 c3 t) / h^2
    is linear in t, so its largest value is at an end of the cell.
    """
    m0 = slope[:-1] * step
    m1 = slope[1:] * step
    d = np.diff(dz)
    c2 = 3.0 * d - 2.0 * m0 - m1
    c3 = m0 + m1 - 2.0 * d
    cell = np.maximum(np.maximum(2.0 * c2, 2.0 * c2 + 6.0 * c3), 0.0) / (step * step)
    return _by_block(cell)


@numba.njit(cache=True, nogil=True, inline='always')
def cell_of(surface, x):
    """Grid cell holding x (clamped to the table) and x's place t in it, in [0, 1)."""
    u = (x - surface.x0) * surface.inv_step
    i = min(max(int(u), 0), surface.dz.shape[0] - 2)
    return i, u - i


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def cell_cubic(surface, i):
    """Coefficients (y0, m0, c2, c3) of the cubic Hermite interpolant on cell i.

    Delta Z = y0 + t (m0 + t (c2 + t c3)) for t in [0, 1] from the node values
    y and slopes m h at both ends.
    """
    j = np.uint64(i)                        # unsigned: no wrap-around checks
    y0 = surface.dz[j]
    d = surface.dz[j + np.uint64(1)] - y0
    m0 = surface.slope[j] * surface.step
    m1 = surface.slope[j + np.uint64(1)] * surface.step
    return y0, m0, 3.0 * d - 2.0 * m0 - m1, m0 + m1 - 2.0 * d


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def cubic_at(cubic, t, inv_step):
    """Delta Z and d Delta Z/dx at t of a cell's cubic (``cell_cubic``)."""
    y0, m0, c2, c3 = cubic
    return (y0 + t * (m0 + t * (c2 + t * c3)),
            (m0 + t * (2.0 * c2 + 3.0 * t * c3)) * inv_step)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def unevenness_at(surface, x):
    """Delta Z and d Delta Z/dx at x: the cubic Hermite interpolant of the table."""
    i, t = cell_of(surface, x)
    return cubic_at(cell_cubic(surface, i), t, surface.inv_step)


@numba.njit(cache=True, nogil=True, inline='always')
def curvature_at(surface, x):
    """d^2 Delta Z/dx^2 at x, linear between the grid nodes."""
    i, t = cell_of(surface, x)
    return surface.curvature[i] + t * (surface.curvature[i + 1] - surface.curvature[i])


@numba.njit(cache=True, nogil=True, inline='always')
def _largest(blocks, surface, x_lo, x_hi):
    """Largest entry of a per-block table over the blocks that [x_lo, x_hi] touches."""
    n_blocks = blocks.shape[0]
    per = surface.inv_step / BLOCK_CELLS
    b_lo = min(max(int((x_lo - surface.x0) * per), 0), n_blocks - 1)
    b_hi = min(max(int((x_hi - surface.x0) * per), 0), n_blocks - 1)
    top = blocks[b_lo]
    for b in range(b_lo + 1, b_hi + 1):
        if blocks[b] > top:
            top = blocks[b]
    return top


@numba.njit(cache=True, nogil=True, inline='always')
def surface_bounds(surface, x_centre, half_width):
    """Two upper bounds of the unevenness over a window |x - x_c| <= half_width.

    Returns (top, value, slope, excess): Delta Z(x) <= top (the block
    maxima: tight for short waves), and Delta Z(x) <= value + slope (x - x_c)
    + excess, the tangent at the centre plus Taylor's remainder with the
    largest bend, excess = bend half_width^2 / 2 (tight for long waves).
    """
    value, slope = unevenness_at(surface, x_centre)
    x_lo = x_centre - half_width
    x_hi = x_centre + half_width
    bend = _largest(surface.bend, surface, x_lo, x_hi)
    return (_largest(surface.top, surface, x_lo, x_hi), value, slope,
            0.5 * bend * half_width * half_width)

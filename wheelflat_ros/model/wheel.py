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

"""The wheel profile with a flat (Eqs. 30-31) and the surface points the contact sees.

Angles: ``theta`` is measured on the wheel from the centre of the flat;
``psi`` is the direction of a surface point from the wheel centre, measured
from the downward vertical, positive forwards (+x) (the paper's Psi_k of
Eq. 32 is measured from the horizontal).  A material point at
wheel angle ``theta`` sits at ``psi = beta + theta``, where ``beta`` (the
*flat angle*) is the rotation still needed to bring the flat onto the rail;
rolling forwards at spin ``Omega`` makes ``beta`` decrease at ``Omega``.

The profile is stored as a table of the polar radius ``r(theta)`` on a
uniform grid, so the step kernel never sums the Fourier series.
"""

import math

import numba
import numpy as np

#: Points of the polar-radius table around the wheel.  Linear interpolation
#: across a kink of the exact chord errs by at most h/4 * slope jump
#: = (2 pi / 2**20) / 4 * R0 tan(theta0) ~ 0.08 um for the paper's flat.
TABLE_SIZE = 2 ** 20


def flat_depth(length, radius):
    """Depth of a flat of chord ``length`` on a wheel of ``radius`` (Eq. 31)."""
    return radius * (1.0 - math.sqrt(1.0 - (length / (2.0 * radius)) ** 2))


def exact_radius(theta, length, radius):
    """Polar radius of a wheel whose flat is the chord of ``length``.

    r = R0 off the flat and R0 cos(theta0) / cos(theta) on it, with
    theta0 = asin(L_F / 2 R0) the half-angle of the chord.
    """
    theta = np.mod(np.asarray(theta, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    r = np.full_like(theta, radius)
    if length > 0.0:
        theta0 = math.asin(length / (2.0 * radius))
        on = np.abs(theta) < theta0
        r[on] = radius * math.cos(theta0) / np.cos(theta[on])
    return r


def fourier_coefficients(length, radius, harmonics, samples=2 ** 16):
    """Coefficients a0, a_k, b_k (k = 1..NH) of the profile series (Eq. 30).

    Eq. 30 as printed lacks the constant term a0; it is added here.  They
    are the Fourier coefficients of the exact chord profile, computed by FFT
    on ``samples`` points (the chord's kinks make them decay as 1/k^2).
    """
    if harmonics >= samples // 2:
        raise ValueError('fourier_harmonics must be below half the FFT samples')
    theta = 2.0 * np.pi * np.arange(samples) / samples
    spectrum = np.fft.rfft(exact_radius(theta, length, radius)) / samples
    a0 = spectrum[0].real
    a = 2.0 * spectrum[1:harmonics + 1].real
    b = -2.0 * spectrum[1:harmonics + 1].imag
    return a0, a, b


def radius_table(length, radius, harmonics, size=TABLE_SIZE):
    """Polar radius on ``size + 1`` uniform angles theta_j = 2 pi j / size.

    ``harmonics == 0`` tabulates the exact chord; otherwise the series of
    Eq. 30 truncated at NH harmonics.  The last entry repeats the first so
    that interpolation never wraps.
    """
    theta = 2.0 * np.pi * np.arange(size + 1) / size
    if harmonics == 0 or length == 0.0:
        return exact_radius(theta, length, radius)
    a0, a, b = fourier_coefficients(length, radius, harmonics)
    spectrum = np.zeros(size // 2 + 1, dtype=complex)
    spectrum[0] = a0
    spectrum[1:harmonics + 1] = 0.5 * (a - 1j * b)
    table = np.fft.irfft(spectrum, n=size) * size
    return np.append(table, table[0])


#: Cells of the coarse dip table used to screen contact points.
DIP_CELLS = 4096


def dip_table(table, nominal_radius, cells=DIP_CELLS):
    """Smallest dip R0 - r(theta) over each of ``cells`` equal arcs of the wheel.

    Each cell also spans the fine-table entries on its borders, so the value
    bounds the interpolated profile from below on the whole arc.  Since the
    gap of a window point is R0 (1 - cos psi) + (R0 - r) cos psi, this gives
    a lower bound of the gap without the fine table (contact.window_geometry).
    """
    size = table.shape[0] - 1
    per = size // cells
    dip = nominal_radius - table[:size]
    wrapped = np.concatenate([dip[-1:], dip, dip[:1]])
    out = np.empty(cells + 1)
    for c in range(cells):
        out[c] = wrapped[c * per:(c + 1) * per + 2].min()
    out[cells] = out[0]
    return out


@numba.njit(cache=True, nogil=True, inline='always')
def table_radius(table, theta):
    """Polar radius r(theta) and dr/dtheta by linear interpolation."""
    size = table.shape[0] - 1
    per_rad = size * (0.5 / math.pi)
    turns = theta * (0.5 / math.pi)
    u = (turns - math.floor(turns)) * size
    i = min(int(u), size - 1)
    frac = u - i
    j = np.uint64(i)                        # unsigned: no wrap-around checks
    r0 = table[j]
    dr = table[j + np.uint64(1)] - r0
    return r0 + frac * dr, dr * per_rad


@numba.njit(cache=True, nogil=True, inline='always')
def surface_point(table, nominal_radius, sin_psi, cos_psi, theta, spin):
    """Locate the wheel surface point in direction psi (Eq. 32, Fig. 4).

    ``theta = psi - beta`` is its angle on the wheel.  Returns (horizontal
    offset r sin psi from the centre, gap R0 - r cos psi above the nominal
    circle's lowest point, their time derivatives, polar radius r).  As the
    wheel spins theta grows at ``spin``, so dr/dt = r'(theta) spin.
    """
    r, dr = table_radius(table, theta)
    r_rate = dr * spin
    return (r * sin_psi, nominal_radius - r * cos_psi, r_rate * sin_psi,
            -r_rate * cos_psi, r)

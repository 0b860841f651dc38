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

"""The track under a train: a flexible section at the site, a static support beyond it.

The finite-element track (model.track) is a fixed *section* around the
site.  A train is longer: its wheels beyond the section run on a rigid
*static support* whose height under wheel j is the static deflection c_j
the uniform track would have there under the whole train,

    c_j = w_0 + sum_k P_k G(x_k - x_j),

w_0 the rail's settlement under the track's own weight, P_k the wheels'
static loads (the lever rule of each wagon: model.vehicle.static_state)
and G the track's static influence line: the rail's deflection at a
distance d from a unit load, computed here from the section's own
stiffness (K_T u = f) and averaged over the load's place within a bay.
All wheels move at one speed, so c_j is constant.  Over a ramp at each end
of the section (schema.section_ramps_m) a wheel passes from the support to the
rail (solver.support); docs/MODEL.md gives the choice and its errors.
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse.linalg as spla

from .compiled import Model, to_scipy


class InfluenceLine(NamedTuple):
    """The static rail deflection per unit downward load, by distance from the load."""

    step: float               # spacing of ``values`` [m] (the rail element's length)
    values: np.ndarray        # (2 n + 1,) deflection at d = (k - n) step [m/N], upwards +
    settlement: float         # the rail's settlement under the track's own weight [m]

    def at(self, distance):
        """Return G at ``distance`` (linear between the samples, 0 beyond the table)."""
        n = (self.values.size - 1) // 2
        k = np.asarray(distance, dtype=float) / self.step + n
        return np.interp(k, np.arange(self.values.size), self.values, left=0.0, right=0.0)


def influence_line(model: Model, reach_m: float) -> InfluenceLine:
    """Tabulate G over +- ``reach_m`` from a load in the middle bay of ``model``'s track.

    The load is put on each rail node of the middle bay in turn (a unit
    downward force on its displacement); the deflection at each distance is
    the mean over those places, so a wheel at any place in a bay sees one G.
    """
    nt = model.first_vehicle
    lu = spla.splu(to_scipy(model.stiffness)[:nt, :nt].tocsc())
    settlement_u = lu.solve(model.load[:nt])
    epb = model.elements_per_bay
    first = (model.n_sleepers // 2 - 1) * epb
    n = int(round(reach_m / model.element_length))
    if first - n < 0 or first + epb + n > model.n_nodes - 1:
        raise ValueError(f'the track ({model.n_sleepers} sleepers) is too short for an '
                         f'influence line of +- {reach_m:g} m')
    loads = np.zeros((nt, epb))
    for k in range(epb):
        loads[2 * (first + k), k] = -1.0
    deflection = lu.solve(loads)
    values = np.zeros(2 * n + 1)
    for k in range(epb):
        node = first + k
        values += deflection[2 * (node - n):2 * (node + n + 1):2, k]
    middle = 2 * (first + epb // 2)
    return InfluenceLine(model.element_length, values / epb, float(settlement_u[middle]))


def support_heights(line: InfluenceLine, positions_m, loads_n) -> np.ndarray:
    """Return c_j for wheels at ``positions_m`` (any origin) carrying ``loads_n`` (N, down +)."""
    x = np.asarray(positions_m, dtype=float)
    p = np.asarray(loads_n, dtype=float)
    heights = np.full(x.size, line.settlement)
    reach = 0.5 * (line.values.size - 1) * line.step
    order = np.argsort(x)
    xs = x[order]
    for j in range(x.size):
        lo, hi = np.searchsorted(xs, [x[j] - reach, x[j] + reach])
        near = order[lo:hi]
        heights[j] += float(np.sum(p[near] * line.at(x[near] - x[j])))
    return heights

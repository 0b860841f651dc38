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

"""The record row of a step: its virtual sensors, in solver.record's layout.

Per wheel the contact (force, largest penetration, contact length), the
friction (Eqs. 61-66, on the recorded steps that ask for it), the flat
angle, the rail under the wheel and the vehicle's chain; then every
sleeper's pad force and motion and the site's rail sensors.
"""

import math

import numba

from .record import (COL_CONTACT_FORCE, COL_CONTACT_LENGTH, COL_FLAT_ANGLE,
                     COL_FRICTION_FORCE, COL_FRICTION_TORQUE, COL_MAX_PENETRATION,
                     COL_NEWTON_ITERATIONS, COL_RAIL_DISPLACEMENT, COL_RAIL_IRREGULARITY, COL_T,
                     COL_VEHICLE_ACCELERATION, COL_VEHICLE_DISPLACEMENT, COL_VEHICLE_VELOCITY,
                     COL_WHEEL_POSITION, N_PER_SLEEPER, N_VEHICLE, SLEEPER_DISPLACEMENT,
                     SLEEPER_PAD_FORCE, SLEEPER_VELOCITY, STEP_COLUMNS, WHEEL_COLUMNS)
from .support import blend_block
from .windows import block_size, wheel_geometry
from ..model.contact import friction_outputs, pad_force, pad_law
from ..model.rail import element_shear, rail_displacement_at
from ..model.rail_surface import unevenness_at


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def chain_point(chain, first_vehicle, w, k, x):
    """Value of m_bg(k+1) of wheel w's chain (the Model's ``chain``) in the global vector ``x``."""
    s = 0.0
    for j in range(chain.shape[2]):
        s += chain[w, k, j] * x[first_vehicle + j]
    return s


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def write_rail_sensors(row, model, first, u, a):
    """Write the site's rail sensors into ``row`` from column ``first`` on.

    Each shear bridge reads EI w''' at its crib (the mean of the elements
    either side when it stands on a node), each rail-foot accelerometer the
    rail's w_tt at its x from the Hermite interpolation of the accelerations.
    """
    n_b = model.bridge_elements.shape[0]
    for b in range(n_b):
        row[first + b] = 0.5 * (
            element_shear(model.poly_n, u, model.bridge_elements[b, 0],
                          model.bending_stiffness, model.element_length)
            + element_shear(model.poly_n, u, model.bridge_elements[b, 1],
                            model.bending_stiffness, model.element_length))
    for i in range(model.accelerometer_x.shape[0]):
        row[first + n_b + i] = rail_displacement_at(model.poly_n, a, model.accelerometer_x[i],
                                                    model.element_length, model.n_elements)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def write_record(row, model, win, t, x_lead, iterations, u, v, a):
    """Write one record row (solver.record's layout): the virtual sensors of a step.

    Per wheel: ``win.contact`` (contact force, largest penetration, points in
    contact), ``win.friction`` (force, torque), its flat angle ``win.beta``;
    then the sleepers and the rail sensors (:func:`write_rail_sensors`).
    """
    ns = model.n_sleepers
    n_w = model.n_wheels
    chain, fv = model.chain, model.first_vehicle
    pads = pad_law(model)
    row[COL_T] = t
    row[COL_NEWTON_ITERATIONS] = iterations
    for w in range(n_w):
        out = row[STEP_COLUMNS + w * WHEEL_COLUMNS:STEP_COLUMNS + (w + 1) * WHEEL_COLUMNS]
        xc = x_lead - model.axle_offsets[w]
        beta = win.beta[w]
        out[COL_CONTACT_FORCE] = win.contact[w, 0]
        out[COL_FRICTION_FORCE] = win.friction[w, 0]
        out[COL_FRICTION_TORQUE] = win.friction[w, 1]
        out[COL_MAX_PENETRATION] = win.contact[w, 1]
        out[COL_CONTACT_LENGTH] = win.contact[w, 2] * model.spacing * model.point_stride[w]
        out[COL_WHEEL_POSITION] = xc
        out[COL_FLAT_ANGLE] = beta - 2.0 * math.pi * math.floor(beta / (2.0 * math.pi))
        rail = rail_displacement_at(model.poly_n, u, xc, model.element_length,
                                    model.n_elements)
        out[COL_RAIL_DISPLACEMENT] = rail if not model.support_on else \
            win.support[w] * rail + win.support_offset[w]   # solver.support's surface
        out[COL_RAIL_IRREGULARITY] = unevenness_at(model.surface, xc)[0] \
            if model.surface.on else 0.0
        for k in range(N_VEHICLE):
            out[COL_VEHICLE_DISPLACEMENT + k] = chain_point(chain, fv, w, k, u)
            out[COL_VEHICLE_VELOCITY + k] = chain_point(chain, fv, w, k, v)
            out[COL_VEHICLE_ACCELERATION + k] = chain_point(chain, fv, w, k, a)
    first = STEP_COLUMNS + n_w * WHEEL_COLUMNS
    pad_cols = first + SLEEPER_PAD_FORCE * ns
    sleepers_u = first + SLEEPER_DISPLACEMENT * ns
    sleepers_v = first + SLEEPER_VELOCITY * ns
    for j in range(ns):
        row[pad_cols + j] = pad_force(pads, j, u, v)
        row[sleepers_u + j] = u[pads.sleeper[j]]
        row[sleepers_v + j] = v[pads.sleeper[j]]
    write_rail_sensors(row, model, first + N_PER_SLEEPER * ns, u, a)


@numba.njit(cache=True, nogil=True, fastmath={'contract'}, inline='always')
def record_friction(model, win, x_lead, u, v, wanted):
    """Each wheel's friction force and torque (Eqs. 61-66) at the converged state.

    NaN when not ``wanted``: a step recorded for its other channels only.
    """
    for w in range(model.n_wheels):
        if not wanted:
            win.friction[w, 0] = math.nan
            win.friction[w, 1] = math.nan
            continue
        s0, m = block_size(win.start, w)
        for i in range(s0, s0 + m):
            win.u_s[i] = u[win.dofs[i]]
            win.v_s[i] = v[win.dofs[i]]
        nr = win.n_rail[w]
        u_w, v_w = win.u_s[s0:s0 + m], win.v_s[s0:s0 + m]
        if model.support_on:            # on the blended surface (solver.support)
            blend_block(u_w, v_w, nr, win.support[w], win.support_rate[w],
                        win.support_offset[w], win.support_offset_rate[w], win.u_blend[:m],
                        win.v_blend[:m])
            u_w, v_w = win.u_blend[:m], win.v_blend[:m]
        fx, my = friction_outputs(model, wheel_geometry(win.geometry, w), win.n_cand[w],
                                  u_w, v_w, win.node_first[w], nr, nr,
                                  x_lead - model.axle_offsets[w])
        win.friction[w, 0] = fx
        win.friction[w, 1] = my

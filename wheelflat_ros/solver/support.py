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

"""A wheel between the flexible section and the static support (trains, docs/MODEL.md).

Beyond the finite-element section a train's wheels run on a *static
support* (model.section): wheel j, with support weight s_j (0 off the
section, 1 on it, a sin^2 ramp between: ``support_weight``), runs on the
surface

    h_j = s_j w_FE(x_j) + o_j,   o_j = c_j - s_j sum_k s_k P_k G(x_k - x_j),

and puts the share s_j of its contact force on the rail (the rest on the
ground).  c_j is the static deflection the uniform track would have under
the whole train at wheel j, P_k the wheels' static loads, G the track's
influence line: the rail carries sum_k s_k P_k, so statically w_FE(x_j)
is that sum's deflection and h_j = c_j whatever the weights, and a wheel
passes from the support to the rail without a jump.  On the section
(s_j = 1) o_j is the deflection due to the loads still off it.

The contact law is the section's law evaluated on the block's rail
unknowns u' = s u + o (displacements; rotations s theta), an affine map T;
the forces on the true unknowns are T^T F(u') and the Jacobian T^T J T:
the block's rail rows and columns scaled by s (``blend_block``,
``unblend_block``).  Models without a support (``support_on`` 0) never
take this path, so their steps are exactly as before.
"""

import math

import numba


@numba.njit(cache=True, nogil=True, inline='always')
def support_weight(ramp, x):
    """Return (s, ds/dx) of a wheel at x: 0 outside the section, 1 inside, sin^2 ramps between.

    ``ramp`` = (entry start, entry end, exit start, exit end), m.
    """
    if x <= ramp[0] or x >= ramp[3]:
        return 0.0, 0.0
    if ramp[1] <= x <= ramp[2]:
        return 1.0, 0.0
    if x < ramp[1]:
        length = ramp[1] - ramp[0]
        xi = (x - ramp[0]) / length
        sign = 1.0
    else:
        length = ramp[3] - ramp[2]
        xi = (ramp[3] - x) / length
        sign = -1.0
    arg = 0.5 * math.pi * xi
    return math.sin(arg) ** 2, sign * math.pi * math.sin(arg) * math.cos(arg) / length


@numba.njit(cache=True, nogil=True, inline='always')
def support_state(ramp, speed, offsets, x_lead, heights, loads, influence, s, s_rate, o,
                  o_rate):
    """Fill each wheel's support weight s, ds/dt, offset o and do/dt at this step.

    ``offsets``, ``heights`` (c_j), ``loads`` (P_j) and ``influence``
    (G(x_k - x_j), 0 between wheels that do not see each other) are the
    Model's; the others (W,) arrays of the Windows.
    """
    n = s.shape[0]
    for w in range(n):
        weight, slope = support_weight(ramp, x_lead - offsets[w])
        s[w] = weight
        s_rate[w] = slope * speed
    for j in range(n):
        carried = 0.0
        carried_rate = 0.0
        for k in range(n):
            g = influence[j, k]
            if g != 0.0:
                carried += s[k] * loads[k] * g
                carried_rate += s_rate[k] * loads[k] * g
        o[j] = heights[j] - s[j] * carried
        o_rate[j] = -s_rate[j] * carried - s[j] * carried_rate


@numba.njit(cache=True, nogil=True, inline='always')
def blend_block(u, v, n_rail, s, s_rate, o, o_rate, ub, vb):
    """Write the block's unknowns as the contact sees them into ``ub``, ``vb`` (u' = T u).

    ``u``, ``v``: the block's local unknowns (rail first, ``n_rail`` of them,
    alternating displacement and rotation); the rest of the block (m_bg1,
    voided pads) is copied.
    """
    for i in range(u.shape[0]):
        if i < n_rail:
            if i % 2 == 0:
                ub[i] = s * u[i] + o
                vb[i] = s * v[i] + s_rate * u[i] + o_rate
            else:
                ub[i] = s * u[i]
                vb[i] = s * v[i] + s_rate * u[i]
        else:
            ub[i] = u[i]
            vb[i] = v[i]


@numba.njit(cache=True, nogil=True, inline='always')
def unblend_block(force, jac, n_rail, s, with_jacobian):
    """Turn the contact's F(u'), J(u') into T^T F and T^T J T on the block's true unknowns."""
    m = force.shape[0]
    for i in range(n_rail):
        force[i] *= s
    if not with_jacobian:
        return
    for i in range(m):
        for j in range(m):
            if i < n_rail:
                jac[i, j] *= s
            if j < n_rail:
                jac[i, j] *= s


@numba.njit(cache=True, nogil=True, inline='always')
def blended_reach(reach, q1, s, o):
    """Return the rail reach (window.rail_reach) of the blended surface from the FE rail's."""
    return s * (reach + q1) + o - q1

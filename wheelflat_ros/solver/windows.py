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

"""The wheels' contact windows and the nonlinear set S they make.

The nonlinear forces of Eq. 71 act only on a small set S of unknowns: per
wheel, the rail unknowns under its contact window and its contact mass
m_bg1, and the pads of voided sleepers.  With several wheels, S is made of
one block per wheel (its window's rail unknowns, its contact mass and the
voided pads nearest to it), axle 1 first.  The :class:`Windows` holds the
step kernel's arrays of S and of its Newton blocks, allocated once;
``nonlinear_set`` and ``window_set`` are the slow paths' face of
``window_unknowns``.
"""

from typing import NamedTuple

import numba
import numpy as np

from ..model.compiled import Model
from ..model.window import WindowGeometry


class Windows(NamedTuple):
    """The wheels' contact windows and the nonlinear set S they make.

    S is one block per wheel, axle 1 first: the rail unknowns under its
    window, its contact mass (local index ``n_rail[w]``), then the unknowns
    of the voided pads nearest to it (the rail's, if outside the window, and
    the sleeper's).  The arrays of S are sized for the largest S
    (``set_capacity``), those of a block for the largest block; a step uses
    the first entries.  The geometry arrays have a row per wheel.
    """

    geometry: WindowGeometry  # of (W, NP) arrays, a row per wheel (``wheel_geometry``)
    start: np.ndarray        # (W + 1,) block w is S[start[w]:start[w + 1]]
    node_first: np.ndarray   # (W,) first rail node under window w
    n_rail: np.ndarray       # (W,) rail unknowns of block w
    n_void: np.ndarray       # (W,) voided pads in block w
    void_r: np.ndarray       # (W, voided pads) local index of each pad's rail unknown
    void_s: np.ndarray       # and of its sleeper
    dofs: np.ndarray         # S as global unknowns
    dofs_prev: np.ndarray    # S of the last step: where f_nl is nonzero
    g: np.ndarray            # (M, M) A^-1[S, S]
    jac: np.ndarray          # (W, m, m) dF_nl/du of each block
    newton: np.ndarray       # (W, m, m) I - A^-1[S_w, S_w] dF_nl/du_w
    u_s: np.ndarray          # the Newton iterate u_S
    v_s: np.ndarray          # its Newmark velocity
    lin_s: np.ndarray        # (A^-1 b_n)_S
    un_s: np.ndarray         # u_S of the last step
    vel_const: np.ndarray    # the part of v_S that u_S does not change
    force: np.ndarray        # F_nl(u_S)
    resid: np.ndarray        # minus the residual of Eq. 71 on S
    delta: np.ndarray        # the Newton correction
    screen: np.ndarray       # (W,) reach bound of each window's screening
    stale: np.ndarray        # (W,) int64: 1 where the geometry must be computed again
    n_cand: np.ndarray       # (W,) candidates of each window
    contact: np.ndarray      # (W, 3) contact force, largest penetration, points touching
    friction: np.ndarray     # (W, 2) friction force and torque (recorded steps)
    beta: np.ndarray         # (W,) each wheel's flat angle at this step
    round_rows: np.ndarray   # (W,) int64: 1 where a round wheel's rows hold every point
    support: np.ndarray      # (W,) each wheel's support weight s on the rail (solver.support)
    support_rate: np.ndarray  # (W,) ds/dt
    support_offset: np.ndarray  # (W,) the support's offset o of each wheel's surface
    support_offset_rate: np.ndarray  # (W,) do/dt
    u_blend: np.ndarray      # a block's unknowns as the contact sees them (u' = T u)
    v_blend: np.ndarray      # and their rates


@numba.njit(cache=True, nogil=True, inline='always')
def wheel_geometry(rows, w):
    """Return the WindowGeometry of wheel w: views on its rows of ``rows`` (Windows.geometry)."""
    return WindowGeometry(rows.offset[w], rows.offset_rate[w], rows.gap[w], rows.gap_rate[w],
                          rows.radius[w], rows.stiffness[w], rows.candidates[w])


@numba.njit(cache=True, nogil=True)
def window_rail_unknowns(model):
    """Bound the number of rail unknowns under the window (window_unknowns)."""
    return 2 * (int(2.0 * model.window_half / model.element_length) + 4)


@numba.njit(cache=True, nogil=True)
def window_capacity(model):
    """Largest number of unknowns one block of the nonlinear set S can have."""
    return min(window_rail_unknowns(model) + 1 + 2 * model.void_rail.shape[0], model.n_dofs)


@numba.njit(cache=True, nogil=True)
def set_capacity(model):
    """Largest number of unknowns the nonlinear set S can have."""
    return min(model.n_wheels * (window_rail_unknowns(model) + 1)
               + 2 * model.void_rail.shape[0], model.n_dofs)


def make_work_window(model: Model) -> Windows:
    """Allocate the Windows of ``model``'s wheels."""
    n_w = model.n_wheels
    cap = set_capacity(model)
    block = window_capacity(model)
    n_void = model.void_rail.shape[0]
    n_pts = model.psi.shape[0]

    def vectors(count, size, dtype=float):
        return [np.zeros(size, dtype=dtype) for _ in range(count)]

    window = Windows(WindowGeometry(*[np.zeros((n_w, n_pts)) for _ in range(6)],
                                    np.zeros((n_w, n_pts), dtype=np.int64)),
                     np.zeros(n_w + 1, dtype=np.int64), *vectors(3, n_w, np.int64),
                     *[np.zeros((n_w, n_void), dtype=np.int64) for _ in range(2)],
                     *vectors(2, cap, np.int64), np.zeros((cap, cap)),
                     *[np.zeros((n_w, block, block)) for _ in range(2)], *vectors(8, cap),
                     np.zeros(n_w), np.ones(n_w, dtype=np.int64), np.zeros(n_w, dtype=np.int64),
                     np.zeros((n_w, 3)), np.zeros((n_w, 2)), np.zeros(n_w),
                     np.zeros(n_w, dtype=np.int64), np.ones(n_w), *vectors(3, n_w),
                     *vectors(2, block))
    return window


@numba.njit(cache=True, nogil=True, inline='always')
def nearest_wheel(model, x_lead, g):
    """Return the wheel nearest to the rail unknown g (its node's x), axle 1 at ``x_lead``."""
    x = (g // 2) * model.element_length
    best = 0
    for w in range(1, model.n_wheels):
        if abs(x - x_lead + model.axle_offsets[w]) < abs(x - x_lead + model.axle_offsets[best]):
            best = w
    return best


@numba.njit(cache=True, nogil=True, inline='always')
def window_unknowns(model, x_lead, dofs, start, node_firsts, n_rails, n_voids, void_r,
                    void_s):
    """Fill ``dofs`` with the nonlinear set S, axle 1 at ``x_lead``, and its blocks' arrays.

    Block w: the rail unknowns under wheel w's window, its contact mass, then
    each voided pad nearest to it (its rail unknown if outside the window,
    its sleeper); ``void_r``, ``void_s`` get their local indices.  The
    arrays are a Windows' (``win_unknowns``).  Returns M, the size of S.
    """
    le = model.element_length
    pos = 0
    for w in range(model.n_wheels):
        x_centre = x_lead - model.axle_offsets[w]
        e_lo = min(max(int((x_centre - model.window_half) / le), 0), model.n_elements - 1)
        e_hi = min(max(int((x_centre + model.window_half) / le), 0), model.n_elements - 1)
        node_first = e_lo
        n_rail = 2 * (e_hi + 2 - e_lo)
        start[w] = pos
        node_firsts[w] = node_first
        n_rails[w] = n_rail
        for i in range(n_rail):
            dofs[pos + i] = 2 * node_first + i
        dofs[pos + n_rail] = model.contact_dofs[w]
        m = n_rail + 1
        count = 0
        for p in range(model.void_rail.shape[0]):
            g = model.void_rail[p]
            if model.n_wheels > 1 and nearest_wheel(model, x_lead, g) != w:
                continue
            if 2 * node_first <= g < 2 * node_first + n_rail:
                void_r[w, count] = g - 2 * node_first
            else:
                dofs[pos + m] = g
                void_r[w, count] = m
                m += 1
            dofs[pos + m] = model.void_sleeper[p]
            void_s[w, count] = m
            m += 1
            count += 1
        n_voids[w] = count
        pos += m
    start[model.n_wheels] = pos
    return pos


@numba.njit(cache=True, nogil=True, inline='always')
def win_unknowns(model, x_lead, win):
    """``window_unknowns`` into ``win``'s arrays (passed one by one: see docs/PERFORMANCE.md)."""
    return window_unknowns(model, x_lead, win.dofs, win.start, win.node_first, win.n_rail,
                           win.n_void, win.void_r, win.void_s)


class NonlinearSet(NamedTuple):
    """The nonlinear set S at one position, for the slow paths (statics, reference)."""

    dofs: np.ndarray         # S as global unknowns
    start: np.ndarray        # (W + 1,) block w is dofs[start[w]:start[w + 1]]
    node_first: np.ndarray   # (W,) first rail node under each window
    n_rail: np.ndarray       # (W,) rail unknowns of each block (local index of m_bg1)
    void_r: list             # per block: local rail index of each of its voided pads
    void_s: list             # and of its sleeper

    def block(self, w):
        """Return the global unknowns of block w."""
        return self.dofs[self.start[w]:self.start[w + 1]]


def nonlinear_set(model: Model, x_lead: float) -> NonlinearSet:
    """Return S with axle 1 at ``x_lead``: the Python face of ``window_unknowns``."""
    work = make_work_window(model)
    m = win_unknowns(model, x_lead, work)
    n_void = work.n_void
    return NonlinearSet(work.dofs[:m].copy(), work.start.copy(), work.node_first.copy(),
                        work.n_rail.copy(),
                        [work.void_r[w, :n_void[w]].copy() for w in range(model.n_wheels)],
                        [work.void_s[w, :n_void[w]].copy() for w in range(model.n_wheels)])


def window_set(model: Model, x_centre: float):
    """Return (S as global unknowns, first rail node, local m_bg1, voided rail, voided sleeper).

    For one wheel; the slow paths' and the checks' face of ``window_unknowns``.
    """
    if model.n_wheels != 1:
        raise ValueError('window_set is for one wheel; use nonlinear_set')
    s = nonlinear_set(model, x_centre)
    return s.dofs, int(s.node_first[0]), int(s.n_rail[0]), s.void_r[0], s.void_s[0]


@numba.njit(cache=True, nogil=True, inline='always')
def block_size(start, w):
    """First unknown and size of block w of S (``start``: a Windows' block starts)."""
    return start[w], start[w + 1] - start[w]


@numba.njit(cache=True, nogil=True, inline='always')
def same_unknowns(dofs, dofs_prev, m, m_prev):
    """Tell whether the set S (its first ``m`` unknowns) is the last step's."""
    if m != m_prev:
        return False
    for i in range(m):
        if dofs[i] != dofs_prev[i]:
            return False
    return True

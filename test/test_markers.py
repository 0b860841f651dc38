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

"""track/markers' geometry against the model's state and the kernel's record; their bytes."""

import math

import numpy as np

from wheelflat_ros import schema
from wheelflat_ros.model import wheel
from wheelflat_ros.node import markers
from wheelflat_ros.solver.simulation import Simulation

EXAGGERATION = 100.0


def _after(params, steps):
    """Return (model, the state's shapes, the record's last row) after ``steps`` steps."""
    sim = Simulation(schema.resolve(params))
    passage = sim.start_passage()
    record = passage.advance(steps, record_every=1)    # its last row: the state now
    snap = markers.passage_snapshot(passage, start_ns=0)
    return sim.model, snap, markers.shapes(sim.model, snap, EXAGGERATION), record, passage


def test_the_shapes_are_the_state_and_the_record_of_its_step():
    model, snap, shapes, record, passage = _after({}, 40)
    u = passage.state.u
    assert snap.stamp_ns == round(record.t[-1] * 1e9)
    # the rail through its nodes, the sleepers under it, each exaggerated
    assert np.array_equal(shapes.rail[:, 0], model.element_length * np.arange(model.n_nodes))
    assert np.allclose(shapes.rail[:, 2], EXAGGERATION * u[0:2 * model.n_nodes:2], rtol=0,
                       atol=1e-15)
    spacing = schema.resolve({})['sleeper_spacing_m']
    assert np.allclose(shapes.sleepers[:, 0], spacing * np.arange(model.n_sleepers), atol=1e-12)
    assert np.allclose(shapes.sleepers[:, 2] - EXAGGERATION * u[model.pad_sleeper],
                       -markers.RAIL_HEIGHT_M - 0.5 * markers.SLEEPER_SIZE_M[2], atol=1e-12)
    # the colours and the arrow carry the kernel's own pad and contact forces of that step
    assert np.allclose(shapes.sleeper_colours[:, 0],
                       np.clip(record.pad_force[-1] / markers.PAD_FULL_SCALE_N, 0, 1),
                       atol=1e-9)
    tail, head = shapes.arrows[0]
    assert math.isclose((head[2] - tail[2]) / markers.ARROW_M_PER_N, record.contact_force[-1],
                        rel_tol=1e-12)
    assert math.isclose(tail[0], record.wheel_position[-1], rel_tol=1e-12)
    assert math.isclose(tail[2], EXAGGERATION * record.rail_displacement_at_contact[-1],
                        abs_tol=EXAGGERATION * 1e-6)    # the rail interpolated between nodes


def test_the_wheel_outline_has_its_flat_where_the_record_says():
    p = schema.resolve({})
    model, snap, shapes, record, _ = _after({}, 200)
    beta = float(record.flat_angle[-1])
    outline = shapes.outlines[0]
    centre = np.array([record.wheel_position[-1], 0.0,
                       model.nominal_radius + EXAGGERATION * snap.wheel_q[0]])
    offsets = outline[:-1] - centre
    radius = np.hypot(offsets[:, 0], offsets[:, 2])
    direction = np.arctan2(offsets[:, 0], -offsets[:, 2])     # from straight down, forwards
    # At the flat's centre the wheel is the chord's distance R0 - depth from
    # its centre (model/wheel.py's exact depth), opposite it R0; the nearest
    # outline point is within half a point's 0.5 degree, 5 um on the chord.
    radius_r0 = p['wheel_radius_m']
    depth = wheel.flat_depth(1e-3 * p['flat_length_mm'], radius_r0)
    at_flat = np.argmin(np.abs(np.angle(np.exp(1j * (direction - beta)))))
    opposite = np.argmin(np.abs(np.angle(np.exp(1j * (direction - beta - math.pi)))))
    assert abs(radius[at_flat] - (radius_r0 - depth)) < 1e-5
    assert abs(radius[opposite] - radius_r0) < 1e-5
    assert np.array_equal(outline[0], outline[-1])            # closed


def test_the_serialised_markers_are_the_marker_array():
    # MarkerBytes refills one template's bytes; deserialised, they are the
    # MarkerArray that marker_array builds, field for field, for the first
    # geometry and for a later one (other values, other stamp, the same sizes)
    # of the wagon (four wheels), and a new template follows a change of sizes.
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    def same(raw, shapes, stamp):
        expected = serialize_message(markers.marker_array(shapes, stamp, 'track'))
        return deserialize_message(raw, MarkerArray) == deserialize_message(expected,
                                                                            MarkerArray)
    sim = Simulation(schema.resolve({'vehicle_model': 'wagon'}))
    passage = sim.start_passage()
    passage.advance(50)
    packer = markers.MarkerBytes('track')
    first = markers.shapes(sim.model, markers.passage_snapshot(passage, 0), EXAGGERATION)
    assert same(packer.pack(first, 1_234_567_890_123), first, 1_234_567_890_123)
    passage.advance(300)
    later = markers.shapes(sim.model, markers.passage_snapshot(passage, 7), 3 * EXAGGERATION)
    raw = packer.pack(later, 9_876_543_210)
    assert same(raw, later, 9_876_543_210)
    assert not same(raw, first, 9_876_543_210)          # the values did change
    _, _, quarter, _, _ = _after({}, 40)
    assert same(packer.pack(quarter, 5), quarter, 5)     # one wheel: a new layout

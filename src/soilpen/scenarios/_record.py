"""The per-cycle record of a run with a rigid head: its forces, the face's means, the contact
nodes and the edge force, the wall forces and the soil's energies, in one compiled call.

The reversed experiment and the penetration by inertia record these every cycle. After the
stage kernels every call into Python and numba finds its code and data out of cache (live,
10-40 us a call where the same call in a loop takes 1-4), so one call composes the compiled
helpers of each quantity (docs/solver.md, "Around the kernels").
"""

from __future__ import annotations

import math

import numba
import numpy as np

from soilpen.solver.contact import RigidHeadContact, _axial_sums, _edge_axial_force
from soilpen.solver.kernels import energies, sums_at
from soilpen.solver.stepper import Solver


@numba.njit(cache=True, error_model="numpy")
def face_means(active, node_r, candidates, p, normal_force, n_z):
    """The face means of :meth:`soilpen.scenarios.reversed.ReversedRun.face_pressure`:
    the mean pressure [Pa] of the top-row cells whose two surface nodes are in contact (top-row
    cell k has surface nodes k and k + 1, the candidates k and k + 1), weighted by the projected
    ring area of their top edge, and the normal contact force over the disk out to the
    outermost node in contact [Pa]; (0, 0) without contact."""
    n = candidates.shape[0]
    area = 0.0
    p_sum = 0.0
    normal = 0.0
    r_max = 0.0
    any_active = False
    for k in range(n):
        if active[k] == 0:
            continue
        any_active = True
        r_k = node_r[candidates[k]]
        r_max = max(r_max, r_k)
        normal += normal_force[k] * n_z[k]
        if k + 1 < n and active[k + 1] != 0:
            r_next = node_r[candidates[k + 1]]
            ring = np.pi * abs(r_next * r_next - r_k * r_k)
            area += ring
            p_sum += p[k] * ring
    if not any_active or not area > 0.0:
        return 0.0, 0.0
    contact_area = np.pi * r_max * r_max
    normal *= 2.0 * np.pi
    return p_sum / area, (normal / contact_area if contact_area > 0.0 else 0.0)


@numba.njit(cache=True, error_model="numpy")
def _record_sums(active, node_r, candidates, p, normal_force, n_z, friction_z, force_r, force_z,
                 side_nodes, bottom_nodes, mass, u_r, u_z, e_int, w_plastic):
    """:func:`contact_record_values` before the scale of the full circumference: the
    compiled helpers of each quantity (the contact's sums and edge force, the face means, the
    wall sums, the energies) called in one compiled function."""
    normal, friction = _axial_sums(normal_force, n_z, friction_z)
    p_face, sn_face = face_means(active, node_r, candidates, p, normal_force, n_z)
    side_r, _ = sums_at(force_r, force_z, side_nodes)
    _, bottom_z = sums_at(force_r, force_z, bottom_nodes)
    ke, ie, _ = energies(mass, u_r, u_z, e_int, w_plastic)
    n_on = 0
    for k in range(active.shape[0]):
        n_on += active[k] != 0
    edge = _edge_axial_force(active, normal_force, n_z, friction_z)
    return normal, friction, p_face, sn_face, side_r, bottom_z, ke, ie, n_on, edge


#: The history columns :func:`contact_record_values` gives, in its order.
RECORDED = ("force_N", "normal_force_N", "friction_force_N", "face_pressure_Pa",
            "face_normal_stress_Pa", "contact_nodes", "edge_force_N", "side_wall_force_N",
            "bottom_wall_force_N", "kinetic_J", "internal_J", "boundary_work_J")


def contact_record_values(contact: RigidHeadContact, solver: Solver, side_nodes: np.ndarray,
                          bottom_nodes: np.ndarray) -> tuple[float, ...]:
    """The state's entries of a history row, :data:`RECORDED` (names and order), after the
    last accepted cycle: the same values, to the bit, as ``contact.forces_N()``, the face
    means, ``np.count_nonzero(contact.active)``, ``contact.edge_force_N()``, the wall forces
    (``-solver.total_force``) and ``solver.energies()`` (tests/test_reversed.py).
    ``side_nodes`` and ``bottom_nodes``: contiguous int64 arrays."""
    c = contact
    s = solver
    st = s.cells
    normal, friction, p_face, sn_face, side_r, bottom_z, ke, ie, n_on, edge = _record_sums(
        c.active, s.nodes.r, c.candidates, st.p, c.normal_force, c._n_z, c.friction_z,
        s.nodes.force_r, s.nodes.force_z, side_nodes, bottom_nodes, s.mass, st.u_r, st.u_z,
        st.e_int, st.w_plastic)
    # the same products as RigidHeadContact.forces_N, Solver.total_force and Solver.energies
    scale = 2.0 * math.pi if s.axisymmetric else 1.0
    return (scale * (normal + friction), scale * normal, scale * friction, p_face, sn_face,
            float(n_on), scale * edge, -(scale * side_r), -(scale * bottom_z), scale * ke,
            scale * ie, scale * s.boundary_work_J)

"""Contact of a rigid head with the soil mesh, applied inside the nodal solver.

Paper, section 2: "on the projectile head in contact with the soil medium, nonpenetration
conditions along the normal and frictional sliding in the tangential direction were imposed";
the free surfaces of soil and projectile carry no traction. For a rigid body the contact is a
moving rigid wall (the hydrocode slide line of Wilkins and Hallquist-Goudreau-Benson, which
handles pressures far above the yield stress), done node by node:

* a candidate node (one of the soil surface facing the head) whose free velocity ``M_p^-1 b_p``
  would carry it into the head during the stage is constrained: its normal velocity is set so
  that it lands exactly on the surface, ``U.n = V_head.n - gap / dt`` (the gap-closing form: it
  gives first contact, sliding on a curved surface and re-contact without any penetration);
* tangentially, Coulomb friction: the node sticks to the head when it presses on the head and
  the tangential force needed is at most ``mu N``; otherwise it slides with the tangential
  force ``mu N`` opposing the slip. Optionally regularised (``friction_regularization_m_s`` =
  v_e > 0): below a slip speed v_e the friction force is ``mu N |slip| / v_e``, so a node
  that Coulomb's law would stick creeps at a slip speed in proportion to the force it needs
  (docs/solver.md, "Rigid head contact": node by node, exact Coulomb friction makes an
  odd-even mode of the flat face's pressure where the face is at the friction limit);
* the node is released (free, zero contact force) when the normal force of the constrained
  solution would be tensile.

The contact force on each node comes out of the node's 2x2 system, ``F = M_p U_p - b_p``: the
force on the head is the sum of these contact tractions (not a difference of momenta), split
into its normal and friction parts.

Body of finite mass (penetration by inertia, paper section 2, Fig. 8): with ``mass_kg`` set the
head is a free rigid body, ``m dV/dt = -F`` (F the axial contact force, positive resisting),
integrated in step with the solver's midpoint cycle so that the body and the soil exchange
energy consistently:

* predictor (the first ``apply`` after ``prepare``, stage dt/2): the head moves at ``V^n``;
  its contact forces give ``F^n``;
* corrector (the second ``apply``, stage dt): the head moves at
  ``V^{n+1/2} = V^n - (dt/2) F^n / m``; its contact forces give ``F^{n+1/2}``;
* after the accepted cycle the owner calls :meth:`RigidHeadContact.advance_body`:
  ``V^{n+1} = V^n - dt F^{n+1/2} / m`` and ``tip += dt V^{n+1/2}``.

The soil nodes in contact move at ``V^{n+1/2}`` during the corrector, the very velocity the
body moves at, and the force they feel is ``F^{n+1/2}``: the work of the head on the soil over
the cycle is ``dt F^{n+1/2} V^{n+1/2}`` and the kinetic energy the body loses is
``dt F^{n+1/2} (V^n + V^{n+1}) / 2``; they differ by ``dt^2 F^{n+1/2} (F^{n+1/2} - F^n) / (2m)``,
second order per cycle.

The solver's one-step cycle (``time_integration = "hancock"``) solves the nodes once, at
t^{n+1/2}: :meth:`RigidHeadContact.anticipate` then marks the cycle as one stage, the head
moves at ``V^{n+1/2} = V^n - (dt/2) F^{n-1/2} / m`` with the force of the last accepted cycle
(0 before the first: the leapfrog's lagged force, the one force this cycle has before its
solve), the single ``apply`` gives ``F^{n+1/2}``, and :meth:`advance_body` is the same update.
Work and kinetic energy then differ by ``dt^2 F^{n+1/2} (F^{n+1/2} - F^{n-1/2}) / (2m)``,
second order per cycle as well.

With ``mass_kg = None`` (the default) the head moves at the prescribed ``velocity_m_s`` in
every stage: the reversed experiment, unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

from soilpen.errors import ConfigError, SimulationError
from soilpen.heads import Head


@numba.njit(cache=True, error_model="numpy")
def _axial_sums(normal_force, n_z, friction_z):
    """Axial components of the candidates' normal and friction forces, summed (per radian):
    one compiled pass, since a body of finite mass asks for them in every stage."""
    normal = 0.0
    friction = 0.0
    for k in range(normal_force.shape[0]):
        normal += normal_force[k] * n_z[k]
        friction += friction_z[k]
    return normal, friction


@numba.njit(cache=True, error_model="numpy")
def _edge_axial_force(active, normal_force, n_z, friction_z):
    """Axial force of the last candidate in contact (per radian), 0 without contact: for
    :meth:`RigidHeadContact.edge_force_N`, recorded every cycle (``np.flatnonzero`` cost
    20 us a cycle there)."""
    for k in range(active.shape[0] - 1, -1, -1):
        if active[k] != 0:
            return normal_force[k] * n_z[k] + friction_z[k]
    return 0.0


@numba.njit(cache=True, error_model="numpy")
def _to_head_frame(node_r, node_z, candidates, tip_z, r, z):
    """The candidates' positions in the head's frame (tip at 0, body along +z), into ``r``
    and ``z``: one compiled pass for the gathers and the shift of every cycle."""
    for k in range(candidates.shape[0]):
        nd = candidates[k]
        r[k] = node_r[nd]
        z[k] = tip_z - node_z[nd]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _constrained(v_req, ut, nr, nz, mrr, mrz, mzz, br, bz):
    """(u_r, u_z, F_r, F_z, N, T) of a node in contact: its velocity with the normal part
    ``v_req`` and the tangential part ``ut`` along t = (-n_z, n_r), and its force
    ``F = M U - b`` with the normal and tangential parts N = F.n, T = F.t."""
    tr = -nz
    tz = nr
    ur = v_req * nr + ut * tr
    uz = v_req * nz + ut * tz
    fr = mrr * ur + mrz * uz - br
    fz = mrz * ur + mzz * uz - bz
    return ur, uz, fr, fz, fr * nr + fz * nz, fr * tr + fz * tz


@numba.njit(cache=True, error_model="numpy")
def contact_solve(nodes, on_axis, m_rr, m_rz, m_zz, b_r, b_z, gap, n_r, n_z, v_r, v_z, dt, mu,
                  creep_m_s, vel_r, vel_z, force_r, force_z, active, normal_force, friction_r,
                  friction_z):
    """Apply the rigid-head contact to the candidate ``nodes`` (after the boundary solve).

    Parameters
    ----------
    nodes : int array
        Candidate node indices; ``on_axis[k]`` marks a node on the symmetry axis (u_r = 0).
    m_rr, m_rz, m_zz, b_r, b_z : arrays over all nodes
        The nodal systems ``M_p U_p = b_p``.
    gap, n_r, n_z : arrays over the candidates
        Signed distance from the node to the head surface [m] (negative inside) and the
        outward unit normal of the head at the closest point, at the start of the stage.
    v_r, v_z : float
        Head velocity [m/s]. dt : stage length [s]. mu : Coulomb friction coefficient.
    creep_m_s : float
        Slip speed v_e [m/s] of the regularised law (module docstring); 0: exact Coulomb.
    vel_*, force_* : arrays over all nodes (in/out)
        Node velocities and boundary forces from the boundary solve; overwritten at
        candidates that are in contact (force = the head's force on the node, per radian).
    active, normal_force, friction_r, friction_z : arrays over the candidates (out)
        Contact flag, normal force N >= 0 along n and the friction force vector [N per radian].
    """
    for k in range(nodes.shape[0]):
        p = nodes[k]
        active[k] = 0
        normal_force[k] = 0.0
        friction_r[k] = 0.0
        friction_z[k] = 0.0
        nr = n_r[k]
        nz = n_z[k]
        mrr = m_rr[p]
        mrz = m_rz[p]
        mzz = m_zz[p]
        br = b_r[p]
        bz = b_z[p]
        # the node's own (pre-contact) velocity: free, or constrained by the axis
        ur0 = vel_r[p]
        uz0 = vel_z[p]
        v_req = v_r * nr + v_z * nz - gap[k] / dt
        if ur0 * nr + uz0 * nz >= v_req:
            continue  # moves away from the head, or not far enough to reach it
        if on_axis[k]:
            # one degree of freedom: u_z; contact along the axis
            if abs(nz) < 1e-12:
                continue
            ur = 0.0
            uz = v_req / nz
            fn_r = mrr * ur + mrz * uz - br
            fn_z = mrz * ur + mzz * uz - bz
            n_force = fn_z * nz  # the axis takes the r part
            if n_force < 0.0:
                continue
            vel_r[p] = ur
            vel_z[p] = uz
            force_r[p] = fn_r
            force_z[p] = fn_z
            active[k] = 1
            normal_force[k] = n_force
            continue
        tr = -nz
        tz = nr
        # normal velocity imposed; stick: tangential velocity of the head
        vt_head = v_r * tr + v_z * tz
        ur, uz, fr, fz, n_force, t_force = _constrained(v_req, vt_head, nr, nz, mrr, mrz, mzz,
                                                        br, bz)
        creeps = False
        if creep_m_s > 0.0 and mu > 0.0 and n_force > 0.0:
            # regularised law, its linear branch: t.(M U - b) = -mu N0 (u_t - v_t) / v_e with
            # N0 the stuck solution's normal force, so u_t - v_t = -T_stuck / (m_tt + k),
            # k = mu N0 / v_e; valid while the slip is below v_e, i.e. while the force needed
            # stuck is below mu N0 + v_e m_tt (continuous with the Coulomb slide beyond)
            mtt = tr * (mrr * tr + mrz * tz) + tz * (mrz * tr + mzz * tz)
            k_creep = mu * n_force / creep_m_s
            ut = vt_head - t_force / (mtt + k_creep)
            if abs(ut - vt_head) < creep_m_s:
                creeps = True
                ur, uz, fr, fz, n_force, t_force = _constrained(v_req, ut, nr, nz, mrr, mrz,
                                                                mzz, br, bz)
                if n_force < 0.0:
                    continue  # creeping it would pull on the head: released
        # stuck only if the soil presses on the head and friction can hold it; otherwise it
        # slides (and is released below if even sliding it would pull on the head)
        if not creeps and (n_force < 0.0 or abs(t_force) > mu * n_force):
            # slide: tangential force -s mu N opposes the slip, s = sign of the relative
            # tangential velocity, taken from the frictionless solution
            mnn = nr * (mrr * nr + mrz * nz) + nz * (mrz * nr + mzz * nz)
            mnt = nr * (mrr * tr + mrz * tz) + nz * (mrz * tr + mzz * tz)
            mtt = tr * (mrr * tr + mrz * tz) + tz * (mrz * tr + mzz * tz)
            bn = br * nr + bz * nz
            bt = br * tr + bz * tz
            ut0 = (bt - mnt * v_req) / mtt  # frictionless: t.(M U - b) = 0
            s = 1.0 if ut0 > vt_head else -1.0
            den = mtt + s * mu * mnt
            ut = (bt - mnt * v_req - s * mu * (mnn * v_req - bn)) / den if den > 0.0 else ut0
            # never slide past the stick velocity (friction cannot reverse the slip)
            stuck = (ut - vt_head) * s < 0.0
            if stuck:
                ut = vt_head
            ur, uz, fr, fz, n_force, t_force = _constrained(v_req, ut, nr, nz, mrr, mrz, mzz,
                                                            br, bz)
            if n_force < 0.0:
                continue
            if not stuck:
                # sliding: the tangential force is the Coulomb force -s mu N (the residual of
                # the 2x2 system equals it up to round-off; mu = 0 must give exactly 0)
                t_force = -s * mu * n_force
                fr = n_force * nr + t_force * tr
                fz = n_force * nz + t_force * tz
        vel_r[p] = ur
        vel_z[p] = uz
        force_r[p] = fr
        force_z[p] = fz
        active[k] = 1
        normal_force[k] = n_force
        friction_r[k] = t_force * tr
        friction_z[k] = t_force * tz


@numba.njit(cache=True, error_model="numpy")
def contact_anticipate(nodes, on_axis, gap, n_r, n_z, v_r, v_z, dt, vel_r, vel_z):
    """Give the candidates that would reach the head within ``dt`` at their velocities
    ``vel_*`` the normal velocity the contact will impose on them (``U.n = V_head.n - gap /
    dt``, :func:`contact_solve`) and the head's tangential velocity (in place; an axis node
    keeps u_r = 0). The one-step cycle judges its impedances and extrapolates its half-step
    nodes with these velocities, so that a node's first contact meets the soil's shock
    impedance rather than its unloading one (soilpen.solver.hancock)."""
    for k in range(nodes.shape[0]):
        p = nodes[k]
        nr = n_r[k]
        nz = n_z[k]
        v_req = v_r * nr + v_z * nz - gap[k] / dt
        un = vel_r[p] * nr + vel_z[p] * nz
        if un >= v_req:
            continue
        if on_axis[k]:
            if abs(nz) >= 1e-12:
                vel_r[p] = 0.0
                vel_z[p] = v_req / nz
            continue
        # tangentially the head's velocity (as if stuck): the tangential jump the cells see
        # is then that of the contact, and their shear impedance is limited by the yield
        # stress (kernels._edge_shear_impedance) instead of the elastic one
        tr = -nz
        tz = nr
        vt = v_r * tr + v_z * tz
        vel_r[p] = v_req * nr + vt * tr
        vel_z[p] = v_req * nz + vt * tz


@dataclass
class RigidHeadContact:
    """A rigid head moving along the axis against the soil surface nodes ``candidates``.

    The head's frame (``soilpen.heads``): tip at the origin, body towards +z_head. In the soil
    frame the head moves towards +z: a soil point (r, z) is at ``z_head = tip_z - z``.

    Attributes
    ----------
    head : Head
        Geometry.
    candidates : int array
        Soil nodes that may touch the head (the surface the head enters).
    on_axis : bool array
        Candidates on the symmetry axis.
    friction : float
        Coulomb coefficient (>= 0).
    friction_regularization_m_s : float
        Slip speed [m/s] below which the friction force grows in proportion to the slip (the
        regularised law, module docstring), >= 0; 0: exact Coulomb friction.
    tip_z_m, velocity_m_s : float
        Tip position [m] and velocity [m/s] along +z at the start of the current cycle; the
        owner (scenario) updates them between cycles (constant velocity), or
        :meth:`advance_body` does (a body of finite mass).
    mass_kg : float or None
        Mass of the rigid body [kg], > 0: the head then moves by inertia (module docstring).
        None: the head moves at the prescribed ``velocity_m_s`` (reversed experiment).
    axisymmetric : bool
        Forces per radian are multiplied by 2 pi to give the force on the whole body (r-z);
        False for a planar grid (force per unit depth, and ``mass_kg`` per unit depth).
    """

    head: Head
    candidates: np.ndarray
    on_axis: np.ndarray
    friction: float
    friction_regularization_m_s: float = 0.0
    tip_z_m: float = 0.0
    velocity_m_s: float = 0.0
    velocity_at: Callable[[float], float] | None = None
    mass_kg: float | None = None
    axisymmetric: bool = True
    active: np.ndarray = field(init=False)
    normal_force: np.ndarray = field(init=False)
    friction_r: np.ndarray = field(init=False)
    friction_z: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.candidates = np.ascontiguousarray(self.candidates, dtype=np.int64)
        self.on_axis = np.ascontiguousarray(self.on_axis, dtype=np.bool_)
        n = self.candidates.size
        self.active = np.zeros(n, dtype=np.int8)
        self.normal_force = np.zeros(n)
        self.friction_r = np.zeros(n)
        self.friction_z = np.zeros(n)
        self._gap = np.zeros(n)
        self._n_r = np.zeros(n)
        self._n_z = np.zeros(n)
        # scratch of prepare(): the candidates' (r, z) in the head's frame, closest points
        self._query = tuple(np.zeros(n) for _ in range(4))
        v_e = self.friction_regularization_m_s
        if not (math.isfinite(v_e) and v_e >= 0.0):
            raise ConfigError(f"friction_regularization_m_s: must be finite and >= 0, got {v_e!r}")
        if self.mass_kg is not None and not (math.isfinite(self.mass_kg) and self.mass_kg > 0.0):
            raise ConfigError(f"mass_kg: must be finite and > 0, got {self.mass_kg!r}")
        # body of finite mass: stage counter of the current cycle try, the forces of the
        # predictor (F^n) and corrector (F^{n+1/2}) and the mid-cycle velocity V^{n+1/2}
        self._stage = 0
        self._force_predictor_N = 0.0
        self._force_corrector_N = 0.0
        self._velocity_half_m_s = self.velocity_m_s
        self._predictor_dt_s = 0.0
        self.head_work_J = 0.0
        # the one-step cycle (anticipate() since prepare()): one stage, the head at
        # V^n - (dt/2) F^{n-1/2} / m with the axial force of the last accepted cycle
        self._one_step = False
        self._force_last_N = 0.0

    def prepare(self, node_r: np.ndarray, node_z: np.ndarray) -> None:
        """Gaps and normals of the candidates at the start of the cycle (positions x^n, head
        at its position at t^n); used by both stages of the cycle."""
        r, z, q_r, q_z = self._query
        _to_head_frame(node_r, node_z, self.candidates, self.tip_z_m, r, z)
        self.head.closest_point_into(r, z, self._gap, q_r, q_z, self._n_r, self._n_z)
        np.negative(self._n_z, out=self._n_z)  # head frame z points against soil z
        # a new cycle (or a retry of a rejected one) starts with the predictor
        self._stage = 0
        self._one_step = False

    def stage_velocity_m_s(self, stage_dt: float) -> float:
        """Head velocity [m/s] for the next stage of length ``stage_dt`` [s].

        Prescribed velocity: ``velocity_m_s`` in both stages. Body of finite mass: ``V^n`` in
        the predictor and ``V^{n+1/2} = V^n - dt_p F^n / m`` in the corrector, with ``dt_p``
        the predictor's stage length (dt/2) and ``F^n`` its axial force; in the one-step
        cycle's single stage (``stage_dt`` = dt), ``V^n - (dt/2) F^{n-1/2} / m``.
        """
        if self.mass_kg is None:
            return self.velocity_m_s
        if self._one_step:
            return self.velocity_m_s - 0.5 * stage_dt * self._force_last_N / self.mass_kg
        if self._stage == 0:
            return self.velocity_m_s
        return (self.velocity_m_s
                - self._predictor_dt_s * self._force_predictor_N / self.mass_kg)

    def anticipate(self, stage_dt: float, vel: tuple[np.ndarray, ...]) -> None:
        """Give the candidates that would reach the head within ``stage_dt`` the normal
        velocity the contact will impose and the head's tangential velocity
        (:func:`contact_anticipate`; in place, on an estimate of the node velocities). After
        :meth:`prepare`; the one-step cycle's call, which makes the cycle one stage (a body of
        finite mass: module docstring)."""
        self._one_step = True
        contact_anticipate(self.candidates, self.on_axis, self._gap, self._n_r, self._n_z, 0.0,
                           self.stage_velocity_m_s(stage_dt), stage_dt, vel[0], vel[1])

    def apply(self, stage_dt: float, msys: list[np.ndarray], vel: tuple[np.ndarray, ...],
              force: tuple[np.ndarray, ...]) -> None:
        """Constrain the candidates for one stage of length ``stage_dt``."""
        if self.mass_kg is not None and self._stage > (0 if self._one_step else 1):
            raise SimulationError("rigid-head contact: more stages after prepare() than the "
                                  "cycle has (two, or one after anticipate())")
        v_head = self.stage_velocity_m_s(stage_dt)
        m_rr, m_rz, m_zz, b_r, b_z = msys
        contact_solve(self.candidates, self.on_axis, m_rr, m_rz, m_zz, b_r, b_z, self._gap,
                      self._n_r, self._n_z, 0.0, v_head, stage_dt, self.friction,
                      self.friction_regularization_m_s, vel[0], vel[1], force[0], force[1],
                      self.active, self.normal_force, self.friction_r, self.friction_z)
        if self.mass_kg is None:
            return
        f_axial = self.forces_N(self.axisymmetric)["force_N"]
        if self._one_step:
            self._force_corrector_N = f_axial
            self._velocity_half_m_s = v_head
            self._stage = 2  # the cycle's one stage is its corrector: advance_body may follow
            return
        if self._stage == 0:
            self._force_predictor_N = f_axial
            self._predictor_dt_s = stage_dt
        else:
            self._force_corrector_N = f_axial
            self._velocity_half_m_s = v_head
        self._stage += 1

    def advance_body(self, dt: float) -> tuple[float, float]:
        """Move the body over the accepted cycle of length ``dt`` [s] (finite mass only).

        ``V^{n+1} = V^n - dt F^{n+1/2} / m`` and ``tip += dt V^{n+1/2}``; the work of the head
        on the soil along its own path, ``dt F^{n+1/2} V^{n+1/2}``, is added to
        ``head_work_J``. Call it once after every accepted ``Solver.step``.

        Returns
        -------
        (velocity_m_s, tip_z_m) : tuple of float
            The new velocity V^{n+1} [m/s] and tip position [m].
        """
        if self.mass_kg is None:
            raise SimulationError("advance_body: the head has no mass (prescribed velocity)")
        if self._stage != 2:
            raise SimulationError(f"advance_body: expected a whole cycle since prepare() (the "
                                  f"predictor and the corrector, or the one-step cycle's stage), "
                                  f"got {self._stage} stage(s)")
        f_half = self._force_corrector_N
        v_half = self._velocity_half_m_s
        self.head_work_J += dt * f_half * v_half
        self.tip_z_m += dt * v_half
        self.velocity_m_s -= dt * f_half / self.mass_kg
        self._force_last_N = f_half
        self._stage = 0
        return self.velocity_m_s, self.tip_z_m

    def edge_force_N(self, axisymmetric: bool = True) -> float:
        """Axial force [N] on the last candidate in contact counted from the axis (the
        candidates run along the surface from the axis outwards), from the last stage applied.

        On a flat head this node, next to the edge, also carries the stress of the soil cell
        that the flow wraps round the edge (docs/reversed.md, "Why the flat head's force
        rises"): its share of the force is the measure of that grid effect. 0 without contact.
        """
        scale = 2.0 * math.pi if axisymmetric else 1.0
        return scale * _edge_axial_force(self.active, self.normal_force, self._n_z,
                                         self.friction_z)

    def contact_pressure_Pa(self, node_r: np.ndarray,
                            node_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r [m], contact pressure [Pa]) of the candidates in contact, in their order along
        the surface (from the axis outwards), from the last stage applied.

        The pressure of a node is its normal force over its share of the surface as the
        solver's corner vectors weight it, ``sum_q |x_q - x_k| (2 r_k + r_q) / 6`` over its
        neighbours q in contact along the surface (kernels._corner_terms' half-edges), so that
        a uniform pressure gives the same value on every node, the axis node included. A
        diagnostic of the pressure's profile (benchmarks/face_pressure_mode.py); the force on
        the head is :meth:`forces_N`."""
        k = np.flatnonzero(self.active)
        nodes = self.candidates[k]
        r, z = node_r[nodes], node_z[nodes]
        if k.size < 2:
            return r, np.full(k.size, np.nan)
        length = np.hypot(np.diff(r), np.diff(z))
        length[np.diff(k) != 1] = 0.0  # not neighbours along the surface
        share = np.zeros(k.size)
        share[1:] += length * (2.0 * r[1:] + r[:-1]) / 6.0
        share[:-1] += length * (2.0 * r[:-1] + r[1:]) / 6.0
        with np.errstate(divide="ignore", invalid="ignore"):
            pressure = np.where(share > 0.0, self.normal_force[k] / share, np.nan)
        return r, pressure

    def forces_N(self, axisymmetric: bool = True) -> dict[str, float]:
        """Axial force of the soil on the head [N] (positive: resisting the motion), and its
        normal and friction parts, from the last stage applied."""
        scale = 2.0 * math.pi if axisymmetric else 1.0
        normal_z, friction_z = _axial_sums(self.normal_force, self._n_z, self.friction_z)
        return {"force_N": scale * (normal_z + friction_z),
                "normal_force_N": scale * normal_z,
                "friction_force_N": scale * friction_z}

"""Time stepping of the Lagrangian Godunov scheme: the Python layer around the kernels.

One cycle is a midpoint predictor-corrector (second order in time):

1. predictor: fluxes (node velocities, corner forces) from the state at t^n, advance by dt/2;
2. corrector: fluxes from the half-step state, advance the state at t^n by the full dt.

The state at t^n is never overwritten before a cycle is accepted: a cycle that inverts a cell
or produces a non-finite value is rejected and retried with half the time step (as Laghos and
PyClaw do); after ``max_retries`` rejections the run stops with a
:class:`soilpen.errors.MeshFailureError` that names the cell, its position and the time, and the
solver keeps the last good state for output.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numba
import numpy as np

from soilpen.errors import ConfigError, MeshFailureError
from soilpen.soil.kernels import initial_state
from soilpen.solver import hancock
from soilpen.solver import kernels as kern
from soilpen.solver import rezone as rez
from soilpen.solver.mesh import BC_FIXED, BC_FREE, BC_SLIP, StructuredGrid

CFL_MAX = 0.6
"""Largest Courant number accepted: the scheme (nodal solver, midpoint predictor-corrector) is
unstable above about 0.7 on square cells (found by the verification tests: at 0.8 the kinetic
energy grows without bound while the total still balances)."""

#: Grids with fewer cells run the serial kernels whatever the number of numba threads. Each
#: parallel loop hands its rows to the threading layer's workers, and a cycle has six such
#: loops (kernels.nodal_fluxes and kernels.advance_cells cut the rows into one block per
#: thread). On the workqueue layer a hand-off costs 60-75 us on the 2-core AMD EPYC; whole
#: reversed runs (flat head, 335 m/s, to H/d = 1.5, one against two threads): 5 000 cells
#: 8.6 s against 10.6 s; 9 800 cells 34.0 against 30.8 s; 20 000 cells 130 against 96 s: hence
#: 10 000. On passive OpenMP (the default layer, kernels module) a hand-off costs 11 us, and
#: two threads are ahead from about 5 000 cells (ns per cell and cycle, best of 4 rounds,
#: serial against parallel: 9 248 cells, the graded m = 20 grid, 289-309 against 156-181;
#: 5 000 cells 292-306 against 264-309). Read from numba's configured layer at import.
PARALLEL_MIN_CELLS = 10_000 if numba.config.THREADING_LAYER == "workqueue" else 5_000


#: The time integrations of a cycle (``Numerics.time_integration``).
TIME_INTEGRATIONS = ("midpoint", "hancock")


@dataclass(frozen=True)
class Numerics:
    """Numerical options of the solver.

    Attributes
    ----------
    cfl : float
        Courant number on the longitudinal wave speed and the smallest cell size, in
        (0, CFL_MAX].
    second_order : bool
        Limited linear reconstruction of velocity and stress (True) or first-order Godunov.
    max_volume_change : float
        Largest relative change of a cell volume in one cycle (a second time-step bound).
    max_retries : int
        Rejected cycles (each halving dt) before the run stops with MeshFailureError.
    dt_growth : float
        Largest ratio of one time step to the previous one.
    rezone_every : int
        Rezone and remap (ALE, :mod:`soilpen.solver.rezone`) after every this many accepted
        cycles; 0 (default): a pure Lagrangian grid.
    rezone_weight : float
        Fraction of the way to the smoothed (Winslow) position a node moves in one rezone,
        in (0, 1].
    rezone_max_move : float
        Largest move of a node in one rezone, as a fraction of its shortest edge, in (0, 0.5].
    rezone_size_ratio : float
        Only the cells whose size (shortest edge or height) fell below this fraction of their
        initial size are rezoned, with the ring of cells around them; elsewhere the grid stays
        Lagrangian. ``math.inf``: every cell.
    rezone_sweeps : int
        Jacobi sweeps of the smoother per rezone (each carries the smoothing one cell further).
    time_integration : str
        ``"midpoint"`` (default): the predictor-corrector cycle, two node solves a cycle.
        ``"hancock"``: the one-step cycle, whose half-step state comes from each cell's own
        slopes (:mod:`soilpen.solver.hancock`, MUSCL-Hancock) and which solves the nodes once.
        A head of finite mass then moves at ``V^n - (dt/2) F^{n-1/2} / m`` during the one
        solve (:mod:`soilpen.solver.contact`).
    """

    cfl: float = 0.4
    second_order: bool = True
    max_volume_change: float = 0.1
    max_retries: int = 6
    dt_growth: float = 1.1
    rezone_every: int = 0
    rezone_weight: float = 1.0
    rezone_max_move: float = 0.25
    rezone_size_ratio: float = 0.5
    rezone_sweeps: int = 30
    time_integration: str = "midpoint"

    def __post_init__(self) -> None:
        if self.time_integration not in TIME_INTEGRATIONS:
            raise ConfigError(f"numerics.time_integration: must be one of "
                              f"{', '.join(TIME_INTEGRATIONS)}, got {self.time_integration!r}")
        if not (0.0 < self.cfl <= CFL_MAX):
            raise ConfigError(f"numerics.cfl: must be in (0, {CFL_MAX}], got {self.cfl}")
        if not (0.0 < self.max_volume_change < 1.0):
            raise ConfigError("numerics.max_volume_change: must be in (0, 1), got "
                              f"{self.max_volume_change}")
        if self.max_retries < 0:
            raise ConfigError(f"numerics.max_retries: must be >= 0, got {self.max_retries}")
        if not self.dt_growth >= 1.0:
            raise ConfigError(f"numerics.dt_growth: must be >= 1, got {self.dt_growth}")
        if self.rezone_every < 0:
            raise ConfigError(f"numerics.rezone_every: must be >= 0, got {self.rezone_every}")
        if not (0.0 < self.rezone_weight <= 1.0):
            raise ConfigError(f"numerics.rezone_weight: must be in (0, 1], got "
                              f"{self.rezone_weight}")
        if self.rezone_sweeps < 1:
            raise ConfigError(f"numerics.rezone_sweeps: must be >= 1, got {self.rezone_sweeps}")
        if not self.rezone_size_ratio > 0.0:
            raise ConfigError(f"numerics.rezone_size_ratio: must be > 0, got "
                              f"{self.rezone_size_ratio}")
        if not (0.0 < self.rezone_max_move <= 0.5):
            raise ConfigError(f"numerics.rezone_max_move: must be in (0, 0.5], got "
                              f"{self.rezone_max_move}")


_CELL_FIELDS = ("u_r", "u_z", "s_rr", "s_zz", "s_rz", "rho", "rho_star", "e_int", "w_plastic",
                "p", "z_long", "z_shear", "c_long", "shear_strength")


@dataclass
class CellState:
    """Per-cell state (structure of arrays, one entry per cell).

    u_r, u_z : cell velocity [m/s]; s_rr, s_zz, s_rz : stress deviator [Pa] (s_tt = -(s_rr + s_zz));
    rho, rho_star : density and maximum density reached in loading [kg/m^3];
    e_int : specific internal energy [J/kg] (bookkeeping: stored plus dissipated);
    w_plastic : plastic work done in the cell [J per radian];
    p : pressure [Pa]; z_long, z_shear : impedances [kg/(m^2 s)]; c_long : wave speed [m/s];
    shear_strength : yield stress in shear sigma_y(p) / sqrt(3) [Pa] (it limits the shear
    impedance of the nodal solver; kept per cell so that the corner loop calls no soil function).
    """

    u_r: np.ndarray
    u_z: np.ndarray
    s_rr: np.ndarray
    s_zz: np.ndarray
    s_rz: np.ndarray
    rho: np.ndarray
    rho_star: np.ndarray
    e_int: np.ndarray
    w_plastic: np.ndarray
    p: np.ndarray
    z_long: np.ndarray
    z_shear: np.ndarray
    c_long: np.ndarray
    shear_strength: np.ndarray

    @classmethod
    def empty(cls, n: int) -> CellState:
        return cls(**{name: np.zeros(n) for name in _CELL_FIELDS})

    def copy_from(self, other: CellState) -> None:
        for name in _CELL_FIELDS:
            getattr(self, name)[:] = getattr(other, name)


@dataclass
class NodeState:
    """Node positions [m] and the node velocities of the last accepted cycle [m/s]."""

    r: np.ndarray
    z: np.ndarray
    vel_r: np.ndarray
    vel_z: np.ndarray
    force_r: np.ndarray
    force_z: np.ndarray

    @classmethod
    def from_grid(cls, grid: StructuredGrid) -> NodeState:
        n = grid.n_nodes
        return cls(r=grid.node_r_m.copy(), z=grid.node_z_m.copy(), vel_r=np.zeros(n),
                   vel_z=np.zeros(n), force_r=np.zeros(n), force_z=np.zeros(n))


@dataclass
class Geometry:
    area: np.ndarray
    volume: np.ndarray
    centre_r: np.ndarray
    centre_z: np.ndarray
    size: np.ndarray

    @classmethod
    def empty(cls, n: int) -> Geometry:
        return cls(*(np.zeros(n) for _ in range(5)))


@dataclass
class Boundary:
    """Boundary conditions of the nodes, applied inside the nodal solver.

    kind : BC_FREE, BC_SLIP (normal velocity prescribed) or BC_FIXED (velocity prescribed);
    n_r, n_z : unit normal of a slip condition; u_r, u_z : prescribed velocity [m/s].
    """

    kind: np.ndarray
    n_r: np.ndarray
    n_z: np.ndarray
    u_r: np.ndarray
    u_z: np.ndarray

    @classmethod
    def free(cls, n_nodes: int) -> Boundary:
        return cls(kind=np.full(n_nodes, BC_FREE, dtype=np.int8), n_r=np.zeros(n_nodes),
                   n_z=np.zeros(n_nodes), u_r=np.zeros(n_nodes), u_z=np.zeros(n_nodes))

    def slip(self, nodes: np.ndarray, normal: tuple[float, float],
             normal_velocity_m_s: float = 0.0) -> None:
        """Prescribe the normal velocity on ``nodes``; a node already constrained along another
        direction becomes fixed (a corner: e.g. the axis meets a wall)."""
        nr, nz = normal
        norm = math.hypot(nr, nz)
        nr, nz = nr / norm, nz / norm
        for nd in np.asarray(nodes, dtype=np.int64):
            if self.kind[nd] == BC_FREE:
                self.kind[nd] = BC_SLIP
                self.n_r[nd], self.n_z[nd] = nr, nz
                self.u_r[nd], self.u_z[nd] = normal_velocity_m_s * nr, normal_velocity_m_s * nz
            elif self.kind[nd] == BC_SLIP:
                # two slip conditions: solve for the velocity meeting both normal components
                n1r, n1z = self.n_r[nd], self.n_z[nd]
                v1 = self.u_r[nd] * n1r + self.u_z[nd] * n1z
                det = n1r * nz - n1z * nr
                if abs(det) < 1e-12:  # parallel: the newer condition wins
                    self.u_r[nd], self.u_z[nd] = normal_velocity_m_s * nr, normal_velocity_m_s * nz
                    continue
                v2 = normal_velocity_m_s
                self.kind[nd] = BC_FIXED
                self.u_r[nd] = (v1 * nz - v2 * n1z) / det
                self.u_z[nd] = (n1r * v2 - nr * v1) / det
            else:
                # already fixed: keep the fixed velocity (it must satisfy this condition too)
                pass

    def fix(self, nodes: np.ndarray, velocity_m_s: tuple[float, float]) -> None:
        """Prescribe the whole velocity on ``nodes``."""
        idx = np.asarray(nodes, dtype=np.int64)
        self.kind[idx] = BC_FIXED
        self.u_r[idx] = velocity_m_s[0]
        self.u_z[idx] = velocity_m_s[1]


@dataclass
class StepInfo:
    """What one accepted cycle did."""

    dt_s: float
    retries: int
    boundary_work_J: float  # work of the boundary forces over the cycle, per radian


@dataclass
class Solver:
    """A Lagrangian Godunov solver on a structured r-z (or planar) grid.

    Parameters
    ----------
    grid : StructuredGrid
        Initial grid.
    material : ndarray
        Packed material parameters (``model.to_array()`` of a soilpen.soil material).
    hydrodynamic : bool
        True when the material carries no deviatoric stress (yield form "none").
    boundary : Boundary
        Node constraints.
    axisymmetric : bool
        r-z geometry with volumes per radian (True) or planar geometry (False).
    numerics : Numerics
        Time-step and scheme options.
    contacts : list
        Node constraints computed from the state inside the nodal solver, e.g.
        :class:`soilpen.solver.contact.RigidHeadContact`: each has ``prepare(r, z)`` (start of
        a cycle) and ``apply(stage_dt, msys, vel, force)`` (after the boundary solve).
    """

    grid: StructuredGrid
    material: np.ndarray
    hydrodynamic: bool
    boundary: Boundary
    axisymmetric: bool = True
    numerics: Numerics = field(default_factory=Numerics)
    time_s: float = 0.0
    cycle: int = 0
    contacts: list = field(default_factory=list)

    def __post_init__(self) -> None:
        n, nn = self.grid.n_cells, self.grid.n_nodes
        self.material = np.ascontiguousarray(self.material, dtype=np.float64)
        self.nodes = NodeState.from_grid(self.grid)
        self.cells = CellState.empty(n)
        self._half = CellState.empty(n)
        self._new = CellState.empty(n)
        self.geometry = Geometry.empty(n)
        self._geo_f = Geometry.empty(n)
        self._geo_new = Geometry.empty(n)
        self._corner = np.zeros((4, 5, n))
        self._msys = [np.zeros(nn) for _ in range(5)]
        self._r_half = np.zeros(nn)
        self._z_half = np.zeros(nn)
        self._r_new = np.zeros(nn)
        self._z_new = np.zeros(nn)
        self._vel_half = (np.zeros(nn), np.zeros(nn))
        self._force_half = (np.zeros(nn), np.zeros(nn))
        # the predictor's node velocities and forces: separate from those of the last accepted
        # cycle (``nodes``), which a rejected cycle must not touch
        self._vel_pred = (np.zeros(nn), np.zeros(nn))
        self._force_pred = (np.zeros(nn), np.zeros(nn))
        self._dt_cell = np.zeros(n)
        # scratch of advance_cells: strain rates (4), spin, cosine and sine of the rotation angle
        self._update_scratch = [np.zeros(n) for _ in range(7)]
        self._bad = np.zeros(n, dtype=np.int8)
        rho0, rho_star0 = initial_state(self.material)
        self._geometry(self.nodes.r, self.nodes.z, self.geometry)
        if np.any(self.geometry.volume <= 0.0):
            c = int(np.argmin(self.geometry.volume))
            raise ConfigError(f"grid: cell {self.grid.cell_ij(c)} has a non-positive volume")
        self.mass = rho0 * self.geometry.volume.copy()
        self.cells.rho[:] = rho0
        self.cells.rho_star[:] = rho_star0
        self._respond(self.cells)
        self.boundary_work_J = 0.0
        self._dt_prev = math.inf
        # the smallest stable step of the cells after the last accepted cycle, and its cell
        # (None and -1 before the first: the CFL step of the initial state is used)
        self._dt_est: float | None = None
        self._dt_est_cell = -1
        self._threads: int | None = None  # numba's thread count, as row_blocks last asked
        self._blocks = self.row_blocks()
        # rezoning (ALE): the accepted rezones; the node kinds, the initial cell sizes, the
        # Winslow correction of the initial grid and the scratch are made at the first rezone
        # (contacts may be added after construction)
        self.rezones = 0
        self._rezone_kind: np.ndarray | None = None

    # -- helpers -----------------------------------------------------------------------
    def _geometry(self, r: np.ndarray, z: np.ndarray, geo: Geometry) -> None:
        kern.cell_geometry(r, z, self.grid.ni, self.grid.n_cells, self.axisymmetric,
                        geo.area, geo.volume, geo.centre_r, geo.centre_z, geo.size)

    def _respond(self, st: CellState) -> None:
        kern.material_response(st.rho, st.rho_star, self.material, self.grid.n_cells,
                            self.hydrodynamic, st.p, st.z_long, st.z_shear, st.c_long,
                               st.shear_strength)

    def set_velocity(self, u_r: np.ndarray | float, u_z: np.ndarray | float) -> None:
        """Set the initial cell velocities [m/s]."""
        self.cells.u_r[:] = u_r
        self.cells.u_z[:] = u_z

    def _cfl_limit(self) -> tuple[float, int]:
        """(CFL time step of the current state [s], the cell that sets it)."""
        steps = self.numerics.cfl * self.geometry.size / self.cells.c_long
        cell = int(np.argmin(steps))
        return float(steps[cell]), cell

    def stable_dt(self) -> float:
        """CFL time step of the current state [s]."""
        return self._cfl_limit()[0]

    def time_step_limit(self) -> tuple[float, int]:
        """(the smallest stable step of the cells [s], the cell that has it): after an accepted
        cycle the bound on the next step (the CFL step on the new cell size, or the bound on
        the relative volume change, whichever is smaller, cell by cell); before the first
        cycle the CFL step. It says why a run slows down: which cell the time step waits for.
        """
        if self._dt_est_cell < 0:
            return self._cfl_limit()
        return float(self._dt_est), int(self._dt_est_cell)

    def total_force(self, nodes: np.ndarray) -> tuple[float, float]:
        """Force the boundary applies to the soil on ``nodes`` in the last cycle [N]
        (summed over the full circumference in r-z; per unit depth if planar)."""
        scale = 2.0 * math.pi if self.axisymmetric else 1.0
        fr, fz = kern.sums_at(self.nodes.force_r, self.nodes.force_z,
                              np.ascontiguousarray(nodes, dtype=np.int64))
        return scale * fr, scale * fz

    def energies(self) -> dict[str, float]:
        """Kinetic, internal, plastic-work and boundary-work totals [J] (full circumference)."""
        scale = 2.0 * math.pi if self.axisymmetric else 1.0
        ke, ie, wp = kern.energies(self.mass, self.cells.u_r, self.cells.u_z, self.cells.e_int,
                                self.cells.w_plastic)
        return {"kinetic_J": scale * ke, "internal_J": scale * ie, "plastic_work_J": scale * wp,
                "boundary_work_J": scale * self.boundary_work_J}

    # -- one stage ---------------------------------------------------------------------
    def _fluxes(self, r, z, geo: Geometry, st: CellState, prev, vel, force,
                stage_dt: float) -> None:
        """Corner terms and node solve of the flux state ``st`` at nodes ``r``, ``z``."""
        g = self.grid
        # the impedances follow the node velocities of the previous stage (``prev``, never the
        # array ``vel`` the nodes are solved into: kernels.nodal_fluxes solves some nodes
        # before it has read all of ``prev``)
        blocks = self._blocks
        nodal_fluxes = kern.nodal_fluxes if blocks > 1 else kern.nodal_fluxes_serial
        m_rr, m_rz, m_zz, b_r, b_z = self._msys
        bc = self.boundary
        nodal_fluxes(g.ni, g.nj, blocks, r, z,
                     self.axisymmetric, st.u_r, st.u_z, st.s_rr, st.s_zz, st.s_rz, st.p,
                     st.z_long, st.z_shear, st.shear_strength, self.numerics.second_order,
                     st.rho, st.rho_star, self.material, prev[0], prev[1], self._corner,
                     bc.kind, bc.n_r, bc.n_z, bc.u_r, bc.u_z, m_rr, m_rz, m_zz, b_r, b_z,
                     vel[0], vel[1], force[0], force[1])
        for contact in self.contacts:
            contact.apply(stage_dt, self._msys, vel, force)

    def row_blocks(self) -> int:
        """Blocks of rows the stage kernels cut the grid into this cycle, one per thread: 1
        means the serial copies of the kernels (kernels._serial_twin says why they exist),
        with one numba thread or on a grid below PARALLEL_MIN_CELLS.

        The thread count is asked of numba every :data:`THREAD_POLL_CYCLES` cycles (first,
        under :func:`follow_thread_source`, of the thread source), not every cycle:
        ``numba.get_num_threads`` takes a process lock, 20-30 us, 1 % of a cycle of the
        identification's m = 20 grid. A change of ``numba.set_num_threads`` between cycles
        therefore takes effect within that many cycles; the results do not depend on it."""
        if self._threads is None or self.cycle % THREAD_POLL_CYCLES == 0:
            source = getattr(_THREAD_SOURCE, "source", None)
            if source is not None:
                wanted = source()
                if wanted is not None:
                    set_threads(max(1, int(wanted)))
            self._threads = numba.get_num_threads()
        return 1 if self.grid.n_cells < PARALLEL_MIN_CELLS else self._threads

    def _advance(self, dt, r_f, z_f, geo_f: Geometry, st_f: CellState, vel, out: CellState,
                 r_out, z_out, geo_out: Geometry) -> None:
        g = self.grid
        blocks = self._blocks
        advance_cells = kern.advance_cells if blocks > 1 else kern.advance_cells_serial
        st = self.cells
        advance_cells(g.ni, g.nj, blocks, self.axisymmetric, dt, self.material,
                      self.hydrodynamic, self.numerics.cfl, self.numerics.max_volume_change,
                      r_f, z_f, geo_f.area, geo_f.volume, st_f.s_rr, st_f.s_zz, st_f.p,
                      self._corner, vel[0], vel[1],
                      self.nodes.r, self.nodes.z, self.mass, st.u_r, st.u_z, st.s_rr, st.s_zz,
                      st.s_rz, st.rho_star, st.e_int, st.w_plastic, self.geometry.volume,
                      *self._update_scratch,
                      r_out, z_out, geo_out.area, geo_out.volume, geo_out.centre_r,
                      geo_out.centre_z, geo_out.size,
                      out.u_r, out.u_z, out.s_rr, out.s_zz, out.s_rz, out.rho, out.rho_star,
                      out.e_int, out.w_plastic, out.p, out.z_long, out.z_shear, out.c_long,
                      out.shear_strength,
                      self._dt_cell, self._bad)

    def _try_cycle(self, dt: float) -> int:
        """One predictor-corrector cycle into the scratch buffers; the first bad cell or -1."""
        if self.numerics.time_integration == "hancock":
            return self._try_one_step_cycle(dt)
        nodes = self.nodes
        self._blocks = self.row_blocks()  # one query of the thread count per cycle
        self.prescribe(self.time_s)
        accepted = (nodes.vel_r, nodes.vel_z)
        vel0 = self._vel_pred
        force0 = self._force_pred
        # predictor: fluxes at t^n, half step
        for contact in self.contacts:
            contact.prepare(nodes.r, nodes.z)
        self._fluxes(nodes.r, nodes.z, self.geometry, self.cells, accepted, vel0, force0,
                     0.5 * dt)
        bad = kern.first_nonfinite(vel0[0], vel0[1])
        if bad >= 0:
            return self._cell_of_node(bad)
        self._advance(0.5 * dt, nodes.r, nodes.z, self.geometry, self.cells, vel0, self._half,
                      self._r_half, self._z_half, self._geo_f)
        bad = kern.first_bad(self._bad)
        if bad >= 0:
            return bad
        # corrector: fluxes at t^{n+1/2}, full step from t^n
        self.prescribe(self.time_s + 0.5 * dt)
        self._fluxes(self._r_half, self._z_half, self._geo_f, self._half, vel0, self._vel_half,
                     self._force_half, dt)
        bad = kern.first_nonfinite(self._vel_half[0], self._vel_half[1])
        if bad >= 0:
            return self._cell_of_node(bad)
        self._advance(dt, self._r_half, self._z_half, self._geo_f, self._half, self._vel_half,
                      self._new, self._r_new, self._z_new, self._geo_new)
        return kern.first_bad(self._bad)

    def _try_one_step_cycle(self, dt: float) -> int:
        """One one-step (MUSCL-Hancock) cycle into the scratch buffers: the half-step state
        from each cell's slopes (:mod:`soilpen.solver.hancock`), one node solve at
        t^{n+1/2}, the full step from t^n. The first bad cell or -1."""
        nodes = self.nodes
        self._blocks = blocks = self.row_blocks()
        g = self.grid
        st = self.cells
        half = self._half
        geo_f = self._geo_f
        # the node velocities the cycle's impedances are judged with and its half-step nodes
        # extrapolated with: the last cycle's, but the contact's normal velocity on the
        # candidates it will constrain (RigidHeadContact.anticipate)
        prev = self._vel_pred
        np.copyto(prev[0], nodes.vel_r)
        np.copyto(prev[1], nodes.vel_z)
        for contact in self.contacts:
            contact.prepare(nodes.r, nodes.z)
            contact.anticipate(dt, prev)
        # the boundary velocities at t^{n+1/2}; the contact's gaps at t^n are closed over the
        # whole step (as in the midpoint corrector)
        self.prescribe(self.time_s + 0.5 * dt)
        kernel = hancock.one_step_fluxes if blocks > 1 else hancock.one_step_fluxes_serial
        m_rr, m_rz, m_zz, b_r, b_z = self._msys
        bc = self.boundary
        vel, force = self._vel_half, self._force_half
        kernel(g.ni, g.nj, blocks, 0.5 * dt, self.axisymmetric, self.numerics.second_order,
               self.material, self.hydrodynamic, nodes.r, nodes.z, prev[0], prev[1],
               self.geometry.area, self.geometry.volume, st.u_r, st.u_z, st.s_rr, st.s_zz,
               st.s_rz, st.p, st.rho, st.rho_star, st.z_long, st.z_shear, st.shear_strength,
               self._corner, bc.kind, bc.n_r, bc.n_z, bc.u_r, bc.u_z, m_rr, m_rz, m_zz, b_r,
               b_z, vel[0], vel[1], force[0], force[1], self._r_half, self._z_half,
               geo_f.area, geo_f.volume, half.s_rr, half.s_zz, half.p)
        for contact in self.contacts:
            contact.apply(dt, self._msys, vel, force)
        bad = kern.first_nonfinite(self._vel_half[0], self._vel_half[1])
        if bad >= 0:
            return self._cell_of_node(bad)
        self._advance(dt, self._r_half, self._z_half, geo_f, half, self._vel_half,
                      self._new, self._r_new, self._z_new, self._geo_new)
        return kern.first_bad(self._bad)

    def prescribe(self, time_s: float) -> None:
        """Hook for scenarios whose boundary velocities change in time (set ``self.boundary``)."""

    def _cell_of_node(self, nd: int) -> int:
        i, j = nd % (self.grid.ni + 1), nd // (self.grid.ni + 1)
        return self.grid.cell(min(i, self.grid.ni - 1), min(j, self.grid.nj - 1))

    def step(self, dt_max: float = math.inf) -> StepInfo:
        """Advance one accepted cycle, at most ``dt_max`` long; retry with smaller steps."""
        dt = min(self._next_dt(), dt_max)
        retries = 0
        while True:
            bad = self._try_cycle(dt)
            if bad < 0:
                break
            retries += 1
            if retries > self.numerics.max_retries:
                self._fail(bad, dt)
            dt *= 0.5
        # accept: swap buffers (the old state becomes scratch)
        self.cells, self._new = self._new, self.cells
        self.geometry, self._geo_new = self._geo_new, self.geometry
        self.nodes.r, self._r_new = self._r_new, self.nodes.r
        self.nodes.z, self._z_new = self._z_new, self.nodes.z
        # the node velocities and forces of the corrector are those of the cycle
        nodes = self.nodes
        nodes.vel_r, nodes.vel_z, self._vel_half = (self._vel_half[0], self._vel_half[1],
                                                    (nodes.vel_r, nodes.vel_z))
        nodes.force_r, nodes.force_z, self._force_half = (self._force_half[0],
                                                          self._force_half[1],
                                                          (nodes.force_r, nodes.force_z))
        power, dt_min, dt_cell = kern.power_and_min_dt(nodes.force_r, nodes.force_z,
                                                        nodes.vel_r, nodes.vel_z, self._dt_cell)
        work = dt * power
        self.boundary_work_J += work
        self.time_s += dt
        self.cycle += 1
        self._dt_prev = dt
        self._dt_est = dt_min
        self._dt_est_cell = dt_cell
        every = self.numerics.rezone_every
        if every > 0 and self.cycle % every == 0:
            self.rezone()
        return StepInfo(dt_s=dt, retries=retries, boundary_work_J=work)

    # -- rezoning (ALE) ----------------------------------------------------------------
    def _rezone_setup(self) -> None:
        g = self.grid
        nd = np.arange(g.n_nodes)
        i, j = nd % (g.ni + 1), nd // (g.ni + 1)
        bc = self.boundary
        kind = np.zeros(g.n_nodes, dtype=np.int8)
        interior = (i > 0) & (i < g.ni) & (j > 0) & (j < g.nj)
        kind[interior & (bc.kind == BC_FREE)] = rez.NODE_FREE
        # nodes held at rest along the normal of a straight logical boundary line (the axis, a
        # wall) slide along it; corners and moving or free boundaries stay Lagrangian
        at_rest = (bc.kind == BC_SLIP) & (bc.u_r == 0.0) & (bc.u_z == 0.0)
        on_r_line = (i == 0) | (i == g.ni)
        on_z_line = (j == 0) | (j == g.nj)
        kind[at_rest & on_r_line & ~on_z_line & (np.abs(bc.n_z) < 1e-12)] = rez.NODE_ON_R_LINE
        kind[at_rest & on_z_line & ~on_r_line & (np.abs(bc.n_r) < 1e-12)] = rez.NODE_ON_Z_LINE
        for contact in self.contacts:
            candidates = getattr(contact, "candidates", None)
            if candidates is not None:
                kind[candidates] = rez.NODE_FIXED
        r0, z0 = g.node_r_m, g.node_z_m
        w_r, w_z = np.empty_like(r0), np.empty_like(z0)
        zero = np.zeros_like(r0)
        rez.winslow_positions(g.ni, g.nj, r0, z0, kind, zero, zero, w_r, w_z)
        self._winslow_corr = (w_r - r0, w_z - z0)
        self._rezone_kind = kind
        initial = Geometry.empty(g.n_cells)
        self._geometry(r0, z0, initial)
        self._size0 = initial.size
        self._rezone_flags = np.zeros(g.n_cells, dtype=np.int8)
        self._rezone_w = np.zeros(g.n_nodes)
        self._mass_new = np.zeros(g.n_cells)
        self._remap_acc = np.zeros((g.n_cells, 10))

    def rezone(self) -> bool:
        """Move the interior nodes towards a smoother grid and remap the cells onto it
        (:mod:`soilpen.solver.rezone`). Returns False when nothing moved or when the moved grid
        would have a cell that is not valid (the rezone is then skipped: the state is kept)."""
        if self._rezone_kind is None:
            self._rezone_setup()
        g = self.grid
        num = self.numerics
        nodes = self.nodes
        corr_r, corr_z = self._winslow_corr
        flagged = rez.rezone_weights(g.ni, g.nj, self.geometry.size, self._size0,
                                     num.rezone_size_ratio, num.rezone_weight,
                                     self._rezone_flags, self._rezone_w)
        if flagged == 0:
            return False
        moved = rez.relax_nodes(g.ni, g.nj, nodes.r, nodes.z, self._rezone_kind, corr_r, corr_z,
                                self._rezone_w, num.rezone_max_move, num.rezone_sweeps,
                                self._r_half, self._z_half, self._r_new, self._z_new)
        if not moved > 0.0:
            return False
        geo = self._geo_new
        self._geometry(self._r_new, self._z_new, geo)
        if not (np.all(geo.volume > 0.0) and np.all(geo.size > 0.0)):
            return False
        st, out = self.cells, self._new
        rho_scratch, w_scratch = self._update_scratch[0], self._update_scratch[1]
        bad = rez.remap_cells(g.ni, g.nj, self.axisymmetric, num.second_order, nodes.r, nodes.z,
                              self._r_new, self._z_new, self.geometry.volume, geo.volume,
                              self.mass, st.u_r, st.u_z, st.e_int, st.s_rr, st.s_zz, st.s_rz,
                              st.rho_star, st.w_plastic, self._remap_acc, rho_scratch,
                              w_scratch, self._mass_new, out.u_r, out.u_z, out.e_int, out.s_rr,
                              out.s_zz, out.s_rz, out.rho, out.rho_star, out.w_plastic)
        if bad >= 0:
            return False
        self._respond(out)
        # the next step's bound: the CFL step on the new grid, and the volume-change bound of
        # the last cycle in the cells where that was the one that bound
        cfl = num.cfl
        cfl_old = cfl * self.geometry.size / st.c_long
        volume_bound = np.where(self._dt_cell < cfl_old * (1.0 - 1e-9), self._dt_cell, np.inf)
        np.minimum(cfl * geo.size / out.c_long, volume_bound, out=self._dt_cell)
        cell = int(np.argmin(self._dt_cell))
        self._dt_est, self._dt_est_cell = float(self._dt_cell[cell]), cell
        self.cells, self._new = out, st
        self.geometry, self._geo_new = geo, self.geometry
        nodes.r, self._r_new = self._r_new, nodes.r
        nodes.z, self._z_new = self._z_new, nodes.z
        self.mass, self._mass_new = self._mass_new, self.mass
        self.rezones += 1
        return True

    def _next_dt(self) -> float:
        est = self._dt_est
        if est is None:
            est = self.stable_dt()
        return min(est, self.numerics.dt_growth * self._dt_prev)

    def _fail(self, cell: int, dt: float) -> None:
        i, j = self.grid.cell_ij(cell)
        n0 = self.grid.node(i, j)
        r, z = float(self.nodes.r[n0]), float(self.nodes.z[n0])
        raise MeshFailureError(
            f"cell (i={i}, j={j}) inverted or became non-finite at t = {self.time_s:.6e} s "
            f"(cycle {self.cycle}, last dt tried {dt:.3e} s) near r = {r:.4e} m, z = {z:.4e} m; "
            "the last good state is kept", cycle=self.cycle, time_s=self.time_s, cell=(i, j),
            position_m=(r, z))

    def run_until(self, end_time_s: float,
                  on_cycle: Callable[[Solver, StepInfo], None] | None = None,
                  max_cycles: int = 10_000_000) -> None:
        """Advance to ``end_time_s``, calling ``on_cycle(solver, info)`` after each cycle."""
        while self.time_s < end_time_s * (1.0 - 1e-12):
            if self.cycle >= max_cycles:
                raise MeshFailureError(f"more than {max_cycles} cycles before t = {end_time_s} s",
                                  cycle=self.cycle, time_s=self.time_s)
            info = self.step(end_time_s - self.time_s)
            if on_cycle is not None:
                on_cycle(self, info)


#: Cycles between two questions of a solver to its thread source (:func:`follow_thread_source`).
THREAD_POLL_CYCLES = 64

#: The thread source of the solvers stepping in this thread (numba's thread count is a
#: property of the calling thread, so only the thread that steps can change it).
_THREAD_SOURCE = threading.local()


@contextlib.contextmanager
def follow_thread_source(source: Callable[[], int | None]) -> Iterator[None]:
    """Within the block, a solver stepping in this thread asks ``source()`` every
    :data:`THREAD_POLL_CYCLES` cycles how many numba threads to use (None: keep them) and
    takes them from that cycle on. The runner's elastic threads (docs/runner.md, "Threads of a
    run") give a run more cores when the run beside it has finished. Results do not depend
    on the thread count (tests/test_solver_blocks.py)."""
    previous = getattr(_THREAD_SOURCE, "source", None)
    _THREAD_SOURCE.source = source
    try:
        yield
    finally:
        _THREAD_SOURCE.source = previous


def set_threads(threads: int | None) -> int:
    """Use ``threads`` numba threads (None: keep the current number). Returns the number used."""
    if threads is not None:
        if threads < 1:
            raise ConfigError(f"threads: must be >= 1, got {threads}")
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()

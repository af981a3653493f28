"""Structured Lagrangian grids in the (r, z) half-plane.

The grid has ``ni`` cells along r and ``nj`` along z; node (i, j) has the flat index
``j * (ni + 1) + i`` and cell (i, j) the flat index ``j * ni + i``. A cell's nodes are
(i, j), (i+1, j), (i+1, j+1), (i, j+1): counter-clockwise when r is the abscissa and z the
ordinate, so that every cell starts with a positive area. The paper's grids are of this kind:
"partitioned by a difference grid into square cells with side sizes R/m" (section 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from soilpen.errors import ConfigError

# Boundary-condition kinds of a node, applied in the nodal solver (see kernels.nodal_fluxes).
BC_FREE = 0
"""No constraint: traction-free surface, or an interior node."""
BC_SLIP = 1
"""The velocity component along the unit normal ``bc_n`` is prescribed (``bc_u . bc_n``);
the tangential component is free (symmetry axis, rigid wall with slip, slipping piston)."""
BC_FIXED = 2
"""The whole velocity vector ``bc_u`` is prescribed (sticking piston, corner of two walls)."""


@dataclass(frozen=True)
class StructuredGrid:
    """Node coordinates of a logically rectangular grid of quadrilaterals.

    Attributes
    ----------
    ni, nj : int
        Number of cells along r and along z.
    node_r_m, node_z_m : ndarray, shape ((ni + 1) * (nj + 1),)
        Initial node coordinates [m].
    """

    ni: int
    nj: int
    node_r_m: np.ndarray
    node_z_m: np.ndarray

    @property
    def n_nodes(self) -> int:
        return (self.ni + 1) * (self.nj + 1)

    @property
    def n_cells(self) -> int:
        return self.ni * self.nj

    def node(self, i: int, j: int) -> int:
        """Flat index of node (i, j)."""
        return j * (self.ni + 1) + i

    def cell(self, i: int, j: int) -> int:
        """Flat index of cell (i, j)."""
        return j * self.ni + i

    def cell_ij(self, c: int) -> tuple[int, int]:
        """(i, j) of the flat cell index ``c``."""
        return c % self.ni, c // self.ni

    def quads(self) -> np.ndarray:
        """Connectivity (n_cells, 4) of the cells, counter-clockwise in (r, z)."""
        i, j = np.meshgrid(np.arange(self.ni), np.arange(self.nj))
        i = i.ravel()
        j = j.ravel()
        n0 = j * (self.ni + 1) + i
        return np.stack([n0, n0 + 1, n0 + self.ni + 2, n0 + self.ni + 1], axis=1)

    def boundary_nodes(self, side: str) -> np.ndarray:
        """Flat indices of the nodes on one side: 'r_min', 'r_max', 'z_min', 'z_max'."""
        i = np.arange(self.ni + 1)
        j = np.arange(self.nj + 1)
        if side == "r_min":
            return j * (self.ni + 1)
        if side == "r_max":
            return j * (self.ni + 1) + self.ni
        if side == "z_min":
            return i
        if side == "z_max":
            return self.nj * (self.ni + 1) + i
        raise ValueError(f"unknown side {side!r}")


def tensor_grid(r_nodes_m: np.ndarray, z_nodes_m: np.ndarray) -> StructuredGrid:
    """The grid of rectangular cells between the node lines ``r = r_nodes_m[i]`` and
    ``z = z_nodes_m[j]`` (each strictly increasing, r >= 0)."""
    r = np.asarray(r_nodes_m, dtype=np.float64)
    z = np.asarray(z_nodes_m, dtype=np.float64)
    if r.ndim != 1 or z.ndim != 1 or r.size < 2 or z.size < 2:
        raise ConfigError("grid: need at least two node lines in r and in z")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z))):
        raise ConfigError("grid: node coordinates must be finite")
    if r[0] < 0.0 or np.any(np.diff(r) <= 0.0):
        raise ConfigError("grid: r node lines must start at r >= 0 and increase strictly")
    if np.any(np.diff(z) <= 0.0):
        raise ConfigError("grid: z node lines must increase strictly")
    rr, zz = np.meshgrid(r, z)
    return StructuredGrid(ni=r.size - 1, nj=z.size - 1, node_r_m=rr.ravel().copy(),
                          node_z_m=zz.ravel().copy())


def graded_nodes(length_m: float, cell_m: float, uniform_m: float, ratio: float) -> np.ndarray:
    """Node coordinates from 0 to ``length_m``: cells of ``cell_m`` up to ``uniform_m``
    (rounded up to whole cells), then each cell ``ratio`` times the one before it, the last
    node exactly at ``length_m`` (a last cell shorter than half its due size is merged into
    the one before). Where a penetration problem's head and plastic zone are, the cells stay
    the square cells R/m of the paper; beyond, a few growing cells carry the waves to the walls
    (docs/reversed.md, "Graded grids").

    ``ratio == 1`` or ``uniform_m >= length_m``: ``round(length_m / cell_m)`` equal cells,
    the uniform grid's ``linspace``.
    """
    if not (math.isfinite(length_m) and math.isfinite(cell_m) and 0.0 < cell_m <= length_m):
        raise ConfigError(f"grid: need 0 < cell size <= length, got cell {cell_m!r} m, "
                          f"length {length_m!r} m")
    if not (math.isfinite(ratio) and ratio >= 1.0):
        raise ConfigError(f"grading: the growth ratio must be >= 1, got {ratio!r}")
    n_total = max(round(length_m / cell_m), 1)
    n_uniform = math.ceil(uniform_m / cell_m - 1e-9) if uniform_m > 0.0 else 0
    if ratio == 1.0 or n_uniform >= n_total:
        return np.linspace(0.0, length_m, n_total + 1)
    nodes = list(np.linspace(0.0, n_uniform * cell_m, n_uniform + 1))
    size = cell_m
    while True:
        size *= ratio
        if nodes[-1] + size >= length_m - 0.5 * size:
            break
        nodes.append(nodes[-1] + size)
    nodes.append(length_m)
    return np.asarray(nodes)


def penetration_grid(ni: int, nj: int, cell_m: float, diameter_m: float, final_depth_m: float,
                     grading: float) -> StructuredGrid:
    """The grid of a penetration problem: ``ni`` x ``nj`` square cells of ``cell_m`` from the
    axis and the surface (``grading == 1``, the paper's grid), or, with ``grading > 1``, square
    cells where the head and its plastic zone are (r <= ``diameter_m``, and down to one
    diameter below ``final_depth_m``) and cells growing by ``grading`` beyond, out to the same
    walls (:func:`graded_nodes`; docs/reversed.md, "Graded grids")."""
    if grading == 1.0:
        return rectangular_grid(0.0, ni * cell_m, 0.0, nj * cell_m, ni, nj)
    return tensor_grid(graded_nodes(ni * cell_m, cell_m, diameter_m, grading),
                       graded_nodes(nj * cell_m, cell_m, final_depth_m + diameter_m, grading))


def rectangular_grid(r_min_m: float, r_max_m: float, z_min_m: float, z_max_m: float,
                     ni: int, nj: int) -> StructuredGrid:
    """A uniform grid of ``ni`` x ``nj`` rectangular cells over [r_min, r_max] x [z_min, z_max].

    With ``(r_max - r_min) / ni == (z_max - z_min) / nj`` the cells are square, as in the paper.
    """
    if ni < 1 or nj < 1:
        raise ConfigError(f"grid: need at least one cell in each direction, got ni={ni}, nj={nj}")
    if not (r_max_m > r_min_m >= 0.0):
        raise ConfigError(f"grid: need 0 <= r_min < r_max, got r_min={r_min_m}, r_max={r_max_m}")
    if not z_max_m > z_min_m:
        raise ConfigError(f"grid: need z_min < z_max, got z_min={z_min_m}, z_max={z_max_m}")
    return tensor_grid(np.linspace(r_min_m, r_max_m, ni + 1),
                       np.linspace(z_min_m, z_max_m, nj + 1))

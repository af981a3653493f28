"""Structured Lagrangian grids in the (r, z) half-plane.

The grid has ``ni`` cells along r and ``nj`` along z; node (i, j) has the flat index
``j * (ni + 1) + i`` and cell (i, j) the flat index ``j * ni + i``. A cell's nodes are
(i, j), (i+1, j), (i+1, j+1), (i, j+1): counter-clockwise when r is the abscissa and z the
ordinate, so that every cell starts with a positive area. The paper's grids are of this kind:
"partitioned by a difference grid into square cells with side sizes R/m" (section 2).
"""

from __future__ import annotations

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
    r = np.linspace(r_min_m, r_max_m, ni + 1)
    z = np.linspace(z_min_m, z_max_m, nj + 1)
    rr, zz = np.meshgrid(r, z)
    return StructuredGrid(ni=ni, nj=nj, node_r_m=rr.ravel().copy(), node_z_m=zz.ravel().copy())

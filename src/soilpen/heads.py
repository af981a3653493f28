"""Rigid projectile heads (noses) as geometry objects: flat, hemispherical, conical, ogival.

Frame and conventions (every head)
----------------------------------
Axisymmetric, in the meridian half-plane ``(r, z)`` with ``r >= 0`` the distance from the axis
and ``z`` along the axis measured from the tip, positive backwards along the body: the tip is
at ``(0, 0)``, the shoulder (where the nose meets the cylindrical body of radius ``R = d/2``) at
``(R, length_m)``. The solid is the nose plus a semi-infinite cylinder ``r <= R`` behind the
shoulder (the length of the body does not matter for contact with the soil ahead of it).

- ``profile(n)`` gives ``n`` points of the nose surface from the tip to the shoulder, equally
  spaced in arc length ``s`` (``0 <= s <= arc_length_m``); ``point_at(s)`` and ``normal_at(s)``
  give the surface point and the outward unit normal at arc length ``s``.
- ``surface_radius(z)`` is the radius of the nose ``z`` behind the tip (``R`` beyond the
  shoulder, 0 ahead of the tip).
- ``signed_distance(r, z)`` and ``closest_point(r, z)`` are exact (no sampling): the distance
  from a point to the head's surface, negative inside the solid, with the closest surface
  point and the outward normal there (for a point outside near an edge or the tip, the normal
  is the direction from the edge to the point, i.e. the gradient of the distance). All heads
  are convex, so the closest point in 3-D lies in the point's own meridian half-plane.

Areas: ``midsection_area_m2 = pi d^2 / 4``; ``wetted_area_m2`` the lateral area of the nose (the
face disk for a flat head); ``reference_area_m2`` the ``S`` of the paper's normalisation
``F / (rho0 V V_k S)``: ``pi d^2 / 4`` except for the hemisphere, whose flow separates at
``phi = pi/3`` so that ``S = pi (d sin phi)^2 / 4 = 0.75 pi d^2 / 4`` (paper, section 2).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba
import numpy as np

from soilpen.errors import ConfigError

__all__ = [
    "HEAD_KINDS",
    "ConicalHead",
    "FlatHead",
    "Head",
    "HemisphericalHead",
    "OgivalHead",
    "SurfaceQuery",
    "make_head",
]


class SurfaceQuery(NamedTuple):
    """Closest surface point of a head to query points (arrays of the query's shape).

    ``distance_m`` is signed (negative inside the solid); ``(r_m, z_m)`` is the closest surface
    point; ``(normal_r, normal_z)`` the outward unit normal there (dimensionless).
    """

    distance_m: np.ndarray
    r_m: np.ndarray
    z_m: np.ndarray
    normal_r: np.ndarray
    normal_z: np.ndarray


def _finite_positive(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
    return x


# ---- closest points on the primitives of a profile ------------------------------------------
# A profile is a table of primitives, one row each: a segment (or a ray, for the body's side)
# ``(SEGMENT, p0_r, p0_z, p1_r, p1_z, n_r, n_z, is_ray)`` with its outward normal, or an arc
# ``(ARC, c_r, c_z, radius, phi_lo, phi_hi, 0, 0)`` of the points c + radius (cos phi, -sin phi).
# The contact asks for the closest points of the soil's surface nodes every cycle; a compiled
# loop over nodes and primitives takes microseconds where the same in numpy took a third of a
# millisecond (the cost of a whole cycle of a 2 000-cell grid).
_SEGMENT = 0.0
_ARC = 1.0


@numba.njit(cache=True, error_model="numpy")
def _closest_on_profile(r, z, prims, radius, dist, q_r, q_z, n_r, n_z):
    """Signed distance (negative inside), closest point and outward normal of the points
    ``(r[k], z[k])`` to the solid bounded by the primitives ``prims`` (see above), a convex
    solid: a point is outside when it lies in front of some primitive's supporting line (its
    outward normal at the point of that primitive closest to it), inside when behind all of
    them. (The sign from the closest primitive alone was wrong next to an edge: a soil node
    sliding off the flat face past the corner, r = R + 4e-7 m, 1e-18 m behind the face plane
    by round-off, was taken to be inside, with the normal pointing at the axis, and the
    contact pulled it back onto the face.) On ties the first primitive wins, and so does a
    primitive the point lies on to round-off (within 1e-12 of the radius): at an edge where two
    primitives meet (the flat face and the side, a cone and the side) the nose's primitive,
    listed first, keeps a point that is on the edge. Without that rule a soil node on the flat
    head's corner went to the face or to the side by one unit in the last place of its
    coordinates (r = R or R + 1.7e-18 m, as a grid's linspace or a sum of cell sizes gives
    it), and the entry peak of a run with it by 20 % (m = 10, 335 m/s: 13.08 against 10.78).
    """
    on_tol2 = (1e-12 * radius) ** 2
    for k in range(r.shape[0]):
        pr = r[k]
        pz = z[k]
        best = np.inf
        br = bz = bnr = bnz = 0.0
        outside = False
        for j in range(prims.shape[0]):
            if prims[j, 0] == _SEGMENT:
                a_r, a_z = prims[j, 1], prims[j, 2]
                dr, dz = prims[j, 3] - a_r, prims[j, 4] - a_z
                t = ((pr - a_r) * dr + (pz - a_z) * dz) / (dr * dr + dz * dz)
                t = max(t, 0.0) if prims[j, 7] != 0.0 else min(max(t, 0.0), 1.0)
                cr, cz = a_r + t * dr, a_z + t * dz
                cnr, cnz = prims[j, 5], prims[j, 6]
            else:
                c_r, c_z, rad = prims[j, 1], prims[j, 2], prims[j, 3]
                lo, hi = prims[j, 4], prims[j, 5]
                ur, uz = pr - c_r, pz - c_z
                phi = math.atan2(-uz, ur)
                if not (phi >= lo and phi <= hi and (ur != 0.0 or uz != 0.0)):
                    # off the arc's angular range the closest arc point is one of its ends
                    lo_r, lo_z = c_r + rad * math.cos(lo), c_z - rad * math.sin(lo)
                    hi_r, hi_z = c_r + rad * math.cos(hi), c_z - rad * math.sin(hi)
                    d_lo = (pr - lo_r) ** 2 + (pz - lo_z) ** 2
                    d_hi = (pr - hi_r) ** 2 + (pz - hi_z) ** 2
                    phi = lo if d_lo <= d_hi else hi
                cnr, cnz = math.cos(phi), -math.sin(phi)
                cr, cz = c_r + rad * cnr, c_z + rad * cnz
            d2 = (pr - cr) ** 2 + (pz - cz) ** 2
            if (pr - cr) * cnr + (pz - cz) * cnz > 0.0:
                outside = True
            if d2 < best and best > on_tol2:
                best, br, bz, bnr, bnz = d2, cr, cz, cnr, cnz
        br = max(br, 0.0)  # an ogive's tip end can land at r = -1e-18 by round-off
        d = math.sqrt(best)
        # away from the surface the outward normal is the distance gradient; on it (to
        # round-off), the primitive's own normal, which is what the gradient tends to, and the
        # offset along that normal (so that a contact closing the gap along the normal drives
        # it to 0: the distance to an edge, which the normal cannot close, would grow)
        if d > 1e-12 * radius:
            signed = d if outside else -d
            bnr = (pr - br) / signed
            bnz = (pz - bz) / signed
        else:
            signed = (pr - br) * bnr + (pz - bz) * bnz
        dist[k] = signed
        q_r[k] = br
        q_z[k] = bz
        n_r[k] = bnr
        n_z[k] = bnz


def _segment(p0, p1, normal, *, ray: bool = False) -> tuple[float, ...]:
    """Row of a segment (or, ``ray``, the ray from p0 through p1) for the profile table."""
    return (_SEGMENT, p0[0], p0[1], p1[0], p1[1], normal[0], normal[1], 1.0 if ray else 0.0)


def _arc(centre, radius, phi_lo, phi_hi) -> tuple[float, ...]:
    """Row of the arc ``centre + radius (cos phi, -sin phi)``, phi in [phi_lo, phi_hi]."""
    return (_ARC, centre[0], centre[1], radius, phi_lo, phi_hi, 0.0, 0.0)


@dataclass(frozen=True)
class Head:
    """Base of the rigid heads: a nose of diameter ``diameter_m`` on a cylindrical body.

    Parameters
    ----------
    diameter_m : float
        Diameter d of the body (and of the nose at the shoulder), m, > 0.
    """

    diameter_m: float

    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "diameter_m", _finite_positive("diameter_m", self.diameter_m))

    # ---- sizes -------------------------------------------------------------------------------
    @property
    def radius_m(self) -> float:
        """R = d / 2, m."""
        return 0.5 * self.diameter_m

    @property
    def length_m(self) -> float:  # pragma: no cover - abstract
        """Nose length along the axis, tip to shoulder, m."""
        raise NotImplementedError

    @property
    def arc_length_m(self) -> float:  # pragma: no cover - abstract
        """Length of the nose profile from the tip to the shoulder, m."""
        raise NotImplementedError

    @property
    def midsection_area_m2(self) -> float:
        """pi d^2 / 4, m^2."""
        return 0.25 * math.pi * self.diameter_m**2

    @property
    def wetted_area_m2(self) -> float:  # pragma: no cover - abstract
        """Lateral area of the nose surface, m^2."""
        raise NotImplementedError

    @property
    def reference_area_m2(self) -> float:
        """The S of the paper's normalisation ``F / (rho0 V V_k S)``, m^2: pi d^2 / 4."""
        return self.midsection_area_m2

    # ---- profile -----------------------------------------------------------------------------
    def _check_s(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        top = self.arc_length_m
        if not np.all(np.isfinite(s)) or np.any(s < -1e-12 * top) or np.any(s > top * (1 + 1e-12)):
            raise ConfigError(f"s must lie in [0, arc_length_m={top!r}] m, got {s!r}")
        return np.clip(s, 0.0, top)

    def point_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Surface point ``(r, z)`` (m) at arc length ``s`` (m) from the tip along the profile."""
        return self._point(self._check_s(s))

    def normal_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normal ``(n_r, n_z)`` at arc length ``s`` (m, ``[0, arc_length_m]``).

        At a tip or an edge the normal of the adjoining nose surface is returned (for a flat
        head, ``(0, -1)`` over the whole face, corner included).
        """
        return self._normal(self._check_s(s))

    def profile(self, n: int = 65) -> tuple[np.ndarray, np.ndarray]:
        """``n`` (>= 2) points ``(r, z)`` (m) of the nose from the tip to the shoulder.

        Equally spaced in arc length; the first is the tip ``(0, 0)``, the last the shoulder
        ``(R, length_m)``.
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise ConfigError(f"n must be an integer >= 2, got {n!r}")
        return self._point(np.linspace(0.0, self.arc_length_m, int(n)))

    def surface_radius(self, z) -> np.ndarray:
        """Radius of the head at distance ``z`` (m) behind the tip, m.

        0 ahead of the tip (``z < 0``), ``R`` behind the shoulder (``z >= length_m``).
        """
        z = np.asarray(z, dtype=float)
        if not np.all(np.isfinite(z)):
            raise ConfigError(f"z must be finite, got {z!r}")
        zc = np.clip(z, 0.0, self.length_m)
        out = np.where(z < 0.0, 0.0, np.where(z >= self.length_m, self.radius_m,
                                               self._nose_radius(zc)))
        return out if out.ndim else float(out)

    # ---- distance queries --------------------------------------------------------------------
    def _primitives(self) -> list[tuple[float, ...]]:  # pragma: no cover - abstract
        raise NotImplementedError

    @functools.cached_property
    def _profile_table(self) -> np.ndarray:
        """The primitives of the nose and of the body's side, as the kernel's table."""
        return np.array([*self._primitives(), self._side()], dtype=float)

    def closest_point(self, r, z) -> SurfaceQuery:
        """Signed distance, closest surface point and outward normal for points ``(r, z)``.

        Parameters
        ----------
        r, z : array_like
            Points in the head's frame (tip at the origin, body along +z), m; ``r >= 0``.
            Broadcast together.

        Returns
        -------
        SurfaceQuery
            Distance (m, negative inside), closest point (m), outward unit normal.
        """
        r = np.asarray(r, dtype=float)
        z = np.asarray(z, dtype=float)
        r, z = np.broadcast_arrays(r, z)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z))):
            raise ConfigError("r and z must be finite")
        if np.any(r < 0.0):
            raise ConfigError("r must be >= 0 (distance from the axis, meridian half-plane)")
        shape = r.shape
        flat_r = np.ascontiguousarray(r, dtype=float).ravel()
        flat_z = np.ascontiguousarray(z, dtype=float).ravel()
        out = [np.empty(flat_r.size) for _ in range(5)]
        self.closest_point_into(flat_r, flat_z, *out)
        signed, qr, qz, nr, nz = (a.reshape(shape) for a in out)
        return SurfaceQuery(signed, qr, qz, nr, nz)

    def closest_point_into(self, r: np.ndarray, z: np.ndarray, distance_m: np.ndarray,
                           point_r: np.ndarray, point_z: np.ndarray, normal_r: np.ndarray,
                           normal_z: np.ndarray) -> None:
        """:meth:`closest_point` of 1-D float arrays ``r``, ``z`` (head frame, r >= 0, finite:
        not checked) into the given arrays of the same length.

        The contact asks this of the soil's surface nodes every cycle; the checks, broadcasts
        and allocations of :meth:`closest_point` cost more than the query itself there
        (about 0.15 ms of a cycle, a tenth of a 1 000-cell cycle)."""
        _closest_on_profile(r, z, self._profile_table, self.radius_m, distance_m, point_r,
                            point_z, normal_r, normal_z)

    def signed_distance(self, r, z) -> np.ndarray:
        """Distance (m) from points ``(r, z)`` to the head's surface, negative inside."""
        return self.closest_point(r, z).distance_m

    # ---- per-head pieces ---------------------------------------------------------------------
    def _point(self, s):  # pragma: no cover - abstract
        raise NotImplementedError

    def _normal(self, s):  # pragma: no cover - abstract
        raise NotImplementedError

    def _nose_radius(self, z):  # pragma: no cover - abstract
        raise NotImplementedError

    def _side(self) -> tuple[float, ...]:
        """The cylindrical side behind the shoulder: the ray r = R, z >= length_m."""
        R, L = self.radius_m, self.length_m
        return _segment((R, L), (R, L + R), (1.0, 0.0), ray=True)


@dataclass(frozen=True)
class FlatHead(Head):
    """Flat (blunt cylinder) head: the face is the disk ``z = 0, r <= R``, its corner ``(R, 0)``.

    ``length_m = 0``; wetted area = the face, ``pi R^2``.
    """

    kind: ClassVar[str] = "flat"

    @property
    def length_m(self) -> float:
        return 0.0

    @property
    def arc_length_m(self) -> float:
        return self.radius_m

    @property
    def wetted_area_m2(self) -> float:
        return math.pi * self.radius_m**2

    def _point(self, s):
        return s, np.zeros_like(s)

    def _normal(self, s):
        return np.zeros_like(s), -np.ones_like(s)

    def _nose_radius(self, z):
        return np.full_like(z, self.radius_m)

    def _primitives(self):
        return [_segment((0.0, 0.0), (self.radius_m, 0.0), (0.0, -1.0))]


@dataclass(frozen=True)
class HemisphericalHead(Head):
    """Hemispherical head of radius ``R``: centre ``(0, R)``, ``length_m = R``, area ``2 pi R^2``.

    Parameters
    ----------
    diameter_m : float
        m, > 0.
    separation_angle_deg : float
        Flow separation angle phi, degrees, in (0, 90]; default 60 (the paper's pi/3, after
        refs. [1, 2]). ``reference_area_m2 = pi (d sin phi)^2 / 4`` (0.75 pi d^2 / 4 at 60).
    """

    separation_angle_deg: float = 60.0

    kind: ClassVar[str] = "hemisphere"

    def __post_init__(self) -> None:
        super().__post_init__()
        phi = _finite_positive("separation_angle_deg", self.separation_angle_deg)
        if phi > 90.0:
            raise ConfigError(f"separation_angle_deg must be in (0, 90], got {phi!r}")
        object.__setattr__(self, "separation_angle_deg", phi)

    @property
    def length_m(self) -> float:
        return self.radius_m

    @property
    def arc_length_m(self) -> float:
        return 0.5 * math.pi * self.radius_m

    @property
    def wetted_area_m2(self) -> float:
        return 2.0 * math.pi * self.radius_m**2

    @property
    def reference_area_m2(self) -> float:
        """Midsection with flow separation, ``pi (d sin phi)^2 / 4``, m^2 (paper, section 2)."""
        phi = math.radians(self.separation_angle_deg)
        return 0.25 * math.pi * (self.diameter_m * math.sin(phi)) ** 2

    def _phi(self, s):
        # angle of the radius to the point, from the shoulder (0) to the tip (pi/2)
        return 0.5 * math.pi - s / self.radius_m

    def _point(self, s):
        R, phi = self.radius_m, self._phi(s)
        return R * np.cos(phi), R - R * np.sin(phi)

    def _normal(self, s):
        phi = self._phi(s)
        return np.cos(phi), -np.sin(phi)

    def _nose_radius(self, z):
        R = self.radius_m
        return np.sqrt(np.maximum(z * (2.0 * R - z), 0.0))

    def _primitives(self):
        R = self.radius_m
        return [_arc((0.0, R), R, 0.0, 0.5 * math.pi)]


@dataclass(frozen=True)
class ConicalHead(Head):
    """Conical head of half-angle theta: ``r = z tan(theta)``, ``length_m = R / tan(theta)``.

    Parameters
    ----------
    diameter_m : float
        m, > 0.
    half_angle_deg : float
        Cone half-angle theta, degrees, in (0, 90).

    Wetted area ``pi R^2 / sin(theta)``; arc length ``R / sin(theta)``.
    """

    half_angle_deg: float = 0.0

    kind: ClassVar[str] = "cone"

    def __post_init__(self) -> None:
        super().__post_init__()
        th = _finite_positive("half_angle_deg", self.half_angle_deg)
        if not th < 90.0:
            raise ConfigError(f"half_angle_deg must be in (0, 90) degrees, got {th!r}")
        object.__setattr__(self, "half_angle_deg", th)

    @property
    def _theta(self) -> float:
        return math.radians(self.half_angle_deg)

    @property
    def length_m(self) -> float:
        return self.radius_m / math.tan(self._theta)

    @property
    def arc_length_m(self) -> float:
        return self.radius_m / math.sin(self._theta)

    @property
    def wetted_area_m2(self) -> float:
        return math.pi * self.radius_m * self.arc_length_m

    def _point(self, s):
        th = self._theta
        return s * math.sin(th), s * math.cos(th)

    def _normal(self, s):
        th = self._theta
        return np.full_like(s, math.cos(th)), np.full_like(s, -math.sin(th))

    def _nose_radius(self, z):
        return z * math.tan(self._theta)

    def _primitives(self):
        th = self._theta
        return [_segment((0.0, 0.0), (self.radius_m, self.length_m),
                         (math.cos(th), -math.sin(th)))]


@dataclass(frozen=True)
class OgivalHead(Head):
    """Tangent-ogive head of calibre-radius-head ``crh`` (psi): ogive radius ``rho = psi d``.

    The arc is tangent to the body at the shoulder, so its centre is ``(R - rho, length_m)``,
    and passes through the tip: ``(rho - R)^2 + L^2 = rho^2`` gives
    ``length_m = sqrt(2 rho R - R^2) = R sqrt(4 psi - 1) = d sqrt(psi - 1/4)``. ``psi = 0.5``
    is the hemisphere. With ``cos(phi_t) = 1 - 1 / (2 psi)`` the angle of the radius to the tip,
    arc length ``rho phi_t`` and wetted area ``2 pi rho [(R - rho) phi_t + L]``.

    Parameters
    ----------
    diameter_m : float
        m, > 0.
    crh : float
        Calibre radius head psi (ogive radius in diameters), >= 0.5.
    """

    crh: float = 0.0

    kind: ClassVar[str] = "ogive"

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            psi = float(self.crh)
        except (TypeError, ValueError):
            raise ConfigError(f"crh must be a number, got {self.crh!r}") from None
        if not math.isfinite(psi) or psi < 0.5:
            raise ConfigError(f"crh must be finite and >= 0.5 (0.5 is the hemisphere), "
                              f"got {self.crh!r}")
        object.__setattr__(self, "crh", psi)

    @property
    def ogive_radius_m(self) -> float:
        """rho = psi d, m."""
        return self.crh * self.diameter_m

    @property
    def length_m(self) -> float:
        return self.radius_m * math.sqrt(4.0 * self.crh - 1.0)

    @property
    def _phi_tip(self) -> float:
        return math.acos(1.0 - 0.5 / self.crh)

    @property
    def arc_length_m(self) -> float:
        return self.ogive_radius_m * self._phi_tip

    @property
    def wetted_area_m2(self) -> float:
        rho, R = self.ogive_radius_m, self.radius_m
        return 2.0 * math.pi * rho * ((R - rho) * self._phi_tip + self.length_m)

    def _phi(self, s):
        return self._phi_tip - s / self.ogive_radius_m

    def _point(self, s):
        rho, R, L, phi = self.ogive_radius_m, self.radius_m, self.length_m, self._phi(s)
        # the tip is where the arc meets the axis: pin it, round-off would move it off (0, 0)
        tip = s == 0.0
        r = np.where(tip, 0.0, np.maximum(R - rho + rho * np.cos(phi), 0.0))
        return r, np.where(tip, 0.0, L - rho * np.sin(phi))

    def _normal(self, s):
        phi = self._phi(s)
        return np.cos(phi), -np.sin(phi)

    def _nose_radius(self, z):
        rho, R, L = self.ogive_radius_m, self.radius_m, self.length_m
        return np.maximum(R - rho + np.sqrt(np.maximum(rho * rho - (z - L) ** 2, 0.0)), 0.0)

    def _primitives(self):
        rho, R, L = self.ogive_radius_m, self.radius_m, self.length_m
        return [_arc((R - rho, L), rho, 0.0, self._phi_tip)]


#: Head kinds and their classes (the same names as the experiment files use).
HEAD_KINDS: dict[str, type[Head]] = {
    "flat": FlatHead,
    "hemisphere": HemisphericalHead,
    "cone": ConicalHead,
    "ogive": OgivalHead,
}

# adjectives of the paper and the brief, accepted as synonyms
_ALIASES = {"hemispherical": "hemisphere", "conical": "cone", "ogival": "ogive"}


def make_head(kind: str, diameter_m: float, *, half_angle_deg: float | None = None,
              crh: float | None = None) -> Head:
    """Build a head by kind name.

    Parameters
    ----------
    kind : str
        ``"flat"``, ``"hemisphere"``, ``"cone"`` or ``"ogive"`` (or the adjectives
        ``"hemispherical"``, ``"conical"``, ``"ogival"``).
    diameter_m : float
        m, > 0.
    half_angle_deg : float, optional
        Cone half-angle, degrees, in (0, 90): required for a cone, refused otherwise.
    crh : float, optional
        Calibre radius head, >= 0.5: required for an ogive, refused otherwise.

    Raises
    ------
    ConfigError
        Unknown kind (the message lists the known ones), bad diameter, missing, invalid or
        inapplicable shape parameter.
    """
    name = _ALIASES.get(kind, kind) if isinstance(kind, str) else kind
    if name not in HEAD_KINDS:
        raise ConfigError(f"unknown head kind {kind!r}; known kinds: "
                          f"{', '.join(HEAD_KINDS)} (or {', '.join(_ALIASES)})")
    if name != "cone" and half_angle_deg is not None:
        raise ConfigError(f"half_angle_deg applies only to a cone head, not {name!r}")
    if name != "ogive" and crh is not None:
        raise ConfigError(f"crh applies only to an ogive head, not {name!r}")
    if name == "cone":
        if half_angle_deg is None:
            raise ConfigError("a cone head needs half_angle_deg (degrees, in (0, 90))")
        return ConicalHead(diameter_m, half_angle_deg=half_angle_deg)
    if name == "ogive":
        if crh is None:
            raise ConfigError("an ogive head needs crh (calibre radius head, >= 0.5)")
        return OgivalHead(diameter_m, crh=crh)
    return HEAD_KINDS[name](diameter_m)

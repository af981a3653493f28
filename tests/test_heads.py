"""Head geometry: sizes and areas against formulas and quadrature of the profile, normals,
exact signed distances against a brute-force sampled boundary, and input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soilpen.errors import ConfigError
from soilpen.heads import (
    ConicalHead,
    FlatHead,
    HemisphericalHead,
    OgivalHead,
    make_head,
)

D = 0.02  # m, the default head of the reversed experiments
R = D / 2

HEADS = {
    "flat": make_head("flat", D),
    "hemisphere": make_head("hemisphere", D),
    "cone30": make_head("cone", D, half_angle_deg=30.0),
    "cone75": make_head("conical", D, half_angle_deg=75.0),
    "ogive3": make_head("ogive", D, crh=3.0),
    "ogive0.8": make_head("ogival", D, crh=0.8),
}


def _polyline_length_and_area(head, n=20001):
    r, z = head.profile(n)
    ds = np.hypot(np.diff(r), np.diff(z))
    # lateral area of the surface of revolution: 2 pi int r ds (each segment a conical frustum)
    area = np.sum(math.pi * (r[1:] + r[:-1]) * ds)
    return ds.sum(), area


def test_lengths_and_areas_against_formulas():
    flat, hemi = HEADS["flat"], HEADS["hemisphere"]
    cone, ogive = HEADS["cone30"], HEADS["ogive3"]
    mid = math.pi * D**2 / 4
    assert flat.length_m == 0.0 and flat.wetted_area_m2 == pytest.approx(mid, rel=1e-15)
    assert hemi.length_m == pytest.approx(R, rel=1e-15)
    assert hemi.wetted_area_m2 == pytest.approx(2 * math.pi * R**2, rel=1e-15)
    th = math.radians(30.0)
    assert cone.length_m == pytest.approx(R / math.tan(th), rel=1e-15)
    assert cone.wetted_area_m2 == pytest.approx(math.pi * R * math.hypot(R, R / math.tan(th)),
                                                rel=1e-14)
    # tangent ogive: (rho - R)^2 + L^2 = rho^2 with rho = psi d
    rho = 3.0 * D
    assert ogive.length_m == pytest.approx(math.sqrt(rho**2 - (rho - R) ** 2), rel=1e-14)
    assert ogive.length_m == pytest.approx(D * math.sqrt(3.0 - 0.25), rel=1e-14)
    for head in HEADS.values():
        assert head.midsection_area_m2 == pytest.approx(mid, rel=1e-15)
        assert head.radius_m == R


@pytest.mark.parametrize("name", list(HEADS))
def test_wetted_area_and_arc_length_match_quadrature_of_the_profile(name):
    head = HEADS[name]
    length, area = _polyline_length_and_area(head)
    # chords of a 20000-segment profile: relative error O((arc / n)^2 / radius^2) ~ 1e-8
    assert length == pytest.approx(head.arc_length_m, rel=1e-7)
    assert area == pytest.approx(head.wetted_area_m2, rel=1e-7)


def test_reference_areas_and_hemisphere_flow_separation():
    mid = math.pi * D**2 / 4
    for name in ("flat", "cone30", "ogive3"):
        assert HEADS[name].reference_area_m2 == pytest.approx(mid, rel=1e-15)
    # paper section 2: S = pi (d sin(pi/3))^2 / 4 = 0.75 pi d^2 / 4
    assert HEADS["hemisphere"].reference_area_m2 == pytest.approx(0.75 * mid, rel=1e-14)
    assert HemisphericalHead(D, separation_angle_deg=90.0).reference_area_m2 == pytest.approx(
        mid, rel=1e-15)


@pytest.mark.parametrize("name", list(HEADS))
def test_profile_runs_from_tip_to_shoulder_and_matches_surface_radius(name):
    head = HEADS[name]
    r, z = head.profile(401)
    assert r[0] == pytest.approx(0.0, abs=1e-15) and z[0] == 0.0
    assert r[-1] == pytest.approx(R, rel=1e-13)
    assert z[-1] == pytest.approx(head.length_m, rel=1e-13, abs=1e-15)
    if head.length_m > 0.0:
        np.testing.assert_allclose(head.surface_radius(z), r, rtol=1e-9, atol=1e-12 * R)
    assert head.surface_radius(-1e-3) == 0.0
    assert head.surface_radius(head.length_m + 1.0) == R


@pytest.mark.parametrize("name", list(HEADS))
def test_normals_are_unit_orthogonal_and_outward(name):
    head = HEADS[name]
    s = np.linspace(0.0, head.arc_length_m, 201)[1:-1]
    nr, nz = head.normal_at(s)
    np.testing.assert_allclose(np.hypot(nr, nz), 1.0, rtol=1e-14)
    h = 1e-6 * head.arc_length_m
    (r1, z1), (r2, z2) = head.point_at(s - h), head.point_at(s + h)
    tr, tz = (r2 - r1) / (2 * h), (z2 - z1) / (2 * h)  # unit tangent (arc-length parameter)
    np.testing.assert_allclose(np.hypot(tr, tz), 1.0, rtol=1e-6)
    np.testing.assert_allclose(nr * tr + nz * tz, 0.0, atol=1e-7)
    r, z = head.point_at(s)
    eps = 1e-4 * R
    assert np.all(head.signed_distance(r + eps * nr, z + eps * nz) > 0.0)
    assert np.all(head.signed_distance(r - eps * nr, z - eps * nz) < 0.0)
    # at the shoulder of a tangent ogive or a hemisphere the normal is radial
    if isinstance(head, HemisphericalHead | OgivalHead):
        nr_s, nz_s = head.normal_at(head.arc_length_m)
        assert nr_s == pytest.approx(1.0) and nz_s == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name", list(HEADS))
def test_signed_distance_zero_on_profile_negative_inside_positive_outside(name):
    head = HEADS[name]
    r, z = head.profile(301)
    np.testing.assert_allclose(head.signed_distance(r, z), 0.0, atol=1e-14)
    zz = np.linspace(0.0, head.length_m + 2 * R, 50)[1:]
    rad = head.surface_radius(zz)
    assert np.all(head.signed_distance(0.5 * rad, zz) < 0.0)
    assert np.all(head.signed_distance(rad + 0.1 * R, zz) > 0.0)
    assert np.all(head.signed_distance(np.linspace(0, 2 * R, 7), -0.1 * R) > 0.0)
    # on the cylinder behind the shoulder, too
    assert head.signed_distance(R, head.length_m + 3 * R) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name", list(HEADS))
def test_inside_is_behind_the_surface_radius(name):
    """The sign of the distance (the compiled closest-point loop reads it off the normal at the
    closest point) against the independent description of the solid: inside when
    z >= 0 and r < surface_radius(z)."""
    head = HEADS[name]
    rng = np.random.default_rng(11)
    pr = rng.uniform(0.0, 2.0 * R, 20000)
    pz = rng.uniform(-R, head.length_m + 2.0 * R, 20000)
    d = head.signed_distance(pr, pz)
    inside = (pz >= 0.0) & (pr < head.surface_radius(pz))
    clear = np.abs(d) > 1e-12 * R
    assert np.count_nonzero(clear) > 19000
    np.testing.assert_array_equal(d[clear] < 0.0, inside[clear])
    # a 2-D query keeps its shape
    q = head.closest_point(pr.reshape(100, 200), pz.reshape(100, 200))
    assert all(np.shape(a) == (100, 200) for a in q)
    np.testing.assert_array_equal(q.distance_m.ravel(), d)


@pytest.mark.parametrize("name", list(HEADS))
def test_closest_point_against_brute_force_boundary(name):
    head = HEADS[name]
    n = 8001
    r, z = head.profile(n)
    side = np.linspace(head.length_m, head.length_m + 4 * R, n)
    br = np.concatenate([r, np.full(n, R)])
    bz = np.concatenate([z, side])
    spacing = max(head.arc_length_m, 4 * R) / (n - 1)
    rng = np.random.default_rng(5)
    pr = rng.uniform(0.0, 2.0 * R, 1500)
    pz = rng.uniform(-R, head.length_m + 2.0 * R, 1500)
    q = head.closest_point(pr, pz)
    brute = np.sqrt(np.min((pr[:, None] - br) ** 2 + (pz[:, None] - bz) ** 2, axis=1))
    # the sampled boundary can only be farther, by at most half a sample spacing
    assert np.all(brute >= np.abs(q.distance_m) - 1e-15)
    assert np.all(brute - np.abs(q.distance_m) <= 0.5 * spacing + 1e-15)
    # the closest point lies on the surface, the normal is unit, and p = q + d n
    np.testing.assert_allclose(head.signed_distance(q.r_m, q.z_m), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.hypot(q.normal_r, q.normal_z), 1.0, rtol=1e-13)
    np.testing.assert_allclose(q.r_m + q.distance_m * q.normal_r, pr, atol=1e-15)
    np.testing.assert_allclose(q.z_m + q.distance_m * q.normal_z, pz, atol=1e-15)


def test_flat_head_face_and_corner():
    head = HEADS["flat"]
    q = head.closest_point([0.3 * R, 1.5 * R, 1.3 * R, 0.5 * R], [-0.2 * R, 0.4 * R, -0.4 * R,
                                                                  0.1 * R])
    np.testing.assert_allclose(q.distance_m, [0.2 * R, 0.5 * R, 0.5 * R, -0.1 * R], rtol=1e-13)
    np.testing.assert_allclose(q.normal_r, [0.0, 1.0, 0.6, 0.0], atol=1e-13)
    np.testing.assert_allclose(q.normal_z, [-1.0, 0.0, -0.8, -1.0], atol=1e-13)
    np.testing.assert_allclose(q.r_m, [0.3 * R, R, R, 0.5 * R], rtol=1e-13)


@pytest.mark.parametrize("name", ["flat", "cone30", "cone75"])
def test_a_point_on_the_shoulder_edge_keeps_the_nose_normal_to_round_off(name):
    """A point on the edge where the nose meets the side, off it by round-off (one unit in the
    last place, either way, in r and in z), gets the nose's normal at the edge, never the
    side's: the contact of a soil node there must not depend on the last bit of its
    coordinates. A point truly beside the body (1e-9 R out, behind the edge) gets the side's."""
    head = HEADS[name]
    r_e, z_e = head.radius_m, head.length_m
    nose_r, nose_z = head.normal_at(np.array([head.arc_length_m]))
    for dr in (-1.7e-18, 0.0, 1.7e-18):
        for dz in (-1.7e-18, 0.0, 1.7e-18, 3.5e-18):
            q = head.closest_point([r_e + dr], [z_e + dz])
            assert abs(q.distance_m[0]) < 1e-15
            np.testing.assert_allclose([q.normal_r[0], q.normal_z[0]],
                                       [nose_r[0], nose_z[0]], atol=1e-12)
    q = head.closest_point([r_e + 1e-9 * R], [z_e + 1e-6 * R])
    np.testing.assert_allclose([q.normal_r[0], q.normal_z[0]], [1.0, 0.0], atol=1e-12)


def test_ogive_of_half_calibre_is_the_hemisphere():
    og, hemi = OgivalHead(D, crh=0.5), HEADS["hemisphere"]
    assert og.length_m == pytest.approx(hemi.length_m, rel=1e-15)
    assert og.wetted_area_m2 == pytest.approx(hemi.wetted_area_m2, rel=1e-14)
    np.testing.assert_allclose(og.profile(50), hemi.profile(50), atol=1e-15)
    p = np.random.default_rng(2).uniform(-R, 3 * R, (2, 200))
    p[0] = np.abs(p[0])
    np.testing.assert_allclose(og.signed_distance(*p), hemi.signed_distance(*p), atol=1e-15)


def test_make_head_returns_the_right_classes():
    assert isinstance(make_head("flat", D), FlatHead)
    assert isinstance(make_head("hemispherical", D), HemisphericalHead)
    assert isinstance(make_head("cone", D, half_angle_deg=20.0), ConicalHead)
    assert make_head("ogive", D, crh=2.0).kind == "ogive"


@pytest.mark.parametrize("call, match", [
    (lambda: make_head("spike", D), "flat, hemisphere, cone, ogive"),
    (lambda: make_head("flat", 0.0), "diameter_m"),
    (lambda: make_head("flat", -D), "diameter_m"),
    (lambda: make_head("flat", float("nan")), "diameter_m"),
    (lambda: make_head("cone", D), "half_angle_deg"),
    (lambda: make_head("cone", D, half_angle_deg=0.0), "half_angle_deg"),
    (lambda: make_head("cone", D, half_angle_deg=90.0), "half_angle_deg"),
    (lambda: make_head("ogive", D), "crh"),
    (lambda: make_head("ogive", D, crh=0.49), "crh"),
    (lambda: make_head("flat", D, crh=3.0), "crh"),
    (lambda: make_head("hemisphere", D, half_angle_deg=30.0), "half_angle_deg"),
    (lambda: HemisphericalHead(D, separation_angle_deg=100.0), "separation_angle_deg"),
    (lambda: HEADS["cone30"].signed_distance(-1e-3, 0.0), "r"),
    (lambda: HEADS["cone30"].normal_at(2 * HEADS["cone30"].arc_length_m), "s"),
    (lambda: HEADS["cone30"].profile(1), "n"),
])
def test_bad_input_raises_config_error(call, match):
    with pytest.raises(ConfigError, match=match):
        call()

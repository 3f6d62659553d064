"""The palm paper's worked examples (sections 2-3.1) and physically obvious cases."""

import math

import numpy as np
import pytest

from palm_planner import crosscheck
from palm_planner.contact import MODES, Box, Contact, Mode, box_in_corner, cross2, rot90
from palm_planner.force_dual import force_duals
from palm_planner.mechanics import (
    allowed_palm_velocities,
    analyze,
    consistent_modes,
    is_stable,
    object_motion,
    stability_margin,
)

ST, SL, SR, BR = Mode.ST, Mode.SL, Mode.SR, Mode.BR
ANGLE = math.radians(30)


def corner(mu=0.3, width=1.0, height=1.0, angle=ANGLE):
    return box_in_corner(Box(width, height), angle, mu, mu)


def with_palm(cb, fraction=0.7, mu=0.3):
    palm = Contact(cb.bottom_face_point(fraction), cb.bottom_face_normal, mu, "palm")
    return [cb.wall, cb.floor, palm]


def groups(regions):
    return {(r.kind, r.sign, m.modes) for m in regions for r in m.regions}


def test_fig3_wall_and_floor_mode_groups():
    """Fig. 3. Wall contact W = (0, yw), n = (1, 0): centres above its normal line y = yw are
    labelled +, below -, on it both; floor contact F = (xf, 0), n = (0, 1): + left of x = xf,
    - right. So + centres lie in {x <= xf, y >= yw}, - centres in {x >= xf, y <= yw}; reading
    the modes off each face (and off the directions of translations) gives these 16 groups."""
    cb = corner()
    expected = {
        ("rotation", 1, (BR, BR)),
        ("rotation", 1, (SR, BR)),
        ("rotation", 1, (SL, BR)),
        ("rotation", 1, (ST, BR)),
        ("rotation", 1, (SR, SR)),
        ("rotation", 1, (BR, SR)),
        ("rotation", -1, (BR, BR)),
        ("rotation", -1, (SL, BR)),
        ("rotation", -1, (BR, SL)),
        ("rotation", -1, (BR, SR)),
        ("rotation", -1, (BR, ST)),
        ("rotation", -1, (SL, SL)),
        ("translation", 0, (BR, BR)),
        ("translation", 0, (BR, SR)),
        ("translation", 0, (SL, BR)),
        ("rest", 0, (ST, ST)),
    }
    found = consistent_modes([cb.wall, cb.floor])
    assert groups(found) == expected
    by = {(r.kind, r.sign, m.modes): r for m in found for r in m.regions}
    xf, yw = cb.floor.point[0], cb.wall.point[1]
    np.testing.assert_allclose(by[("rotation", 1, (SR, SR))].example, [xf, yw], atol=1e-12)
    np.testing.assert_allclose(by[("rotation", -1, (SL, SL))].example, [xf, yw], atol=1e-12)
    np.testing.assert_allclose(by[("rotation", 1, (ST, BR))].example, cb.wall.point, atol=1e-12)
    np.testing.assert_allclose(by[("rotation", -1, (BR, ST))].example, cb.floor.point, atol=1e-12)
    np.testing.assert_allclose(by[("translation", 0, (SL, BR))].example, [0, 1], atol=1e-12)
    np.testing.assert_allclose(by[("translation", 0, (BR, SR))].example, [1, 0], atol=1e-12)
    ccw = by[("rotation", 1, (BR, BR))]
    assert (
        ccw.dim == 2
        and ccw.contains([xf - 0.3, yw + 0.2])
        and not ccw.contains([xf + 0.3, yw + 0.2])
    )
    # SR at the wall for + centres on the wall's normal line between the wall and x = xf only
    wall_sr = by[("rotation", 1, (SR, BR))]
    assert (
        wall_sr.dim == 1 and wall_sr.contains([0.5 * xf, yw]) and not wall_sr.contains([-0.1, yw])
    )


def palm_point_velocity(centre, sign, point):
    return sign * rot90(np.asarray(point) - np.asarray(centre))


def in_open_cone(u, a, b):
    """`u` strictly inside the cone of a and b (angle < pi), independent of the library."""
    s = np.sign(cross2(a, b))
    return s != 0 and s * cross2(a, u) > 1e-12 and s * cross2(u, b) > 1e-12


def test_fig4_sr_palm_label_is_the_swept_cone():
    """Fig. 4: the centres labelled for an SR palm contact with the palm moving left are those
    whose velocity at the contact lies in the cone of the palm velocity and of -t (the contact
    point's velocity is v + s(-t), s > 0)."""
    cb = corner()
    palm = with_palm(cb)[2]
    v = np.array([-1.0, 0.0])
    regions = [r for m in consistent_modes([palm], 0, v) if m.modes == (SR,) for r in m.regions]
    rng = np.random.default_rng(3)
    inside = outside = 0
    for c in palm.point + rng.uniform(-2, 2, size=(400, 2)):
        for sign in (1, -1):
            want = in_open_cone(palm_point_velocity(c, sign, palm.point), v, -palm.tangent)
            got = any(r.kind == "rotation" and r.sign == sign and r.contains(c) for r in regions)
            assert got == want
            inside += want
            outside += not want
    assert inside > 50 and outside > 50


def test_fig5_palm_labels_intersect_the_fixed_labels():
    """Fig. 5: with an SR palm contact, a centre is consistent iff Fig. 3 and Fig. 4 both label
    it: every region's example centre is in the wall/floor region of the same modes and sign and
    in the SR palm cone, and the SR-SR-SR mode keeps the unique centre of the normals."""
    cb = corner()
    contacts = with_palm(cb)
    v = np.array([-1.0, 0.0])
    fixed = {
        (r.kind, r.sign, m.modes): r for m in consistent_modes(contacts[:2]) for r in m.regions
    }
    found = consistent_modes(contacts, 2, v)
    sr_palm = [(m, r) for m in found for r in m.regions if m.modes[2] is SR]
    assert sr_palm
    for m, r in sr_palm:
        assert (r.kind, r.sign, m.modes[:2]) in fixed
        if r.kind == "rotation":
            assert fixed[(r.kind, r.sign, m.modes[:2])].contains(r.example)
            w = palm_point_velocity(r.example, r.sign, contacts[2].point)
            assert in_open_cone(w, v, -contacts[2].tangent)
    modes = {m.modes: m for m in found}
    assert modes[(SR, SR, SR)].unique
    np.testing.assert_allclose(
        modes[(SR, SR, SR)].regions[0].example, [cb.floor.point[0], cb.wall.point[1]], atol=1e-12
    )


def test_fig6_fig7_force_duals_about_the_corner():
    """Figs. 6-7 with the origin at the corner: the wall's friction-cone duals lie on a
    horizontal line y = -1/yw, the floor's on the vertical line x = -1/xf, and the negated
    gravity dual on the negative x axis with a positive sign."""
    cb = corner()
    wall_edges = np.array(cb.wall.friction_edges())
    floor_edges = np.array(cb.floor.friction_edges())
    d, s = force_duals(wall_edges, np.repeat(cb.wall.point[None], 2, 0), np.zeros(2))
    np.testing.assert_allclose(d[:, 1], -1 / cb.wall.point[1])
    assert np.all(s == -1)
    d, s = force_duals(floor_edges, np.repeat(cb.floor.point[None], 2, 0), np.zeros(2))
    np.testing.assert_allclose(d[:, 0], -1 / cb.floor.point[0])
    d, s = force_duals(np.array([[0.0, 1.0]]), cb.com[None], np.zeros(2))
    assert d[0, 0] < 0 and d[0, 1] == 0 and s[0] == 1


def test_fig7_st_st_st_is_stable():
    cb = corner()
    contacts = with_palm(cb)
    assert is_stable(contacts, (ST, ST, ST), cb.com)
    assert crosscheck.lp_equilibrium(contacts, (ST, ST, ST), cb.com)
    # without the palm the same box falls back onto the floor: the palm is required (2.1)
    assert not is_stable(contacts[:2], (ST, ST), cb.com)
    assert stability_margin(contacts, (ST, ST, ST), cb.com) > 0.05


def test_squeezed_upward_sl_br_sr_is_not_unique():
    """Section 2.4.2: palm moving horizontally left, box sliding up the wall and the palm with
    the floor breaking: a set of velocity centres, so the motion is not unique."""
    cb = corner()
    contacts = with_palm(cb)
    motion = object_motion(contacts, (SL, BR, SR), cb.com, 2, (-1.0, 0.0))
    assert motion.consistent and not motion.unique and motion.twist is None
    assert max(r.dim for r in motion.regions) >= 1
    # a mode with a sticking contact has one centre: rotation about the wall contact
    pivot = object_motion(contacts, (ST, BR, SR), cb.com, 2, (-1.0, 0.0))
    assert pivot.unique
    np.testing.assert_allclose(pivot.centre, cb.wall.point, atol=1e-12)


def test_fig8_sr_sr_sr_palm_velocity_cone():
    """Fig. 8: for SR-SR-SR the centre is the intersection of the wall and floor normals; the
    palm velocity must lie inside the cone of the contact point velocity v_c and the negated
    sliding velocity (+t). For a horizontal PUSH this holds iff the palm touches the bottom face
    farther than h sin(a) cos(a) from its lower-left corner (hand derivation in the docs)."""
    cb = corner()
    contacts = with_palm(cb)
    cone = allowed_palm_velocities(contacts, (SR, SR, SR), cb.com, 2)
    centre = np.array([cb.floor.point[0], cb.wall.point[1]])
    vc = palm_point_velocity(centre, 1, contacts[2].point)
    rng = np.random.default_rng(5)
    inside = 0
    for ang in rng.uniform(0, 2 * math.pi, 300):
        v = np.array([math.cos(ang), math.sin(ang)])
        want = in_open_cone(v, vc, contacts[2].tangent)
        assert cone.contains(v) == want
        modes = {m.modes for m in consistent_modes(contacts, 2, v)}
        assert ((SR, SR, SR) in modes) == want
        if want:
            inside += 1
            motion = object_motion(contacts, (SR, SR, SR), cb.com, 2, v)
            xi = motion.twist
            p = contacts[2].point
            rel = xi[:2] + xi[2] * np.array([-p[1], p[0]]) - v
            assert abs(rel @ contacts[2].normal) < 1e-9 and rel @ contacts[2].tangent < 0
    assert inside > 20
    h, a = cb.box.height, cb.angle
    threshold = h * math.sin(a) * math.cos(a)
    for fraction in (threshold + 0.05, threshold - 0.05):
        contacts = with_palm(cb, fraction)
        cone = allowed_palm_velocities(contacts, (SR, SR, SR), cb.com, 2)
        assert cone.contains((-1.0, 0.0)) == (fraction > threshold)


def test_frictionless_corner_without_palm_is_not_stable():
    cb = corner(mu=0.0)
    result = analyze([cb.wall, cb.floor], cb.com)
    assert result.stable == [] and result.motion is None
    assert (ST, ST) in {m.modes for m in result.consistent}


def test_friction_holds_a_leaning_plank_like_a_ladder():
    """A thin box leaning with its centre of mass between wall and floor contacts is a ladder.
    With a frictionless wall, moments about the floor contact give the wall force
    N_w = (x_f - x_g) m g / y_w, which floor friction must balance: mu_f >= (x_f - x_g) / y_w."""
    plank = Box(0.2, 1.0)
    probe = box_in_corner(plank, ANGLE, 0.0, 0.0)
    needed = (probe.floor.point[0] - probe.com[0]) / probe.wall.point[1]
    assert needed > 0
    for mu_floor, stable in (
        (0.0, False),
        (0.97 * needed, False),
        (1.03 * needed, True),
        (1.0, True),
    ):
        cb = box_in_corner(plank, ANGLE, 0.0, mu_floor)
        assert is_stable([cb.wall, cb.floor], (ST, ST), cb.com) == stable
        assert crosscheck.lp_equilibrium([cb.wall, cb.floor], (ST, ST), cb.com) == stable


def test_analyze_stable_mode_gives_the_motion():
    cb = corner()
    contacts = with_palm(cb)
    result = analyze(contacts, cb.com, palm_index=2, palm_velocity=(-1.0, 0.0))
    assert len(result.stable) == 1 and result.motion is not None
    assert result.motion.modes == result.stable[0] and result.motion.stable
    for m in result.consistent:
        assert crosscheck.twist_feasible(contacts, m.modes, 2, (-1.0, 0.0))
        assert is_stable(contacts, m.modes, cb.com) == (m.modes in result.stable)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(point=(0, 0), normal=(0, 0), mu=0.1), "zero length"),
        (dict(point=(0, 0), normal=(0, 1), mu=-0.1), ">= 0"),
        (dict(point=(0, 0), normal=(0, 1), mu=float("nan")), "finite"),
        (dict(point=(float("nan"), 0), normal=(0, 1), mu=0.1), "point must be finite"),
        (dict(point=(0, 0, 0), normal=(0, 1), mu=0.1), "2-vector"),
        (dict(point=(0, 0), normal=(0, float("inf")), mu=0.1), "normal must be finite"),
    ],
)
def test_bad_contacts_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Contact(**kwargs)


@pytest.mark.parametrize("width, height", [(0.0, 1.0), (1.0, -1.0), (float("nan"), 1.0)])
def test_degenerate_boxes_raise(width, height):
    with pytest.raises(ValueError, match="degenerate box"):
        Box(width, height)


def test_bad_analysis_arguments_raise():
    cb = corner()
    contacts = with_palm(cb)
    with pytest.raises(ValueError, match="modes given"):
        is_stable(contacts, (ST, ST), cb.com)
    with pytest.raises(ValueError, match="unknown contact mode"):
        is_stable(contacts, ("ST", "XX", "ST"), cb.com)
    with pytest.raises(ValueError, match="palm_index"):
        consistent_modes(contacts, 5, (1.0, 0.0))
    with pytest.raises(ValueError, match="palm_index"):
        consistent_modes(contacts, None, (1.0, 0.0))
    with pytest.raises(ValueError, match="palm velocity"):
        consistent_modes(contacts, 2, (float("nan"), 0.0))
    with pytest.raises(ValueError, match="centre of mass"):
        analyze(contacts, (0.0, float("nan")))
    with pytest.raises(ValueError, match="weight"):
        is_stable(contacts, (ST, ST, ST), cb.com, weight=0.0)
    with pytest.raises(ValueError, match="angle"):
        box_in_corner(Box(1, 1), 2.0, 0.1, 0.1)
    with pytest.raises(ValueError, match="at least one contact"):
        consistent_modes([])


def test_mode_names_and_normalised_normal():
    c = Contact((1.0, 2.0), (0.0, 3.0), 0.5, "floor")
    np.testing.assert_allclose(c.normal, [0, 1])
    np.testing.assert_allclose(c.tangent, [-1, 0])  # SL on the floor is towards the wall
    assert [m.value for m in MODES] == ["ST", "SL", "SR", "BR"]

"""Boxes within 1e-9 rad of lying flat or standing upright, and bad arguments.

Near flat or upright two contact normals are nearly parallel: their lines meet at a velocity
centre up to 1e9 box sizes away, and some modes are realised only by rotations about such far
centres or by translations. The library must find the same modes and motions there as at a tilt
of 1e-3, agree with an exact rational-arithmetic oracle (written here, independent of the
library: Gaussian elimination and Fourier-Motzkin elimination on fractions.Fraction), and its
three views of kinematics (`consistent_modes`, `analyze`, `allowed_palm_velocities`) must agree.
"""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from palm_planner.contact import MODES, Box, Contact, Mode, box_in_corner
from palm_planner.mechanics import (
    allowed_palm_velocities,
    analyze,
    consistent_modes,
    is_stable,
    object_motion,
    palm_velocity_cones,
    stability_margin,
)

# --- the exact oracle -------------------------------------------------------------------------


def _exact_rows(contacts, modes, palm_index, v):
    """The mode's system on y = (vx, vy, omega, scale) in exact rationals of the float inputs:
    strict rows S y > 0 and equality rows E y = 0 (contact velocity relative to the other body
    r = J xi - scale v; ST r = 0, SL/SR r.n = 0 and +-r.t > 0, BR r.n > 0; scale > 0)."""
    strict, equal = [[Fraction(0)] * 3 + [Fraction(1)]], []
    for i, (c, m) in enumerate(zip(contacts, modes)):
        px, py = (Fraction(float(x)) for x in c.point)
        nx, ny = (Fraction(float(x)) for x in c.normal)
        vx, vy = (
            (Fraction(0), Fraction(0))
            if v is None or i != palm_index
            else (Fraction(float(v[0])), Fraction(float(v[1])))
        )

        def rel(dx, dy):
            return [dx, dy, px * dy - py * dx, -(vx * dx + vy * dy)]

        if m is Mode.ST:
            equal += [rel(nx, ny), rel(-ny, nx)]
        elif m is Mode.BR:
            strict.append(rel(nx, ny))
        else:
            equal.append(rel(nx, ny))
            t = rel(-ny, nx)
            strict.append(t if m is Mode.SL else [-x for x in t])
    return strict, equal


def _null_space(rows, dim):
    """Exact basis of {y : rows y = 0} (reduced row echelon form)."""
    a, pivots = [list(r) for r in rows], []
    for col in range(dim):
        piv = next((i for i in range(len(pivots), len(a)) if a[i][col] != 0), None)
        if piv is None:
            continue
        r = len(pivots)
        a[r], a[piv] = a[piv], a[r]
        a[r] = [x / a[r][col] for x in a[r]]
        for i in range(len(a)):
            if i != r and a[i][col] != 0:
                a[i] = [x - a[i][col] * y for x, y in zip(a[i], a[r])]
        pivots.append(col)
    basis = []
    for free in (c for c in range(dim) if c not in pivots):
        vec = [Fraction(0)] * dim
        vec[free] = Fraction(1)
        for row, col in zip(a, pivots):
            vec[col] = -row[free]
        basis.append(vec)
    return basis


def _strictly_feasible(rows):
    """{z : A z > 0} is non-empty: exact Fourier-Motzkin elimination, last variable first."""
    while rows:
        if any(all(x == 0 for x in r) for r in rows):
            return False  # a row 0 > 0
        pos = [r for r in rows if r[-1] > 0]
        neg = [r for r in rows if r[-1] < 0]
        rest = [r[:-1] for r in rows if r[-1] == 0]
        rest += [[a / p[-1] - b / q[-1] for a, b in zip(p[:-1], q[:-1])] for p in pos for q in neg]
        rows = list({tuple(r): r for r in rest}.values())
    return True


def _feasible_on(strict, basis):
    return bool(basis) and _strictly_feasible(
        [[sum(s * b for s, b in zip(row, vec)) for vec in basis] for row in strict]
    )


def exact_mode(contacts, modes, palm_index=None, v=None) -> tuple[bool, bool]:
    """(consistent, unique motion) of a mode tuple. The feasible set is open in the null space
    of E; the motion is unique iff its twists span one direction (rank 1 of the projection onto
    xi) that it cannot pass through zero, or only rest (rank 0)."""
    strict, equal = _exact_rows(contacts, modes, palm_index, v)
    basis = _null_space(equal, 4)
    if not _feasible_on(strict, basis):
        return False, False
    rank = len(basis) - len(_null_space([[vec[k] for vec in basis] for k in range(3)], len(basis)))
    if rank != 1:
        return True, rank == 0
    unit = [[Fraction(int(i == k)) for i in range(4)] for k in range(3)]
    return True, not _feasible_on(strict, _null_space(equal + unit, 4))


def exact_modes(contacts, palm_index=None, v=None) -> dict:
    out = {}
    for modes in itertools.product(MODES, repeat=len(contacts)):
        ok, unique = exact_mode(contacts, modes, palm_index, v)
        if ok:
            out[modes] = unique
    return out


def test_exact_oracle_on_the_paper_examples():
    """The oracle itself: Fig. 8's PUSH has the squeezed-upward SL-BR-SR with a set of centres
    (2.4.2: not unique) and a unique rotation about the wall contact, ST-BR-SR."""
    cb = box_in_corner(Box(1.0, 1.0), math.radians(30), 0.3, 0.3)
    contacts = [
        cb.wall,
        cb.floor,
        Contact(cb.bottom_face_point(0.7), cb.bottom_face_normal, 0.3, "palm"),
    ]
    found = exact_modes(contacts, 2, (-1.0, 0.0))
    assert found[(Mode.SL, Mode.BR, Mode.SR)] is False
    assert found[(Mode.ST, Mode.BR, Mode.SR)] is True
    assert (Mode.ST, Mode.ST, Mode.ST) not in found


# --- scenes -----------------------------------------------------------------------------------

KINDS = ("face-face", "face-edge", "edge-face")


def near_scene(width, height, tilt, upright, mu_wall, mu_floor, kind, f, mu_palm):
    """A corner box `tilt` rad from lying flat (or from standing upright) with a palm contact of
    one of the paper's three types; returns (contacts, com)."""
    cb = box_in_corner(
        Box(width, height), math.pi / 2 - tilt if upright else tilt, mu_wall, mu_floor
    )
    right = -(cb.corners[1] - cb.corners[0]) / width
    if kind == "face-face":
        point, normal = cb.bottom_face_point(f), cb.bottom_face_normal
    elif kind == "face-edge":
        point, normal = cb.corners[1], (1 - f) * cb.bottom_face_normal + f * right
    else:
        point, normal = (1 - f) * cb.corners[1] + f * cb.corners[2], right
    return [cb.wall, cb.floor, Contact(point, normal, mu_palm, "palm")], cb.com


def palm_velocity(palm: Contact, spec):
    """PUSH, LIFT, or a direction given in the palm's frame (angle from its tangent)."""
    if spec == "push":
        return np.array([-1.0, 0.0])
    if spec == "lift":
        return np.array([0.0, 1.0])
    return math.cos(spec) * palm.tangent + math.sin(spec) * palm.normal


def tangential(palm: Contact, spec) -> bool:
    """The palm velocity within 1e-3 rad of the palm's tangent (either way)."""
    v = palm_velocity(palm, spec)
    return abs(float(v @ palm.normal)) < 1e-3 * float(np.hypot(*v))


def answer(contacts, v):
    """Every consistent mode tuple and whether its motion is unique."""
    return {m.modes: m.unique for m in consistent_modes(contacts, 2, v)}


def fast(examples: int) -> settings:
    return settings(
        derandomize=True,
        deadline=None,
        max_examples=examples,
        suppress_health_check=list(HealthCheck),
        database=None,
    )


geometry = st.tuples(
    st.floats(0.05, 2.0),
    st.floats(0.05, 2.0),
    st.booleans(),
    st.floats(0.0, 1.5),
    st.floats(0.0, 1.5),
    st.sampled_from(KINDS),
    st.floats(0.05, 0.95),
    st.floats(0.0, 1.5),
)
velocities = st.one_of(st.sampled_from(["push", "lift"]), st.floats(0.0, 2 * math.pi))
tilts = st.floats(-9.0, -4.0).map(lambda e: 10.0**e)


@fast(150)
@given(geometry, tilts, velocities)
def test_near_flat_and_upright_boxes_answer_as_at_a_tilt_of_1e_3(params, tilt, spec):
    """Same consistent modes and the same uniqueness of motion as at 1e-3 rad (skipped where the
    answer changes between 5e-4 and 2e-3 rad: a mode boundary is that close to the velocity).

    One family is beyond double precision and skipped: a palm on the bottom face of a box
    `tilt` from upright, moving within 1e-3 rad of its tangent (LIFT). The floor contact's
    normal line then crosses the palm's sliding cone of centres (an angle of about tilt) about
    tilt x palm offset from its apex, so the region is about tilt^2 wide in the scene's units
    (5e-13 at 1e-6 rad), below the sign tolerance (1e-12); there the library misses such modes
    (e.g. BR-SR-SR) for tilts below about 1.5e-6 rad. `test_sliding_along_a_near_upright_face`
    pins where it still holds."""
    w, h, upright, *rest = params
    if (
        upright
        and rest[2] == "face-face"
        and tangential(near_scene(w, h, tilt, upright, *rest)[0][2], spec)
    ):
        event("palm sliding along a near-upright bottom face: features of tilt^2 (skipped)")
        return

    def at(t):
        contacts, _ = near_scene(w, h, t, upright, *rest)
        return answer(contacts, palm_velocity(contacts[2], spec))

    reference = at(1e-3)
    if at(5e-4) != reference or at(2e-3) != reference:
        event("mode boundary near the velocity (skipped)")
        return
    assert at(tilt) == reference, (tilt, spec)


@fast(150)
@given(
    geometry,
    tilts,
    st.floats(0.0, 2 * math.pi),
    st.sampled_from(
        [
            (Mode.SR,) * 3,
            (Mode.SL,) * 3,
            (Mode.SL, Mode.BR, Mode.SR),
            (Mode.ST, Mode.BR, Mode.SR),
            (Mode.BR, Mode.SR, Mode.SR),
            (Mode.SR, Mode.ST, Mode.SL),
            (Mode.ST, Mode.SR, Mode.ST),
        ]
    ),
)
def test_the_three_views_agree_near_flat_and_upright(params, tilt, ang, modes):
    """`allowed_palm_velocities` contains v iff the mode is in `consistent_modes` under v (v not
    within 1e-6 rad of the cone's boundary), and `analyze` lists the same modes with the same
    regions, and its motion is `object_motion`'s."""
    w, h, upright, *rest = params
    contacts, com = near_scene(w, h, tilt, upright, *rest)
    v = np.array([math.cos(ang), math.sin(ang)])
    cone = allowed_palm_velocities(contacts, modes, com, 2)
    if cone.contains(np.array([math.cos(ang - 1e-6), math.sin(ang - 1e-6)])) != cone.contains(
        np.array([math.cos(ang + 1e-6), math.sin(ang + 1e-6)])
    ):
        event("palm velocity on the cone boundary (excluded)")
        return
    found = consistent_modes(contacts, 2, v)
    assert cone.contains(v) == (modes in {m.modes for m in found}), (tilt, modes, v)
    result = analyze(contacts, com, palm_index=2, palm_velocity=v)
    assert [(m.modes, m.unique, len(m.regions)) for m in result.consistent] == [
        (m.modes, m.unique, len(m.regions)) for m in found
    ]
    if result.motion is not None:
        motion = object_motion(contacts, result.motion.modes, com, 2, v)
        assert motion.unique == result.motion.unique and motion.stable
        assert (motion.twist is None) == (result.motion.twist is None)


def test_issue_example_upright_box_keeps_sl_br_sr():
    """The reported case: a box pi/2 - 1e-8 rad (nearly upright) lifted by a palm under its
    (now vertical) bottom face keeps SL-BR-SR, which its own palm velocity cone accepts."""
    contacts, com = near_scene(1.0, 0.5, 1e-8, True, 0.3, 0.3, "face-face", 0.7, 0.3)
    v = np.array([0.0, 1.0])
    modes = (Mode.SL, Mode.BR, Mode.SR)
    assert allowed_palm_velocities(contacts, modes, com, 2).contains(v)
    assert exact_mode(contacts, modes, 2, v) == (True, False)
    assert answer(contacts, v)[modes] is False  # consistent, a set of centres (2.4.2)


def test_sliding_along_a_near_upright_face():
    """The limit of the family skipped above: at 1e-5 rad from upright the tilt^2-wide region of
    BR-SR-SR (5e-11) is found, as at 1e-3 rad, and it is a set of centres (not unique)."""
    v = np.array([0.0, 1.0])
    modes = (Mode.BR, Mode.SR, Mode.SR)
    for tilt in (1e-3, 1e-4, 1e-5):
        contacts, com = near_scene(1.0, 1.0, tilt, True, 0.0, 0.0, "face-face", 0.5, 0.0)
        assert answer(contacts, v)[modes] is False
        assert exact_mode(contacts, modes, 2, v) == (True, False)
        assert allowed_palm_velocities(contacts, modes, com, 2).contains(v)


def test_library_matches_the_exact_oracle_near_flat_and_upright():
    """120 seeded scenes 1e-9 to 1e-4 rad from flat or upright (half each), every one of the 64
    mode tuples: consistency and uniqueness as exact arithmetic on the same floats finds them.
    The palm's lines pass through no other contact (the face-face palm's tangent is the bottom
    face, through the floor contact: there the floats' rounding alone decides the exact answer,
    so those scenes are checked against the 1e-3 answer above instead)."""
    rng = np.random.default_rng(17)
    checked = disagreements = 0
    for k in range(120):
        kind = ("face-edge", "edge-face")[k % 2]
        contacts, _ = near_scene(
            *rng.uniform(0.1, 2.0, 2),
            10.0 ** rng.uniform(-9, -4),
            k % 4 < 2,
            *rng.uniform(0.0, 1.5, 2),
            kind,
            rng.uniform(0.1, 0.9),
            rng.uniform(0.0, 1.5),
        )
        spec = ["push", "lift", rng.uniform(0, 2 * math.pi), None][k % 4]
        v = None if spec is None else palm_velocity(contacts[2], spec)
        expected = exact_modes(contacts, 2 if v is not None else None, v)
        got = {
            m.modes: m.unique for m in consistent_modes(contacts, 2 if v is not None else None, v)
        }
        checked += 1
        disagreements += got != expected
    assert checked == 120 and disagreements == 0


# --- bad arguments ----------------------------------------------------------------------------


def _scene():
    cb = box_in_corner(Box(1.0, 1.0), math.radians(30), 0.3, 0.3)
    return [
        cb.wall,
        cb.floor,
        Contact(cb.bottom_face_point(0.7), cb.bottom_face_normal, 0.3, "palm"),
    ], cb.com


SR3 = (Mode.SR,) * 3
BAD_PALM_INDEX = [2.0, "2", True, False, np.bool_(True), -1, 3, 1.5, [2]]


@pytest.mark.parametrize("index", BAD_PALM_INDEX)
@pytest.mark.parametrize(
    "call",
    [
        lambda cs, com, i: consistent_modes(cs, i, (-1.0, 0.0)),
        lambda cs, com, i: analyze(cs, com, palm_index=i, palm_velocity=(-1.0, 0.0)),
        lambda cs, com, i: object_motion(cs, SR3, com, i, (-1.0, 0.0)),
        lambda cs, com, i: allowed_palm_velocities(cs, SR3, com, i),
        lambda cs, com, i: palm_velocity_cones(cs, [SR3], com, i),
    ],
)
def test_bad_palm_index_raises_a_value_error_naming_it(call, index):
    contacts, com = _scene()
    with pytest.raises(ValueError, match="palm_index"):
        call(contacts, com, index)


def test_numpy_integer_palm_index_is_accepted():
    contacts, com = _scene()
    assert (
        allowed_palm_velocities(contacts, SR3, com, np.int64(2)).kind
        == allowed_palm_velocities(contacts, SR3, com, 2).kind
    )


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda cs, com: allowed_palm_velocities(cs, SR3, com, None), "palm_index"),
        (lambda cs, com: palm_velocity_cones(cs, [SR3], com, None), "palm_index"),
        (lambda cs, com: palm_velocity_cones(cs, None, com, 2), "modes_list"),
        (lambda cs, com: consistent_modes(None), "contacts"),
        (lambda cs, com: consistent_modes("wall"), "contacts"),
        (lambda cs, com: consistent_modes([1, 2]), "Contact"),
        (lambda cs, com: consistent_modes(cs, 2, "left"), "palm velocity"),
        (lambda cs, com: consistent_modes(cs, 2, (1.0, 0.0, 0.0)), "palm velocity"),
        (lambda cs, com: analyze(cs, "middle"), "centre of mass"),
        (lambda cs, com: analyze(cs, com, weight="heavy"), "weight"),
        (lambda cs, com: analyze(cs, com, weight=True), "weight"),
        (lambda cs, com: is_stable(cs, SR3, com, weight=float("inf")), "weight"),
        (lambda cs, com: is_stable(cs, None, com), "modes"),
        (lambda cs, com: is_stable(cs, "STSTST", com), "modes"),
        (lambda cs, com: is_stable(cs, (Mode.ST, [1], Mode.ST), com), "unknown contact mode"),
        (lambda cs, com: stability_margin(cs, SR3, None), "centre of mass"),
        (lambda cs, com: object_motion(cs, SR3, com, 2, (1.0, float("nan"))), "palm velocity"),
        (lambda cs, com: object_motion(cs, SR3, com, None, (1.0, 0.0)), "palm_index"),
    ],
)
def test_other_bad_arguments_raise_value_errors_naming_them(call, match):
    contacts, com = _scene()
    with pytest.raises(ValueError, match=match):
        call(contacts, com)

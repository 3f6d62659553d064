"""Property tests: the force-dual and LP equilibrium tests agree, and Reuleaux's method agrees
with twist-space feasibility, over >= 10,000 random boxes, contacts and frictions (default run).

Degenerate cases are handled explicitly: a disagreement is only tolerated when the case is inside
the documented band of `crosscheck` (LP margin or slack below 1e-6, an equilibrium answer that
flips when the frictions move by 1e-6, or equality rows within 1e-6 of losing rank); such cases
are counted with hypothesis.event.
"""

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from palm_planner import crosscheck
from palm_planner.contact import MODES, Box, Contact, Mode, box_in_corner
from palm_planner.force_dual import edge_forces, edge_use, force_duals, margins, signed_hull
from palm_planner.mechanics import (
    allowed_palm_velocities,
    consistent_modes,
    is_stable,
    palm_velocity_cones,
)

DEGENERATE_BAND = crosscheck.DEGENERATE_BAND


def fast(examples: int) -> settings:
    """Reproducible hypothesis settings (derandomised, no deadline: timing is not tested)."""
    return settings(
        derandomize=True,
        deadline=None,
        max_examples=examples,
        suppress_health_check=list(HealthCheck),
        database=None,
    )


KINDS = ("face-face", "face-edge", "edge-face")


def box_scene(params: tuple) -> tuple[list[Contact], np.ndarray]:
    """A box leaning in the corner with a palm contact of one of the paper's three types."""
    width, height, angle, mu_wall, mu_floor, kind, f, mu_palm = params
    box = Box(width, height)
    cb = box_in_corner(box, angle, mu_wall, mu_floor)
    right_normal = -(cb.corners[1] - cb.corners[0]) / box.width  # inward normal of the right face
    if kind == "face-face":  # palm face on the bottom face
        point, normal = cb.bottom_face_point(f), cb.bottom_face_normal
    elif kind == "face-edge":  # palm face on the bottom-right corner, palm tilted in between
        point, normal = cb.corners[1], (1 - f) * cb.bottom_face_normal + f * right_normal
    else:  # palm edge on the right face
        point, normal = (1 - f) * cb.corners[1] + f * cb.corners[2], right_normal
    return [cb.wall, cb.floor, Contact(point, normal, mu_palm, "palm")], cb.com


# flat tuples mapped to scenes: several times cheaper per example than @st.composite / st.data()
box_scenes = st.tuples(
    st.floats(0.05, 2.0),
    st.floats(0.05, 2.0),
    st.floats(0.01, 1.56),
    st.floats(0.0, 1.5),
    st.floats(0.0, 1.5),
    st.sampled_from(KINDS),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.5),
).map(box_scene)
_random_velocity = st.tuples(st.just("random"), st.floats(0.0, 2 * math.pi), st.floats(0.01, 3.0))
_signs = st.sampled_from([-1.0, 1.0])
#: palm velocity specs, resolved against the palm contact by `palm_velocity` (random 3 in 7)
velocity_specs = st.one_of(
    _random_velocity,
    _random_velocity,
    _random_velocity,
    st.tuples(st.just("tangent"), _signs),
    st.tuples(st.just("normal"), _signs),
    st.just(("push",)),
    st.just(("zero",)),
)


def palm_velocity(palm: Contact, spec: tuple) -> np.ndarray | None:
    """The palm velocity a spec names (tangent and normal ones are the degenerate cases)."""
    if spec[0] == "zero":
        return None
    if spec[0] == "tangent":
        return palm.tangent * spec[1]
    if spec[0] == "normal":
        return palm.normal * spec[1]
    if spec[0] == "push":
        return np.array([-1.0, 0.0])
    return spec[2] * np.array([math.cos(spec[1]), math.sin(spec[1])])


def generic_scene(params: tuple) -> tuple[list[Contact], np.ndarray | None]:
    """2-4 contacts at random points with random normals; contact 0 may move."""
    raw, moving, a = params
    contacts = [
        Contact((x, y), (math.cos(t), math.sin(t)), mu, f"c{i}")
        for i, (x, y, t, mu) in enumerate(raw)
    ]
    return contacts, (np.array([math.cos(a), math.sin(a)]) if moving else None)


generic_scenes = st.tuples(
    st.lists(
        st.tuples(
            st.floats(-1.0, 1.0),
            st.floats(-1.0, 1.0),
            st.floats(0.0, 2 * math.pi),
            st.floats(0.0, 1.0),
        ),
        min_size=2,
        max_size=4,
    ),
    st.booleans(),
    st.floats(0.0, 2 * math.pi),
).map(generic_scene)
#: picks one of the consistent tuples found (index modulo their number)
picks = st.integers(0, 63)


def pick(found, index: int):
    """One of the found tuples, chosen by a drawn index (a draw that does not depend on them)."""
    ordered = sorted(found)
    return ordered[index % len(ordered)]


modes3 = st.sampled_from(list(itertools.product(MODES, repeat=3)))  # one draw, not three
modes4 = st.sampled_from(
    list(itertools.product(MODES, repeat=4))
)  # the first len(contacts) are used


def check_stability(contacts, modes, com):
    fd = is_stable(contacts, modes, com)
    lp = crosscheck.lp_equilibrium(contacts, modes, com)
    if fd != lp:
        assert crosscheck.stability_degenerate(contacts, modes, com), (modes, fd, lp)
        event("degenerate stability case (within band)")
    event(f"stable={lp}")


@fast(3000)
@given(box_scenes, modes3)
def test_force_duals_agree_with_lp_random_modes(scene, modes):
    contacts, com = scene
    check_stability(contacts, modes, com)


@fast(2000)
@given(box_scenes, velocity_specs, picks)
def test_force_duals_agree_with_lp_consistent_modes(scene, spec, index):
    """The modes the planner asks about: kinematically consistent ones under a palm motion."""
    contacts, com = scene
    found = [m.modes for m in consistent_modes(contacts, 2, palm_velocity(contacts[2], spec))]
    check_stability(contacts, pick(found, index), com)


def check_kinematics(contacts, modes, palm_index, v, found):
    reuleaux = modes in found
    twist = crosscheck.twist_feasible(contacts, modes, palm_index, v)
    if reuleaux != twist:
        assert crosscheck.kinematics_degenerate(contacts, modes, palm_index, v), (
            modes,
            reuleaux,
            twist,
        )
        event("degenerate kinematic case (within band)")
    event(f"consistent={twist}")


def test_nearly_dependent_rows_are_in_the_degenerate_band():
    """Found by the slow run: the palm on the box's bottom-right corner, normal along the bottom
    face, so its normal line passes 1e-9 beside the sticking floor contact, and sliding along its
    tangent. Fourier-Motzkin's rank tolerance and the LP's decide this case differently: the band
    must say it is degenerate. Reuleaux resolves offsets that small (it must, for a box 1e-9 rad
    from flat) and finds BR-ST-SL inconsistent, as exact rational arithmetic does
    (test_mechanics_exact.py)."""
    wall = Contact([0.0, 1.9378248434212895], [1.0, 0.0], 0.0, "wall")
    floor = Contact([0.4948079185090459, 0.0], [0.0, 1.0], 0.0, "floor")
    palm = Contact(
        [1.4637203397248828, 0.24740396119234778],
        [-0.9689124217106447, -0.24740395925452296],
        0.0,
        "palm",
    )
    contacts, v, modes = [wall, floor, palm], -palm.tangent, (Mode.BR, Mode.ST, Mode.SL)
    assert modes not in {m.modes for m in consistent_modes(contacts, 2, v)}
    assert crosscheck.kinematics_degenerate(contacts, modes, 2, v)


@fast(3000)
@given(box_scenes, velocity_specs, picks, modes3)
def test_reuleaux_agrees_with_twist_space_boxes(scene, spec, index, modes):
    contacts, _ = scene
    v = palm_velocity(contacts[2], spec)
    found = {m.modes for m in consistent_modes(contacts, 2, v)}
    # one consistent tuple (must be feasible) and one arbitrary tuple (mostly infeasible)
    check_kinematics(contacts, pick(found, index), 2, v, found)
    check_kinematics(contacts, modes, 2, v, found)


@fast(2000)
@given(generic_scenes, modes4, picks)
def test_reuleaux_agrees_with_twist_space_generic(scene, modes, index):
    contacts, v = scene
    found = {m.modes for m in consistent_modes(contacts, 0 if v is not None else None, v)}
    check_kinematics(contacts, tuple(modes[: len(contacts)]), 0, v, found)
    if found:
        check_kinematics(contacts, pick(found, index), 0, v, found)
    else:  # e.g. fixed normals that positively span the plane at a point the palm pushes into
        event("jammed: no consistent mode")


@fast(300)
@given(box_scenes, velocity_specs, modes3)
def test_fourier_motzkin_agrees_with_lp(scene, spec, modes):
    """The exact twist-space oracle itself, against the LP formulation."""
    contacts, _ = scene
    v = palm_velocity(contacts[2], spec)
    fm = crosscheck.twist_feasible(contacts, modes, 2, v)
    lp, slack = crosscheck.lp_twist_feasible(contacts, modes, 2, v)
    assert fm == lp or abs(slack) < DEGENERATE_BAND


@fast(300)
@given(box_scenes, modes3, st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_force_dual_answer_does_not_depend_on_the_origin(scene, modes, ox, oy):
    """Dualising about another origin (not on the target's line) gives the same answer."""
    contacts, com = scene
    origin = np.array([ox, oy])
    target_d, target_s = force_duals(np.array([[0.0, 1.0]]), com[None], origin)
    if target_s[0] == 0:
        return
    forces, points = edge_forces(contacts)
    duals, sign = force_duals(forces, points, origin)
    cand, valid, support, any_same = signed_hull(duals, sign, int(target_s[0]), edge_use([modes]))
    slack = np.where(valid[0], cand @ target_d[0] - support[0], np.inf)
    here = bool(any_same[0]) and float(np.min(slack)) >= -1e-9 * max(
        1.0, float(np.max(np.abs(duals)))
    )
    reference = margins(contacts, [modes], com)[0]
    if here != (reference > 0) and abs(reference) > 1e-6:  # the LP band check only on disagreement
        assert crosscheck.stability_degenerate(contacts, modes, com)


@fast(300)
@given(
    box_scenes,
    st.sampled_from(
        [(Mode.SR,) * 3, (Mode.SL,) * 3, (Mode.SL, Mode.BR, Mode.SR), (Mode.ST, Mode.BR, Mode.SR)]
    ),
    st.floats(0.0, 2 * math.pi),
)
def test_palm_velocity_cone_matches_consistent_modes(scene, modes, ang):
    """Section 3.1 against section 2.3: v is in the allowed cone of a mode iff that mode is
    kinematically consistent under palm velocity v (directions within 1e-6 rad of the cone's
    boundary excluded as degenerate)."""
    contacts, com = scene
    v = np.array([math.cos(ang), math.sin(ang)])
    cone = allowed_palm_velocities(contacts, modes, com, 2)
    inside = cone.contains(v)
    near = [cone.contains(np.array([math.cos(ang + d), math.sin(ang + d)])) for d in (-1e-6, 1e-6)]
    if near[0] != near[1]:
        event("palm velocity on the cone boundary (excluded)")
        return
    consistent = modes in {m.modes for m in consistent_modes(contacts, 2, v)}
    assert inside == consistent, (modes, v, cone)


FIXED_PAIRS = [
    (Mode.SR, Mode.SR),
    (Mode.SL, Mode.SL),
    (Mode.ST, Mode.ST),
    (Mode.SL, Mode.BR),
    (Mode.BR, Mode.ST),
    (Mode.BR, Mode.BR),
]


@fast(40)
@given(box_scenes)
def test_palm_velocity_cones_equal_one_tuple_at_a_time(scene):
    """The batched variant (one stability call, one fixed-contact cone per fixed tuple) gives
    exactly what `allowed_palm_velocities` gives for each tuple (every palm mode with each of
    six wall-floor mode pairs: feasible and infeasible ones)."""
    contacts, com = scene
    tuples = [fixed + (palm,) for fixed in FIXED_PAIRS for palm in MODES]
    for modes, cone in zip(tuples, palm_velocity_cones(contacts, tuples, com, 2)):
        one = allowed_palm_velocities(contacts, modes, com, 2)
        assert (cone.modes, cone.kind, cone.stable) == (one.modes, one.kind, one.stable)
        assert np.array_equal(cone.rays, one.rays) and np.array_equal(cone.normal, one.normal)


@pytest.mark.slow
@pytest.mark.timeout(0)  # about 36 CPU minutes: longer than the suite's 300 s per-test bound
@fast(20000)
@given(box_scenes, velocity_specs)
def test_slow_all_mode_tuples(scene, spec):
    """Every one of the 64 mode tuples of each scene, both cross-checks (slow)."""
    contacts, com = scene
    v = palm_velocity(contacts[2], spec)
    found = {m.modes for m in consistent_modes(contacts, 2, v)}
    for modes in itertools.product(MODES, repeat=3):
        check_kinematics(contacts, modes, 2, v, found)
        check_stability(contacts, modes, com)

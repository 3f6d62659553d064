"""Property tests: the force-dual and LP equilibrium tests agree, and Reuleaux's method agrees
with twist-space feasibility, over >= 10,000 random boxes, contacts and frictions (default run).

Degenerate cases are handled explicitly: a disagreement is only tolerated when the case is inside
the documented band of `crosscheck` (LP margin or slack below 1e-6, or an equilibrium answer that
flips when the frictions move by 1e-6); such cases are counted with hypothesis.event.
"""
import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from palm_planner import crosscheck
from palm_planner.contact import MODES, Box, Contact, Mode, box_in_corner
from palm_planner.force_dual import force_duals, margins
from palm_planner.mechanics import allowed_palm_velocities, consistent_modes, is_stable

DEGENERATE_BAND = crosscheck.DEGENERATE_BAND


def fast(examples: int) -> settings:
    """Reproducible hypothesis settings (derandomised, no deadline: timing is not tested)."""
    return settings(derandomize=True, deadline=None, max_examples=examples,
                    suppress_health_check=list(HealthCheck), database=None)


@st.composite
def box_scenes(draw):
    """A box leaning in the corner with a palm contact of one of the paper's three types."""
    box = Box(draw(st.floats(0.05, 2.0)), draw(st.floats(0.05, 2.0)))
    cb = box_in_corner(box, draw(st.floats(0.01, 1.56)), draw(st.floats(0.0, 1.5)), draw(st.floats(0.0, 1.5)))
    kind = draw(st.sampled_from(["face-face", "face-edge", "edge-face"]))
    right_normal = -(cb.corners[1] - cb.corners[0]) / box.width  # inward normal of the right face
    if kind == "face-face":  # palm face on the bottom face
        point, normal = cb.bottom_face_point(draw(st.floats(0.0, 1.0))), cb.bottom_face_normal
    elif kind == "face-edge":  # palm face on the bottom-right corner, palm tilted in between
        s = draw(st.floats(0.0, 1.0))
        point, normal = cb.corners[1], (1 - s) * cb.bottom_face_normal + s * right_normal
    else:  # palm edge on the right face
        f = draw(st.floats(0.0, 1.0))
        point, normal = (1 - f) * cb.corners[1] + f * cb.corners[2], right_normal
    palm = Contact(point, normal, draw(st.floats(0.0, 1.5)), "palm")
    return [cb.wall, cb.floor, palm], cb.com


@st.composite
def palm_velocities(draw, contacts):
    palm = contacts[2]
    choice = draw(st.sampled_from(["random", "random", "random", "tangent", "normal", "push", "zero"]))
    if choice == "zero":
        return None
    if choice == "tangent":
        return palm.tangent * draw(st.sampled_from([-1.0, 1.0]))
    if choice == "normal":
        return palm.normal * draw(st.sampled_from([-1.0, 1.0]))
    if choice == "push":
        return np.array([-1.0, 0.0])
    ang = draw(st.floats(0.0, 2 * math.pi))
    return draw(st.floats(0.01, 3.0)) * np.array([math.cos(ang), math.sin(ang)])


@st.composite
def generic_scenes(draw):
    """2-4 contacts at random points with random normals; contact 0 may move."""
    n = draw(st.integers(2, 4))
    contacts = []
    for i in range(n):
        p = [draw(st.floats(-1.0, 1.0)) for _ in range(2)]
        a = draw(st.floats(0.0, 2 * math.pi))
        contacts.append(Contact(p, (math.cos(a), math.sin(a)), draw(st.floats(0.0, 1.0)), f"c{i}"))
    v = None
    if draw(st.booleans()):
        a = draw(st.floats(0.0, 2 * math.pi))
        v = np.array([math.cos(a), math.sin(a)])
    return contacts, v


modes3 = st.tuples(*[st.sampled_from(MODES)] * 3)


def check_stability(contacts, modes, com):
    fd = is_stable(contacts, modes, com)
    lp = crosscheck.lp_equilibrium(contacts, modes, com)
    if fd != lp:
        assert crosscheck.stability_degenerate(contacts, modes, com), (modes, fd, lp)
        event("degenerate stability case (within band)")
    event(f"stable={lp}")


@fast(3000)
@given(box_scenes(), modes3)
def test_force_duals_agree_with_lp_random_modes(scene, modes):
    contacts, com = scene
    check_stability(contacts, modes, com)


@fast(2000)
@given(box_scenes(), st.data())
def test_force_duals_agree_with_lp_consistent_modes(scene, data):
    """The modes the planner asks about: kinematically consistent ones under a palm motion."""
    contacts, com = scene
    v = data.draw(palm_velocities(contacts))
    found = consistent_modes(contacts, 2, v)
    region = data.draw(st.sampled_from(found))
    check_stability(contacts, region.modes, com)


def check_kinematics(contacts, modes, palm_index, v, found):
    reuleaux = modes in found
    twist = crosscheck.twist_feasible(contacts, modes, palm_index, v)
    if reuleaux != twist:
        assert crosscheck.kinematics_degenerate(contacts, modes, palm_index, v), (modes, reuleaux, twist)
        event("degenerate kinematic case (within band)")
    event(f"consistent={twist}")


@fast(3000)
@given(box_scenes(), st.data())
def test_reuleaux_agrees_with_twist_space_boxes(scene, data):
    contacts, _ = scene
    v = data.draw(palm_velocities(contacts))
    found = {m.modes for m in consistent_modes(contacts, 2, v)}
    # one consistent tuple (must be feasible) and one arbitrary tuple (mostly infeasible)
    check_kinematics(contacts, data.draw(st.sampled_from(sorted(found))), 2, v, found)
    check_kinematics(contacts, data.draw(modes3), 2, v, found)


@fast(2000)
@given(generic_scenes(), st.data())
def test_reuleaux_agrees_with_twist_space_generic(scene, data):
    contacts, v = scene
    found = {m.modes for m in consistent_modes(contacts, 0 if v is not None else None, v)}
    modes = data.draw(st.tuples(*[st.sampled_from(MODES)] * len(contacts)))
    check_kinematics(contacts, modes, 0, v, found)
    if found:
        check_kinematics(contacts, data.draw(st.sampled_from(sorted(found))), 0, v, found)
    else:  # e.g. fixed normals that positively span the plane at a point the palm pushes into
        event("jammed: no consistent mode")


@fast(300)
@given(box_scenes(), st.data())
def test_fourier_motzkin_agrees_with_lp(scene, data):
    """The exact twist-space oracle itself, against the LP formulation."""
    contacts, _ = scene
    v = data.draw(palm_velocities(contacts))
    modes = data.draw(modes3)
    fm = crosscheck.twist_feasible(contacts, modes, 2, v)
    lp, slack = crosscheck.lp_twist_feasible(contacts, modes, 2, v)
    assert fm == lp or abs(slack) < DEGENERATE_BAND


@fast(300)
@given(box_scenes(), modes3, st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_force_dual_answer_does_not_depend_on_the_origin(scene, modes, ox, oy):
    """Dualising about another origin (not on the target's line) gives the same answer."""
    from palm_planner.force_dual import edge_forces, edge_use, signed_hull
    contacts, com = scene
    origin = np.array([ox, oy])
    target_d, target_s = force_duals(np.array([[0.0, 1.0]]), com[None], origin)
    if target_s[0] == 0:
        return
    forces, points = edge_forces(contacts)
    duals, sign = force_duals(forces, points, origin)
    cand, valid, support, any_same = signed_hull(duals, sign, int(target_s[0]), edge_use([modes]))
    slack = np.where(valid[0], cand @ target_d[0] - support[0], np.inf)
    here = bool(any_same[0]) and float(np.min(slack)) >= -1e-9 * max(1.0, float(np.max(np.abs(duals))))
    reference = margins(contacts, [modes], com)[0]
    if abs(reference) > 1e-6 and not crosscheck.stability_degenerate(contacts, modes, com):
        assert here == (reference > 0)


@fast(300)
@given(box_scenes(), st.data())
def test_palm_velocity_cone_matches_consistent_modes(scene, data):
    """Section 3.1 against section 2.3: v is in the allowed cone of a mode iff that mode is
    kinematically consistent under palm velocity v (directions within 1e-6 rad of the cone's
    boundary excluded as degenerate)."""
    contacts, com = scene
    modes = data.draw(st.sampled_from([(Mode.SR,) * 3, (Mode.SL,) * 3, (Mode.SL, Mode.BR, Mode.SR),
                                       (Mode.ST, Mode.BR, Mode.SR)]))
    ang = data.draw(st.floats(0.0, 2 * math.pi))
    v = np.array([math.cos(ang), math.sin(ang)])
    cone = allowed_palm_velocities(contacts, modes, com, 2)
    inside = cone.contains(v)
    near = [cone.contains(np.array([math.cos(ang + d), math.sin(ang + d)])) for d in (-1e-6, 1e-6)]
    if near[0] != near[1]:
        event("palm velocity on the cone boundary (excluded)")
        return
    consistent = modes in {m.modes for m in consistent_modes(contacts, 2, v)}
    assert inside == consistent, (modes, v, cone)


@pytest.mark.slow
@fast(20000)
@given(box_scenes(), st.data())
def test_slow_all_mode_tuples(scene, data):
    """Every one of the 64 mode tuples of each scene, both cross-checks (slow)."""
    contacts, com = scene
    v = data.draw(palm_velocities(contacts))
    found = {m.modes for m in consistent_modes(contacts, 2, v)}
    for modes in itertools.product(MODES, repeat=3):
        check_kinematics(contacts, modes, 2, v, found)
        check_stability(contacts, modes, com)

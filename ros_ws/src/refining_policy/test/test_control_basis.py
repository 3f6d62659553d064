"""Null-space composition: the subordinate never changes a superior's task velocity."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from refining_policy.control_basis import (
    Task,
    damped_pinv,
    force_task,
    null_space_projector,
    orientation_task,
    position_task,
    rotation_error,
    stack,
    subject_to,
)


def random_task(rng, name, rows, n):
    return Task(name, rng.normal(size=rows), rng.normal(size=(rows, n)), rng.normal(size=rows))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(4, 12),
    rows1=st.integers(1, 3),
    rows2=st.integers(1, 6),
)
def test_subordinate_does_not_change_superior_velocity(seed, n, rows1, rows2):
    rng = np.random.default_rng(seed)
    sup = random_task(rng, "sup", rows1, n)
    sub = random_task(rng, "sub", rows2, n)
    alone = subject_to(sup)
    both = subject_to(sup, sub)
    assert np.allclose(sup.jacobian @ both, sup.jacobian @ alone, atol=1e-9)
    # The subordinate did contribute something (otherwise the check above is trivial).
    assert np.linalg.norm(both - alone) > 1e-6


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), depth=st.integers(2, 4))
def test_any_depth_keeps_every_superior(seed, depth):
    rng = np.random.default_rng(seed)
    n = 3 * depth + 2
    tasks = [random_task(rng, f"t{i}", 3, n) for i in range(depth)]
    for k in range(1, depth):
        upper = subject_to(*tasks[:k])
        full = subject_to(*tasks)
        for t in tasks[:k]:
            assert np.allclose(t.jacobian @ full, t.jacobian @ upper, atol=1e-8)


def test_free_null_space_achieves_both():
    rng = np.random.default_rng(3)
    n = 9
    sup, sub = random_task(rng, "a", 3, n), random_task(rng, "b", 4, n)
    qdot = subject_to(sup, sub, damping=1e-8)
    assert np.allclose(sup.jacobian @ qdot, sup.velocity, atol=1e-6)
    assert np.allclose(sub.jacobian @ qdot, sub.velocity, atol=1e-6)


def test_conflict_resolved_in_favour_of_superior():
    # Both tasks want the same joint: the superior wins, the subordinate gets nothing.
    j = np.array([[1.0, 0.0]])
    sup = Task("sup", np.zeros(1), j, np.array([0.0]))
    sub = Task("sub", np.ones(1), j, np.array([1.0]))
    assert np.allclose(subject_to(sup, sub), 0.0)
    assert np.allclose(subject_to(sub, sup), [1.0, 0.0])


def test_projector_is_exact_and_damped_pinv_bounded_at_singularity():
    rng = np.random.default_rng(1)
    j = rng.normal(size=(3, 7))
    n = null_space_projector(j)
    assert np.abs(j @ n).max() < 1e-12
    assert np.allclose(n @ n, n)
    singular = np.array([[1.0, 0.0], [1.0, 1e-9]])
    assert np.linalg.norm(damped_pinv(singular, 1e-2)) < 1e3
    assert np.allclose(
        damped_pinv(j, 1e-9) @ j @ damped_pinv(j, 1e-9), damped_pinv(j, 1e-9), atol=1e-6
    )


def test_position_task_restricted_to_axes_and_speed_limited():
    p = np.array([[0.0, 0.0, 0.0]])
    ref = np.array([[1.0, 2.0, 0.5]])
    jac = np.eye(3)[None]
    full = position_task("p", p, jac, ref, gain=10.0, max_speed=0.1)
    assert np.isclose(np.linalg.norm(full.velocity), 0.1)
    assert np.allclose(
        full.velocity / np.linalg.norm(full.velocity), ref[0] / np.linalg.norm(ref[0])
    )
    line = position_task(
        "p", p, jac, ref, gain=1.0, max_speed=10.0, axes=np.array([[[1, 0, 0], [0, 1, 0]]])
    )
    assert np.allclose(line.error, [1.0, 2.0])


@pytest.mark.parametrize("axis", [np.array([0, 0, 1.0]), np.array([1.0, 1.0, 0]) / np.sqrt(2)])
@pytest.mark.parametrize("angle", [0.3, -1.2, np.pi - 1e-3])
def test_rotation_error_recovers_axis_angle(axis, angle):
    from scipy.spatial.transform import Rotation

    r0 = Rotation.from_euler("xyz", [0.2, -0.4, 0.9]).as_matrix()
    ref = Rotation.from_rotvec(axis * angle).as_matrix() @ r0
    assert np.allclose(rotation_error(r0, ref), axis * angle, atol=1e-6)
    task = orientation_task("r", r0[None], np.eye(3)[None], ref[None], gain=1.0, max_rate=0.1)
    assert np.isclose(np.linalg.norm(task.velocity), 0.1)


def test_force_task_moves_away_from_excess_force_and_toward_missing_force():
    t = force_task(
        "f", forces=[5.0, 0.0], references=[2.0, 2.0], jacobians=np.eye(2), gain=0.01, max_speed=1.0
    )
    assert t.velocity[0] < 0 < t.velocity[1]
    assert np.allclose(t.error, [-3.0, 2.0])


def test_stack_concatenates_rows():
    rng = np.random.default_rng(0)
    a, b = random_task(rng, "a", 2, 5), random_task(rng, "b", 3, 5)
    s = stack("ab", [a, b])
    assert s.jacobian.shape == (5, 5) and np.allclose(s.velocity[2:], b.velocity)

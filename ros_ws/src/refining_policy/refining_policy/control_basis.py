"""Control basis (section III of the refinement paper): primitives and null-space composition.

Each primitive turns a sensor reading and a reference into a `Task`: the task error, the task
Jacobian (task rows x joints) and the desired task velocity. `subject_to` composes tasks by
priority, so that a subordinate acts only in the null space of its superiors; the paper writes
this `subordinate ◁ superior`. No rclpy here: the node and the benchmarks call these functions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Singular values below this (relative to the largest) count as zero in the projectors.
RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Task:
    """One control objective: error e, Jacobian J and desired task velocity xd (rows match)."""

    name: str
    error: np.ndarray
    jacobian: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:
        rows = self.jacobian.shape[0]
        if self.error.shape != (rows,) or self.velocity.shape != (rows,):
            raise ValueError(f"task {self.name}: error, velocity and Jacobian rows disagree")


def _svd_inverse(jacobian: np.ndarray, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Damped pseudo-inverse and the rows spanning J's row space, from one SVD."""
    u, s, vt = np.linalg.svd(jacobian, full_matrices=False)
    pinv = (vt.T * (s / (s * s + damping * damping))) @ u.T
    rank = int(np.sum(s > RANK_TOLERANCE * max(s[0], 1.0))) if len(s) else 0
    return pinv, vt[:rank]


def damped_pinv(jacobian: np.ndarray, damping: float = 1e-3) -> np.ndarray:
    """Damped least-squares pseudo-inverse J^T (J J^T + l^2 I)^-1: bounded near singularities."""
    return _svd_inverse(jacobian, damping)[0]


def null_space_projector(jacobian: np.ndarray) -> np.ndarray:
    """N = I - J^+ J with the exact (rank-truncated) pseudo-inverse, so that J N = 0 exactly.

    The damped inverse is right for solving a task but would leak a little subordinate motion
    into the superior's task space; the projector must not leak, so it truncates instead.
    """
    n = jacobian.shape[1]
    if jacobian.shape[0] == 0:
        return np.eye(n)
    v = _svd_inverse(jacobian, 0.0)[1]
    return np.eye(n) - v.T @ v


def clamp_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    """Scale `vector` down to norm `limit` (keeps its direction): a speed limit per task."""
    norm = float(np.linalg.norm(vector))
    return vector if norm <= limit or norm == 0.0 else vector * (limit / norm)


def stack(name: str, tasks: list[Task]) -> Task:
    """Concurrent objectives of equal priority (e.g. both palms) as one task."""
    return Task(name, np.concatenate([t.error for t in tasks]),
                np.vstack([t.jacobian for t in tasks]), np.concatenate([t.velocity for t in tasks]))


def subject_to(*tasks: Task, damping: float = 1e-3) -> np.ndarray:
    """Joint velocity for `tasks[-1] ◁ ... ◁ tasks[0]` (first = highest priority), any depth.

    Recursive task-priority resolution: each task is solved for what its superiors left undone,
    inside the null space left by all of them, so it never changes a superior's task velocity,
    and when the null space is free every task is achieved.
    """
    if not tasks:
        raise ValueError("subject_to needs at least one task")
    n = tasks[0].jacobian.shape[1]
    qdot = np.zeros(n)
    projector = np.eye(n)
    for task in tasks:
        if task.jacobian.shape[1] != n:
            raise ValueError(f"task {task.name} has {task.jacobian.shape[1]} joints, expected {n}")
        if task.jacobian.shape[0] == 0:
            continue
        projected = task.jacobian @ projector
        pinv, rows = _svd_inverse(projected, damping)
        # Project once more so that damping never lets motion escape the superiors' null space.
        qdot = qdot + projector @ (pinv @ (task.velocity - task.jacobian @ qdot))
        projector = projector - (projector @ rows.T) @ rows
    return qdot


def position_task(name: str, positions: np.ndarray, jacobians: np.ndarray, references: np.ndarray,
                  gain: float, max_speed: float, axes: np.ndarray | None = None) -> Task:
    """pi_p: control points (k x 3, linear Jacobians k x 3 x n) toward reference positions.

    `axes` (k x a x 3) restricts each point to the given unit directions (rows of the task), as
    comply's `pi_p(p_palm, x_line)` does to keep the palm on its line normal to the object.
    """
    jacobians = np.asarray(jacobians, float)
    rows_e, rows_j, rows_v = [np.zeros(0)], [np.zeros((0, jacobians.shape[-1]))], [np.zeros(0)]
    for i, (p, jac, ref) in enumerate(zip(positions, jacobians, references)):
        basis = np.eye(3) if axes is None else np.asarray(axes[i])
        err = basis @ (ref - p)
        rows_e.append(err)
        rows_j.append(basis @ jac)
        rows_v.append(clamp_norm(gain * err, max_speed))
    return Task(name, np.concatenate(rows_e), np.vstack(rows_j), np.concatenate(rows_v))


def rotation_error(rotation: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world frame) rotating `rotation` onto `reference`."""
    r = reference @ rotation.T
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos))
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    sin2 = float(np.linalg.norm(axis))
    if sin2 < 1e-12:
        if angle < 1e-6:
            return np.zeros(3)
        # 180 deg: the axis is the eigenvector of r with eigenvalue 1.
        w, v = np.linalg.eigh((r + r.T) / 2.0)
        return angle * v[:, int(np.argmax(w))]
    return angle * axis / sin2


def orientation_task(name: str, rotations: np.ndarray, jacobians: np.ndarray, references: np.ndarray,
                     gain: float, max_rate: float) -> Task:
    """pi_r: control frames (k x 3 x 3, angular Jacobians k x 3 x n) toward reference orientations."""
    errs = [rotation_error(r, ref) for r, ref in zip(rotations, references)]
    return Task(name, np.concatenate(errs), np.vstack(list(jacobians)),
                np.concatenate([clamp_norm(gain * e, max_rate) for e in errs]))


def force_task(name: str, forces: np.ndarray, references: np.ndarray, jacobians: np.ndarray,
               gain: float, max_speed: float) -> Task:
    """pi_f: move each contact along its pushing direction by admittance, v = k (f_ref - f).

    `forces` are the measured normal forces (N, positive pressing), `jacobians` (k x n) the rows
    mapping joint velocity to each contact's velocity along its pushing direction. A measured
    force above the reference moves the contact away, which is how pi_f(p, 0) "moves the palm
    away from applied forces".
    """
    err = np.asarray(references, float) - np.asarray(forces, float)
    vel = np.clip(gain * err, -max_speed, max_speed)
    jac = np.asarray(jacobians, float)
    return Task(name, err, jac if jac.ndim == 2 else jac[None], vel)

"""Control basis (section III of the refinement paper): primitives and null-space composition.

Each primitive turns a sensor reading and a reference into a `Task`: the task error, the task
Jacobian (task rows x joints) and the desired task velocity. `subject_to` composes tasks by
priority, so that a subordinate acts only in the null space of its superiors; the paper writes
this `subordinate ◁ superior`. No rclpy here: the node and the benchmarks call these functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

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


def _svd(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Economy SVD by LAPACK's gesdd called directly: the routine np.linalg.svd calls, without its
    per-call overhead (about half the cost at the controllers' 6 x 12)."""
    shape = matrix.shape
    if min(shape) == 0:
        return np.linalg.svd(matrix, full_matrices=False)
    lwork = _SVD_LWORK.get(shape)
    if lwork is None:
        lwork = _SVD_LWORK[shape] = int(
            lapack.dgesdd_lwork(*shape, compute_uv=1, full_matrices=0)[0]
        )
    u, s, vt, info = lapack.dgesdd(matrix, compute_uv=1, full_matrices=0, lwork=lwork)
    if info != 0:
        return np.linalg.svd(matrix, full_matrices=False)  # raises LinAlgError as it always did
    return u, s, vt


_SVD_LWORK: dict[tuple[int, int], int] = {}


def _svd_inverse(jacobian: np.ndarray, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Damped pseudo-inverse and the rows spanning J's row space, from one SVD."""
    u, s, vt = _svd(jacobian)
    pinv = (vt.T * (s / (s * s + damping * damping))) @ u.T
    rank = int(np.count_nonzero(s > RANK_TOLERANCE * max(s[0], 1.0))) if len(s) else 0
    return pinv, vt[:rank]


def _damped_solve(
    jacobian: np.ndarray, gram: np.ndarray, residual: np.ndarray, damping: float
) -> np.ndarray:
    """J^+ r with the damped pseudo-inverse J^T (J J^T + l^2 I)^-1, by a Cholesky solve of the
    small normal equations (`gram` = J J^T): the same inverse as the SVD's V S / (S^2 + l^2) U^T
    at a fraction of the cost, where the row space (for a projector) is not needed."""
    damped = gram + _scaled_eye(len(gram), damping * damping)
    _, x, info = lapack.dposv(damped, residual)
    if (
        info != 0
    ):  # not positive definite: no damping on a singular J (the SVD's answer, NaN or not)
        return _svd_inverse(jacobian, damping)[0] @ residual
    return jacobian.T @ x


_EYES: dict[tuple[int, float], np.ndarray] = {}


def _scaled_eye(n: int, scale: float) -> np.ndarray:
    """`scale * I` (n x n), kept: subject_to needs the same few every cycle. Read-only."""
    eye = _EYES.get((n, scale))
    if eye is None:
        eye = _EYES[(n, scale)] = scale * np.eye(n)
        eye.flags.writeable = False
    return eye


def _row_space(jacobian: np.ndarray) -> np.ndarray | None:
    """Orthonormal rows spanning J's row space, of the rank the SVD would give it (`_svd_inverse`),
    by QR with column pivoting of J^T (a fraction of the SVD's cost); None when R's diagonal does
    not prove that rank, and then the SVD decides.

    With column pivoting, |r_kk| / 2^k <= sigma_k <= sqrt(m) |r_kk| and |r_11| <= sigma_1 <=
    sqrt(m) |r_11|, so a diagonal entry clearly above the SVD's threshold (RANK_TOLERANCE
    max(sigma_1, 1)) keeps its row and one clearly below drops it; the rows the controllers see
    are either O(0.1) or rounding noise (lift's position rows once the squeeze's normals are
    projected out), six orders of magnitude from the threshold on either side.
    """
    m = jacobian.shape[0]
    qr, _, tau, _, info = lapack.dgeqp3(jacobian.T)
    if info != 0:
        return None
    diagonal = np.abs(np.diagonal(qr)).tolist()
    root_m = math.sqrt(m)
    keep_above = RANK_TOLERANCE * max(root_m * diagonal[0], 1.0)  # >= the SVD's threshold
    drop_below = RANK_TOLERANCE * max(diagonal[0], 1.0)  # <= the SVD's threshold
    rank = 0
    while rank < len(diagonal) and diagonal[rank] > 2.0 ** (rank + 1) * keep_above:
        rank += 1
    if any(root_m * d >= drop_below for d in diagonal[rank:]):
        return None
    if rank == 0:
        return np.zeros((0, jacobian.shape[1]))
    q, _, info = lapack.dorgqr(qr[:, :rank], tau[:rank])
    return q.T if info == 0 else None


def _solve_and_rows(
    jacobian: np.ndarray, residual: np.ndarray, damping: float
) -> tuple[np.ndarray, np.ndarray]:
    """(J^+ r with the damped inverse, rows spanning J's row space), as `_svd_inverse` gives
    them."""
    rows = _row_space(jacobian)
    if rows is None:
        pinv, rows = _svd_inverse(jacobian, damping)
        return pinv @ residual, rows
    return _damped_solve(jacobian, jacobian @ jacobian.T, residual, damping), rows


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
    norm = math.sqrt(vector.dot(vector))  # np.linalg.norm's own formula, without its overhead
    return vector if norm <= limit or norm == 0.0 else vector * (limit / norm)


def _clamped_rows(rows: list[list[float]], gain: float, limit: float) -> np.ndarray:
    """clamp_norm(gain * row, limit) for each row, concatenated: in floats, as the one or two
    palms' few numbers cost less so than as numpy calls."""
    out = []
    for row in rows:
        scaled = [gain * x for x in row]
        norm = math.sqrt(sum(x * x for x in scaled))
        out.extend(scaled if norm <= limit or norm == 0.0 else [x * (limit / norm) for x in scaled])
    return np.array(out)


def stack(name: str, tasks: list[Task]) -> Task:
    """Concurrent objectives of equal priority (e.g. both palms) as one task."""
    return Task(
        name,
        np.concatenate([t.error for t in tasks]),
        np.vstack([t.jacobian for t in tasks]),
        np.concatenate([t.velocity for t in tasks]),
    )


def subject_to(*tasks: Task, damping: float = 1e-3) -> np.ndarray:
    """Joint velocity for `tasks[-1] ◁ ... ◁ tasks[0]` (first = highest priority), any depth.

    Recursive task-priority resolution: each task is solved for what its superiors left undone,
    inside the null space left by all of them, so it never changes a superior's task velocity,
    and when the null space is free every task is achieved. Each task's damped solve is a
    Cholesky solve of its small normal equations, its row space (for the projector) a pivoted QR
    that proves the SVD's rank (the SVD itself only when it does not); the last task leaves no
    projector, so it needs no row space, and the first sees the identity projector and zero
    velocity, so its products with them are skipped (exact).
    """
    if not tasks:
        raise ValueError("subject_to needs at least one task")
    n = tasks[0].jacobian.shape[1]
    for task in tasks:
        if task.jacobian.shape[1] != n:
            raise ValueError(f"task {task.name} has {task.jacobian.shape[1]} joints, expected {n}")
    active = [task for task in tasks if task.jacobian.shape[0]]
    if not active:
        return np.zeros(n)
    qdot = projector = None  # zero, the identity
    for task in active[:-1]:
        if projector is None:
            step, rows = _solve_and_rows(task.jacobian, task.velocity, damping)
            qdot, projector = step, _scaled_eye(n, 1.0) - rows.T @ rows
        else:
            step, rows = _solve_and_rows(
                task.jacobian @ projector, task.velocity - task.jacobian @ qdot, damping
            )
            # Project once more so that damping never lets motion escape the superiors' null space.
            qdot = qdot + projector @ step
            projector = projector - (projector @ rows.T) @ rows
    task = active[-1]
    if projector is None:
        return _damped_solve(task.jacobian, task.jacobian @ task.jacobian.T, task.velocity, damping)
    projected = task.jacobian @ projector
    step = _damped_solve(
        projected, projected @ projected.T, task.velocity - task.jacobian @ qdot, damping
    )
    return qdot + projector @ step


def position_task(
    name: str,
    positions: np.ndarray,
    jacobians: np.ndarray,
    references: np.ndarray,
    gain: float,
    max_speed: float,
    axes: np.ndarray | None = None,
) -> Task:
    """pi_p: control points (k x 3, linear Jacobians k x 3 x n) toward reference positions.

    `axes` (k x a x 3) restricts each point to the given unit directions (rows of the task), as
    comply's `pi_p(p_palm, x_line)` does to keep the palm on its line normal to the object.
    All points in one batched expression: per-point numpy calls would be most of this task's cost.
    """
    jacobians = np.asarray(jacobians, float)
    n = jacobians.shape[-1]
    k = min(len(positions), len(jacobians), len(references))
    if k == 0:
        return Task(name, np.zeros(0), np.zeros((0, n)), np.zeros(0))
    diff = np.asarray(references, float)[:k] - np.asarray(positions, float)[:k]  # k x 3
    jacobians = jacobians[:k]
    if axes is None:
        err, rows = diff, jacobians.reshape(-1, n)
    else:
        basis = np.asarray(axes, float)[:k]  # k x a x 3
        err, rows = (basis @ diff[:, :, None])[:, :, 0], (basis @ jacobians).reshape(-1, n)
    return Task(name, err.reshape(-1), rows, _clamped_rows(err.tolist(), gain, max_speed))


def _axis_angle(r: list[list[float]]) -> list[float]:
    """Axis-angle vector of the rotation matrix `r` (rows, as floats: no numpy per element)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    cos = min(max((r00 + r11 + r22 - 1.0) / 2.0, -1.0), 1.0)
    angle = math.acos(cos)
    ax, ay, az = r21 - r12, r02 - r20, r10 - r01
    sin2 = math.sqrt(ax * ax + ay * ay + az * az)
    if sin2 < 1e-12:
        if angle < 1e-6:
            return [0.0, 0.0, 0.0]
        # 180 deg: the axis is the eigenvector of r with eigenvalue 1.
        m = np.array(r)
        w, v = np.linalg.eigh((m + m.T) / 2.0)
        return (angle * v[:, int(np.argmax(w))]).tolist()
    return [angle * ax / sin2, angle * ay / sin2, angle * az / sin2]


def rotation_error(rotation: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world frame) rotating `rotation` onto `reference`."""
    return np.array(_axis_angle((reference @ rotation.T).tolist()))


def orientation_task(
    name: str,
    rotations: np.ndarray,
    jacobians: np.ndarray,
    references: np.ndarray,
    gain: float,
    max_rate: float,
) -> Task:
    """pi_r: control frames (k x 3 x 3, angular Jacobians k x 3 x n) toward reference
    orientations."""
    rotations, references = np.asarray(rotations, float), np.asarray(references, float)
    k = min(len(rotations), len(references))
    relative = references[:k] @ rotations[:k].transpose(
        0, 2, 1
    )  # every frame's error rotation at once
    errs = [_axis_angle(r) for r in relative.tolist()]
    jacobians = np.asarray(jacobians, float)
    return Task(
        name,
        np.array(errs).reshape(-1),
        jacobians.reshape(-1, jacobians.shape[-1]),
        _clamped_rows(errs, gain, max_rate),
    )


def force_task(
    name: str,
    forces: np.ndarray,
    references: np.ndarray,
    jacobians: np.ndarray,
    gain: float,
    max_speed: float,
) -> Task:
    """pi_f: move each contact along its pushing direction by admittance, v = k (f_ref - f).

    `forces` are the measured normal forces (N, positive pressing), `jacobians` (k x n) the rows
    mapping joint velocity to each contact's velocity along its pushing direction. A measured
    force above the reference moves the contact away, which is how pi_f(p, 0) "moves the palm
    away from applied forces".
    """
    err = np.asarray(references, float) - np.asarray(forces, float)
    vel = np.minimum(np.maximum(gain * err, -max_speed), max_speed)  # np.clip, without its overhead
    jac = np.asarray(jacobians, float)
    return Task(name, err, jac if jac.ndim == 2 else jac[None], vel)

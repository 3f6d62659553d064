"""Independent oracles for the mechanics: wrench-space LP and twist-space feasibility.

They share nothing with the force-dual and Reuleaux code paths except the contact model, so that
agreement is evidence (see the property tests and docs/mechanics.md):

* `lp_equilibrium` / `lp_margin`: is the negated gravity wrench a non-negative combination of the
  contact-force generators the modes allow? (scipy.optimize.linprog, HiGHS)
* `twist_feasible`: is there an object twist (and, with a moving palm, a positive motion scale)
  realising every contact's mode? Solved exactly by Fourier-Motzkin elimination on the
  homogeneous system {rows > 0, rows = 0} in (vx, vy, omega, scale); `lp_twist_feasible` solves
  the same question by a slack-maximising LP.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from .contact import Contact, Mode, rot90

#: coefficients below this are zero in the Fourier-Motzkin elimination (rows are unit)
FM_TOL = 1e-9


def _wrenches(contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float):
    """Unit-force generator wrenches (3, k) and the unit target, torques about com over scale."""
    com = np.asarray(com, dtype=float)
    pts = np.array([c.point for c in contacts])
    scale = max(float(np.max(np.hypot(*(pts - com).T))), 1e-9)
    cols = []
    for c, m in zip(contacts, modes):
        n, t = c.normal, rot90(c.normal)
        edges = {
            Mode.ST: (n + c.mu * t, n - c.mu * t),
            Mode.SL: (n - c.mu * t,),
            Mode.SR: (n + c.mu * t,),
            Mode.BR: (),
        }[Mode(m)]
        arm = (c.point - com) / scale
        for f in edges:
            f = f / np.linalg.norm(f)
            cols.append([f[0], f[1], arm[0] * f[1] - arm[1] * f[0]])
    g = np.array(cols).reshape(-1, 3).T
    return g, np.array([0.0, 1.0, 0.0]) * np.sign(weight)


def lp_equilibrium(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> bool:
    """Feasibility of G lambda = -gravity, lambda >= 0 (torques about the centre of mass)."""
    g, target = _wrenches(contacts, modes, com, weight)
    if g.shape[1] == 0:
        return False
    res = linprog(np.zeros(g.shape[1]), A_eq=g, b_eq=target, bounds=(0, None), method="highs")
    return res.status == 0


def lp_margin(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> float:
    """Signed robustness of equilibrium in wrench space (unit target, torques over scene size):
    > 0 the largest r with target +- r e_j reachable for every axis j; < 0 minus the infinity-norm
    distance from the target to the reachable cone."""
    g, target = _wrenches(contacts, modes, com, weight)
    k = g.shape[1]
    if k == 0:
        return -1.0
    # outside distance: min s  s.t. -s <= G l - target <= s, l >= 0
    c = np.zeros(k + 1)
    c[-1] = 1.0
    a_ub = np.block([[g, -np.ones((3, 1))], [-g, -np.ones((3, 1))]])
    b_ub = np.concatenate([target, -target])
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=[(0, None)] * k + [(0, None)], method="highs")
    if res.status == 0 and res.fun > 1e-12:
        return -float(res.fun)
    # inside margin: max r s.t. G l_d = target + r d for d in {+-e_j}, l_d >= 0, r <= 1
    dirs = np.concatenate([np.eye(3), -np.eye(3)])
    nd = len(dirs)
    nv = nd * k + 1
    a_eq = np.zeros((3 * nd, nv))
    b_eq = np.zeros(3 * nd)
    for q, d in enumerate(dirs):
        a_eq[3 * q : 3 * q + 3, q * k : (q + 1) * k] = g
        a_eq[3 * q : 3 * q + 3, -1] = -d
        b_eq[3 * q : 3 * q + 3] = target
    c = np.zeros(nv)
    c[-1] = -1.0
    res = linprog(c, A_eq=a_eq, b_eq=b_eq, bounds=[(0, None)] * (nv - 1) + [(0, 1)], method="highs")
    return float(-res.fun) if res.status == 0 else 0.0


def mode_system(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    palm_index: int | None,
    palm_velocity: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The twist-space system of a mode tuple in y = (vx, vy, omega, scale):
    (strict rows S with S y > 0, equality rows E with E y = 0), all rows unit.

    The relative velocity at contact i is r_i = J_i xi - scale * v_i (v_i the palm velocity at
    the palm, zero elsewhere) and the mode requires ST: r = 0; SL: r.n = 0, r.t > 0;
    SR: r.n = 0, r.t < 0; BR: r.n > 0. scale > 0 is always required.
    """
    strict, equal = [np.array([0.0, 0.0, 0.0, 1.0])], []
    for i, (c, m) in enumerate(zip(contacts, modes)):
        v = (
            np.zeros(2)
            if palm_velocity is None or i != palm_index
            else np.asarray(palm_velocity, float)
        )
        n, t = c.normal, rot90(c.normal)

        def rel(d: np.ndarray) -> np.ndarray:
            """Row giving r . d."""
            return np.array([d[0], d[1], c.point[0] * d[1] - c.point[1] * d[0], -float(v @ d)])

        m = Mode(m)
        if m is Mode.ST:
            equal += [rel(n), rel(t)]
        elif m is Mode.BR:
            strict.append(rel(n))
        else:
            equal.append(rel(n))
            strict.append(rel(t) if m is Mode.SL else -rel(t))
    strict = np.array(strict)
    equal = np.array(equal).reshape(-1, 4)
    return strict, equal


def _nullspace(e: np.ndarray, dim: int) -> np.ndarray:
    if len(e) == 0:
        return np.eye(dim)
    _, s, vt = np.linalg.svd(e / np.linalg.norm(e, axis=1, keepdims=True))
    rank = int(np.sum(s > FM_TOL))
    return vt[rank:].T


def strictly_feasible(a: np.ndarray) -> bool:
    """Exact test of {z : A z > 0} != {} by Fourier-Motzkin elimination (rows normalised)."""
    a = np.asarray(a, dtype=float)
    while True:
        if len(a) == 0:
            return True
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms <= FM_TOL):
            return False  # a row 0 > 0
        a = a / norms[:, None]
        if a.shape[1] == 0:
            return False
        col = a[:, -1]
        pos, neg, zero = a[col > FM_TOL], a[col < -FM_TOL], a[np.abs(col) <= FM_TOL]
        if a.shape[1] == 1:  # one variable left: a lower and an upper bound at 0 clash
            return not (len(pos) and len(neg))
        rest = zero[:, :-1]
        if len(pos) and len(neg):
            # z_last > -p'z/p_last for p in pos, z_last < n'z/|n_last| for n in neg
            pp = pos[:, :-1] / pos[:, -1:]
            nn = neg[:, :-1] / -neg[:, -1:]
            comb = (pp[:, None, :] + nn[None, :, :]).reshape(-1, a.shape[1] - 1)
            rest = np.concatenate([rest, comb])
        a = rest


def twist_feasible(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    palm_index: int | None = None,
    palm_velocity: np.ndarray | None = None,
) -> bool:
    """Whether some motion (or rest) realises the modes, decided exactly in twist space."""
    strict, equal = mode_system(contacts, modes, palm_index, palm_velocity)
    basis = _nullspace(equal, 4)
    if basis.shape[1] == 0:
        return False
    return strictly_feasible(strict @ basis)


def lp_twist_feasible(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    palm_index: int | None = None,
    palm_velocity: np.ndarray | None = None,
) -> tuple[bool, float]:
    """LP form of `twist_feasible`: max s with S y >= s, E y = 0, |y| <= 1; returns (s > tol, s)."""
    strict, equal = mode_system(contacts, modes, palm_index, palm_velocity)
    c = np.zeros(5)
    c[-1] = -1.0
    a_ub = np.column_stack([-strict, np.ones(len(strict))])
    a_eq = np.column_stack([equal, np.zeros(len(equal))]) if len(equal) else None
    b_eq = np.zeros(len(equal)) if len(equal) else None
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=np.zeros(len(strict)),
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=[(-1, 1)] * 4 + [(None, 1)],
        method="highs",
    )
    s = float(-res.fun) if res.status == 0 else -np.inf
    return s > 1e-9, s


#: the documented degenerate band: |LP margin| or |LP slack| below this, or (stability) an LP
#: answer that changes when every friction coefficient moves by FRICTION_BAND, or (kinematics)
#: equality rows within this of losing rank
DEGENERATE_BAND = 1e-6
FRICTION_BAND = 1e-6
#: singular values below this are rounding noise of exactly dependent rows
ROUNDING = 1e-12


def stability_degenerate(
    contacts: list[Contact], modes: tuple[Mode, ...], com: np.ndarray, weight: float = 1.0
) -> bool:
    """Whether equilibrium under the modes is within the degenerate band: the LP margin is tiny,
    or the answer jumps under a friction change of FRICTION_BAND (e.g. a box wedged between a
    wall and a nearly frictionless palm is held for any mu > 0 by forces growing like 1/mu)."""
    if abs(lp_margin(contacts, modes, com, weight)) < DEGENERATE_BAND:
        return True
    answers = set()
    for delta in (-FRICTION_BAND, 0.0, FRICTION_BAND):
        moved = [Contact(c.point, c.normal, max(c.mu + delta, 0.0), c.name) for c in contacts]
        answers.add(lp_equilibrium(moved, modes, com, weight))
    return len(answers) > 1


def kinematics_degenerate(
    contacts: list[Contact],
    modes: tuple[Mode, ...],
    palm_index: int | None = None,
    palm_velocity: np.ndarray | None = None,
) -> bool:
    """Whether the mode tuple is within the degenerate band: its twist-space slack (LP) is tiny,
    or its unit equality rows are nearly but not exactly dependent (a singular value between
    ROUNDING and DEGENERATE_BAND), so that each method's rank tolerance decides the answer: e.g.
    a palm sliding along its tangent with its normal line through a sticking floor contact to
    1e-9 (found by hypothesis: the palm on the box's corner, normal along the bottom face)."""
    if abs(lp_twist_feasible(contacts, modes, palm_index, palm_velocity)[1]) < DEGENERATE_BAND:
        return True
    _, equal = mode_system(contacts, modes, palm_index, palm_velocity)
    if len(equal) == 0:
        return False
    s = np.linalg.svd(equal / np.linalg.norm(equal, axis=1, keepdims=True), compute_uv=False)
    return bool(np.any((s > ROUNDING) & (s < DEGENERATE_BAND)))

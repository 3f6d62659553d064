"""Object estimator: honest covariance (Monte Carlo), drift, touch refinement shrinks variance."""

import math

import numpy as np
import pytest
from scipy import stats

from refining_policy.estimator import EstimatorParams, ObjectEstimator, PoseHistory, TouchContact

TRUE = np.array([2.0, 1.0, 0.5, 0.3])  # box in odom: x, y, z, yaw


def detect(rng, robot, sigma):
    """A detection of TRUE in base_link from robot pose (x, y, yaw), noise sigma (4,)."""
    c, s = math.cos(robot[2]), math.sin(robot[2])
    dx, dy = TRUE[0] - robot[0], TRUE[1] - robot[1]
    exact = np.array([c * dx + s * dy, -s * dx + c * dy, TRUE[2], TRUE[3] - robot[2]])
    return exact + rng.normal(0, sigma), np.diag(np.asarray(sigma) ** 2)


def test_first_detection_transforms_to_odom():
    est = ObjectEstimator()
    robot = (1.0, -1.0, 0.7)
    z, r = detect(np.random.default_rng(0), robot, np.array([1e-9] * 4))
    est.update_vision(z, r, robot)
    assert est.mean == pytest.approx(TRUE, abs=1e-6)


def test_covariance_is_honest_monte_carlo():
    """Normalised estimation error squared follows chi-square(4): the covariance is not
    optimistic."""
    rng = np.random.default_rng(1)
    nees = []
    sigma = np.array([0.05, 0.08, 0.03, 0.05])
    for _ in range(300):
        est = ObjectEstimator(EstimatorParams(drift_per_metre=0.0, drift_per_radian=0.0))
        for k in range(10):
            robot = (0.1 * k, -0.2, 0.05 * k)
            est.update_vision(*detect(rng, robot, sigma), robot)
        err = est.mean - TRUE
        nees.append(err @ np.linalg.solve(est.cov, err))
    lo, hi = stats.chi2.ppf([0.005, 0.995], 4 * 300) / 300
    assert lo < np.mean(nees) < hi


def test_variance_shrinks_with_detections_and_grows_with_motion():
    rng = np.random.default_rng(2)
    est = ObjectEstimator()
    sig = []
    for _ in range(5):
        est.update_vision(*detect(rng, (0, 0, 0), [0.1, 0.1, 0.05, 0.1]), (0, 0, 0))
        sig.append(est.position_sigma)
    assert all(b < a for a, b in zip(sig, sig[1:]))
    before = est.position_sigma
    est.predict_motion(distance=2.0, rotation=1.0)
    assert est.position_sigma > before


def test_touch_refinement_shrinks_variance_stage_by_stage():
    """Vision far, vision near, then two palms on opposite faces: Fig. 6's falling bars."""
    rng = np.random.default_rng(4)
    est = ObjectEstimator()
    for _ in range(5):
        est.update_vision(*detect(rng, (0, -1.0, 0), [0.15, 0.15, 0.1, 0.2]), (0, -1.0, 0))
    far = est.position_sigma
    for _ in range(5):
        est.update_vision(*detect(rng, (1.4, 0.5, 0), [0.03, 0.03, 0.02, 0.05]), (1.4, 0.5, 0))
    near = est.position_sigma
    yaw_sigma_before = math.sqrt(est.cov[3, 3])
    # Palms on the faces normal to the box's y axis (yaw 0.3): each face 0.1 m from the centre.
    n = np.array([-math.sin(TRUE[3]), math.cos(TRUE[3])])
    left = TouchContact(TRUE[:2] - 0.1 * n, n, 0.1)
    right = TouchContact(TRUE[:2] + 0.1 * n, -n, 0.1)
    est.update_touch([left, right], with_yaw=True)
    touched = est.position_sigma
    assert far > near > touched
    assert math.sqrt(est.cov[3, 3]) < yaw_sigma_before
    # The constrained direction is now known to about the touch noise.
    assert math.sqrt(n @ est.cov[:2, :2] @ n) < 0.006
    assert abs(n @ (est.mean[:2] - TRUE[:2])) < 0.01


def test_yaw_symmetry_of_the_box_face():
    est = ObjectEstimator()
    est.update_vision(np.array([1.0, 0.0, 0.0, 0.02]), np.diag([1e-4, 1e-4, 1e-4, 0.01]), (0, 0, 0))
    # A palm normal along +y is a face normal of a box with yaw 0 (modulo 90 degrees).
    est.update_touch(
        [TouchContact(np.array([1.0, -0.1]), np.array([0.0, 1.0]), 0.1)], with_yaw=True
    )
    assert abs(est.mean[3]) < 0.005


def test_touch_before_any_detection_is_ignored():
    est = ObjectEstimator()
    est.update_touch([TouchContact(np.zeros(2), np.array([1.0, 0.0]), 0.1)], with_yaw=True)
    assert est.mean is None and est.position_sigma == math.inf


def test_carried_box_follows_the_palms_and_keeps_its_covariance():
    est = ObjectEstimator()
    est.update_vision(
        np.array([1.0, 0.2, 0.9, 0.1]), np.diag([1e-4, 1e-4, 1e-4, 1e-3]), (0.5, -0.1, 0.3)
    )
    mean, cov = est.mean.copy(), est.cov.copy()
    est.carry(np.array([0.0, 0.01, 0.12]))
    assert np.allclose(est.mean[:3], mean[:3] + [0.0, 0.01, 0.12]) and est.mean[3] == mean[3]
    assert np.array_equal(est.cov, cov)


def test_pose_history_interpolates_by_stamp_and_forgets_old_poses():
    history = PoseHistory(keep=1.0)
    assert history.at(0.0) is None
    for k in range(30):  # turning on the spot at 1 rad/s through +-pi, 10 Hz
        history.add(
            0.1 * k, (0.01 * k, 0.0, math.atan2(math.sin(0.1 * k + 3.0), math.cos(0.1 * k + 3.0)))
        )
    x, _, yaw = history.at(2.55)
    assert x == pytest.approx(0.255)
    assert math.cos(yaw - (2.55 + 3.0)) == pytest.approx(1.0)  # interpolated across the wrap
    assert history.at(0.5) == history.poses[0] and history.times[0] >= 2.9 - 1.0 - 1e-9
    assert history.at(99.0) == history.poses[-1]
    history.add(0.0, (5.0, 5.0, 0.0))  # time went back: a reset
    assert history.at(2.0) == (5.0, 5.0, 0.0)


def test_a_position_measured_along_one_direction_refines_only_that_direction():
    """The corner's touch: the centre along the heading known to 5 mm, nothing across it."""
    est = ObjectEstimator()
    est.update_vision(
        TRUE + np.array([0.03, 0.02, 0.0, 0.0]), np.diag([0.02**2] * 2 + [1e-4, 0.01]), (0, 0, 0)
    )
    heading = np.array([math.cos(0.5), math.sin(0.5)])
    across = np.array([-heading[1], heading[0]])
    across_before = across @ est.cov[:2, :2] @ across
    est.update_along(heading, float(heading @ TRUE[:2]), 0.005)
    assert math.sqrt(heading @ est.cov[:2, :2] @ heading) < 0.005
    assert abs(heading @ (est.mean[:2] - TRUE[:2])) < 0.003
    assert across @ est.cov[:2, :2] @ across == pytest.approx(across_before)

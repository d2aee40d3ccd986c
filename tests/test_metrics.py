"""Metrics on data small enough to check by hand; the expected values are worked out in comments."""

import numpy as np
import pytest

from dlcc import metrics

# Four repetitions of one commanded pose, m.
ATTAINED = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [2.0, 3.0, 0.0], [2.0, -3.0, 0.0]])
COMMANDED = np.array([-1.0, -4.0, 0.0])


def test_barycentre():
    # x_bar = (1 + 3 + 2 + 2)/4 = 2, y_bar = (0 + 0 + 3 - 3)/4 = 0, z_bar = 0
    assert metrics.barycentre(ATTAINED) == pytest.approx([2.0, 0.0, 0.0])


def test_pose_accuracy():
    # AP_x = 2 - (-1) = 3, AP_y = 0 - (-4) = 4, AP_z = 0; AP = sqrt(9 + 16) = 5
    assert metrics.pose_accuracy_axes(ATTAINED, COMMANDED) == pytest.approx([3.0, 4.0, 0.0])
    assert metrics.pose_accuracy(ATTAINED, COMMANDED) == pytest.approx(5.0)


def test_pose_accuracy_at_the_barycentre_is_zero():
    assert metrics.pose_accuracy(ATTAINED, [2.0, 0.0, 0.0]) == pytest.approx(0.0)


def test_pose_repeatability():
    # l_j = 1, 1, 3, 3; l_bar = 2; sum (l_j - l_bar)^2 = 4; S_l = sqrt(4/3) = 1.1547005
    # RP = 2 + 3 * 1.1547005 = 5.4641016
    assert metrics.pose_repeatability(ATTAINED) == pytest.approx(5.4641016, abs=1e-7)


def test_pose_repeatability_of_identical_poses_is_zero():
    assert metrics.pose_repeatability([[0.1, 0.2, 0.3]] * 3) == pytest.approx(0.0)


def test_pose_repeatability_needs_two_repetitions():
    with pytest.raises(ValueError):
        metrics.pose_repeatability([[0.0, 0.0, 0.0]])


def test_pose_accuracy_planar():
    # barycentre (1, 1); AP = sqrt(1 + 1) = 1.4142136
    attained = [[0.0, 0.0], [2.0, 2.0]]
    assert metrics.pose_accuracy(attained, [0.0, 0.0]) == pytest.approx(1.4142136, abs=1e-7)


ACTUAL = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 2.0]])
DESIRED = np.zeros((4, 3))


def test_path_errors_and_max():
    # Euclidean: 0, sqrt(2) = 1.4142136, 5, 2; inf-norm: 0, 1, 4, 2
    assert metrics.path_errors(ACTUAL, DESIRED) == pytest.approx([0.0, 1.4142136, 5.0, 2.0], abs=1e-7)
    assert metrics.path_errors(ACTUAL, DESIRED, norm="inf") == pytest.approx([0.0, 1.0, 4.0, 2.0])
    assert metrics.max_abs_error(ACTUAL, DESIRED) == pytest.approx(5.0)
    assert metrics.max_abs_error(ACTUAL, DESIRED, norm="inf") == pytest.approx(4.0)


def test_sse_variation_mse_vectors():
    # squared errors 0, 2, 25, 4; SSE = 31; variation = 31/(4 - 2) = 15.5; MSE = 31/4 = 7.75
    assert metrics.sse(ACTUAL, DESIRED) == pytest.approx(31.0)
    assert metrics.sse_variation(ACTUAL, DESIRED) == pytest.approx(15.5)
    assert metrics.mse(ACTUAL, DESIRED) == pytest.approx(7.75)


def test_scalar_path():
    # errors 1, -2, 0.5, 0 -> max 2; SSE = 1 + 4 + 0.25 = 5.25; variation 5.25/2 = 2.625;
    # MSE 5.25/4 = 1.3125
    actual = [1.0, -2.0, 0.5, 0.0]
    desired = [0.0, 0.0, 0.0, 0.0]
    assert metrics.max_abs_error(actual, desired) == pytest.approx(2.0)
    assert metrics.sse(actual, desired) == pytest.approx(5.25)
    assert metrics.sse_variation(actual, desired) == pytest.approx(2.625)
    assert metrics.mse(actual, desired) == pytest.approx(1.3125)


def test_shape_mismatch_and_bad_norm():
    with pytest.raises(ValueError):
        metrics.sse(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError):
        metrics.path_errors(ACTUAL, DESIRED, norm="l1")
    with pytest.raises(ValueError):
        metrics.sse_variation([1.0, 2.0], [0.0, 0.0])


def test_torque_deviation():
    # e = [[1, 2], [2, -2], [0, -4]]: max |e| = [2, 4];
    # rms = [sqrt(5/3), sqrt(24/3)] = [1.2909944, 2.8284271]
    a = np.array([[1.0, 2.0], [3.0, -1.0], [0.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 4.0]])
    max_abs, rms = metrics.torque_deviation(a, b)
    assert max_abs == pytest.approx([2.0, 4.0])
    assert rms == pytest.approx([1.2909944, 2.8284271], abs=1e-7)


# Non-uniform times, two joints.
T = np.array([0.0, 1.0, 3.0, 3.5])
U = np.array([[2.0, 1.0], [2.0, 1.0], [-2.0, 1.0], [-2.0, 1.0]])
W = np.array([[1.0, 0.0], [1.0, 2.0], [1.0, 2.0], [1.0, 0.0]])


def test_actuator_energy():
    # joint 1 power 2, 2, -2, -2 -> |p| = 2 everywhere: 2*1 + 2*2 + 2*0.5 = 7
    # joint 2 power 0, 2, 2, 0: (0+2)/2*1 + (2+2)/2*2 + (2+0)/2*0.5 = 1 + 4 + 0.5 = 5.5
    assert metrics.actuator_energy(T, U, W, per_joint=True) == pytest.approx([7.0, 5.5])
    assert metrics.actuator_energy(T, U, W) == pytest.approx(12.5)


def test_net_work():
    # joint 1: (2+2)/2*1 + (2-2)/2*2 + (-2-2)/2*0.5 = 2 + 0 - 1 = 1; joint 2: 5.5
    assert metrics.net_work(T, U, W, per_joint=True) == pytest.approx([1.0, 5.5])
    assert metrics.net_work(T, U, W) == pytest.approx(6.5)


def test_energy_rejects_unordered_times():
    with pytest.raises(ValueError):
        metrics.actuator_energy([0.0, 2.0, 1.0, 3.0], U, W)


def test_jerk_from_samples():
    # |j|^2 = 1, 9, 1 on t = 0, 1, 2: (1+9)/2 + (9+1)/2 = 10
    assert metrics.jerk_smoothness([0.0, 1.0, 2.0], jerk=[1.0, 3.0, 1.0]) == pytest.approx(10.0)


def test_jerk_from_positions():
    # t = 0, 0.5, ..., 2 (h = 0.5, h^3 = 0.125)
    # q1 = t^3 = 0, 0.125, 1, 3.375, 8:
    #   (3.375 - 3 + 0.375 - 0)/0.125 = 6 and (8 - 10.125 + 3 - 0.125)/0.125 = 6
    # q2 = 2t^3 - t^2 + t = 0, 0.5, 2, 6, 14:
    #   (6 - 6 + 1.5 - 0)/0.125 = 12 and (14 - 18 + 6 - 0.5)/0.125 = 12
    # midpoints 0.75 and 1.25: integrals 36*0.5 = 18 and 144*0.5 = 72
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    q = np.array([[0.0, 0.0], [0.125, 0.5], [1.0, 2.0], [3.375, 6.0], [8.0, 14.0]])
    assert metrics.third_difference(q, 0.5) == pytest.approx(np.array([[6.0, 12.0], [6.0, 12.0]]))
    assert metrics.jerk_smoothness(t, q=q, per_joint=True) == pytest.approx([18.0, 72.0])
    assert metrics.jerk_smoothness(t, q=q) == pytest.approx(90.0)


def test_jerk_argument_checks():
    t = np.array([0.0, 0.5, 1.0, 1.7, 2.0])
    with pytest.raises(ValueError):
        metrics.jerk_smoothness(t, q=np.zeros(5))
    with pytest.raises(ValueError):
        metrics.jerk_smoothness(t)
    with pytest.raises(ValueError):
        metrics.jerk_smoothness(t, jerk=np.zeros(5), q=np.zeros(5))

"""The operation counter against hand counts: pattern products, one KF step of a 1-D
constant-velocity model, and Spike-Kal cheaper than the KF/EKF after its teacher phase."""
import numpy as np
import pytest

from spikekal.analysis.opcount import KalmanCost, step_costs
from spikekal.models.patterns import CONST, ONE, VAR, ZERO, mul, pattern
from spikekal.models.config import config_for
from spikekal.models.scenarios import make
from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.models import (LinearModel, constant_velocity,
                                              white_noise_acceleration)


def test_pattern_products_skip_zeros_ones_and_folded_constants():
    A = np.array([[ONE, CONST], [ZERO, VAR]])
    B = np.array([[VAR], [VAR]])
    C, macs = mul(A, B)
    # row 0: 1*v (an add) + c*v (a MAC); row 1: 0*v (skipped) + v*v (a MAC)
    assert macs == 2 and C.tolist() == [[VAR], [VAR]]
    C, macs = mul(np.array([[CONST, CONST]]), np.array([[CONST], [ONE]]))
    assert macs == 0 and C.tolist() == [[CONST]]       # constants fold at compile time
    np.testing.assert_array_equal(pattern([[0.0, 1.0], [-1.0, 0.5]]), [[ZERO, ONE], [ONE, CONST]])


def test_kf_step_of_a_one_axis_constant_velocity_model_hand_counted():
    dt = 0.01
    model = LinearModel(constant_velocity(dt, axes=1), np.array([[1.0, 0.0]]))
    Q = white_noise_acceleration(dt, 1.0)
    R = np.array([[0.25]])
    scenario = Scenario("cv1", ("X", "V"), dt, model, Q, R, Q[None], R[None],
                        np.zeros(2), np.eye(2), None, np.zeros((5, 1)), (0,), 0)
    # prior x0 + dt x1: 1; F P F^T: 2 + 1 (upper triangle); K = P H^T / S: 2 and one division;
    # x += K y: 2; Joseph (I - K H) P (I - K H)^T: 4 + 3; K R K^T: 2 + 3
    assert KalmanCost(scenario, (0, 1)).step() == {"macs": 20, "divisions": 1, "nfu": 0}


@pytest.mark.parametrize("name", ["linear", "lorenz", "uav"])
def test_spikekal_after_training_needs_fewer_macs_and_no_division(name):
    scenario = make(name, 0, steps=30) if name != "uav" else make(name, 0)
    costs = step_costs(scenario, config_for(scenario))
    kalman = costs["EKF" if name == "lorenz" else "KF"]
    after = costs["Spike-Kal (after training)"]
    assert after["macs"] < kalman["macs"] and after["divisions"] < kalman["divisions"] == 1
    assert costs["Spike-Kal (teacher phase)"]["macs"] > kalman["macs"]   # the teacher runs too

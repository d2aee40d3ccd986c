"""The reported binding constraint against problems whose binding constraint is known."""

import math

import pytest

import dlcc

G = 9.81
HOLD = 0.3  # rad, pendulum pose held at rest


def pendulum(drive, deflection=0.01):
    """A 1 m, 1 kg uniform rod held at rest at ``HOLD`` rad for 1 s."""
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "binding", "gravity": [0.0, -G, 0.0]},
            "robot": {
                "joints": [
                    {
                        "type": "revolute",
                        "a": 1.0,
                        "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0]},
                        "drive": drive,
                    }
                ]
            },
            "trajectory": {"duration": 1.0, "space": "joint", "start": [HOLD], "goal": [HOLD]},
            "constraints": {"deflection": deflection, "settle": True},
            "solver": {"nodes": 20},
        }
    )


def holding_capacity(torque):
    """Static capacity at HOLD: (m_l L / 2 + m L) g cos(q) <= torque, L = 1 m, m_l = 1 kg."""
    return torque / (G * math.cos(HOLD)) - 0.5


@pytest.mark.parametrize(
    "drive, kind, torque",
    [
        ({"torque_limit": 20.0}, "torque-limit", 20.0),
        ({"stall_torque": 20.0, "no_load_speed": 5.0}, "torque-speed", 20.0),
        ({"stall_torque": 30.0, "no_load_speed": 5.0, "torque_limit": 20.0}, "torque-limit", 20.0),
    ],
)
def test_static_pose_binds_on_the_holding_torque(drive, kind, torque):
    result = dlcc.solve(pendulum(drive))
    assert result.success, result.status
    assert result.payload == pytest.approx(holding_capacity(torque), rel=1e-4)
    assert result.binding["kind"] == kind
    assert result.binding["joint"] == 0

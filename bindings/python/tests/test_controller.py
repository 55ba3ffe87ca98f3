"""Controller: the walk's controller driven from the caller's own loop."""

import numpy as np
import pytest

import stepwise


def test_a_controller_driven_from_python_decides_as_in_the_walk():
    # Without sensor noise the measured state is the walk's true state; fed
    # the same states in order, the controller decides the walk's controls.
    sc = stepwise.Scenario.default()
    steps = stepwise.walk(sc, controller="footholds-first").steps
    c = stepwise.Controller(sc, "footholds-first")
    assert c.name == "footholds-first"
    controls = ["i1_N_s", "i2_N_s", "kp1_N_m_per_rad", "kp2_N_m_per_rad",
                "kd1_N_m_s_per_rad", "kd2_N_m_s_per_rad"]
    state = ["theta_st_rad", "dtheta_st_rad_per_s", "dtheta_sw_rad_per_s", "p_m"]
    for n in range(5):  # before the push of step 6 and its in-step reaction
        x = np.array([steps[k][n] for k in state])
        d = c.decide(x, step=n)
        assert np.array_equal(d["u"], np.array([steps[k][n] for k in controls])), n
        assert d["status"] and len(d["footholds"]) == 10
    q = np.array([0.2, -0.3, -1.0, 0.5])
    u = d["u"]
    qd = c.reference(0.1)
    assert c.hip_torque(0.1, q, u) == pytest.approx(-np.dot(u[2:], q - qd), rel=1e-12)


def test_before_any_decision_there_is_no_step_to_react_within():
    c = stepwise.Controller(stepwise.Scenario.default())
    q = [0.2, -0.3, -1.0, 0.5]
    with pytest.raises(stepwise.StepwiseError, match="no step was decided"):
        c.react(0.1, q)
    c.decide([0.3234, 1.4942, 1.8057, -0.5354], step=0)
    u = c.react(0.1, q)
    assert u is None or u.shape == (6,)
    passive = stepwise.Controller(stepwise.Scenario.default(), "passive")
    passive.decide([0.3234, 1.4942, 1.8057, -0.5354], step=0)
    assert passive.react(0.1, q) is None  # it keeps the step's controls


def test_a_bad_controller_or_state_is_an_error_naming_it():
    sc = stepwise.Scenario.default()
    with pytest.raises(stepwise.StepwiseError, match="controller"):
        stepwise.Controller(sc, "unifed")
    c = stepwise.Controller(sc)
    with pytest.raises(stepwise.StepwiseError, match="x"):
        c.decide([0.1, 0.2], step=0)
    with pytest.raises(stepwise.StepwiseError, match="q"):
        c.hip_torque(0.0, [0.1, 0.2], np.zeros(6))

"""The Python surface: names, keywords, shapes, dtypes, exceptions."""

import inspect

import numpy as np
import pytest

import stepwise

X = [0.32338856, 1.4942049, 1.80567887]
PASSIVE = np.zeros(6)


def test_the_package_exports_its_curated_names_and_nothing_private():
    assert sorted(stepwise.__all__) == sorted(
        ["CompassGait", "Controller", "PassiveGait", "PlanResult", "Scenario", "StepResult",
         "StepwiseError", "Sweep", "SweepResult", "WalkResult", "plan", "sweep", "walk"]
    )
    for name in stepwise.__all__:
        assert getattr(stepwise, name).__doc__, name
    assert "time_rust_step" not in stepwise.__all__


def test_stepwise_error_is_a_value_error():
    assert issubclass(stepwise.StepwiseError, ValueError)
    assert stepwise.StepwiseError.__module__ == "stepwise"


def test_help_describes_the_arrays_and_units():
    doc = inspect.getdoc(stepwise)
    assert "u = [ι1, ι2, kp1, kp2, kd1, kd2]" in doc and "float64" in doc
    assert "slope" in inspect.getdoc(stepwise.CompassGait)


def test_passive_gait_has_the_documented_shapes_and_dtypes(walker):
    g = walker.passive_gait()
    assert g.x_minus.shape == (4,) and g.x_plus.shape == (4,) and g.section.shape == (3,)
    assert g.x_minus.dtype == np.float64 and g.section.dtype == np.float64
    assert g.eigenvalues.shape == (3,) and g.eigenvalues.dtype == np.complex128
    assert g.jacobian.shape == (3, 3)
    assert np.all(np.abs(g.eigenvalues) < 1.0)  # the passive gait on 3° is stable
    assert abs(g.period - 0.7343) < 1e-3 and g.slope == pytest.approx(np.pi / 60)


def test_the_model_keywords_set_the_parameters():
    w = stepwise.CompassGait(slope=0.06, m=5.0, mh=10.0, l=1.0, b=0.5, g=9.81)
    assert w.params == {"m": 5.0, "mh": 10.0, "l": 1.0, "b": 0.5, "g": 9.81, "slope": 0.06}
    with pytest.raises(TypeError):
        stepwise.CompassGait(0.05, 5.0)  # the mass parameters are keyword-only


def test_a_step_from_the_fixed_point_returns_to_it(walker):
    g = walker.passive_gait()
    r = walker.step(g.section, PASSIVE)
    assert r.outcome == "impact"
    assert r.x_next.shape == (3,) and r.x_next.dtype == np.float64 and r.q_minus.shape == (4,)
    np.testing.assert_allclose(r.x_next, g.section, atol=1e-9)
    assert r.time == pytest.approx(g.period, abs=1e-9)


def test_lists_and_four_entry_states_are_accepted(walker):
    a = walker.step(X, [0, 0, 0, 0, 0, 0])
    b = walker.step(np.array(X + [0.0]), PASSIVE)
    np.testing.assert_array_equal(a.x_next, b.x_next)


def test_a_fall_is_an_outcome_not_an_exception(walker):
    r = walker.step([0.3, -3.0, 0.0], PASSIVE)
    assert r.outcome != "impact" and r.x_next is None and r.step_length is None


def test_linearize_returns_a_and_b_of_the_documented_shapes(walker):
    g = walker.passive_gait()
    u = [0, 0.2, 0, 0, 0, 0]
    for method in ["analytic", "forward", "central", "dual"]:
        a, b = walker.linearize(g.section, u, method=method)
        assert a.shape == (4, 4) and b.shape == (4, 6) and a.dtype == np.float64
    a1, b1 = walker.linearize(g.section, u)
    a2, b2 = walker.linearize(g.section, u, method="dual")
    np.testing.assert_allclose(a1, a2, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(b1, b2, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda w: w.step([0.0, 1.0], PASSIVE), "x (section state [θst, θ̇st, θ̇sw] or [θst, θ̇st, θ̇sw, p]): expected 3 values, found 2"),
        (lambda w: w.step(X, np.zeros(5)), "u (controls [ι1, ι2, kp1, kp2, kd1, kd2]): expected 6 values, found 5"),
        (lambda w: w.step(X, [0, 9, 0, 0, 0, 0]), "control i2 = 9 is outside its bounds [0, 3]"),
        (lambda w: w.step([np.nan, 1.0, 1.0], PASSIVE), "invalid theta_st = NaN: must be finite"),
        (lambda w: w.step("abc", PASSIVE), "x: expected a 1-D sequence of numbers, got str"),
        (lambda w: w.step(np.zeros((3, 1)), PASSIVE), "x: expected a 1-D sequence of numbers, got ndarray"),
        (lambda w: w.linearize(X, PASSIVE, method="magic"), "method 'magic': expected analytic, forward, central or dual"),
        (lambda w: w.linearize([0.3, -3.0, 0.0], PASSIVE), "no Jacobian at this point: the step ends in"),
    ],
)
def test_bad_input_raises_stepwise_error_with_a_message_naming_it(walker, call, message):
    with pytest.raises(stepwise.StepwiseError) as e:
        call(walker)
    assert str(e.value).startswith(message), str(e.value)


def test_a_bad_parameter_names_the_field():
    with pytest.raises(stepwise.StepwiseError, match=r"invalid m = -1"):
        stepwise.CompassGait(m=-1.0)


def test_scenarios_build_from_the_embedded_files_text_and_dicts(tmp_path):
    d = stepwise.Scenario.default()
    assert d.file == "<default>" and d.steps > 0 and d.horizon > 0
    assert stepwise.Scenario.paper().file == "<paper>"
    text = '[walk]\nsteps = 3\n'
    s = stepwise.Scenario.from_str(text)
    assert s.steps == 3 and s.file == "<string>"
    path = tmp_path / "three.toml"
    path.write_text(text)
    assert stepwise.Scenario.from_toml(path).steps == 3
    assert stepwise.Scenario.from_dict({"walk": {"steps": 4}}).steps == 4


def test_a_bad_scenario_raises_with_file_line_and_key():
    with pytest.raises(stepwise.StepwiseError) as e:
        stepwise.Scenario.from_str("[walk]\nstepz = 3\n", name="mine.toml")
    assert str(e.value).startswith("mine.toml line 2")
    with pytest.raises(stepwise.StepwiseError, match="<dict> line 2: steps: invalid value: integer `-1`"):
        stepwise.Scenario.from_dict({"walk": {"steps": -1}})
    with pytest.raises(stepwise.StepwiseError, match="no-such-file.toml"):
        stepwise.Scenario.from_toml("no-such-file.toml")


def test_walk_rejects_an_unknown_controller():
    sc = stepwise.Scenario.from_str("[walk]\nsteps = 2\n")
    with pytest.raises(stepwise.StepwiseError, match="controller 'lqr': expected one of unified, unified-h1, footholds-first, footholds-first-lqr, passive"):
        stepwise.walk(sc, controller="lqr")


def test_walk_takes_one_to_five_distinct_controllers():
    sc = stepwise.Scenario.from_str("[walk]\nsteps = 2\n")
    with pytest.raises(stepwise.StepwiseError, match="controller: 0 entries; expected 1 to 5"):
        stepwise.walk(sc, controller=[])
    with pytest.raises(stepwise.StepwiseError, match="controller 'passive': listed twice"):
        stepwise.walk(sc, controller=["passive", "passive"])

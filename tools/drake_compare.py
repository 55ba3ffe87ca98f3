#!/usr/bin/env python3
"""One passive step of the compass gait: stepwise against Drake, side by side.

Creates (or reuses) a virtual environment with pydrake (PyPI `drake`), then
times one step from the passive fixed point on Drake's default slope
(0.0525 rad) with

* Drake's `CompassGait` (pydrake.examples; witness function and reset as
  Drake ships them), `runge_kutta5` at several target accuracies;
* stepwise's plain step at its `accurate` and `fast` presets
  (`stepwise linearize --bench`, median of repeated calls in one process),

interleaved round by round on the same machine, and measures each one's
error against `data/compass_gait_reference.json` (scipy DOP853 at 3e-14):
the pre-impact section state `[θst⁻, θ̇st⁻, θ̇sw⁻]` (Drake's from a separate
run with a monitor that records the state where its witness stops a step)
and the touchdown time. Drake is timed with no monitor, to just past the
touchdown (the step, the witness isolation and the reset).

Usage (from the repository root, after `cargo build --release`):

    python3 tools/drake_compare.py [--venv DIR] [--rounds 3] [--repeat 200]

Prints a Markdown table. Optional: not run by `.ci/run` (the pydrake wheel is
large and its install needs the package index).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "stepwise")
SLOPE = 0.0525
TARGET_ACCURACIES = [1e-8, 1e-10, 1e-11, 1e-12, 1e-13]


def ensure_pydrake(env_dir):
    """Re-run this script inside a virtual environment that has pydrake."""
    try:
        import pydrake  # noqa: F401

        return
    except ImportError:
        pass
    python = os.path.join(env_dir, "bin", "python")
    if not os.path.exists(python):
        venv.create(env_dir, with_pip=True)
    check = subprocess.run([python, "-c", "import pydrake"], capture_output=True)
    if check.returncode != 0:
        subprocess.run([python, "-m", "pip", "install", "-q", "drake", "numpy"], check=True)
    os.execv(python, [python] + sys.argv)


def reference_case():
    with open(os.path.join(ROOT, "data", "compass_gait_reference.json")) as f:
        data = json.load(f)
    case = next(c for c in data["cases"] if abs(c["slope"] - SLOPE) < 1e-12)
    passive = next(j for j in case["jacobians"] if j["label"] == "passive_fixed_point")
    return case, passive


class DrakeStep:
    """One step of Drake's compass gait from the post-impact state `q_plus`."""

    def __init__(self, q_plus, accuracy):
        from pydrake.examples import CompassGait
        from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
        from pydrake.systems.framework import EventStatus

        self.plant = CompassGait()
        self.simulator = Simulator(self.plant)
        self.context = self.simulator.get_mutable_context()
        self.context.get_mutable_numeric_parameter(0).set_slope(SLOPE)
        ResetIntegratorFromFlags(self.simulator, "runge_kutta5", 0.1)
        self.simulator.get_mutable_integrator().set_target_accuracy(accuracy)
        self.context.SetAccuracy(accuracy)
        self.q_plus = list(q_plus)
        self.toe0 = 0.0
        self.last = None

        # The simulator ends a step exactly at the witness's zero (before
        # the reset, which it applies at the start of the next step): the
        # last step before the toe moves ends at (t_c, q⁻).
        def record_until_touchdown(context):
            toe = context.get_discrete_state_vector().GetAtIndex(0)
            if toe != self.toe0:
                return EventStatus.ReachedTermination(self.plant, "touchdown")
            q = context.get_continuous_state_vector().CopyToVector()
            self.last = (context.get_time(), q)
            return EventStatus.DidNothing()

        self.record_until_touchdown = record_until_touchdown

    def reset(self):
        context = self.context
        context.SetTime(0.0)
        context.get_mutable_continuous_state_vector().SetFromVector(self.q_plus)
        context.get_mutable_discrete_state_vector().SetAtIndex(0, self.toe0)
        context.get_mutable_abstract_state(0).set_value(True)
        self.simulator.Initialize()

    def touchdown(self):
        """(t_c, q⁻) of the step, from a run with a monitor."""
        self.simulator.set_monitor(self.record_until_touchdown)
        self.reset()
        self.simulator.AdvanceTo(2.0)
        self.simulator.clear_monitor()
        return self.last

    def run(self, t_end):
        """The step through its touchdown and reset, with no monitor."""
        self.reset()
        self.simulator.AdvanceTo(t_end)


def time_drake(step, repeat, t_end):
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        step.run(t_end)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def stepwise_error(case, passive, fast):
    args = [BIN, "step", "--slope", repr(SLOPE), "--json", "--state"]
    args.append(",".join(repr(v) for v in passive["x"][:3]))
    if fast:
        args.append("--fast")
    out = json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)
    state = max(abs(a - b) for a, b in zip(out["x_next"], passive["x_next"][:3]))
    return state, abs(out["time"] - passive["step_time"])


def time_stepwise(fast, repeat):
    args = [BIN, "linearize", "--bench", "--json", "--slope", repr(SLOPE), "--repeat", str(repeat)]
    if fast:
        args.append("--fast")
    out = json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)
    return out["timings"]["step_median_s"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--venv", default=os.path.join(ROOT, "target", "drake-venv"))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    ensure_pydrake(args.venv)
    import pydrake

    case, passive = reference_case()
    q_plus = passive["q_plus"]
    drake_steps = {acc: DrakeStep(q_plus, acc) for acc in TARGET_ACCURACIES}
    errors = {}
    for acc, step in drake_steps.items():
        t_c, q = step.touchdown()
        # The section state [θst⁻, θ̇st⁻, θ̇sw⁻] of q⁻ = [θst, θsw, θ̇st, θ̇sw].
        x = [q[0], q[2], q[3]]
        errors[("drake", acc)] = (
            max(abs(a - b) for a, b in zip(x, passive["x_next"][:3])),
            abs(t_c - passive["step_time"]),
        )
    for fast in (False, True):
        errors[("stepwise", fast)] = stepwise_error(case, passive, fast)
    times = {key: [] for key in errors}
    drake_repeat = max(5, args.repeat // 10)
    for _ in range(args.rounds):
        for acc, step in drake_steps.items():
            # Just past the touchdown: the step, the witness and the reset.
            t_end = passive["step_time"] + 1e-4
            times[("drake", acc)].append(time_drake(step, drake_repeat, t_end))
        for fast in (False, True):
            times[("stepwise", fast)].append(time_stepwise(fast, args.repeat))
    ours = statistics.median(times[("stepwise", False)])
    try:
        from importlib.metadata import version as package_version

        version = package_version("drake")
    except Exception:  # the wheel's metadata is missing: print the module's
        version = getattr(pydrake, "__version__", "?")
    print(f"Drake {version}, {args.rounds} interleaved rounds, median of medians")
    print()
    print("| integrator | setting | state error | time error [s] | one step [µs] | / stepwise accurate |")
    print("|---|---|---:|---:|---:|---:|")
    rows = [("stepwise", "accurate (DOPRI5 1e-12)", ("stepwise", False))]
    rows.append(("stepwise", "fast (DOP853 1e-7)", ("stepwise", True)))
    rows += [("Drake runge_kutta5", f"target accuracy {acc:g}", ("drake", acc)) for acc in TARGET_ACCURACIES]
    for name, setting, key in rows:
        state, t_err = errors[key]
        t = statistics.median(times[key])
        print(f"| {name} | {setting} | {state:.1e} | {t_err:.1e} | {t * 1e6:.1f} | {t / ours:.1f} |")


if __name__ == "__main__":
    main()

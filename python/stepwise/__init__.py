"""stepwise: footstep-by-footstep planning and control of a compass gait walker.

iLQR over the step-to-step (Poincaré) return map P(x, u) of Drake's compass
gait, with analytic Jacobians, a terrain cost on footholds and
model-predictive replanning. The same library, and the same numbers, as the
``stepwise`` command line.

Arrays are numpy float64. Section state x = [θst⁻, θ̇st⁻, θ̇sw⁻] (3,) just
before a touchdown [rad, rad/s, rad/s], optionally with the stance toe p [m]
as a fourth entry; full state q = [θst, θsw, θ̇st, θ̇sw] (4,); controls
u = [ι1, ι2, kp1, kp2, kd1, kd2] (6,): toe impulses [N·s] and hip PD gains
[N·m/rad, N·m·s/rad], applied once per step.

    >>> import numpy as np, stepwise
    >>> w = stepwise.CompassGait(slope=np.pi / 60)
    >>> g = w.passive_gait()
    >>> r = w.step(g.section, np.zeros(6))
    >>> A, B = w.linearize(g.section, np.zeros(6), method="analytic")
    >>> res = stepwise.walk(stepwise.Scenario.default())
    >>> res.summary["runs"][0]["steps_walked"]
    >>> rows = stepwise.sweep("sweeps/push_limit.toml").rows   # stepwise sweep's CSV rows
    >>> c = stepwise.Controller(stepwise.Scenario.default())  # in your own loop:
    >>> d = c.decide(x_measured, step=0)                      # d["u"] for the coming step

Bad input raises StepwiseError (a ValueError) with the command line's
message; a fall of the walker is an outcome, never an exception.
"""

from ._native import (
    CompassGait,
    Controller,
    PassiveGait,
    PlanResult,
    Scenario,
    StepResult,
    StepwiseError,
    Sweep,
    SweepResult,
    WalkResult,
    plan,
    sweep,
    walk,
)

__all__ = [
    "CompassGait",
    "Controller",
    "PassiveGait",
    "PlanResult",
    "Scenario",
    "StepResult",
    "StepwiseError",
    "Sweep",
    "SweepResult",
    "WalkResult",
    "plan",
    "sweep",
    "walk",
]

#!/usr/bin/env python3
"""Independent high-accuracy reference for the SLIP runner's apex-to-apex return map.

Everything here comes from the written model (tools/reference/README.md, "SLIP"); nothing
is shared with the Rust implementation, which integrates all four phases numerically in
Cartesian coordinates with the foot in the state. Here instead:

  * both flights are solved in closed form (ballistic parabola: touchdown time from the
    foot height, apex from the lift-off vertical speed);
  * stance is integrated in polar coordinates (r, psi) about the fixed foot, from the
    Lagrangian T = m/2 (r'^2 + r^2 psi'^2), V = m g r cos psi + k/2 (r0 - r)^2, with
    scipy's DOP853 at rtol = atol = 3e-14;
  * maximum compression (r' = 0) and lift-off (r = r0) are bracketed on the dense output,
    then refined by re-integrating from the bracketing step's start with Newton on the
    event function;
  * the Jacobians A = dP/dx, B = dP/du are Richardson-extrapolated central differences of
    this map (no variational equations, so they share nothing with the Rust lineariser).

Run:  python3 tools/reference/slip_reference.py [--out data/slip_reference.json]
"""

import argparse
import json
import math
import os
import sys

import numpy as np
import scipy
from scipy.integrate import DOP853
from scipy.optimize import brentq

M = 80.0            # body mass [kg]
R0 = 1.0            # leg rest length [m]
G = 9.81            # [m/s^2]
K_DIMLESS = 10.7    # k r0 / (m g)
K = K_DIMLESS * M * G / R0
RTOL = ATOL = 3e-14
T_MAX = 3.0         # [s] a stance longer than this is a failure


class Fell(Exception):
    pass


def stance_rhs(w2):
    def f(_t, y):
        r, psi, rd, psid = y
        return np.array([
            rd,
            psid,
            r * psid * psid - G * math.cos(psi) + w2 * (R0 - r),
            (G * math.sin(psi) - 2.0 * rd * psid) / r,
        ])
    return f


def integrate_to_event(f, y0, event, event_rate):
    """Integrate y' = f(y) from t = 0 until event(y) crosses zero downward."""
    sol = DOP853(f, 0.0, np.array(y0, dtype=float), T_MAX, rtol=RTOL, atol=ATOL, max_step=0.05)
    g_old = event(sol.y)
    while sol.status == "running":
        t_old, y_old = sol.t, sol.y.copy()
        sol.step()
        g_new = event(sol.y)
        if g_old > 0.0 >= g_new:
            dense = sol.dense_output()
            tc = brentq(lambda t: event(dense(t)), t_old, sol.t, xtol=1e-16, rtol=4 * np.finfo(float).eps)
            # Newton on the event function, re-integrating from the step's start.
            for _ in range(4):
                yc = reintegrate(f, t_old, y_old, tc)
                tc = tc - event(yc) / event_rate(yc, f(tc, yc))
            yc = reintegrate(f, t_old, y_old, tc)
            return tc, yc
        g_old = g_new
        if sol.y[0] * math.cos(sol.y[1]) <= 0.0:
            raise Fell("body hit the ground")
    raise Fell("no event")


def reintegrate(f, t0, y0, t1):
    if t1 == t0:
        return y0.copy()
    s = DOP853(f, t0, y0, t1, rtol=RTOL, atol=ATOL, max_step=0.05)
    while s.status == "running":
        s.step()
    return s.y.copy()


def step(x, u):
    """One apex-to-apex step: x = [z, xdot, s, p], u = [theta, e] -> (x_next, time, info)."""
    z, xd, s, _p = x
    theta, e = u
    # Descending flight (closed form): the foot at height z - r0 cos(theta).
    h_foot = z - R0 * math.cos(theta)
    if h_foot <= 0.0:
        raise Fell("foot below ground at apex")
    t_td = math.sqrt(2.0 * h_foot / G)
    x_td = s + xd * t_td
    zd_td = -G * t_td
    x_foot = x_td + R0 * math.sin(theta)
    # Polar state about the foot: body = (x_foot - r sin psi, r cos psi).
    psi = theta
    rd = -xd * math.sin(psi) + zd_td * math.cos(psi)
    psid = (-xd * math.cos(psi) - zd_td * math.sin(psi)) / R0
    w2 = K / M
    # Compression to r' = 0.
    f1 = stance_rhs(w2)
    t1, y1 = integrate_to_event(f1, [R0, psi, rd, psid],
                                lambda y: -y[2], lambda y, yd: -yd[2])
    # Extension with k (1 + e) to r = r0.
    f2 = stance_rhs(w2 * (1.0 + e))
    t2, y2 = integrate_to_event(f2, y1, lambda y: R0 - y[0], lambda y, yd: -yd[0])
    r, psi, rd, psid = y2
    x_lo = x_foot - r * math.sin(psi)
    z_lo = r * math.cos(psi)
    xd_lo = -rd * math.sin(psi) - r * math.cos(psi) * psid
    zd_lo = rd * math.cos(psi) - r * math.sin(psi) * psid
    if xd_lo <= 0.0:
        raise Fell("ran backward")
    if zd_lo <= 0.0:
        raise Fell("no lift-off")
    # Ascending flight (closed form) to the apex.
    t_up = zd_lo / G
    x_next = np.array([z_lo + zd_lo * zd_lo / (2.0 * G), xd_lo, x_lo + xd_lo * t_up, x_foot])
    info = {
        "t_touchdown": t_td, "t_compression": t1, "t_extension": t2, "t_ascent": t_up,
        "delta_max": R0 - y1[0],
        "energy_change_predicted": 0.5 * K * e * (R0 - y1[0]) ** 2,
    }
    return x_next, t_td + t1 + t2 + t_up, info


def energy(x):
    return M * (0.5 * x[1] ** 2 + G * x[0])


def apex_speed(z, e_dimless):
    return math.sqrt(2.0 * G * (e_dimless * R0 - z))


def fixed_points(theta, e_dimless, n=400):
    """Apex fixed points on the energy level: zeros of z'(z) - z (bracketed, brentq)."""
    def res(z):
        try:
            return step([z, apex_speed(z, e_dimless), 0.0, 0.0], [theta, 0.0])[0][0] - z
        except Fell:
            return None
    lo, hi = R0 * math.cos(theta), e_dimless * R0
    zs = [lo + (hi - lo) * i / n for i in range(1, n)]
    rs = [res(z) for z in zs]
    roots = []
    for a, b, ra, rb in zip(zs, zs[1:], rs, rs[1:]):
        if ra is None or rb is None or ra * rb > 0:
            continue
        roots.append(brentq(res, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    return roots


def fd_jacobian(x, u, hs=(2e-3, 1e-3, 5e-4, 2.5e-4)):
    """Central differences at four steps, Richardson-extrapolated three times (O(h^8));
    the error estimate is the change made by the last level."""
    z = np.concatenate([x, u])

    def P(v):
        return step(v[:4], v[4:])[0]

    cols, errs = [], []
    for j in range(6):
        level = []
        for h in hs:
            e = np.zeros(6)
            e[j] = h
            level.append((P(z + e) - P(z - e)) / (2.0 * h))
        prev = level
        for n in range(1, len(hs)):
            f = 4.0 ** n
            prev, before = [(f * prev[i + 1] - prev[i]) / (f - 1.0) for i in range(len(prev) - 1)], prev
        cols.append(prev[0])
        errs.append(float(np.max(np.abs(prev[0] - before[-1]))))
    J = np.array(cols).T
    return J[:, :4], J[:, 4:], max(errs)


def eig2(a):
    ev = np.linalg.eigvals(np.array(a)[:2, :2])
    ev = sorted(ev, key=lambda v: abs(v - 1.0))
    return [[float(v.real), float(v.imag)] for v in ev]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--out", default=os.path.join(here, "..", "..", "data", "slip_reference.json"))
    args = ap.parse_args()

    theta, e_dimless = 0.6, 2.1
    roots = fixed_points(theta, e_dimless)
    fps = []
    for z in roots:
        x = [z, apex_speed(z, e_dimless), 0.0, 0.0]
        x_next, period, _ = step(x, [theta, 0.0])
        a, _b, _ = fd_jacobian(np.array(x), np.array([theta, 0.0]))
        fps.append({"x_apex": [z, x[1]], "period": period, "step_length": x_next[2],
                    "foothold": x_next[3], "residual": abs(x_next[0] - z),
                    "eigenvalues": eig2(a)})
    stable = [f for f in fps if math.hypot(*f["eigenvalues"][1]) < 1.0]
    fp = stable[0]
    z0, xd0 = fp["x_apex"]
    points = [
        ("fixed_point", [z0, xd0, 0.0, 0.0], [theta, 0.0]),
        ("perturbed_state", [z0 + 0.02, xd0 - 0.15, 1.3, 0.7], [theta, 0.0]),
        ("energy_added", [z0 - 0.01, xd0 + 0.1, 0.0, 0.0], [0.62, 0.15]),
        ("energy_removed", [z0 + 0.03, xd0 + 0.2, -2.0, 0.0], [0.57, -0.1]),
    ]
    cases = []
    for label, x, u in points:
        x_next, t, info = step(np.array(x), u)
        a, b, fd_err = fd_jacobian(np.array(x), np.array(u))
        cases.append({
            "label": label, "x": x, "u": u, "x_next": x_next.tolist(), "time": t,
            "A": a.tolist(), "B": b.tolist(), "fd_richardson_error_estimate": fd_err,
            "energy_before": energy(x), "energy_after": energy(x_next),
            **info,
        })
    doc = {
        "generator": "tools/reference/slip_reference.py",
        "versions": {"python": sys.version.split()[0], "numpy": np.__version__, "scipy": scipy.__version__},
        "params": {"m": M, "r0": R0, "g": G, "k_dimensionless": K_DIMLESS, "k": K,
                   "section": "x=[z, xdot, s, p] at the apex", "control": "u=[theta, e]",
                   "integrator": f"closed-form flights; stance in polar coordinates, scipy DOP853 rtol=atol={RTOL}"},
        "gait": {"touchdown_angle": theta, "energy": e_dimless, "fixed_points": fps},
        "cases": cases,
    }
    with open(args.out, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    for c in cases:
        print(c["label"], c["x_next"], "E drift", c["energy_after"] - c["energy_before"] - c["energy_change_predicted"],
              "fd err", c["fd_richardson_error_estimate"])
    print("fixed points", fps)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Independent high-accuracy reference for the compass-gait step-to-step return map.

Everything here is derived from the written specification (tools/reference/README.md
repeats it); nothing is shared with the Rust implementation.

  * swing dynamics derived from the Lagrangian with sympy and checked symbolically against
    the Drake form M(q) q'' + bias = B tau;
  * impact map = toe impulse (pinned stance toe) -> plastic heel strike (planar floating
    base, contact projection) -> leg swap -> rear-toe impulse (pinned new stance toe);
    its Jacobians come from sympy differentiation of each piece;
  * the swing is integrated with scipy's DOP853 at rtol = atol = 1e-13 together with the
    variational equations dS/dt = F_q S + F_u; the heel strike is located on the dense
    output and then refined by re-integrating to the root with Newton on the guard;
  * A = dP/dx and B = dP/du are checked against Richardson-extrapolated central
    differences of the full (non-variational) step.

Run:  python3 tools/reference/compass_gait_reference.py [--out data/compass_gait_reference.json]
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import scipy
import sympy as sp
from scipy.integrate import DOP853
from scipy.optimize import brentq

# --------------------------------------------------------------------------------------
# Parameters (Drake's compass gait)
# --------------------------------------------------------------------------------------
M_LEG = sp.Integer(5)          # leg point mass [kg]
M_HIP = sp.Integer(10)         # hip point mass [kg]
L_LEG = sp.Integer(1)          # leg length [m]
B_LEN = sp.Rational(1, 2)      # hip -> leg mass [m]
A_LEN = L_LEG - B_LEN          # toe -> leg mass [m]
GRAV = sp.Rational(981, 100)   # [m/s^2]

m_, mh_, l_, b_, a_, g_ = (float(v) for v in (M_LEG, M_HIP, L_LEG, B_LEN, A_LEN, GRAV))

SLOPES = [("3deg", math.pi / 60.0), ("drake_default", 0.0525)]

RTOL = 3e-14
ATOL = 3e-14
T_MAX = 4.0  # [s] a step longer than this is declared a failure


# --------------------------------------------------------------------------------------
# Symbolic derivation
# --------------------------------------------------------------------------------------
def derive():
    """Derive dynamics, energy and impact pieces symbolically; return lambdified callables."""
    t0 = time.time()
    th1, th2, w1, w2 = sp.symbols("th1 th2 w1 w2", real=True)  # theta_st, theta_sw, rates
    m, mh, l, b, g = sp.symbols("m m_h l b g", positive=True)
    a = l - b
    th = sp.Matrix([th1, th2])
    w = sp.Matrix([w1, w2])

    # ---- kinematics, stance toe at the origin --------------------------------------
    def e(q):
        return sp.Matrix([sp.sin(q), sp.cos(q)])

    r_st = a * e(th1)               # stance-leg mass
    r_hip = l * e(th1)              # hip
    r_sw = r_hip - b * e(th2)       # swing-leg mass
    masses = [(m, r_st), (mh, r_hip), (m, r_sw)]

    # ---- Lagrangian: M = sum m J^T J, Coriolis from Christoffel symbols, G = dV/dq ---
    Mq = sp.zeros(2, 2)
    for mass, r in masses:
        J = r.jacobian(th)
        Mq += mass * J.T * J
    Mq = sp.simplify(Mq)
    V = sum(mass * g * r[1] for mass, r in masses)
    G = sp.Matrix([sp.diff(V, q) for q in th])
    C = sp.zeros(2, 1)
    for i in range(2):
        s = 0
        for j in range(2):
            for k in range(2):
                gam = sp.Rational(1, 2) * (sp.diff(Mq[i, j], th[k]) + sp.diff(Mq[i, k], th[j])
                                           - sp.diff(Mq[j, k], th[i]))
                s += gam * w[j] * w[k]
        C[i] = s
    bias = sp.simplify(C + G)
    KE = sp.simplify((w.T * Mq * w)[0] / 2)

    # ---- check against the Drake form of the specification --------------------------
    M_drake = sp.Matrix([[mh * l**2 + m * (l**2 + a**2), -m * l * b * sp.cos(th2 - th1)],
                         [-m * l * b * sp.cos(th2 - th1), m * b**2]])
    bias_drake = sp.Matrix([
        -m * l * b * w2**2 * sp.sin(th1 - th2) - (mh * l + m * (a + l)) * g * sp.sin(th1),
        m * l * b * w1**2 * sp.sin(th1 - th2) + m * b * g * sp.sin(th2)])
    drake_ok = (sp.simplify(Mq - M_drake) == sp.zeros(2, 2)
                and sp.simplify(sp.expand_trig(bias - bias_drake)) == sp.zeros(2, 1))
    if not drake_ok:
        raise RuntimeError("Lagrangian derivation disagrees with the Drake form")

    num = {m: M_LEG, mh: M_HIP, l: L_LEG, b: B_LEN, g: GRAV}

    # ---- closed-loop swing vector field and its derivatives ---------------------------
    d = sp.symbols("d1:5", real=True)       # reference q^d(t)
    k = sp.symbols("k1:5", real=True)       # kp1 kp2 kd1 kd2
    qv = [th1, th2, w1, w2]
    tau = -sum(k[i] * (qv[i] - d[i]) for i in range(4))
    Bv = sp.Matrix([-1, 1])
    Mn = Mq.subs(num)
    acc = Mn.LUsolve(Bv * tau - bias.subs(num))
    f = sp.Matrix([w1, w2, acc[0], acc[1]])
    Fq = f.jacobian(qv)
    Fk = f.jacobian(list(k))
    args = qv + list(d) + list(k)
    flat = list(f) + list(Fq) + list(Fk)
    f_var = sp.lambdify(args, flat, modules="math", cse=True)
    f_pass_expr = [ex.subs({ki: 0 for ki in k}) for ex in f]
    f_pass = sp.lambdify(qv, f_pass_expr, modules="math", cse=True)
    f_ctrl = sp.lambdify(args, list(f), modules="math", cse=True)
    energy = sp.lambdify(qv, (KE + V).subs(num), modules="math")
    mass_matrix = sp.lambdify([th1, th2], Mn, modules="numpy")

    # ---- impact piece 1/4: toe impulse along the swing leg (toe -> hip), stance pinned -
    iota = sp.symbols("iota", real=True)
    r_toe = r_hip - l * e(th2)
    J_toe = r_toe.jacobian(th)
    e_toe_hip = (r_hip - r_toe) / l           # unit, = (sin th2, cos th2)
    w_after = w + Mq.LUsolve(J_toe.T * e_toe_hip * iota)
    w_after = sp.simplify(w_after.subs(num))
    imp_args = [th1, th2, w1, w2, iota]
    imp_fun = sp.lambdify(imp_args, list(w_after), modules="math", cse=True)
    imp_jac = sp.lambdify(imp_args, list(w_after.jacobian(imp_args)), modules="math", cse=True)

    # ---- impact piece 2: plastic heel strike, planar floating base --------------------
    # z = [x_hip, y_hip, th_st, th_sw]; each leg hangs from the hip.
    xh, yh = sp.symbols("x_h y_h", real=True)
    z = sp.Matrix([xh, yh, th1, th2])
    H = sp.Matrix([xh, yh])
    fb_masses = [(mh, H), (m, H - b * e(th1)), (m, H - b * e(th2))]
    Mfb = sp.zeros(4, 4)
    for mass, r in fb_masses:
        J = r.jacobian(z)
        Mfb += mass * J.T * J
    Mfb = sp.simplify(Mfb.subs(num))
    Jc = (H - l * e(th2)).jacobian(z).subs(num)           # new (landing) toe
    vminus = sp.Matrix([l * sp.cos(th1) * w1, -l * sp.sin(th1) * w1, w1, w2]).subs(num)
    Minv = sp.simplify(Mfb.inv())
    Lam = sp.simplify(Jc * Minv * Jc.T)
    impulse = -Lam.inv() * (Jc * vminus)                  # contact impulse (world frame)
    vplus = vminus + Minv * Jc.T * impulse
    strike_rates = sp.Matrix([vplus[3], vplus[2]])        # (landing leg, old stance leg)
    st_args = [th1, th2, w1, w2]
    strike_fun = sp.lambdify(st_args, list(strike_rates), modules="math", cse=True)
    strike_jac = sp.lambdify(st_args, list(strike_rates.jacobian(st_args)), modules="math",
                             cse=True)
    strike_full = sp.lambdify(st_args, [list(vplus), list(impulse)], modules="math", cse=True)

    return dict(f_var=f_var, f_pass=f_pass, f_ctrl=f_ctrl, energy=energy,
                mass_matrix=mass_matrix, imp_fun=imp_fun, imp_jac=imp_jac,
                strike_fun=strike_fun, strike_jac=strike_jac, strike_full=strike_full,
                drake_form_verified=bool(drake_ok), derive_seconds=time.time() - t0)


SYM = None


# --------------------------------------------------------------------------------------
# Impact map M(q-, iota1, iota2) and its Jacobians
# --------------------------------------------------------------------------------------
def impact(qm, i1, i2):
    """Return q+, dq+/dq- (4x4), dq+/d[iota1, iota2] (4x2)."""
    t1, t2, v1, v2 = qm
    # 1. front-toe impulse, old stance toe pinned
    wa = SYM["imp_fun"](t1, t2, v1, v2, i1)
    J1 = np.array(SYM["imp_jac"](t1, t2, v1, v2, i1)).reshape(2, 5)
    D1 = np.eye(4)
    D1[2:, :] = J1[:, :4]
    U1 = np.zeros((4, 2))
    U1[2:, 0] = J1[:, 4]
    # 2. plastic strike (floating base); output (landing-leg rate, old-stance rate)
    wb = SYM["strike_fun"](t1, t2, wa[0], wa[1])
    J2 = np.array(SYM["strike_jac"](t1, t2, wa[0], wa[1])).reshape(2, 4)
    D2 = np.eye(4)
    D2[2:, :] = J2
    # 3. swap legs: theta_st+ = theta_sw-, theta_sw+ = theta_st-
    P3 = np.zeros((4, 4))
    P3[0, 1] = P3[1, 0] = 1.0
    P3[2, 2] = P3[3, 3] = 1.0
    s1, s2 = t2, t1
    # 4. rear-toe impulse on the new swing (trailing) toe, new stance toe pinned
    wc = SYM["imp_fun"](s1, s2, wb[0], wb[1], i2)
    J4 = np.array(SYM["imp_jac"](s1, s2, wb[0], wb[1], i2)).reshape(2, 5)
    D4 = np.eye(4)
    D4[2:, :] = J4[:, :4]
    U4 = np.zeros((4, 2))
    U4[2:, 1] = J4[:, 4]
    qp = np.array([s1, s2, wc[0], wc[1]])
    T = D4 @ P3 @ D2
    dq = T @ D1
    du = T @ U1 + U4
    return qp, dq, du


def strike_checks(qm, gamma):
    """Cross-check the floating-base strike with angular momentum; return diagnostics."""
    t1, t2, v1, v2 = qm
    vplus, imp = SYM["strike_full"](t1, t2, v1, v2)
    W_land, W_old = vplus[3], vplus[2]
    es = lambda q: np.array([math.sin(q), math.cos(q)])
    ec = lambda q: np.array([math.cos(q), -math.sin(q)])
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]
    # pre-impact (old stance toe at origin pinned)
    H = l_ * es(t1)
    c = H - l_ * es(t2)                      # new toe
    pre = [(m_, a_ * es(t1), a_ * v1 * ec(t1)),
           (mh_, H, l_ * v1 * ec(t1)),
           (m_, H - b_ * es(t2), l_ * v1 * ec(t1) - b_ * v2 * ec(t2))]
    # post-impact (new toe pinned): landing leg angle t2 rate W_land, trailing leg t1 rate W_old
    Hd = l_ * W_land * ec(t2)
    post = [(m_, c + a_ * es(t2), a_ * W_land * ec(t2)),
            (mh_, H, Hd),
            (m_, H - b_ * es(t1), Hd - b_ * W_old * ec(t1))]
    Lc_pre = sum(mm * cross(r - c, v) for mm, r, v in pre)
    Lc_post = sum(mm * cross(r - c, v) for mm, r, v in post)
    Lh_pre = m_ * cross(pre[0][1] - H, pre[0][2])
    Lh_post = m_ * cross(post[2][1] - H, post[2][2])
    # hip velocity consistency between floating base and pinned-at-new-toe model
    hip_err = max(abs(vplus[0] - Hd[0]), abs(vplus[1] - Hd[1]))
    normal = np.array([math.sin(gamma), math.cos(gamma)])
    old_toe_vel = Hd - l_ * W_old * ec(t1)
    return dict(
        ang_mom_about_new_toe_err=abs(Lc_post - Lc_pre) / max(1.0, abs(Lc_pre)),
        ang_mom_trailing_leg_about_hip_err=abs(Lh_post - Lh_pre) / max(1.0, abs(Lh_pre)),
        hip_velocity_consistency_err=hip_err,
        old_toe_normal_velocity=float(old_toe_vel @ normal),   # > 0: old stance toe lifts
        contact_normal_impulse=float(np.array(imp) @ normal),  # > 0: compressive
    )


# --------------------------------------------------------------------------------------
# Swing phase integration with guard location
# --------------------------------------------------------------------------------------
def phi_of(q, gamma):
    return 2.0 * gamma - q[0] - q[1]


class Swing:
    """Integrates one swing from t = 0 with the PD torque around the passive reference.

    y = [q (4), q^d (4), S (4 x 10 row-major)] when variational, else [q, q^d].
    ref = (qd0, T_star); the reference integrates the passive dynamics from qd0 and is
    held at q^d(T_star) afterwards.
    """

    def __init__(self, gains, ref, gamma, variational):
        self.k = [float(v) for v in gains]
        self.qd0, self.Tstar = ref
        self.gamma = gamma
        self.var = variational
        self.nfev = 0

    def rhs(self, t, y, hold):
        self.nfev += 1
        q = y[:4]
        qd = y[4:8]
        out = np.empty_like(y)
        if self.var:
            vals = SYM["f_var"](*q, *qd, *self.k)
            out[:4] = vals[:4]
            Fq = np.array(vals[4:20]).reshape(4, 4)
            Fk = np.array(vals[20:36]).reshape(4, 4)
            S = y[8:].reshape(4, 10)
            dS = Fq @ S
            dS[:, 6:] += Fk
            out[8:] = dS.ravel()
        else:
            out[:4] = SYM["f_ctrl"](*q, *qd, *self.k)
        if hold:
            out[4:8] = 0.0
        else:
            out[4:8] = SYM["f_pass"](*qd)
        return out

    def field(self, q, qd):
        return np.array(SYM["f_ctrl"](*q, *qd, *self.k))

    def _solver(self, t0, y0, t1, hold):
        return DOP853(lambda t, y: self.rhs(t, y, hold), t0, y0, t1, rtol=RTOL, atol=ATOL)

    def run(self, q0, S0=None):
        y = np.concatenate([q0, self.qd0] + ([S0.ravel()] if self.var else []))
        segments = [(0.0, self.Tstar, False), (self.Tstar, T_MAX, True)]
        t_start = 0.0
        nsteps = 0
        for (ta, tb, hold) in segments:
            if tb <= ta:
                continue
            sol = self._solver(t_start, y, tb, hold)
            while sol.status == "running":
                t_old, y_old = sol.t, sol.y.copy()
                msg = sol.step()
                if sol.status == "failed":
                    raise RuntimeError(f"integration failed: {msg}")
                nsteps += 1
                p_old = phi_of(y_old, self.gamma)
                p_new = phi_of(sol.y, self.gamma)
                if p_old > 0.0 and p_new <= 0.0:
                    dense = sol.dense_output()
                    g = lambda t: phi_of(dense(t), self.gamma)
                    tc = brentq(g, t_old, sol.t, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                                maxiter=200)
                    yc = dense(tc)
                    if yc[0] > yc[1]:   # legs have passed each other: a real heel strike
                        tc, yc = self._refine(t_old, y_old, tc, hold)
                        return tc, yc, nsteps
                    # otherwise: downward crossing with theta_st <= theta_sw is the
                    # mid-stance scuff/t=0 touch, ignore it.
            t_start, y = sol.t, sol.y.copy()
        raise RuntimeError("no heel strike before T_MAX")

    def _refine(self, t_old, y_old, tc, hold):
        """Re-integrate from the last accepted step to tc; Newton on the guard."""
        for _ in range(6):
            if tc <= t_old:
                yc = y_old.copy()
            else:
                sol = self._solver(t_old, y_old, tc, hold)
                while sol.status == "running":
                    sol.step()
                yc = sol.y.copy()
            ph = phi_of(yc, self.gamma)
            dphi = -(self.field(yc[:4], yc[4:8])[0] + self.field(yc[:4], yc[4:8])[1])
            dt = -ph / dphi
            tc = tc + dt
            if abs(dt) < 1e-16:
                break
        sol = self._solver(t_old, y_old, tc, hold) if tc > t_old else None
        if sol is not None:
            while sol.status == "running":
                sol.step()
            yc = sol.y.copy()
        return tc, yc


# --------------------------------------------------------------------------------------
# One step of the return map
# --------------------------------------------------------------------------------------
GRAD_PHI = np.array([-1.0, -1.0, 0.0, 0.0])


def dinv(x, gamma):
    return np.array([x[0], 2.0 * gamma - x[0], x[1], x[2]])


def step(x, u, gamma, ref, variational=False):
    """P(x, u). Returns dict with x_next, step_time (and A, B when variational)."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    qm = dinv(x, gamma)
    qp, dqp_dqm, dqp_di = impact(qm, u[0], u[1])
    p_next = x[3] + 2.0 * l_ * math.sin((qm[0] - qm[1]) / 2.0)
    sw = Swing(u[2:], ref, gamma, variational)
    S0 = None
    if variational:
        Dinv_x = np.zeros((4, 4))
        Dinv_x[0, 0] = 1.0
        Dinv_x[1, 0] = -1.0
        Dinv_x[2, 1] = 1.0
        Dinv_x[3, 2] = 1.0
        S0 = np.zeros((4, 10))
        S0[:, :4] = dqp_dqm @ Dinv_x
        S0[:, 4:6] = dqp_di
    tc, yc, nsteps = sw.run(qp, S0)
    qc = yc[:4]
    out = dict(x_next=np.array([qc[0], qc[2], qc[3], p_next]), step_time=tc, q_plus=qp,
               q_minus_next=qc, nsteps=nsteps, nfev=sw.nfev, q_minus=qm)
    if variational:
        S = yc[8:].reshape(4, 10)
        fc = sw.field(qc, yc[4:8])
        dtc = -(GRAD_PHI @ S) / (GRAD_PHI @ fc)          # impact-time sensitivity
        dq = S + np.outer(fc, dtc)                        # d q(t_c^-) / d(x, u)
        A = np.zeros((4, 4))
        Bm = np.zeros((4, 6))
        A[:3, :] = dq[[0, 2, 3], :4]
        Bm[:3, :] = dq[[0, 2, 3], 4:]
        A[3, 0] = 2.0 * l_ * math.cos(x[0] - gamma)       # p' = p + 2 l sin(th_st - gamma)
        A[3, 3] = 1.0
        out.update(A=A, B=Bm, dtc=dtc)
    return out


# --------------------------------------------------------------------------------------
# Passive fixed point
# --------------------------------------------------------------------------------------
def passive_ref_dummy():
    return (np.zeros(4), 0.0)   # gains are zero: the reference never enters


def fixed_point(gamma, guess3):
    ref = passive_ref_dummy()
    z = np.array(guess3, float)
    hist = []
    best = None
    for it in range(12):
        r = step([*z, 0.0], np.zeros(6), gamma, ref, variational=True)
        F = r["x_next"][:3] - z
        res = float(np.max(np.abs(F)))
        hist.append(res)
        if best is None or res < best[0]:
            best = (res, z.copy(), r)
        if res < 2e-15 or (it >= 3 and res > 0.5 * min(hist[:-1])):
            break   # converged to the noise floor of the integrator
        J = r["A"][:3, :3] - np.eye(3)
        z = z - np.linalg.solve(J, F)
    return best[1], best[2], hist


def guess_from_post_impact(qplus, gamma):
    """Invert the (linear in velocities) passive impact map for a Newton start."""
    th_st_minus = qplus[1]
    qm0 = np.array([th_st_minus, 2 * gamma - th_st_minus, 0.0, 0.0])
    _, dq, _ = impact(qm0, 0.0, 0.0)
    R = dq[2:, 2:]
    wm = np.linalg.solve(R, np.asarray(qplus[2:], float))
    return [th_st_minus, wm[0], wm[1]]


# --------------------------------------------------------------------------------------
# Finite-difference verification (Richardson-extrapolated central differences)
# --------------------------------------------------------------------------------------
FD_STEPS = [2e-3, 1e-2, 3e-2, 1.0, 0.1, 0.1, 0.5, 0.5, 0.5, 0.25]
FD_LEVELS = 4


def fd_jacobian(x, u, gamma, ref, hs=None, levels=FD_LEVELS):
    """Central differences at h, h/2, ..., h/2^(levels-1), Richardson-extrapolated.

    Returns (A_fd, B_fd, error estimate per entry = |last - previous Richardson level|).
    """
    z0 = np.concatenate([x, u]).astype(float)
    hs = np.array(FD_STEPS if hs is None else hs, float)
    J = np.zeros((4, 10))
    err = np.zeros((4, 10))

    def P(z):
        return step(z[:4], z[4:], gamma, ref, variational=False)["x_next"]

    for j in range(10):
        if j == 3:                   # p enters only p' = p + ..., exactly linear
            D = [(P(z0 + hs[j] * e) - P(z0 - hs[j] * e)) / (2 * hs[j])
                 for e in [np.eye(10)[j]]]
            J[:, j] = D[0]
            continue
        e = np.eye(10)[j]
        table = []
        for lev in range(levels):
            h = hs[j] / 2**lev
            table.append((P(z0 + h * e) - P(z0 - h * e)) / (2 * h))
        # Richardson on the h^2, h^4, ... expansion
        cols = [table]
        for k in range(1, levels):
            prev = cols[-1]
            fac = 4.0**k
            cols.append([(fac * prev[i + 1] - prev[i]) / (fac - 1) for i in range(len(prev) - 1)])
        J[:, j] = cols[-1][-1]
        err[:, j] = np.abs(cols[-1][-1] - cols[-2][-1])
    return J[:, :4], J[:, 4:], err


# --------------------------------------------------------------------------------------
# Independent integrator cross-check: fixed-step RK4 in extended precision
# --------------------------------------------------------------------------------------
def rk4_longdouble_step(x, u, gamma, ref, n_per_period=40000):
    """P(x, u) with hand-written formulas and fixed-step RK4 in np.longdouble.

    Independent of the sympy/DOP853 path: hand-coded dynamics (Drake form), toe impulses
    from J^T e = [l sin(th_sw - th_st), 0], heel strike from angular-momentum conservation
    (whole system about the new toe, trailing leg about the hip), RK4 with h = T*/n so
    that the reference hold at T* falls on a step boundary, Newton on the last step.
    Returns (x_next[:3], step_time, q_plus).
    """
    LD = np.longdouble
    sin, cos = np.sin, np.cos
    m, mh, l, b, a, g = LD(5), LD(10), LD(1), LD(1) / LD(2), LD(1) / LD(2), LD(981) / LD(100)
    kp1, kp2, kd1, kd2 = (LD(v) for v in u[2:])

    def mass(t1, t2):
        return (mh * l * l + m * (l * l + a * a), -m * l * b * cos(t2 - t1), m * b * b)

    def f(y, hold):
        t1, t2, v1, v2 = y[:4]
        M11, M12, M22 = mass(t1, t2)
        s = sin(t1 - t2)
        tau = -(kp1 * (t1 - y[4]) + kp2 * (t2 - y[5]) + kd1 * (v1 - y[6]) + kd2 * (v2 - y[7]))
        r1 = -tau - (-m * l * b * v2 * v2 * s - (mh * l + m * (a + l)) * g * sin(t1))
        r2 = tau - (m * l * b * v1 * v1 * s + m * b * g * sin(t2))
        det = M11 * M22 - M12 * M12
        out = np.zeros(8, dtype=LD)
        out[:4] = [v1, v2, (M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det]
        if not hold:   # passive reference dynamics
            d1, d2, e1, e2 = y[4:]
            N11, N12, N22 = mass(d1, d2)
            s = sin(d1 - d2)
            r1 = -(-m * l * b * e2 * e2 * s - (mh * l + m * (a + l)) * g * sin(d1))
            r2 = -(m * l * b * e1 * e1 * s + m * b * g * sin(d2))
            det = N11 * N22 - N12 * N12
            out[4:] = [e1, e2, (N22 * r1 - N12 * r2) / det, (N11 * r2 - N12 * r1) / det]
        return out

    def rk4(y, h, hold):
        k1 = f(y, hold)
        k2 = f(y + h / 2 * k1, hold)
        k3 = f(y + h / 2 * k2, hold)
        k4 = f(y + h * k3, hold)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def toe_impulse(t1, t2, v1, v2, iota):
        M11, M12, M22 = mass(t1, t2)
        q1 = l * sin(t2 - t1) * iota
        det = M11 * M22 - M12 * M12
        return v1 + M22 * q1 / det, v2 - M12 * q1 / det

    gam = LD(gamma)
    t1 = LD(x[0])
    t2 = 2 * gam - t1
    v1, v2 = toe_impulse(t1, t2, LD(x[1]), LD(x[2]), LD(u[0]))
    es = lambda q: np.array([sin(q), cos(q)], dtype=LD)
    ec = lambda q: np.array([cos(q), -sin(q)], dtype=LD)
    cr = lambda r, v: r[0] * v[1] - r[1] * v[0]
    H = l * es(t1)
    c = H - l * es(t2)
    Lc_pre = (m * cr(a * es(t1) - c, a * v1 * ec(t1)) + mh * cr(H - c, l * v1 * ec(t1))
              + m * cr(H - b * es(t2) - c, l * v1 * ec(t1) - b * v2 * ec(t2)))
    Lh_pre = m * cr(a * es(t1) - H, a * v1 * ec(t1))

    def post(Wl, Wo):
        Hd = l * Wl * ec(t2)
        vt = Hd - b * Wo * ec(t1)
        Lc = (m * cr(a * es(t2), a * Wl * ec(t2)) + mh * cr(H - c, Hd)
              + m * cr(H - b * es(t1) - c, vt))
        Lh = m * cr(-b * es(t1), vt)
        return np.array([Lc, Lh], dtype=LD)

    col1, col2 = post(LD(1), LD(0)), post(LD(0), LD(1))
    det = col1[0] * col2[1] - col2[0] * col1[1]
    Wl = (Lc_pre * col2[1] - col2[0] * Lh_pre) / det
    Wo = (col1[0] * Lh_pre - Lc_pre * col1[1]) / det
    # swap, then the rear-toe impulse with the new stance toe pinned
    w1p, w2p = toe_impulse(t2, t1, Wl, Wo, LD(u[1]))
    qplus = np.array([t2, t1, w1p, w2p], dtype=LD)
    y = np.concatenate([qplus, np.asarray(ref[0], dtype=LD)])
    Tstar = LD(ref[1])
    h = Tstar / n_per_period
    i = 0
    while True:
        hold = i >= n_per_period
        yn = rk4(y, h, hold)
        ph_old = 2 * gam - y[0] - y[1]
        ph_new = 2 * gam - yn[0] - yn[1]
        if ph_old > 0 and ph_new <= 0 and yn[0] > yn[1]:
            break
        y, i = yn, i + 1
        if i * h > T_MAX:
            raise RuntimeError("rk4: no strike")
    dt = h * (ph_old / (ph_old - ph_new))
    for _ in range(40):
        yc = rk4(y, dt, hold)
        ph = 2 * gam - yc[0] - yc[1]
        fc = f(yc, hold)
        ddt = ph / (fc[0] + fc[1])
        dt = dt + ddt
        if abs(ddt) < LD(1e-19):
            break
    yc = rk4(y, dt, hold)
    return (np.array([yc[0], yc[2], yc[3]], dtype=float), float(i * h + dt),
            qplus.astype(float))


# --------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------
def energy_check(qplus, T):
    """Max |E(t) - E(0)| over a passive swing (sampled on the dense output)."""
    fp = SYM["f_pass"]
    sol = DOP853(lambda t, y: np.array(fp(*y)), 0.0, np.asarray(qplus, float), T,
                 rtol=RTOL, atol=ATOL)
    E0 = SYM["energy"](*qplus)
    dev = 0.0
    while sol.status == "running":
        sol.step()
        dense = sol.dense_output()
        for tt in np.linspace(dense.t_old, dense.t, 5):
            dev = max(dev, abs(SYM["energy"](*dense(tt)) - E0))
    return E0, dev


def tolist(a):
    return np.asarray(a, float).tolist()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    default_out = os.path.normpath(os.path.join(here, "..", "..", "data",
                                                "compass_gait_reference.json"))
    ap.add_argument("--out", default=default_out)
    ap.add_argument("--quick", action="store_true", help="skip FD and RK4 checks")
    args = ap.parse_args()

    global SYM, RTOL, ATOL
    SYM = derive()
    print(f"symbolic derivation: {SYM['derive_seconds']:.1f} s, Drake form verified: "
          f"{SYM['drake_form_verified']}", flush=True)

    goswami_plus = [-0.2187, 0.3234, 1.0924, 0.3774]
    cases = []
    global_max_dis = 0.0
    global_max_rk4 = 0.0
    global_max_tol = 0.0
    guess = None
    for name, gamma in SLOPES:
        t0 = time.time()
        if guess is None:
            guess = guess_from_post_impact(goswami_plus, gamma)
        z, r, hist = fixed_point(gamma, guess)
        guess = z
        xstar = np.array([*z, 0.0])
        qm, qp, T = r["q_minus"], r["q_plus"], r["step_time"]
        A3 = r["A"][:3, :3]
        ev = np.linalg.eigvals(A3)
        ev = sorted(ev, key=lambda c: (-abs(c), -c.imag))
        residual = float(np.max(np.abs(r["x_next"][:3] - z)))
        step_len = 2 * l_ * math.sin((qm[0] - qm[1]) / 2)
        E0, edev = energy_check(qp, T)
        # energy balance of the periodic gait: heel-strike loss = M_tot g L sin(gamma)
        KE = lambda q: SYM["energy"](*q) - SYM["energy"](q[0], q[1], 0.0, 0.0)
        strike_loss = KE(qm) - KE(qp)
        balance_err = abs(strike_loss - (mh_ + 2 * m_) * g_ * step_len * math.sin(gamma))
        chk = strike_checks(qm, gamma)
        ref = (qp.copy(), float(T))
        print(f"[{name}] gamma={gamma:.10f} x-={qm} x+={qp} T={T:.15f} eig={ev} "
              f"residual={residual:.2e} newton={hist}", flush=True)
        print(f"   energy drift over passive swing {edev:.2e} (E={E0:.6f}), "
              f"strike-loss balance err {balance_err:.2e}, strike checks {chk}", flush=True)

        dx1 = np.array([0.01, -0.03, 0.05, 0.0])
        u1 = np.array([0.3, 0.2, 8.0, -4.0, 1.5, 0.5])
        dx2 = np.array([-0.015, 0.04, -0.08, 0.37])
        u2 = np.array([0.5, 0.8, -3.0, 6.0, -0.8, 1.2])
        points = [("passive_fixed_point", xstar, np.zeros(6)),
                  ("perturbed_A", xstar + dx1, u1),
                  ("perturbed_B", xstar + dx2, u2)]
        jacs = []
        for label, x, u in points:
            rv = step(x, u, gamma, ref, variational=True)
            # the step must end in a normal heel strike
            qn = rv["q_minus_next"]
            ok_strike = bool(qn[0] > qn[1] and abs(phi_of(qn, gamma)) < 1e-12)
            chk_next = strike_checks(qn, gamma)
            entry = dict(label=label, x=tolist(x), u=tolist(u), x_next=tolist(rv["x_next"]),
                         step_time=float(rv["step_time"]), A=tolist(rv["A"]), B=tolist(rv["B"]),
                         q_plus=tolist(rv["q_plus"]), q_minus_next=tolist(qn),
                         dstep_time_dx=tolist(rv["dtc"][:4]), dstep_time_du=tolist(rv["dtc"][4:]),
                         guard_residual=float(phi_of(qn, gamma)),
                         step_time_minus_period=float(rv["step_time"] - T),
                         next_strike_checks=chk_next)
            if not args.quick:
                xr, Tr, qpr = rk4_longdouble_step(x, u, gamma, ref)
                entry["rk4_longdouble_check"] = dict(
                    max_abs_diff_x_next=float(np.max(np.abs(xr - rv["x_next"][:3]))),
                    abs_diff_step_time=float(abs(Tr - rv["step_time"])),
                    max_abs_diff_q_plus=float(np.max(np.abs(qpr - rv["q_plus"]))))
                global_max_rk4 = max(global_max_rk4,
                                     entry["rk4_longdouble_check"]["max_abs_diff_x_next"],
                                     entry["rk4_longdouble_check"]["abs_diff_step_time"])
                saved = (RTOL, ATOL)
                RTOL = ATOL = 1e-12
                rl = step(x, u, gamma, ref, variational=True)
                RTOL, ATOL = saved
                entry["jacobian_change_at_rtol_1e12"] = float(max(
                    np.max(np.abs(rl["A"] - rv["A"])), np.max(np.abs(rl["B"] - rv["B"]))))
                global_max_tol = max(global_max_tol, entry["jacobian_change_at_rtol_1e12"])
                Afd, Bfd, fderr = fd_jacobian(x, u, gamma, ref)
                dis = float(max(np.max(np.abs(Afd - rv["A"])), np.max(np.abs(Bfd - rv["B"]))))
                entry["fd_disagreement"] = dis
                entry["fd_richardson_error_estimate"] = float(np.max(fderr))
                entry["fd_disagreement_A"] = float(np.max(np.abs(Afd - rv["A"])))
                entry["fd_disagreement_B"] = float(np.max(np.abs(Bfd - rv["B"])))
                global_max_dis = max(global_max_dis, dis)
            print(f"   [{label}] T={rv['step_time']:.12f} strike_ok={ok_strike} "
                  f"fd_dis={entry.get('fd_disagreement')} "
                  f"(richardson est {entry.get('fd_richardson_error_estimate')}) "
                  f"rk4 {entry.get('rk4_longdouble_check')} "
                  f"nfev={rv['nfev']}", flush=True)
            if not ok_strike or chk_next["old_toe_normal_velocity"] <= 0:
                raise RuntimeError(f"{label}: not a normal heel strike")
            jacs.append(entry)

        cases.append(dict(
            name=name, slope=gamma,
            fixed_point=dict(
                x_minus=tolist(qm), x_plus=tolist(qp), period=float(T), step_length=step_len,
                eigenvalues=[[float(c.real), float(c.imag)] for c in ev],
                section_x=tolist(xstar), residual=residual, newton_history=hist,
                jacobian_3x3=tolist(A3), energy=E0, energy_drift_passive_swing=edev,
                strike_energy_balance_err=balance_err, strike_checks=chk,
                ),
            jacobians=jacs))
        print(f"   case time {time.time() - t0:.1f} s", flush=True)

    doc = dict(
        generator="tools/reference/compass_gait_reference.py",
        versions=dict(python=sys.version.split()[0], numpy=np.__version__, scipy=scipy.__version__,
                      sympy=sp.__version__),
        params=dict(m=m_, mh=mh_, l=l_, a=a_, b=b_, g=g_, B=[-1.0, 1.0],
                    state="q=[theta_st, theta_sw, dtheta_st, dtheta_sw]",
                    section="x=[theta_st-, dtheta_st-, dtheta_sw-, p], theta_sw- = 2 gamma - theta_st-",
                    control="u=[iota1, iota2, kp1, kp2, kd1, kd2]",
                    guard="phi = 2 gamma - theta_st - theta_sw, downward crossing with theta_st > theta_sw",
                    integrator=f"scipy DOP853 rtol={RTOL} atol={ATOL}"),
        self_check=dict(
            drake_form_verified=SYM["drake_form_verified"],
            max_fd_disagreement=None if args.quick else global_max_dis,
            max_rk4_longdouble_disagreement=None if args.quick else global_max_rk4,
            fd_method=("central differences of the full step at h, h/2, h/4, h/8 with three "
                       "Richardson levels (error O(h^8)); h per column of [x, u] = "
                       + str(FD_STEPS)),
            max_jacobian_change_at_rtol_1e12=None if args.quick else global_max_tol,
            max_rk4_note="RK4 in np.longdouble, h = T*/40000, hand-written dynamics and "
                         "angular-momentum strike; compares x_next and step_time"),
        cases=cases)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print(f"wrote {args.out}; max FD disagreement {global_max_dis:.3e}")


if __name__ == "__main__":
    main()

//! Our integrator (`src/integrate.rs`) on ODEs with known solutions, for
//! both methods: the order of each pair at fixed steps (5 for DOPRI5, 8 for
//! DOP853), tolerance proportionality of the adaptive error, event location
//! on a known event time, and dual numbers through the step giving the
//! exact derivative of the solution and of the event time with respect to
//! the initial state.

use nalgebra::{SVector, Vector2, Vector4};
use num_dual::{DualSVec64, DualStruct};
use std::f64::consts::PI;
use std::marker::PhantomData;
use stepwise::hybrid::{FallReason, Real};
use stepwise::integrate::{self, Ending, Method, Problem, Settings};

const METHODS: [(Method, f64); 2] = [(Method::Dopri5, 5.0), (Method::Dop853, 8.0)];

/// Kepler's problem `q̈ = −q/|q|³` with eccentricity `E`, from pericentre:
/// the orbit has period 2π and returns to its initial state.
struct Kepler;

const E: f64 = 0.1;

fn kepler_start() -> Vector4<f64> {
    Vector4::new(1.0 - E, 0.0, 0.0, ((1.0 + E) / (1.0 - E)).sqrt())
}

impl Problem for Kepler {
    type Y = Vector4<f64>;
    fn rhs(&self, _t: f64, y: &Self::Y) -> Self::Y {
        let r3 = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        Vector4::new(y[2], y[3], -y[0] / r3, -y[1] / r3)
    }
    fn guard(&self, _y: &Self::Y) -> f64 {
        1.0
    }
    fn guard_rate(&self, _y: &Self::Y, _y_dot: &Self::Y) -> f64 {
        0.0
    }
    fn check(&self, _y: &Self::Y) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
}

/// One Kepler period; the error is the distance to the initial state.
fn kepler_error(settings: &Settings) -> (f64, usize) {
    let y0 = kepler_start();
    match integrate::integrate(&Kepler, y0, settings, None) {
        Ending::NoEvent { t, y, steps } => {
            assert!((t - 2.0 * PI).abs() < 1e-12, "ended at {t}");
            ((y - y0).amax(), steps)
        }
        other => panic!("{other:?}"),
    }
}

/// Fixed steps of length `h`: tolerances so loose that every step is
/// accepted and the controller always asks for more than `h_max`.
fn fixed(method: Method, h: f64) -> Settings {
    Settings {
        rtol: 1e6,
        atol: 1e6,
        h_max: h,
        max_steps: 1_000_000,
        t_max: 2.0 * PI,
        method,
    }
}

fn adaptive(method: Method, tol: f64) -> Settings {
    Settings {
        rtol: tol,
        atol: tol,
        h_max: 10.0,
        max_steps: 1_000_000,
        t_max: 2.0 * PI,
        method,
    }
}

/// Global error at fixed steps falls as h⁵ (DOPRI5) and h⁸ (DOP853): the
/// observed order ln(e₁/e₂)/ln(n₂/n₁) within [p − 0.25, p + 0.3]. (Measured
/// 4.90, 5.00 and 7.86, 7.98; the step counts are where the error is
/// asymptotic but well above round-off.)
#[test]
fn fixed_step_error_shows_the_order_of_each_method() {
    for (method, order, steps) in [
        (Method::Dopri5, 5.0, [160, 320, 640]),
        (Method::Dop853, 8.0, [40, 57, 80]),
    ] {
        let errors = steps.map(|n| kepler_error(&fixed(method, 2.0 * PI / n as f64)));
        for i in 0..2 {
            let (n, (e, taken), (e2, _)) = (steps[i], errors[i], errors[i + 1]);
            assert!(
                taken >= n && taken <= n + 1,
                "{method:?}: {taken} steps for {n}"
            );
            let observed = (e / e2).ln() / (steps[i + 1] as f64 / n as f64).ln();
            println!("{method:?} n = {n}: error {e:.2e}, observed order {observed:.2}");
            assert!(
                (order - 0.25..order + 0.3).contains(&observed),
                "{method:?} at {n} steps: order {observed:.2}"
            );
        }
    }
}

/// The adaptive global error is proportional to the tolerance for both
/// methods: over 1e-7 … 1e-12 it stays within [1, 100] × tol (measured
/// 9–36 × for DOPRI5, 15–20 × for DOP853) and its log-log slope is within
/// [0.85, 1.15]. DOP853 needs fewer RHS evaluations at every tolerance.
#[test]
fn adaptive_error_is_proportional_to_the_tolerance() {
    let tols = [1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12];
    let mut evals = [[0usize; 6]; 2];
    for (m, (method, _)) in METHODS.iter().enumerate() {
        let errors = tols.map(|tol| kepler_error(&adaptive(*method, tol)));
        for (i, (tol, (e, steps))) in tols.iter().zip(errors).enumerate() {
            println!(
                "{method:?} tol {tol:.0e}: error {e:.2e} = {:.2} tol, {steps} steps",
                e / tol
            );
            assert!(
                (1.0..100.0).contains(&(e / tol)),
                "{method:?} at {tol:.0e}: {e:.1e}"
            );
            evals[m][i] = steps * if *method == Method::Dopri5 { 6 } else { 12 };
        }
        let slope = (errors[0].0 / errors[5].0).log10() / (tols[0] / tols[5]).log10();
        assert!(
            (0.85..1.15).contains(&slope),
            "{method:?}: slope {slope:.2}"
        );
    }
    for i in 1..6 {
        assert!(evals[1][i] < evals[0][i], "at {:.0e}: {:?}", tols[i], evals);
    }
}

/// The harmonic oscillator `ẍ = −x` from `(x0, v0)`, generic over the
/// scalar; the event is `x` crossing `LEVEL` downwards.
struct Oscillator<T>(PhantomData<T>);

const LEVEL: f64 = 0.5;

impl<T: Real> Problem for Oscillator<T> {
    type Y = SVector<T, 2>;
    fn rhs(&self, _t: T, y: &Self::Y) -> Self::Y {
        Vector2::new(y[1], -y[0])
    }
    fn guard(&self, y: &Self::Y) -> T {
        y[0] - LEVEL
    }
    fn guard_rate(&self, _y: &Self::Y, y_dot: &Self::Y) -> T {
        y_dot[0]
    }
    fn check(&self, _y: &Self::Y) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        // Forces steps to end here, so the event is not in the first step.
        &[0.3]
    }
}

const X0: f64 = 1.0;
const V0: f64 = 0.3;

/// The exact event time: x(t) = X0 cos t + V0 sin t = A cos(t − φ) = LEVEL.
fn exact_event_time() -> f64 {
    let (a, phi) = (X0.hypot(V0), V0.atan2(X0));
    phi + (LEVEL / a).acos()
}

/// The event is located on the known event time to 1e-12 and the state
/// there is the exact one to 1e-12, with both methods, at rtol 1e-12.
#[test]
fn event_is_located_at_the_known_time() {
    let tc = exact_event_time();
    let exact = Vector2::new(
        X0 * tc.cos() + V0 * tc.sin(),
        -X0 * tc.sin() + V0 * tc.cos(),
    );
    for (method, _) in METHODS {
        let settings = Settings {
            method,
            ..Settings::accurate()
        };
        let p = Oscillator::<f64>(PhantomData);
        match integrate::integrate(&p, Vector2::new(X0, V0), &settings, None) {
            Ending::Event { t, y, y_dot, steps } => {
                println!(
                    "{method:?}: t error {:.1e}, state error {:.1e}, {steps} steps",
                    t - tc,
                    (y - exact).amax()
                );
                assert!((t - tc).abs() < 1e-12, "{method:?}: t = {t}, exact {tc}");
                assert!((y - exact).amax() < 1e-12, "{method:?}: y = {y}");
                assert!(
                    (y[0] - LEVEL).abs() < 1e-14,
                    "{method:?}: guard {}",
                    y[0] - LEVEL
                );
                assert!((y_dot - Vector2::new(y[1], -y[0])).amax() < 1e-15);
            }
            other => panic!("{method:?}: {other:?}"),
        }
    }
}

type D2 = DualSVec64<2>;

/// The event location converges to the re-taken step's own root at any
/// tolerance, with both methods, however few re-taken steps it spends:
/// the guard vanishes there to round-off, and the `f64` run (which stops at
/// the converged length) and the dual run (which ends with one more Newton
/// update in dual arithmetic) agree on the event time and state to
/// round-off.
#[test]
fn event_location_converges_to_the_retaken_steps_root_at_every_tolerance() {
    for (method, _) in METHODS {
        for tol in [1e-6, 1e-9, 1e-12] {
            let settings = Settings {
                method,
                rtol: tol,
                atol: tol,
                ..Settings::accurate()
            };
            let plain = integrate::integrate(
                &Oscillator::<f64>(PhantomData),
                Vector2::new(X0, V0),
                &settings,
                None,
            );
            let dual =
                integrate::integrate(&Oscillator::<D2>(PhantomData), seeded(), &settings, None);
            let (Ending::Event { t, y, .. }, Ending::Event { t: td, y: yd, .. }) = (plain, dual)
            else {
                panic!("{method:?} at {tol:e}: {plain:?} / {dual:?}")
            };
            assert!(
                (y[0] - LEVEL).abs() <= 1e-15,
                "{method:?} at {tol:e}: guard {:e}",
                y[0] - LEVEL
            );
            assert!(
                (td.re() - t).abs() <= 1e-15,
                "{method:?} at {tol:e}: t {:e}",
                td.re() - t
            );
            for i in 0..2 {
                assert!(
                    (yd[i].re() - y[i]).abs() <= 1e-15,
                    "{method:?} at {tol:e}: y{i}"
                );
            }
        }
    }
}

/// On random controlled steps of the compass gait, at both presets, the
/// touchdown the return map reports lies on the guard to round-off.
#[test]
fn touchdowns_lie_on_the_guard_to_round_off() {
    use stepwise::hybrid::HybridModel;
    use stepwise::models::compass_gait::{Controls, Section};
    let walker = stepwise::gait::Walker::default_walker().unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    for settings in [Settings::accurate(), Settings::fast()] {
        let w = walker.with_settings(settings).unwrap();
        let mut touchdowns = 0;
        for _ in 0..60 {
            let x = w.gait().section
                + Section::new(
                    uniform(-0.02, 0.02),
                    uniform(-0.05, 0.05),
                    uniform(-0.1, 0.1),
                    0.0,
                );
            let u = Controls::from([
                uniform(0.0, 0.3),
                uniform(0.0, 0.3),
                uniform(-10.0, 10.0),
                uniform(-10.0, 10.0),
                uniform(-10.0, 10.0),
                uniform(-10.0, 10.0),
            ]);
            if let Some(step) = w.step(&x, &u).unwrap().impact() {
                let g = w.model().guard(&step.q_minus);
                assert!(
                    g.abs() <= 1e-14,
                    "{:?}: guard {g:e} at x = {x}, u = {u}",
                    settings.method
                );
                touchdowns += 1;
            }
        }
        assert!(touchdowns > 30, "{touchdowns}");
    }
}

fn seeded() -> SVector<D2, 2> {
    Vector2::new(D2::from_re(X0).derivative(0), D2::from_re(V0).derivative(1))
}

fn grad(d: &D2) -> [f64; 2] {
    let g = d.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
    [g[0], g[1]]
}

/// Dual numbers through every stage: the derivative of y(t) with respect to
/// (x0, v0) at a pause time is the exact transition matrix
/// [[cos t, sin t], [−sin t, cos t]], to the integration's accuracy.
#[test]
fn duals_give_the_derivative_with_respect_to_the_initial_state() {
    let t_pause = 0.9;
    for (method, _) in METHODS {
        let settings = Settings {
            method,
            ..Settings::accurate()
        };
        let p = Oscillator::<D2>(PhantomData);
        let ending = integrate::integrate_span(&p, 0.0, seeded(), t_pause, &settings, None);
        let Ending::Paused { t, y, .. } = ending else {
            panic!("{method:?}: {ending:?}")
        };
        assert_eq!(t, t_pause);
        let (s, c) = t.sin_cos();
        let exact = [[c, s], [-s, c]];
        for (i, row) in exact.iter().enumerate() {
            let g = grad(&y[i]);
            for j in 0..2 {
                assert!(
                    (g[j] - row[j]).abs() < 1e-11,
                    "{method:?} ∂y{i}/∂y0{j}: {} vs {}",
                    g[j],
                    row[j]
                );
            }
        }
    }
}

/// Dual numbers through the event location: the event time's derivative is
/// the implicit-function one, ∂t_c/∂y0 = −(∂x/∂y0)/ẋ at t_c, and the state
/// at the event has the exact total derivative (∂x_c/∂y0 = 0, since x_c is
/// the level).
#[test]
fn duals_give_the_derivative_of_the_event_time() {
    let tc = exact_event_time();
    let (s, c) = tc.sin_cos();
    let x_dot = -X0 * s + V0 * c;
    let x_ddot = -LEVEL;
    let dt = [-c / x_dot, -s / x_dot];
    // v_c = −X0 sin t_c + V0 cos t_c, with t_c depending on (X0, V0).
    let dv = [-s + x_ddot * dt[0], c + x_ddot * dt[1]];
    for (method, _) in METHODS {
        let settings = Settings {
            method,
            ..Settings::accurate()
        };
        let p = Oscillator::<D2>(PhantomData);
        let ending = integrate::integrate(&p, seeded(), &settings, None);
        let Ending::Event { t, y, .. } = ending else {
            panic!("{method:?}: {ending:?}")
        };
        assert!((t.re() - tc).abs() < 1e-12);
        let (gt, gx, gv) = (grad(&t), grad(&y[0]), grad(&y[1]));
        println!("{method:?}: ∂t_c {gt:?} (exact {dt:?}), ∂x_c {gx:?}, ∂v_c {gv:?} (exact {dv:?})");
        for j in 0..2 {
            assert!((gt[j] - dt[j]).abs() < 1e-11, "{method:?} ∂t_c/∂y0{j}");
            assert!(gx[j].abs() < 1e-13, "{method:?} ∂x_c/∂y0{j} = {}", gx[j]);
            assert!((gv[j] - dv[j]).abs() < 1e-11, "{method:?} ∂v_c/∂y0{j}");
        }
    }
}

/// The pause is reached exactly even when steps of `h_max` accumulate to an
/// ulp short of it (0.3 + 6 × 0.1 = 0.8999999999999999): the step landing
/// within 1e-14 of it is stretched onto it, not followed by one across it.
#[test]
fn pause_is_reached_exactly() {
    for (method, _) in METHODS {
        let settings = Settings {
            method,
            ..Settings::accurate()
        };
        let p = Oscillator::<f64>(PhantomData);
        let mut ends = Vec::new();
        let mut observer = |r: &integrate::StepRecord<Vector2<f64>>| ends.push(r.t1);
        let ending = integrate::integrate_span(
            &p,
            0.0,
            Vector2::new(X0, V0),
            0.9,
            &settings,
            Some(&mut observer),
        );
        let Ending::Paused { t, y, .. } = ending else {
            panic!("{method:?}: {ending:?}")
        };
        assert_eq!(t, 0.9, "{method:?}");
        assert!(
            ends.contains(&0.3) && ends.last() == Some(&0.9),
            "{method:?}: {ends:?}"
        );
        let exact = Vector2::new(X0 * t.cos() + V0 * t.sin(), -X0 * t.sin() + V0 * t.cos());
        assert!((y - exact).amax() < 1e-12, "{method:?}");
    }
}

/// A watcher that says stop ends the integration at the end of that accepted
/// step, as a pause there, with the state the integration had reached: the
/// steps before it are those of the unwatched integration, bit for bit.
#[test]
fn a_watcher_stops_the_integration_at_the_step_it_rejects() {
    for (method, _) in METHODS {
        let settings = Settings {
            method,
            ..Settings::accurate()
        };
        let p = Oscillator::<f64>(PhantomData);
        let y0 = Vector2::new(X0, V0);
        let mut all = Vec::new();
        let mut observer = |r: &integrate::StepRecord<Vector2<f64>>| all.push((r.t1, r.y1));
        integrate::integrate_span(&p, 0.0, y0, 2.0, &settings, Some(&mut observer));
        let mut seen = 0;
        let mut watcher = |r: &integrate::StepRecord<Vector2<f64>>| {
            seen += 1;
            r.t1 < 0.5
        };
        let ending =
            integrate::integrate_span_watched(&p, 0.0, y0, 2.0, &settings, Some(&mut watcher));
        let Ending::Paused { t, y, steps } = ending else {
            panic!("{method:?}: {ending:?}")
        };
        let first_past = all.iter().position(|(t1, _)| *t1 >= 0.5).unwrap();
        assert_eq!((t, y), all[first_past], "{method:?}");
        assert_eq!(
            (steps, seen),
            (first_past + 1, first_past + 1),
            "{method:?}"
        );
    }
}

/// The passive swing of the default walker (`u = 0`), for the PD reference
/// checks below.
struct PassiveSwing<'a> {
    model: &'a stepwise::models::compass_gait::CompassGait,
}

impl Problem for PassiveSwing<'_> {
    type Y = Vector4<f64>;
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        use stepwise::hybrid::HybridModel;
        self.model
            .flow(t, y, &stepwise::models::compass_gait::Controls::zeros())
    }
    fn guard(&self, _y: &Self::Y) -> f64 {
        1.0
    }
    fn guard_rate(&self, _y: &Self::Y, _y_dot: &Self::Y) -> f64 {
        0.0
    }
    fn check(&self, _y: &Self::Y) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
}

/// The PD reference is C² across its knots: its value, first and second
/// time derivatives (second-order duals through `Reference::eval`) agree
/// just left and right of every interior knot (each side's Taylor expansion
/// carried to the knot; q̈ᵈ to the O(ε·q⃛) the offset ε leaves), and the
/// second derivative there is the passive flow's `q̈ = F_q(q)·f(q)` at
/// the sample.
#[test]
fn pd_reference_is_c2_at_its_knots() {
    use num_dual::Dual2_64;
    use stepwise::hybrid::HybridModel;
    let walker = stepwise::gait::Walker::default_walker().unwrap();
    let model = walker.model();
    let reference = model.reference();
    let n = stepwise::gait::REFERENCE_INTERVALS;
    let dt = reference.duration() / n as f64;
    let eps = 1e-7 * dt;
    let at = |t: f64| reference.eval(Dual2_64::new(t, 1.0, 0.0));
    let mut worst = [0.0f64; 3];
    for i in 1..n {
        let t = i as f64 * dt;
        let (left, right) = (at(t - eps), at(t + eps));
        let q = reference.eval(t);
        let (f, f_q, _) =
            model.flow_jacobians(t, &q, &stepwise::models::compass_gait::Controls::zeros());
        let acc = f_q * f;
        for k in 0..4 {
            let scale = 1.0 + acc[k].abs();
            // Each side's Taylor expansion carried to the knot.
            let (l, r) = (&left[k], &right[k]);
            let value = (l.re + eps * l.v1 + 0.5 * eps * eps * l.v2)
                - (r.re - eps * r.v1 + 0.5 * eps * eps * r.v2);
            let slope = (l.v1 + eps * l.v2) - (r.v1 - eps * r.v2);
            worst[0] = worst[0].max(value.abs());
            worst[1] = worst[1].max(slope.abs() / scale);
            worst[2] = worst[2].max((l.v2 - r.v2).abs() / scale);
            worst[2] = worst[2].max((l.v2 - acc[k]).abs() / scale);
        }
    }
    println!(
        "jumps across knots (value, q̇ᵈ, q̈ᵈ rel.): {:.1e} {:.1e} {:.1e}",
        worst[0], worst[1], worst[2]
    );
    assert!(
        worst[0] < 1e-13 && worst[1] < 1e-10 && worst[2] < 1e-6,
        "{worst:?}"
    );
}

/// Between its knots the PD reference reproduces the passive gait: at every
/// interval's midpoint it is within 1e-12 of the passive flow integrated
/// (DOP853, 1e-14) from the interval's left sample. The 4.9e-13 measured is
/// the per-interval error of the `accurate` integration that made the
/// samples (1.8e-14 when they are made with DOP853 at 1e-13), not of the
/// quintic interpolation.
#[test]
fn pd_reference_interpolates_the_passive_gait() {
    let walker = stepwise::gait::Walker::default_walker().unwrap();
    let model = walker.model();
    let reference = model.reference();
    let n = stepwise::gait::REFERENCE_INTERVALS;
    let dt = reference.duration() / n as f64;
    let settings = Settings {
        rtol: 1e-14,
        atol: 1e-14,
        method: Method::Dop853,
        ..Settings::accurate()
    };
    let swing = PassiveSwing { model };
    let mut worst = 0.0f64;
    for i in 0..n {
        let (t0, t1) = (i as f64 * dt, (i as f64 + 0.5) * dt);
        let ending = integrate::integrate_span(&swing, t0, reference.eval(t0), t1, &settings, None);
        let Ending::Paused { y, .. } = ending else {
            panic!("{ending:?}")
        };
        worst = worst.max((reference.eval(t1) - y).amax());
    }
    println!("midpoint error of the PD reference: {worst:.1e}");
    assert!(worst < 1e-12, "{worst:.1e}");
}

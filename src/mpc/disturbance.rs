//! What the world does to the plant that the controller does not expect:
//! hip pushes, stance-toe slips, and sensor noise (seeded ChaCha8, Gaussian
//! by Box–Muller). Late terrain is the ground's business ([`super::ground`]).
//!
//! Units: impulses [N·s], distances [m], times [s] after the impact that
//! starts the step; noise standard deviations of `[θst, θ̇st, θ̇sw, p]`
//! [rad, rad/s, rad/s, m].

use crate::error::Error;
use crate::models::compass_gait::{Section, State};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Latest push time accepted [s] (the default integrator's longest swing).
pub const MAX_PUSH_TIME: f64 = 3.0;
/// Largest push impulse accepted, each component [N·s].
pub const MAX_PUSH_IMPULSE: f64 = 1000.0;
/// Largest slip accepted [m].
pub const MAX_SLIP: f64 = 1.0;
/// Largest sensor-noise standard deviation accepted [rad, rad/s or m].
pub const MAX_NOISE_STD: f64 = 1.0;

fn bad(field: &'static str, value: f64, reason: &'static str) -> Result<(), Error> {
    Err(Error::InvalidParameter {
        field,
        value,
        reason,
    })
}

/// A push on the hip.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Step during which it acts.
    pub step: usize,
    /// Time after the impact that starts the step [s], in [0, 3].
    pub time: f64,
    /// Horizontal impulse [N·s], positive forward (downhill), within ±1000.
    pub impulse: f64,
    /// Vertical impulse [N·s], positive up, within ±1000. Default 0.
    #[serde(default)]
    pub vertical: f64,
}

impl Push {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.time.is_finite() && (0.0..=MAX_PUSH_TIME).contains(&self.time)) {
            return bad("time", self.time, "must be in [0, 3] s");
        }
        for (field, v) in [("impulse", self.impulse), ("vertical", self.vertical)] {
            if !(v.is_finite() && v.abs() <= MAX_PUSH_IMPULSE) {
                return bad(field, v, "must be within ±1000 N·s");
            }
        }
        Ok(())
    }
}

/// The stance toe slips: the foothold of step `step` is displaced.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slip {
    /// Step whose stance toe slips (just after its touchdown).
    pub step: usize,
    /// Displacement along the ramp [m], positive forward, within ±1.
    pub distance: f64,
}

impl Slip {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.distance.is_finite() && self.distance.abs() <= MAX_SLIP) {
            return bad("distance", self.distance, "must be within ±1 m");
        }
        Ok(())
    }
}

/// Gaussian measurement noise on the section state, seeded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Standard deviations of `[θst, θ̇st, θ̇sw, p]` [rad, rad/s, rad/s, m], each in [0, 1].
    pub std: [f64; 4],
}

impl SensorNoise {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        match self
            .std
            .iter()
            .find(|v| !(v.is_finite() && (0.0..=MAX_NOISE_STD).contains(*v)))
        {
            Some(&v) => bad("std", v, "each must be in [0, 1]"),
            None => Ok(()),
        }
    }
}

/// What happens to the plant that the planner does not expect.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Disturbances {
    pub pushes: Vec<Push>,
    pub slips: Vec<Slip>,
    pub noise: Option<SensorNoise>,
}

impl Disturbances {
    /// Check every push, slip and the noise (the first bad one's error).
    pub fn validate(&self) -> Result<(), Error> {
        self.pushes.iter().try_for_each(Push::validate)?;
        self.slips.iter().try_for_each(Slip::validate)?;
        self.noise.as_ref().map_or(Ok(()), SensorNoise::validate)
    }

    /// The push acting during step `n`, if any (the first listed).
    pub fn push_at(&self, n: usize) -> Option<&Push> {
        self.pushes.iter().find(|p| p.step == n)
    }

    /// The slips of the stance toe at the touchdown starting step `n`.
    pub fn slips_at(&self, n: usize) -> impl Iterator<Item = &Slip> {
        self.slips.iter().filter(move |s| s.step == n)
    }
}

/// The sensors: the true state plus seeded Gaussian noise (none without a
/// [`SensorNoise`]). One stream of draws for the whole walk, in the order
/// the measurements are taken.
#[derive(Clone, Debug)]
pub struct Sensors {
    noise: Option<(SensorNoise, ChaCha8Rng)>,
}

impl Sensors {
    pub fn new(noise: Option<SensorNoise>) -> Sensors {
        Sensors {
            noise: noise.map(|n| (n, ChaCha8Rng::seed_from_u64(n.seed))),
        }
    }

    /// The measured section state at a touchdown.
    pub fn section(&mut self, x: &Section) -> Section {
        let mut x_meas = *x;
        if let Some((n, rng)) = self.noise.as_mut() {
            for i in 0..4 {
                x_meas[i] += n.std[i] * standard_normal(rng);
            }
        }
        x_meas
    }

    /// The measured full state mid-swing: angles with the stance angle's
    /// std, rates with the section's rates'.
    pub fn full(&mut self, q: &State) -> State {
        let mut q_meas = *q;
        if let Some((n, rng)) = self.noise.as_mut() {
            for (i, std) in [n.std[0], n.std[0], n.std[1], n.std[2]]
                .into_iter()
                .enumerate()
            {
                q_meas[i] += std * standard_normal(rng);
            }
        }
        q_meas
    }
}

/// Box–Muller standard normal from two uniforms in (0, 1].
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let uniform =
        |rng: &mut ChaCha8Rng| ((rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let (u1, u2) = (uniform(rng), uniform(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

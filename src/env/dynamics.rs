//! Pendulum dynamics: the pure state derivative, a classical RK4 step, and one noisy
//! control step with failure and reward (docs/model.md §8).

use nalgebra::Vector2;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Gravitational acceleration g in m/s².
pub const GRAVITY: f64 = 9.8;
/// Length of one control step in seconds; the action is held over it.
pub const STEP_SECONDS: f64 = 0.1;
/// The forces (N) of actions 0, 1, 2 before noise: left, none, right.
pub const ACTION_FORCES: [f64; 3] = [-50.0, 0.0, 50.0];
/// Number of actions.
pub const N_ACTIONS: usize = ACTION_FORCES.len();
/// A state with `|θ|` above this angle (rad) has failed.
pub const FAILURE_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

/// Physical parameters of one pendulum task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PendulumParams {
    /// Pole mass m (kg), > 0.
    pub pole_mass: f64,
    /// Pole length l (m), > 0; enters the formula of [`derivative`] directly.
    pub pole_length: f64,
    /// Cart mass M_c (kg), > 0.
    pub cart_mass: f64,
    /// Half-width η (N) of the uniform action noise, ≥ 0.
    pub noise: f64,
}

impl PendulumParams {
    /// The nominal task of Lagoudakis & Parr (2003): m = 2, M_c = 8, l = 0.5, η = 10.
    pub const NOMINAL: PendulumParams = PendulumParams {
        pole_mass: 2.0,
        pole_length: 0.5,
        cart_mass: 8.0,
        noise: 10.0,
    };
}

/// The per-task constants of [`derivative`], computed once per task instead of once per
/// call: `α = 1/(m + M_c)`, `α m l` and `4l/3`.
///
/// Each is the left-associated prefix of the expression [`derivative`] is written with
/// (`α m l θ̇²…` is `((α·m)·l)·θ̇…`, `4l/3` is `(4·l)/3`), so hoisting them changes no bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    alpha: f64,
    alpha_m_l: f64,
    four_l_thirds: f64,
}

impl Dynamics {
    /// The constants of one task.
    #[inline]
    pub fn new(params: &PendulumParams) -> Self {
        let (m, l) = (params.pole_mass, params.pole_length);
        let alpha = 1.0 / (m + params.cart_mass);
        Dynamics {
            alpha,
            alpha_m_l: alpha * m * l,
            four_l_thirds: 4.0 * l / 3.0,
        }
    }

    /// θ̈ of [`derivative`] from `sin θ`, `cos θ`, `θ̇` and the force `u`; split from the
    /// `sin_cos` so that batched callers can issue several lanes' `sin_cos` back to back.
    #[inline(always)]
    pub fn acceleration(&self, (sin, cos): (f64, f64), omega: f64, force: f64) -> f64 {
        // sin(2θ)/2 = sin θ cos θ.
        let numerator =
            GRAVITY * sin - self.alpha_m_l * omega * omega * sin * cos - self.alpha * cos * force;
        let denominator = self.four_l_thirds - self.alpha_m_l * cos * cos;
        numerator / denominator
    }

    /// `(θ̇, θ̈)` at `(θ, θ̇)`: [`derivative`] on plain numbers.
    #[inline(always)]
    pub fn derivative(&self, theta: f64, omega: f64, force: f64) -> (f64, f64) {
        (omega, self.acceleration(theta.sin_cos(), omega, force))
    }

    /// [`rk4_step`] on plain numbers.
    #[inline(always)]
    pub fn rk4_step(&self, start: (f64, f64), force: f64) -> (f64, f64) {
        let mut stages = Rk4::new(start);
        for stage in 0..RK4_STAGES {
            let (theta, omega) = stages.point(stage);
            stages.push(stage, self.derivative(theta, omega, force));
        }
        stages.result()
    }
}

/// Number of derivative evaluations in one RK4 step.
pub const RK4_STAGES: usize = 4;

/// The four stages of one classical RK4 step of length [`STEP_SECONDS`], driven from outside:
/// for `stage` in `0..RK4_STAGES`, [`Rk4::point`] is where the derivative is wanted and
/// [`Rk4::push`] takes it. Lets a batched caller run several lanes' stages in lockstep with
/// exactly the arithmetic of [`rk4_step`].
#[derive(Debug, Clone, Copy)]
pub struct Rk4 {
    start: (f64, f64),
    k: [(f64, f64); RK4_STAGES],
}

impl Rk4 {
    /// The stages of a step from `start`.
    #[inline(always)]
    pub fn new(start: (f64, f64)) -> Self {
        Rk4 {
            start,
            k: [(0.0, 0.0); RK4_STAGES],
        }
    }

    /// The point of stage 0, 1, 2, 3: `s`, `s + h k1/2`, `s + h k2/2`, `s + h k3` (stages
    /// before `stage` must have been pushed).
    #[inline(always)]
    pub fn point(&self, stage: usize) -> (f64, f64) {
        let (s, h) = (self.start, STEP_SECONDS);
        let along = |k: (f64, f64), t: f64| (s.0 + k.0 * t, s.1 + k.1 * t);
        match stage {
            0 => s,
            1 => along(self.k[0], h / 2.0),
            2 => along(self.k[1], h / 2.0),
            _ => along(self.k[2], h),
        }
    }

    /// Records the derivative at [`Rk4::point`] of `stage` (< [`RK4_STAGES`]).
    #[inline(always)]
    pub fn push(&mut self, stage: usize, k: (f64, f64)) {
        self.k[stage] = k;
    }

    /// `s + h (k1 + 2 k2 + 2 k3 + k4)/6`, once all four stages are pushed.
    #[inline(always)]
    pub fn result(&self) -> (f64, f64) {
        let (s, [k1, k2, k3, k4]) = (self.start, self.k);
        let h = STEP_SECONDS;
        (
            s.0 + (k1.0 + (k2.0 + k3.0) * 2.0 + k4.0) * (h / 6.0),
            s.1 + (k1.1 + (k2.1 + k3.1) * 2.0 + k4.1) * (h / 6.0),
        )
    }
}

/// The time derivative of the state `s = (θ, θ̇)` under a constant force `u`.
///
/// # Formula
///
/// With `α = 1/(m + M_c)` (docs/model.md §8):
///
/// ```text
/// θ̈ = [ g sin θ − α m l θ̇² sin(2θ)/2 − α cos θ · u ] / [ 4l/3 − α m l cos²θ ]
/// ```
///
/// The denominator is positive for every valid parameter set, since `α m < 1`.
#[inline]
pub fn derivative(params: &PendulumParams, state: Vector2<f64>, force: f64) -> Vector2<f64> {
    let (d_theta, d_omega) = Dynamics::new(params).derivative(state.x, state.y, force);
    Vector2::new(d_theta, d_omega)
}

/// One classical fourth-order Runge–Kutta step of length [`STEP_SECONDS`].
///
/// # Formula
///
/// `k1 = f(s)`, `k2 = f(s + h k1/2)`, `k3 = f(s + h k2/2)`, `k4 = f(s + h k3)`,
/// `s' = s + h (k1 + 2 k2 + 2 k3 + k4)/6`, `h = 0.1 s`, `f` = [`derivative`] at fixed `u`.
#[inline]
pub fn rk4_step(params: &PendulumParams, state: Vector2<f64>, force: f64) -> Vector2<f64> {
    let (theta, omega) = Dynamics::new(params).rk4_step((state.x, state.y), force);
    Vector2::new(theta, omega)
}

/// The force of `action` plus the noise `U[−η, η)`: one uniform draw in [0, 1) mapped to
/// [−η, η), cheaper than a range sampler, and consumed even when η = 0 so the stream stays
/// aligned across tasks.
#[inline(always)]
pub fn noisy_force(params: &PendulumParams, action: usize, rng: &mut impl Rng) -> f64 {
    let noise = params.noise * (2.0 * rng.random::<f64>() - 1.0);
    ACTION_FORCES[action] + noise
}

/// Whether a state has failed: `|θ| > π/2`.
#[inline]
pub fn has_failed(state: Vector2<f64>) -> bool {
    angle_has_failed(state.x)
}

/// Whether a state with angle `theta` has failed: `|θ| > π/2`.
#[inline(always)]
pub fn angle_has_failed(theta: f64) -> bool {
    theta.abs() > FAILURE_ANGLE
}

/// The result of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The next state s'.
    pub next: Vector2<f64>,
    /// −1 if s' has failed, else 0.
    pub reward: f64,
    /// s' has failed; the episode ends there (absorbing).
    pub failed: bool,
}

/// One control step: the action's force plus noise `U[−η, η)`, drawn once and held over the
/// step, integrated by [`rk4_step`]; reward −1 and failure if `|θ'| > π/2` (docs/model.md §8).
///
/// `action` must be `< N_ACTIONS` (it indexes [`ACTION_FORCES`]).
pub fn step(
    params: &PendulumParams,
    state: Vector2<f64>,
    action: usize,
    rng: &mut impl Rng,
) -> StepOutcome {
    let next = rk4_step(params, state, noisy_force(params, action, rng));
    let failed = has_failed(next);
    StepOutcome {
        next,
        reward: if failed { -1.0 } else { 0.0 },
        failed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// θ̈ written out independently from docs/model.md §8, with sin(2θ) taken literally.
    fn accel(p: &PendulumParams, theta: f64, omega: f64, u: f64) -> f64 {
        let a = 1.0 / (p.pole_mass + p.cart_mass);
        (9.8 * theta.sin()
            - a * p.pole_mass * p.pole_length * omega.powi(2) * (2.0 * theta).sin() / 2.0
            - a * theta.cos() * u)
            / (4.0 * p.pole_length / 3.0 - a * p.pole_mass * p.pole_length * theta.cos().powi(2))
    }

    #[test]
    fn derivative_at_rest_upright_is_zero_and_force_pushes_opposite() {
        let p = PendulumParams::NOMINAL;
        assert_eq!(derivative(&p, Vector2::zeros(), 0.0), Vector2::zeros());
        // At θ = 0: θ̈ = −α u / (4l/3 − α m l) = −(50/10) / (2/3 − 0.1) = −5/0.5666….
        let d = derivative(&p, Vector2::zeros(), 50.0);
        assert!((d.y - (-5.0 / (2.0 / 3.0 - 0.1))).abs() < 1e-12);
    }

    #[test]
    fn one_rk4_step_matches_hand_written_stages() {
        let p = PendulumParams::NOMINAL;
        let (t0, w0, u, h) = (0.1, -0.3, 50.0 - 3.0, 0.1);
        // k_i = (k_iθ, k_iω) written out stage by stage.
        let (k1t, k1w) = (w0, accel(&p, t0, w0, u));
        let (k2t, k2w) = (
            w0 + h / 2.0 * k1w,
            accel(&p, t0 + h / 2.0 * k1t, w0 + h / 2.0 * k1w, u),
        );
        let (k3t, k3w) = (
            w0 + h / 2.0 * k2w,
            accel(&p, t0 + h / 2.0 * k2t, w0 + h / 2.0 * k2w, u),
        );
        let (k4t, k4w) = (w0 + h * k3w, accel(&p, t0 + h * k3t, w0 + h * k3w, u));
        let theta = t0 + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
        let omega = w0 + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
        let got = rk4_step(&p, Vector2::new(t0, w0), u);
        assert!((got.x - theta).abs() < 1e-13 && (got.y - omega).abs() < 1e-13);
        // Sanity on magnitude: θ̈(0.1, −0.3, u = 47) ≈ −3.70/0.568 ≈ −6.5 rad/s², so θ moves
        // by about −0.3·0.1 − 6.5·0.1²/2 ≈ −0.063 in one step.
        assert!((got.x - (t0 - 0.063)).abs() < 0.005, "θ' = {}", got.x);
    }

    /// The formula as written before the constants were hoisted, on `Vector2`.
    fn unhoisted_rk4(p: &PendulumParams, s: Vector2<f64>, u: f64) -> Vector2<f64> {
        let f = |s: Vector2<f64>| {
            let (m, l) = (p.pole_mass, p.pole_length);
            let alpha = 1.0 / (m + p.cart_mass);
            let (sin, cos) = s.x.sin_cos();
            let num = GRAVITY * sin - alpha * m * l * s.y * s.y * sin * cos - alpha * cos * u;
            Vector2::new(s.y, num / (4.0 * l / 3.0 - alpha * m * l * cos * cos))
        };
        let h = STEP_SECONDS;
        let k1 = f(s);
        let k2 = f(s + k1 * (h / 2.0));
        let k3 = f(s + k2 * (h / 2.0));
        let k4 = f(s + k3 * h);
        s + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }

    /// Hoisting α, α m l and 4l/3 and the staged RK4 change no bit (the balanced-steps
    /// tables of docs/results.md depend on it).
    #[test]
    fn hoisted_constants_change_no_bit() {
        let classes = crate::env::default_classes();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..2000 {
            let (_, p) = classes.draw(&mut rng);
            let s = Vector2::new(rng.random_range(-1.6..1.6), rng.random_range(-4.0..4.0));
            let u = rng.random_range(-60.0..60.0);
            assert_eq!(rk4_step(&p, s, u), unhoisted_rk4(&p, s, u));
        }
    }

    #[test]
    fn failure_gives_reward_minus_one_and_noise_is_bounded() {
        let p = PendulumParams {
            noise: 0.0,
            ..PendulumParams::NOMINAL
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let near_edge = Vector2::new(1.5, 2.0);
        let out = step(&p, near_edge, 1, &mut rng);
        assert!(out.failed && out.reward == -1.0 && out.next.x > FAILURE_ANGLE);
        let calm = step(&p, Vector2::zeros(), 1, &mut rng);
        assert!(!calm.failed && calm.reward == 0.0 && calm.next == Vector2::zeros());
        // With noise η, the step equals an RK4 step at some force in [u − η, u + η]:
        // θ' is monotone in u, so it lies between the two extreme steps.
        let noisy = PendulumParams::NOMINAL;
        for _ in 0..100 {
            let out = step(&noisy, Vector2::zeros(), 2, &mut rng);
            let lo = rk4_step(&noisy, Vector2::zeros(), 60.0).x;
            let hi = rk4_step(&noisy, Vector2::zeros(), 40.0).x;
            assert!(lo <= out.next.x && out.next.x <= hi);
        }
    }
}

//! Balanced-steps evaluation of a greedy policy (docs/model.md §8): one task at a time, or
//! several tasks in lockstep ([`balanced_steps_batch`]) with exactly the same results.

use nalgebra::Vector2;
use rand::Rng;

use crate::env::{Dynamics, PendulumParams, RK4_STAGES, Rk4, angle_has_failed, noisy_force, step};
use crate::error::{Error, Result};
use crate::rl::features::state_block;
use crate::rl::policy::GreedyPolicy;
use crate::rl::samples::random_start;

/// Episodes and their length cap; the paper uses 30 episodes of at most 3000 steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EvaluationSettings {
    /// Number of episodes averaged, ≥ 1.
    pub episodes: usize,
    /// Steps after which an episode counts as fully balanced, ≥ 1.
    pub max_steps: usize,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        EvaluationSettings {
            episodes: 30,
            max_steps: 3000,
        }
    }
}

impl EvaluationSettings {
    /// Checks both fields are ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if self.episodes == 0 {
            return Err(Error::invalid("evaluation.episodes", "must be ≥ 1"));
        }
        if self.max_steps == 0 {
            return Err(Error::invalid("evaluation.max_steps", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// Mean number of balanced steps of the greedy policy over `settings.episodes` episodes from
/// `(0, 0) + U[−0.2, 0.2]²`. An episode's balanced steps are the steps whose next state has
/// not failed, so an episode that never fails scores `max_steps`.
pub fn balanced_steps(
    params: &PendulumParams,
    policy: &GreedyPolicy,
    settings: &EvaluationSettings,
    rng: &mut impl Rng,
) -> f64 {
    let mut total = 0usize;
    for _ in 0..settings.episodes {
        let mut state = random_start(rng);
        for _ in 0..settings.max_steps {
            let o = step(params, state, policy.action(&state_block(state)), rng);
            if o.failed {
                break;
            }
            total += 1;
            state = o.next;
        }
    }
    total as f64 / settings.episodes as f64
}

/// One task's evaluation in a [`balanced_steps_batch`]: its parameters, greedy policy and
/// the random stream its episodes draw from.
#[derive(Debug, Clone)]
pub struct EvaluationJob<'a, R> {
    /// The task's physical parameters.
    pub params: &'a PendulumParams,
    /// The policy evaluated.
    pub policy: &'a GreedyPolicy,
    /// The stream of start states and action noise, used as [`balanced_steps`] uses it.
    pub rng: R,
}

/// Number of jobs [`balanced_steps_batch`] steps in lockstep. Two beat three, four and eight
/// on the 2-core machine (12.0 – 12.5 against 10.4 – 11.2 M steps per CPU-second for four):
/// two lanes' state stays in registers across the `sin_cos` calls, and the out-of-order window
/// holds about two calls' worth of instructions anyway.
pub const EVALUATION_LANES: usize = 2;

/// A job being evaluated in one lane.
struct Lane<'a, R> {
    job: usize,
    dynamics: Dynamics,
    params: &'a PendulumParams,
    policy: &'a GreedyPolicy,
    rng: R,
    state: (f64, f64),
    episode: usize,
    episode_steps: usize,
    balanced: usize,
}

impl<'a, R: Rng> Lane<'a, R> {
    fn start(job: usize, evaluation: EvaluationJob<'a, R>) -> Self {
        let mut rng = evaluation.rng;
        let start = random_start(&mut rng);
        Lane {
            job,
            dynamics: Dynamics::new(evaluation.params),
            params: evaluation.params,
            policy: evaluation.policy,
            rng,
            state: (start.x, start.y),
            episode: 0,
            episode_steps: 0,
            balanced: 0,
        }
    }

    /// Takes the next state of one step; `true` once the last episode has ended.
    fn advance(&mut self, next: (f64, f64), settings: &EvaluationSettings) -> bool {
        let failed = angle_has_failed(next.0);
        if !failed {
            self.balanced += 1;
            self.episode_steps += 1;
            self.state = next;
        }
        if failed || self.episode_steps == settings.max_steps {
            self.episode += 1;
            if self.episode == settings.episodes {
                return true;
            }
            let start = random_start(&mut self.rng);
            self.state = (start.x, start.y);
            self.episode_steps = 0;
        }
        false
    }
}

/// [`balanced_steps`] of every job, in job order, each bit-identical to evaluating it alone
/// with its own stream.
///
/// Up to [`EVALUATION_LANES`] jobs run in lockstep, a finished job's lane taking the next
/// job: each RK4 stage issues every lane's `sin_cos` back to back, so the CPU overlaps the
/// lanes' independent dependency chains, while each lane does exactly the arithmetic and
/// draws of [`balanced_steps`] in the same order.
pub fn balanced_steps_batch<'a, R: Rng>(
    jobs: impl IntoIterator<Item = EvaluationJob<'a, R>>,
    settings: &EvaluationSettings,
) -> Vec<f64> {
    let mut queue = jobs.into_iter().enumerate();
    let mut results = Vec::new();
    let mut lanes: [Option<Lane<'a, R>>; EVALUATION_LANES] = std::array::from_fn(|_| {
        queue.next().map(|(job, evaluation)| {
            results.push(0.0);
            Lane::start(job, evaluation)
        })
    });
    while lanes.iter().any(Option::is_some) {
        let mut stages = [Rk4::new((0.0, 0.0)); EVALUATION_LANES];
        let mut forces = [0.0; EVALUATION_LANES];
        for ((lane, stage), force) in lanes.iter_mut().zip(&mut stages).zip(&mut forces) {
            if let Some(lane) = lane {
                let block = state_block(Vector2::new(lane.state.0, lane.state.1));
                *force = noisy_force(lane.params, lane.policy.action(&block), &mut lane.rng);
                *stage = Rk4::new(lane.state);
            }
        }
        for k in 0..RK4_STAGES {
            let mut points = [(0.0, 0.0); EVALUATION_LANES];
            let mut trig = [(0.0, 0.0); EVALUATION_LANES];
            for (l, lane) in lanes.iter().enumerate() {
                if lane.is_some() {
                    points[l] = stages[l].point(k);
                    trig[l] = points[l].0.sin_cos();
                }
            }
            for (l, lane) in lanes.iter().enumerate() {
                if let Some(lane) = lane {
                    let omega = points[l].1;
                    let accel = lane.dynamics.acceleration(trig[l], omega, forces[l]);
                    stages[l].push(k, (omega, accel));
                }
            }
        }
        for (slot, stage) in lanes.iter_mut().zip(&stages) {
            let done = slot
                .as_mut()
                .is_some_and(|lane| lane.advance(stage.result(), settings));
            if done {
                if let Some(lane) = slot.take() {
                    results[lane.job] = lane.balanced as f64 / settings.episodes as f64;
                }
                *slot = queue.next().map(|(job, evaluation)| {
                    results.push(0.0);
                    Lane::start(job, evaluation)
                });
            }
        }
    }
    results
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::default_classes;
    use crate::rl::features::{BLOCK_LEN, FEATURE_DIM, RBF_CENTRES};
    use crate::rl::streams::{Purpose, stream_rng};
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Pushes right (action 2, which drives θ down) when θ + θ̇/2 > 0 and left otherwise,
    /// through the RBFs: balances most tasks for long episodes.
    fn balancing_policy() -> GreedyPolicy {
        let mut w = DVector::zeros(FEATURE_DIM);
        for (i, &(angle, velocity)) in RBF_CENTRES.iter().enumerate() {
            w[2 * BLOCK_LEN + 1 + i] = angle + velocity / 2.0;
            w[1 + i] = -(angle + velocity / 2.0);
        }
        GreedyPolicy::new(&w).unwrap()
    }

    fn policies() -> Vec<GreedyPolicy> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut out = vec![
            balancing_policy(),
            GreedyPolicy::new(&DVector::from_fn(FEATURE_DIM, |i, _| {
                ((i * 7) % 5) as f64 - 2.0
            }))
            .unwrap(),
        ];
        out.extend((0..3).map(|_| {
            GreedyPolicy::new(&DVector::from_fn(FEATURE_DIM, |_, _| rng.random())).unwrap()
        }));
        out
    }

    /// The batch gives every job exactly (bitwise) the score it gets alone, for job counts
    /// below, at and above the lane count, episodes that fail and episodes that hit the cap.
    #[test]
    fn batch_equals_sequential_bit_for_bit() {
        let classes = default_classes();
        let policies = policies();
        let settings = [
            EvaluationSettings {
                episodes: 30,
                max_steps: 3000,
            },
            EvaluationSettings {
                episodes: 7,
                max_steps: 40,
            },
        ];
        let (mut capped, mut failed) = (false, false);
        for seed in [1, 2010] {
            for n_jobs in [1, 3, 4, 9] {
                let tasks: Vec<PendulumParams> = (0..n_jobs)
                    .map(|m| classes.draw(&mut stream_rng(seed, m, Purpose::TaskDraw)).1)
                    .collect();
                for settings in &settings {
                    let rng = |m: usize| stream_rng(seed, m as u64, Purpose::Evaluation);
                    let policy = |m: usize| &policies[(m + seed as usize) % policies.len()];
                    let sequential: Vec<f64> = tasks
                        .iter()
                        .enumerate()
                        .map(|(m, p)| balanced_steps(p, policy(m), settings, &mut rng(m)))
                        .collect();
                    let jobs = tasks.iter().enumerate().map(|(m, params)| EvaluationJob {
                        params,
                        policy: policy(m),
                        rng: rng(m),
                    });
                    assert_eq!(balanced_steps_batch(jobs, settings), sequential);
                    capped |= sequential.contains(&(settings.max_steps as f64));
                    failed |= sequential.iter().any(|&s| s < settings.max_steps as f64);
                }
            }
        }
        assert!(capped && failed, "both episode endings were exercised");
    }
}

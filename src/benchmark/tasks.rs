//! Regression tasks drawn from the classes of docs/model.md §7, with prefix-stable random streams.
//!
//! Every random quantity comes from its own ChaCha8 stream, identified by
//! `(seed, run, scope, purpose, index)` (docs/model.md §9): the key holds the first four, the
//! 64-bit ChaCha stream number holds the task index. So task m's class, weights and samples
//! do not depend on how many other tasks are drawn, and because a task's samples are drawn
//! one after the other from its own stream, its first N samples are the same for every
//! larger N. Used by the regression experiments ([`crate::experiment::reproduce::regression`]).

use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::benchmark::classes::RegressionClasses;
use crate::benchmark::features::{POLYNOMIAL_DIM, design_matrix, polynomial_features};
use crate::error::{Error, Result};
use crate::model::TaskStats;

/// What a random stream is used for; part of the stream's identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamPurpose {
    /// A task's class label.
    ClassLabel,
    /// A task's true weights.
    Weights,
    /// A task's inputs and target noise.
    Samples,
    /// A run's test inputs for the MSE.
    TestPoints,
    /// The Gibbs sampler of one MCMTL fit.
    Gibbs,
    /// The Gibbs sampler of one transfer to a new task.
    Transfer,
}

impl StreamPurpose {
    fn tag(self) -> u64 {
        match self {
            StreamPurpose::ClassLabel => 1,
            StreamPurpose::Weights => 2,
            StreamPurpose::Samples => 3,
            StreamPurpose::TestPoints => 4,
            StreamPurpose::Gibbs => 5,
            StreamPurpose::Transfer => 6,
        }
    }
}

/// The identity of one independent random stream (docs/model.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamId {
    /// The experiment's seed.
    pub seed: u64,
    /// The independent run.
    pub run: u64,
    /// Which family of tasks or fits within the run (an experiment and class, say).
    pub scope: u64,
    /// What the numbers are for.
    pub purpose: StreamPurpose,
    /// The task (or fit) index within the scope.
    pub index: u64,
}

impl StreamId {
    /// The generator of this stream: key `(seed, run, scope, purpose)`, stream `index`.
    pub fn rng(&self) -> ChaCha8Rng {
        let mut key = [0u8; 32];
        let words = [self.seed, self.run, self.scope, self.purpose.tag()];
        for (chunk, word) in key.chunks_exact_mut(8).zip(words) {
            chunk.copy_from_slice(&word.to_le_bytes());
        }
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(self.index);
        rng
    }
}

/// How a task's class is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClassChoice {
    /// Every task from the class with this index (experiment E1).
    Fixed(usize),
    /// Each task's class uniformly at random (experiments E2, E3).
    Uniform,
}

/// One regression task: its class, true weights and samples.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionTask {
    /// The index of the class it was drawn from.
    pub class: usize,
    /// The true weights `w`, length d.
    pub weights: DVector<f64>,
    /// Inputs `x_n ~ U[−1, 1]`.
    pub inputs: Vec<f64>,
    /// Targets `y_n = φ(x_n)ᵀw + ε_n`, `ε_n ~ N(0, noise_var)`.
    pub targets: Vec<f64>,
}

impl RegressionTask {
    /// The white-noise statistics of the task's samples (docs/model.md §1, γ = 0).
    pub fn stats(&self) -> Result<TaskStats> {
        TaskStats::from_regression(
            &design_matrix(&self.inputs),
            &DVector::from_column_slice(&self.targets),
        )
    }
}

/// Draws the tasks of one scope of one run.
#[derive(Debug, Clone, Copy)]
pub struct TaskGenerator<'a> {
    classes: &'a RegressionClasses,
    seed: u64,
    run: u64,
    scope: u64,
    choice: ClassChoice,
}

impl<'a> TaskGenerator<'a> {
    /// A generator of the tasks of `(seed, run, scope)`; errors if a fixed class is out of range.
    pub fn new(
        classes: &'a RegressionClasses,
        seed: u64,
        run: u64,
        scope: u64,
        choice: ClassChoice,
    ) -> Result<Self> {
        if let ClassChoice::Fixed(c) = choice
            && c >= classes.len()
        {
            return Err(Error::invalid(
                "class",
                format!("{c} must be < the number of classes {}", classes.len()),
            ));
        }
        Ok(TaskGenerator {
            classes,
            seed,
            run,
            scope,
            choice,
        })
    }

    fn stream(&self, purpose: StreamPurpose, index: usize) -> ChaCha8Rng {
        StreamId {
            seed: self.seed,
            run: self.run,
            scope: self.scope,
            purpose,
            index: index as u64,
        }
        .rng()
    }

    /// Task `index` with its first `n_samples` samples.
    ///
    /// # Formula
    ///
    /// `c ~ U{classes}` (or fixed), `w = mean_c + diag(var_c)^{1/2} z`, `z ~ N(0, I)`;
    /// `x_n ~ U[−1, 1]`, `y_n = φ(x_n)ᵀw + sqrt(noise_var_c) ε_n`, `ε_n ~ N(0, 1)` (docs/model.md §7).
    pub fn task(&self, index: usize, n_samples: usize) -> RegressionTask {
        let class = match self.choice {
            ClassChoice::Fixed(c) => c,
            ClassChoice::Uniform => self
                .stream(StreamPurpose::ClassLabel, index)
                .random_range(0..self.classes.len()),
        };
        let spec = &self.classes.classes[class];
        let mut weight_rng = self.stream(StreamPurpose::Weights, index);
        let weights = DVector::from_fn(POLYNOMIAL_DIM, |j, _| {
            let z: f64 = weight_rng.sample(StandardNormal);
            spec.mean[j] + spec.var[j].sqrt() * z
        });
        let noise_sd = spec.noise_var.sqrt();
        let mut sample_rng = self.stream(StreamPurpose::Samples, index);
        let mut inputs = Vec::with_capacity(n_samples);
        let mut targets = Vec::with_capacity(n_samples);
        for _ in 0..n_samples {
            let x: f64 = sample_rng.random_range(-1.0..1.0);
            let noise: f64 = sample_rng.sample(StandardNormal);
            inputs.push(x);
            targets.push(polynomial_features(x).dot(&weights) + noise_sd * noise);
        }
        RegressionTask {
            class,
            weights,
            inputs,
            targets,
        }
    }

    /// Tasks `0..count`, each with `n_samples` samples.
    pub fn tasks(&self, count: usize, n_samples: usize) -> Vec<RegressionTask> {
        (0..count).map(|m| self.task(m, n_samples)).collect()
    }
}

/// `count` test inputs `x ~ U[−1, 1]` of one run, from the `TestPoints` stream of `(seed, run)`.
pub fn test_inputs(seed: u64, run: u64, count: usize) -> Vec<f64> {
    let mut rng = StreamId {
        seed,
        run,
        scope: 0,
        purpose: StreamPurpose::TestPoints,
        index: 0,
    }
    .rng();
    (0..count).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// The statistics of a set of tasks.
pub fn regression_stats(tasks: &[RegressionTask]) -> Result<Vec<TaskStats>> {
    tasks.iter().map(RegressionTask::stats).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn classes() -> RegressionClasses {
        RegressionClasses::spec_default().unwrap()
    }

    #[test]
    fn first_samples_do_not_depend_on_n_or_on_other_tasks() {
        let classes = classes();
        let generator = TaskGenerator::new(&classes, 7, 3, 1, ClassChoice::Uniform).unwrap();
        let short = generator.tasks(5, 20);
        let long = generator.tasks(40, 60);
        for (a, b) in short.iter().zip(&long) {
            assert_eq!(a.class, b.class);
            assert_eq!(a.weights, b.weights);
            assert_eq!(a.inputs[..], b.inputs[..20]);
            assert_eq!(a.targets[..], b.targets[..20]);
        }
    }

    #[test]
    fn streams_differ_by_run_scope_and_purpose() {
        let classes = classes();
        let base = TaskGenerator::new(&classes, 7, 0, 1, ClassChoice::Fixed(0)).unwrap();
        let other_run = TaskGenerator::new(&classes, 7, 1, 1, ClassChoice::Fixed(0)).unwrap();
        let other_scope = TaskGenerator::new(&classes, 7, 0, 2, ClassChoice::Fixed(0)).unwrap();
        let other_seed = TaskGenerator::new(&classes, 8, 0, 1, ClassChoice::Fixed(0)).unwrap();
        let t = base.task(0, 5);
        for g in [other_run, other_scope, other_seed] {
            assert_ne!(g.task(0, 5).inputs, t.inputs);
        }
        assert_ne!(base.task(1, 5).inputs, t.inputs);
        assert_ne!(test_inputs(7, 0, 5), test_inputs(7, 1, 5));
    }

    #[test]
    fn tasks_follow_their_class() {
        let classes = classes();
        let generator = TaskGenerator::new(&classes, 1, 0, 0, ClassChoice::Uniform).unwrap();
        let tasks = generator.tasks(400, 0);
        let mut counts = [0usize; 4];
        for t in &tasks {
            counts[t.class] += 1;
            // var = 0.01: a weight more than 6 sd (0.6) from its class mean is a bug.
            let mean = DVector::from_column_slice(&classes.classes[t.class].mean);
            let gap = (&t.weights - mean).amax();
            assert!(gap < 0.6, "weight {gap} away from its class mean");
        }
        // Uniform over 4 classes: 100 expected each, sd ≈ 8.7; 60..140 is beyond 4.5 sd.
        assert!(counts.iter().all(|&c| (60..140).contains(&c)), "{counts:?}");
        assert!(TaskGenerator::new(&classes, 1, 0, 0, ClassChoice::Fixed(4)).is_err());
    }

    #[test]
    fn residuals_of_true_weights_match_the_noise_variance() {
        let classes = classes();
        let generator = TaskGenerator::new(&classes, 2, 0, 0, ClassChoice::Fixed(1)).unwrap();
        let task = generator.task(0, 4000);
        assert!(task.inputs.iter().all(|x| (-1.0..1.0).contains(x)));
        let stats = task.stats().unwrap();
        assert_eq!(design_matrix(&task.inputs).nrows(), 4000);
        // q(w)/N estimates noise_var = 4 with relative sd sqrt(2/4000) ≈ 2.2%; allow 10%.
        let per_sample = stats.residual(&task.weights) / 4000.0;
        assert!((per_sample - 4.0).abs() < 0.4, "{per_sample}");
    }
}

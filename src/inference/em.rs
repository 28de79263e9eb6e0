//! EM for the MAP class parameters of one class of tasks (SCMTL, SPEC §4), and STL as the
//! same EM run on one task at a time.

use crate::error::{Error, Result};
use crate::math::symmetrize;
use crate::model::{ClassParams, Hyperprior, PreparedClass, TaskPosterior, TaskStats};

/// Settings of the EM of SPEC §4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmSettings {
    /// ε_EM: stop when `|L_t − L_{t−1}| ≤ ε |L_{t−1}|`.
    pub tolerance: f64,
    /// The iteration cap (M-steps).
    pub max_iterations: usize,
}

impl Default for EmSettings {
    fn default() -> Self {
        EmSettings {
            tolerance: 1e-4,
            max_iterations: 500,
        }
    }
}

impl EmSettings {
    /// Checks `tolerance > 0` and `max_iterations ≥ 1`; errors name `em.<field>`.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::invalid(
                "em.tolerance",
                format!("{} must be > 0 and finite", self.tolerance),
            ));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid("em.max_iterations", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// How an EM run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct EmReport {
    /// M-steps performed.
    pub iterations: usize,
    /// True if the relative-change rule stopped it, false if the cap did.
    pub converged: bool,
    /// `L(θ)` at the start and after every iteration (length `iterations + 1`).
    pub objective_trace: Vec<f64>,
}

impl EmReport {
    /// The final objective `L(θ)`.
    pub fn objective(&self) -> f64 {
        self.objective_trace.last().copied().unwrap_or(f64::NAN)
    }
}

/// The result of EM on one class: θ, the posteriors of its tasks given θ, the report.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassFit {
    /// The MAP class parameters θ.
    pub params: ClassParams,
    /// Posterior of each task's weights given `params`, in input order.
    pub tasks: Vec<TaskPosterior>,
    /// Iterations, convergence, objective trace.
    pub report: EmReport,
}

/// EM for the MAP estimate of θ given the tasks of one class (SPEC §4).
///
/// Starts at the hyper-prior mode, alternates [`e_step`] and [`m_step`], and stops on the
/// relative-change rule or the cap. The returned posteriors match the returned θ.
pub fn fit_class(stats: &[&TaskStats], prior: &Hyperprior, em: &EmSettings) -> Result<ClassFit> {
    if stats.is_empty() {
        return Err(Error::invalid("tasks", "a class needs at least one task"));
    }
    let mut params = prior.mode();
    let mut prepared = params.prepare()?;
    let mut tasks = e_step(stats, &prepared)?;
    let mut trace = vec![objective(&tasks, prior, &prepared)];
    let mut converged = false;
    let mut iterations = 0;
    while iterations < em.max_iterations {
        params = m_step(stats, &tasks, prior);
        prepared = params.prepare()?;
        tasks = e_step(stats, &prepared)?;
        let value = objective(&tasks, prior, &prepared);
        if !value.is_finite() {
            return Err(Error::non_finite("EM objective L(θ)"));
        }
        iterations += 1;
        let previous = trace[trace.len() - 1];
        trace.push(value);
        if (value - previous).abs() <= em.tolerance * previous.abs() {
            converged = true;
            break;
        }
    }
    Ok(ClassFit {
        params,
        tasks,
        report: EmReport {
            iterations,
            converged,
            objective_trace: trace,
        },
    })
}

/// SCMTL: all tasks in one class (SPEC §4).
pub fn scmtl(stats: &[TaskStats], prior: &Hyperprior, em: &EmSettings) -> Result<ClassFit> {
    let refs: Vec<&TaskStats> = stats.iter().collect();
    fit_class(&refs, prior, em)
}

/// STL: the EM of SPEC §4 on one task at a time; one [`ClassFit`] per task.
pub fn stl(stats: &[TaskStats], prior: &Hyperprior, em: &EmSettings) -> Result<Vec<ClassFit>> {
    stats.iter().map(|s| fit_class(&[s], prior, em)).collect()
}

/// E-step: the posterior of every task's weights given θ (SPEC §3).
pub fn e_step(stats: &[&TaskStats], class: &PreparedClass) -> Result<Vec<TaskPosterior>> {
    stats.iter().map(|s| class.posterior(s)).collect()
}

/// M-step: the exact maximiser of the expected complete-data log posterior (SPEC §4).
///
/// # Formula
///
/// `μ = (k0 μ0 + Σ μ_wm)/(k0 + M)`,
/// `Σ = [Σ0 + k0 (μ−μ0)(μ−μ0)ᵀ + Σ (Σ_wm + (μ_wm−μ)(μ_wm−μ)ᵀ)] / (ν0 + M + d + 2)`,
/// `σ² = [β0 + ½ Σ (q_m(μ_wm) + tr(G_m Σ_wm))] / (α0 + 1 + ½ Σ n_m)`.
pub fn m_step(stats: &[&TaskStats], tasks: &[TaskPosterior], prior: &Hyperprior) -> ClassParams {
    let m = tasks.len() as f64;
    let d = prior.dim() as f64;
    let k0 = prior.strength();
    let mut mean = prior.mean() * k0;
    for t in tasks {
        mean += &t.mean;
    }
    mean /= k0 + m;
    let dev0 = &mean - prior.mean();
    let mut scatter = prior.scale() + &dev0 * dev0.transpose() * k0;
    let mut expected_residual = 0.0;
    let mut samples = 0.0;
    for (s, t) in stats.iter().zip(tasks) {
        let dev = &t.mean - &mean;
        scatter += &t.cov;
        scatter.ger(1.0, &dev, &dev, 1.0);
        expected_residual += s.residual(&t.mean) + s.gram.component_mul(&t.cov).sum();
        samples += s.n as f64;
    }
    ClassParams {
        mean,
        cov: symmetrize(scatter / (prior.dof() + m + d + 2.0)),
        noise_var: (prior.rate() + 0.5 * expected_residual) / (prior.shape() + 1.0 + 0.5 * samples),
    }
}

/// The EM objective `L(θ) = Σ_m ln p(R_m | θ) + ln p(θ | ψ0)` (SPEC §4), from the E-step's
/// marginals.
pub fn objective(tasks: &[TaskPosterior], prior: &Hyperprior, class: &PreparedClass) -> f64 {
    tasks.iter().map(|t| t.ln_marginal).sum::<f64>() + prior.ln_density(class)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    /// Regression tasks `y = Xw + noise` with `w` around a common mean.
    fn tasks(m: usize, n: usize, d: usize, seed: u64) -> Vec<TaskStats> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let centre = DVector::from_fn(d, |i, _| i as f64 - 1.0);
        (0..m)
            .map(|_| {
                let w = &centre
                    + DVector::from_fn(d, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
                let x = DMatrix::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
                let y = &x * &w
                    + DVector::from_fn(n, |_, _| 0.3 * rng.sample::<f64, _>(StandardNormal));
                TaskStats::from_regression(&x, &y).unwrap()
            })
            .collect()
    }

    fn prior(d: usize) -> Hyperprior {
        Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 2.0, 2.0, 1.0).unwrap()
    }

    /// The expected complete-data log posterior `Q(θ) = E_w[ln p(R, w | θ)] + ln p(θ)`, up to
    /// θ-free constants, with the expectation under the given posteriors.
    fn expected_complete(
        stats: &[&TaskStats],
        post: &[TaskPosterior],
        theta: &ClassParams,
        p: &Hyperprior,
    ) -> f64 {
        let c = theta.prepare().unwrap();
        let s2 = theta.noise_var;
        let mut q = p.ln_density(&c);
        for (s, t) in stats.iter().zip(post) {
            let eq = s.residual(&t.mean) + s.gram.component_mul(&t.cov).sum();
            q += -(s.n as f64) / 2.0 * s2.ln() - eq / (2.0 * s2);
            let dev = &t.mean - &theta.mean;
            let trace = c.cov_factor().solve_mat(&t.cov).trace();
            q += -0.5 * c.ln_det_cov() - 0.5 * (c.cov_factor().quad_inv(&dev) + trace);
        }
        q
    }

    fn perturbations(theta: &ClassParams) -> Vec<ClassParams> {
        let d = theta.mean.len();
        let mut out = Vec::new();
        for &eps in &[1e-3, -1e-3] {
            let mut a = theta.clone();
            a.mean[0] += eps;
            out.push(a);
            let mut b = theta.clone();
            b.cov[(1, 1)] *= 1.0 + eps;
            out.push(b);
            let mut c = theta.clone();
            c.cov[(0, d - 1)] += eps * 0.1;
            c.cov[(d - 1, 0)] += eps * 0.1;
            out.push(c);
            let mut e = theta.clone();
            e.noise_var *= 1.0 + eps;
            out.push(e);
        }
        out
    }

    #[test]
    fn m_step_maximises_expected_complete_log_posterior() {
        let stats = tasks(5, 12, 3, 31);
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let p = prior(3);
        let post = e_step(&refs, &p.mode().prepare().unwrap()).unwrap();
        let theta = m_step(&refs, &post, &p);
        let best = expected_complete(&refs, &post, &theta, &p);
        for other in perturbations(&theta) {
            assert!(expected_complete(&refs, &post, &other, &p) < best);
        }
    }

    #[test]
    fn converged_em_is_a_local_maximum_of_the_objective() {
        let stats = tasks(6, 10, 3, 32);
        let p = prior(3);
        let tight = EmSettings {
            tolerance: 1e-12,
            max_iterations: 5000,
        };
        let fit = scmtl(&stats, &p, &tight).unwrap();
        assert!(fit.report.converged);
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let at = |theta: &ClassParams| {
            let c = theta.prepare().unwrap();
            objective(&e_step(&refs, &c).unwrap(), &p, &c)
        };
        let best = at(&fit.params);
        assert!((best - fit.report.objective()).abs() < 1e-9);
        for other in perturbations(&fit.params) {
            assert!(at(&other) < best);
        }
    }

    #[test]
    fn objective_never_decreases() {
        for seed in 0..5 {
            let stats = tasks(8, 6, 4, 40 + seed);
            let fit = scmtl(
                &stats,
                &prior(4),
                &EmSettings {
                    tolerance: 1e-10,
                    max_iterations: 300,
                },
            )
            .unwrap();
            for pair in fit.report.objective_trace.windows(2) {
                assert!(
                    pair[1] >= pair[0] - 1e-9 * pair[0].abs(),
                    "{} → {}",
                    pair[0],
                    pair[1]
                );
            }
            assert_eq!(fit.report.objective_trace.len(), fit.report.iterations + 1);
        }
    }

    #[test]
    fn stl_equals_scmtl_on_one_task() {
        let stats = tasks(3, 9, 3, 50);
        let p = prior(3);
        let em = EmSettings::default();
        let single = stl(&stats, &p, &em).unwrap();
        for (m, fit) in single.iter().enumerate() {
            assert_eq!(fit, &scmtl(&stats[m..=m], &p, &em).unwrap());
        }
    }

    #[test]
    fn iteration_cap_is_reported() {
        let stats = tasks(4, 8, 3, 51);
        let fit = scmtl(
            &stats,
            &prior(3),
            &EmSettings {
                tolerance: 1e-15,
                max_iterations: 2,
            },
        )
        .unwrap();
        assert!(!fit.report.converged);
        assert_eq!(fit.report.iterations, 2);
    }

    #[test]
    fn pooling_pulls_weights_toward_the_shared_mean() {
        // Few samples per task: SCMTL's weights lie closer to the true common centre than STL's.
        let stats = tasks(20, 4, 3, 52);
        let p = prior(3);
        let em = EmSettings::default();
        let centre = DVector::from_fn(3, |i, _| i as f64 - 1.0);
        let spread =
            |ws: Vec<DVector<f64>>| ws.iter().map(|w| (w - &centre).norm_squared()).sum::<f64>();
        let joint = spread(
            scmtl(&stats, &p, &em)
                .unwrap()
                .tasks
                .into_iter()
                .map(|t| t.mean)
                .collect(),
        );
        let alone = spread(
            stl(&stats, &p, &em)
                .unwrap()
                .into_iter()
                .map(|f| f.tasks[0].mean.clone())
                .collect(),
        );
        assert!(joint < alone, "{joint} ≥ {alone}");
    }
}

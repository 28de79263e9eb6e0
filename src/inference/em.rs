//! EM for the MAP class parameters (docs/model.md §4, §10): one loop for C classes that share
//! one covariance Σ (the tied form of docs/model.md §10.6) under any [`ModelPrior`]. C = 1 is
//! SCMTL's EM, and STL is that EM on one task at a time; MCMTL runs it per class (C = 1) or,
//! under a tied covariance, once over all its classes.
//!
//! Sums are formed in the paper's order (docs/model.md §4.2), so the paper's model gives the
//! same bits whatever the number of classes: Σ's numerator starts at Σ0, then adds
//! `k0 (μ_c−μ0)(μ_c−μ0)ᵀ` per class, then `Σ_wm + (μ_wm−μ_c)(μ_wm−μ_c)ᵀ` per task in task
//! order; the objective is `Σ_m ln p(R_m | θ) + (ln p(θ_1 | ψ0) + noise prior) + Σ_{c≥2} …`.

use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::math::symmetrize;
use crate::model::{
    ClassCov, ClassParams, ModelPrior, NoiseScope, PreparedClass, TaskPosterior, TaskStats,
};

/// Settings of the EM of docs/model.md §4.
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

    /// Appends the objective `value` of a new iteration to `trace` (which holds at least
    /// the starting value) and reports whether the stop rule `|L_t − L_{t−1}| ≤ ε |L_{t−1}|`
    /// holds (docs/model.md §4.3); a non-finite objective is an error.
    fn record(&self, trace: &mut Vec<f64>, value: f64) -> Result<bool> {
        if !value.is_finite() {
            return Err(Error::non_finite("EM objective L(θ)"));
        }
        let previous = trace[trace.len() - 1];
        trace.push(value);
        Ok((value - previous).abs() <= self.tolerance * previous.abs())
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
    /// The MAP class parameters θ. Under task noise `params.noise_var` is the mean of
    /// `task_noise` (a summary; the E-step uses each task's own σ²_m).
    pub params: ClassParams,
    /// Posterior of each task's weights given `params`, in input order.
    pub tasks: Vec<TaskPosterior>,
    /// Iterations, convergence, objective trace.
    pub report: EmReport,
    /// σ²_m of each task, in input order, under noise scope `task`; `None` under `class`.
    pub task_noise: Option<Vec<f64>>,
    /// The empirical-Bayes scale s of the hyper-prior used, `None` when fixed.
    pub prior_scale: Option<f64>,
}

impl ClassFit {
    /// The posterior means `μ_wm` of the class's tasks, in task order.
    pub fn means(self) -> Vec<nalgebra::DVector<f64>> {
        self.tasks.into_iter().map(|t| t.mean).collect()
    }
}

/// EM for one class holding every task of `stats` (SCMTL; STL on one task): [`fit_classes`]
/// with C = 1.
pub fn fit_class(stats: &[&TaskStats], prior: &ModelPrior, em: &EmSettings) -> Result<ClassFit> {
    if stats.is_empty() {
        return Err(Error::invalid("tasks", "a class needs at least one task"));
    }
    let mut fits = fit_classes(stats, &vec![0; stats.len()], prior, em)?;
    Ok(fits.swap_remove(0))
}

/// EM for C classes sharing one covariance (docs/model.md §4, §10.6): class means `μ_c`, one Σ
/// (of family `class_cov`), noise per class or per task. `labels` are canonical (0..C, every
/// class non-empty); returns one [`ClassFit`] per class, its tasks in ascending order, all
/// with the same Σ and EM report.
///
/// Starts at the prior's mode (noise `β0/(α0+1)` for every task), alternates [`e_step`] and
/// [`m_step`], and stops on the relative-change rule or the cap; the returned posteriors match
/// the returned θ. The objective ([`objective`]) never decreases.
pub fn fit_classes(
    stats: &[&TaskStats],
    labels: &[usize],
    prior: &ModelPrior,
    em: &EmSettings,
) -> Result<Vec<ClassFit>> {
    let k = class_count(stats, labels)?;
    let mode = prior.mode();
    let mut params = vec![mode.clone(); k];
    let mut noise = vec![mode.noise_var; stats.len()];
    let mut prepared = prepare_all(&params)?;
    let mut tasks = e_step(stats, labels, &prepared, &noise)?;
    let mut trace = vec![objective(&tasks, prior, &prepared, &noise)];
    let mut converged = false;
    let mut iterations = 0;
    while iterations < em.max_iterations {
        (params, noise) = m_step(stats, labels, &tasks, prior);
        prepared = prepare_all(&params)?;
        tasks = e_step(stats, labels, &prepared, &noise)?;
        let value = objective(&tasks, prior, &prepared, &noise);
        iterations += 1;
        if em.record(&mut trace, value)? {
            converged = true;
            break;
        }
    }
    let report = EmReport {
        iterations,
        converged,
        objective_trace: trace,
    };
    let task_scope = prior.settings().noise_scope == NoiseScope::Task;
    let mut members: Vec<Vec<TaskPosterior>> = vec![Vec::new(); k];
    let mut member_noise: Vec<Vec<f64>> = vec![Vec::new(); k];
    for ((t, &c), s2) in tasks.into_iter().zip(labels).zip(noise) {
        members[c].push(t);
        member_noise[c].push(s2);
    }
    Ok(params
        .into_iter()
        .zip(members.into_iter().zip(member_noise))
        .map(|(params, (tasks, noise))| ClassFit {
            params,
            tasks,
            report: report.clone(),
            task_noise: task_scope.then_some(noise),
            prior_scale: None,
        })
        .collect())
}

/// C, checking that `labels` has one canonical label per task and every class a task.
fn class_count(stats: &[&TaskStats], labels: &[usize]) -> Result<usize> {
    let k = labels.iter().copied().max().map_or(0, |v| v + 1);
    let mut seen = vec![false; k];
    labels.iter().for_each(|&c| seen[c] = true);
    if stats.is_empty() || labels.len() != stats.len() || seen.contains(&false) {
        return Err(Error::invalid(
            "assignment",
            format!(
                "{} labels for {} tasks, every class of 0..{k} non-empty",
                labels.len(),
                stats.len()
            ),
        ));
    }
    Ok(k)
}

fn prepare_all(params: &[ClassParams]) -> Result<Vec<PreparedClass>> {
    params.iter().map(ClassParams::prepare).collect()
}

/// `tr(G Σ_w) = Σ_ij G_ij (Σ_w)_ij` for symmetric `G` and `Σ_w`, summed in storage order
/// (the order of nalgebra's `component_mul(..).sum()`, so the same bits) without a d×d
/// temporary.
fn trace_of_product(gram: &DMatrix<f64>, cov: &DMatrix<f64>) -> f64 {
    gram.iter()
        .zip(cov.iter())
        .fold(0.0, |acc, (g, c)| acc + g * c)
}

/// E-step: each task's posterior under its class's `(μ_c, Σ)` and its noise variance
/// `noise[m]` (docs/model.md §3, §10.1).
pub fn e_step(
    stats: &[&TaskStats],
    labels: &[usize],
    classes: &[PreparedClass],
    noise: &[f64],
) -> Result<Vec<TaskPosterior>> {
    stats
        .iter()
        .zip(labels)
        .zip(noise)
        .map(|((s, &c), &s2)| classes[c].posterior_with_noise(s, s2))
        .collect()
}

/// M-step: the exact maximiser of the expected complete-data log posterior. Returns θ_c per
/// class and the noise variance of every task (its class's under class noise).
///
/// # Formula
///
/// `μ_c = (k0 μ0 + Σ_{m∈c} μ_wm)/(k0 + M_c)`; with `S = Σ_c k0 (μ_c−μ0)(μ_c−μ0)ᵀ +
/// Σ_m (Σ_wm + (μ_wm−μ_c(m))(μ_wm−μ_c(m))ᵀ)` over C classes and M tasks, and
/// `e_m = q_m(μ_wm) + tr(G_m Σ_wm)` (docs/model.md §4, §10.1, §10.2, §10.6):
/// - full: `Σ = (Σ0 + S) / (ν0 + M + d + C + 1)`;
/// - diag: `v_j = (b_vj + ½ S_jj) / (a_v + 1 + (M + C)/2)`;
/// - iso: `v = (b_v + ½ tr S) / (a_v + 1 + d(M + C)/2)`;
/// - class noise: `σ²_c = (β0 + ½ Σ_{m∈c} e_m) / (α0 + 1 + ½ Σ_{m∈c} n_m)`;
/// - task noise: `σ²_m = (β0 + ½ e_m) / (α0 + 1 + ½ n_m)`, and `θ_c`'s σ² their mean.
///
/// With C = 1, full covariance and class noise these are the paper's M-step (docs/model.md §4).
pub fn m_step(
    stats: &[&TaskStats],
    labels: &[usize],
    tasks: &[TaskPosterior],
    prior: &ModelPrior,
) -> (Vec<ClassParams>, Vec<f64>) {
    let niw = prior.niw();
    let d = niw.dim();
    let k0 = niw.strength();
    let k = labels.iter().copied().max().map_or(0, |v| v + 1);
    let mut means = vec![niw.mean() * k0; k];
    let mut counts = vec![0.0; k];
    for (t, &c) in tasks.iter().zip(labels) {
        means[c] += &t.mean;
        counts[c] += 1.0;
    }
    for (mean, &count) in means.iter_mut().zip(&counts) {
        *mean /= k0 + count;
    }
    let mut scatter = match prior.settings().class_cov {
        ClassCov::Full => niw.scale().clone(),
        ClassCov::Diag | ClassCov::Iso => DMatrix::zeros(d, d),
    };
    for mean in &means {
        let dev0 = mean - niw.mean();
        scatter += &dev0 * dev0.transpose() * k0;
    }
    let mut expected_residual = Vec::with_capacity(tasks.len());
    for ((s, t), &c) in stats.iter().zip(tasks).zip(labels) {
        let dev = &t.mean - &means[c];
        scatter += &t.cov;
        scatter.ger(1.0, &dev, &dev, 1.0);
        expected_residual.push(s.residual(&t.mean) + trace_of_product(&s.gram, &t.cov));
    }
    let cov = shared_cov(prior, scatter, tasks.len() as f64, k as f64);
    let noise = noise_m_step(prior, stats, labels, &expected_residual, k);
    let params = means
        .into_iter()
        .enumerate()
        .map(|(c, mean)| ClassParams {
            mean,
            cov: cov.clone(),
            noise_var: class_noise_summary(prior, labels, &noise, c),
        })
        .collect();
    (params, noise)
}

/// Σ from the scatter `S` (plus Σ0 for the full family) of [`m_step`], `m` tasks, `c` classes.
fn shared_cov(prior: &ModelPrior, scatter: DMatrix<f64>, m: f64, c: f64) -> DMatrix<f64> {
    let niw = prior.niw();
    let d = niw.dim();
    let df = d as f64;
    let variance = prior.variance();
    match prior.settings().class_cov {
        ClassCov::Full => symmetrize(scatter / (niw.dof() + m + df + (c + 1.0))),
        ClassCov::Diag => {
            let denominator = variance.shape + 1.0 + (m + c) / 2.0;
            DMatrix::from_diagonal(&((&variance.rates + scatter.diagonal() * 0.5) / denominator))
        }
        ClassCov::Iso => {
            let denominator = variance.shape + 1.0 + df * (m + c) / 2.0;
            DMatrix::identity(d, d) * ((variance.rates[0] + 0.5 * scatter.trace()) / denominator)
        }
    }
}

/// The noise variance of every task from the expected residuals `e_m` of [`m_step`].
fn noise_m_step(
    prior: &ModelPrior,
    stats: &[&TaskStats],
    labels: &[usize],
    expected_residual: &[f64],
    k: usize,
) -> Vec<f64> {
    let niw = prior.niw();
    let (alpha, beta) = (niw.shape(), niw.rate());
    match prior.settings().noise_scope {
        NoiseScope::Class => {
            let mut sum_e = vec![0.0; k];
            let mut sum_n = vec![0.0; k];
            for ((s, e), &c) in stats.iter().zip(expected_residual).zip(labels) {
                sum_e[c] += e;
                sum_n[c] += s.n as f64;
            }
            let class: Vec<f64> = sum_e
                .iter()
                .zip(&sum_n)
                .map(|(e, n)| (beta + 0.5 * e) / (alpha + 1.0 + 0.5 * n))
                .collect();
            labels.iter().map(|&c| class[c]).collect()
        }
        NoiseScope::Task => stats
            .iter()
            .zip(expected_residual)
            .map(|(s, e)| (beta + 0.5 * e) / (alpha + 1.0 + 0.5 * s.n as f64))
            .collect(),
    }
}

/// Class `c`'s σ²: its own under class noise, the mean of its tasks' σ²_m under task noise.
fn class_noise_summary(prior: &ModelPrior, labels: &[usize], noise: &[f64], c: usize) -> f64 {
    let mut own = labels.iter().zip(noise).filter(|(l, _)| **l == c);
    match prior.settings().noise_scope {
        NoiseScope::Class => own.next().map_or(f64::NAN, |(_, &v)| v),
        NoiseScope::Task => {
            let (sum, count) = own.fold((0.0, 0.0), |(a, b), (_, v)| (a + v, b + 1.0));
            sum / f64::max(count, 1.0)
        }
    }
}

/// The EM objective `L(θ)`: the tasks' marginals, the first class's `ln p(μ_1, Σ | ψ0)` (it
/// carries Σ's prior) with the noise priors, and `ln N(μ_c; μ0, Σ/k0)` for the other classes.
///
/// # Formula
///
/// `L = Σ_m ln p(R_m | θ_c(m), σ²_m) + [ln p(μ_1, Σ | ψ0) + N] + Σ_{c≥2} ln N(μ_c; μ0, Σ/k0)`,
/// `N = Σ_c ln IG(σ²_c; α0, β0)` (class noise) or `Σ_m ln IG(σ²_m; α0, β0)` (task noise).
/// With C = 1 under the paper's model, `Σ_m ln p(R_m | θ) + ln p(θ | ψ0)` (docs/model.md §4).
pub fn objective(
    tasks: &[TaskPosterior],
    prior: &ModelPrior,
    classes: &[PreparedClass],
    noise: &[f64],
) -> f64 {
    let niw = prior.niw();
    let df = niw.dim() as f64;
    let k0 = niw.strength();
    let noise_prior: f64 = match prior.settings().noise_scope {
        NoiseScope::Class => classes
            .iter()
            .map(|c| prior.ln_density_noise(c.params().noise_var))
            .sum(),
        NoiseScope::Task => noise.iter().map(|&s2| prior.ln_density_noise(s2)).sum(),
    };
    let mut ln_prior = prior.ln_density_mean_cov(&classes[0]) + noise_prior;
    for c in &classes[1..] {
        let dev = &c.params().mean - niw.mean();
        ln_prior += -0.5 * df * (2.0 * std::f64::consts::PI / k0).ln()
            - 0.5 * c.ln_det_cov()
            - 0.5 * k0 * c.cov_factor().quad_inv(&dev);
    }
    tasks.iter().map(|t| t.ln_marginal).sum::<f64>() + ln_prior
}

#[cfg(test)]
mod tests;

//! [`SessionObserver`]: MCMTL's [`McmtlObserver`] for a dashboard job. Each sweep becomes an
//! [`Update::Sweep`] and a step boundary; what the worker wants there is mapped, once, onto
//! the inference side's [`Directive`].

use crate::dashboard::snapshot::{EmRecord, SweepRecord, Update};
use crate::dashboard::worker::{Interlude, Session, Stop};
use crate::inference::{Directive, McmtlObserver, SweepInfo};

/// Reports every sweep of one MCMTL run to a [`Session`] and applies the UI's commands at
/// the sweep boundary.
pub struct SessionObserver<'s> {
    session: &'s mut Session,
    /// What serves the new tasks asked for at the sweep boundaries, if anything.
    interlude: Option<&'s mut dyn Interlude>,
    policy_iteration: usize,
    stop: Option<Stop>,
    /// The outer iteration of the last sweep seen (0 before the first).
    outer: usize,
}

impl<'s> SessionObserver<'s> {
    /// An observer for the MCMTL run of policy iteration `policy_iteration` (1-based).
    pub fn new(session: &'s mut Session, policy_iteration: usize) -> Self {
        SessionObserver {
            session,
            interlude: None,
            policy_iteration,
            stop: None,
            outer: 0,
        }
    }

    /// [`SessionObserver::new`] with `interlude` serving new tasks at every sweep boundary.
    pub fn serving(
        session: &'s mut Session,
        policy_iteration: usize,
        interlude: &'s mut dyn Interlude,
    ) -> Self {
        SessionObserver {
            interlude: Some(interlude),
            ..Self::new(session, policy_iteration)
        }
    }

    /// Turns MCMTL's result into the job's: a cancellation becomes the stop that caused it.
    pub fn finish<T>(self, result: crate::Result<T>) -> Result<T, Stop> {
        match result {
            Ok(value) => Ok(value),
            Err(crate::Error::Cancelled) => Err(self.stop.unwrap_or(Stop::Quit)),
            Err(error) => Err(error.into()),
        }
    }
}

impl McmtlObserver for SessionObserver<'_> {
    fn on_sweep(&mut self, info: &SweepInfo<'_>) -> Directive {
        let em = (info.outer != self.outer).then(|| {
            self.outer = info.outer;
            EmRecord {
                classes: info.em.classes,
                iterations: info.em.iterations,
                converged: info.em.converged,
            }
        });
        self.session.emit(Update::Sweep(SweepRecord {
            policy_iteration: self.policy_iteration,
            outer: info.outer,
            classes: info.classes,
            log_joint: info.log_joint,
            assignment: info.assignment.to_vec(),
            em,
        }));
        let boundary = match self.interlude.as_deref_mut() {
            Some(interlude) => self.session.gibbs_boundary_with(interlude),
            None => self.session.gibbs_boundary(),
        };
        match boundary {
            Ok(None) => Directive::Continue,
            Ok(Some(tau)) => Directive::SetTau(tau),
            Err(stop) => {
                self.stop = Some(stop);
                Directive::Cancel
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::protocol::Command;
    use crate::dashboard::snapshot::{LogKind, TaskParams, TaskRecord};
    use crate::dashboard::worker::bare_session;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Two well-separated groups of 1-d regression tasks (y = ±3 x + small noise).
    fn two_group_stats() -> Vec<crate::model::TaskStats> {
        use nalgebra::{DMatrix, DVector};
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        (0..4)
            .map(|m| {
                let slope = if m < 2 { 3.0 } else { -3.0 };
                let x = DMatrix::from_fn(20, 1, |i, _| i as f64 / 10.0 - 1.0);
                let y = DVector::from_fn(20, |i, _| {
                    slope * x[(i, 0)] + 0.1 * (rng.random::<f64>() - 0.5)
                });
                crate::model::TaskStats::from_regression(&x, &y).unwrap()
            })
            .collect()
    }

    #[test]
    fn observer_records_sweeps_and_passes_tau_and_cancel_to_mcmtl() {
        use crate::inference::{McmtlSettings, mcmtl};
        use crate::model::Hyperprior;
        let prior = Hyperprior::isotropic(1, 1.0, 2.0, 10.0, 2.0, 1.0).unwrap();
        let settings = McmtlSettings {
            n_outer: 2,
            gibbs_per_task: 2,
            ..McmtlSettings::pendulum()
        };
        let stats = two_group_stats();
        let (mut session, commands, _snapshots) = bare_session();
        session.emit(Update::Tasks(
            (0..4)
                .map(|m| TaskRecord {
                    true_class: m / 2,
                    class: None,
                    params: Some(TaskParams {
                        pole_mass: 1.0,
                        pole_length: 1.0,
                        cart_mass: 1.0,
                        noise: 1.0,
                    }),
                    weights: Vec::new(),
                })
                .collect(),
        ));
        commands.send(Command::SetTau(5.0)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut observer = SessionObserver::new(&mut session, 1);
        let result = mcmtl(&stats, &prior, &settings, &mut rng, &mut observer);
        let fit = observer.finish(result).unwrap();
        assert_eq!(fit.tau, Some(5.0));
        assert_eq!(session.snapshot().gibbs_trace.len(), 16);
        assert_eq!(session.snapshot().progress.gibbs_sweep, 16);
        let commands_logged: Vec<_> = session
            .snapshot()
            .log
            .iter()
            .filter(|e| matches!(e.kind, LogKind::Command { .. }))
            .map(|e| e.sweep)
            .collect();
        assert_eq!(commands_logged, [1], "τ applied after the first sweep");
        let em: Vec<_> = session
            .snapshot()
            .log
            .iter()
            .filter_map(|e| match e.kind {
                LogKind::Em {
                    outer, converged, ..
                } => Some((e.sweep, outer, converged)),
                _ => None,
            })
            .collect();
        assert_eq!(
            em,
            [(0, 1, true), (8, 2, true)],
            "one EM entry per outer iteration"
        );
        assert!(
            matches!(session.snapshot().log[1].kind, LogKind::ClassBorn { .. }),
            "the first sweep's classes are born: {:?}",
            session.snapshot().log
        );
        let classes: Vec<_> = session.snapshot().tasks.iter().map(|t| t.class).collect();
        let expected: Vec<_> = fit.assignment.iter().map(|&c| Some(c)).collect();
        assert_eq!(classes, expected, "the last sweep's assignment is shown");
        commands.send(Command::Quit).unwrap();
        let mut observer = SessionObserver::new(&mut session, 2);
        let result = mcmtl(&stats, &prior, &settings, &mut rng, &mut observer);
        assert_eq!(observer.finish(result).unwrap_err(), Stop::Quit);
        assert_eq!(session.snapshot().gibbs_trace.last().unwrap().sweep, 17);
    }
}

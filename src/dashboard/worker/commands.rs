//! How a [`Session`] applies the UI's commands other than pause, resume and step: τ,
//! pace, export, new tasks (queued for the job), and the restarts, a burst of which starts
//! one run.

use crate::dashboard::config::tau_text;
use crate::dashboard::protocol::Command;
use crate::dashboard::snapshot::{self, Update};
use crate::dashboard::worker::{NextRun, Session, Stop};
use crate::model::{ModelSettings, Samples, Tau};

impl Session {
    /// Applies a command other than pause/resume/step; returns a new τ if it set one.
    pub(super) fn apply(&mut self, command: Command) -> Result<Option<Tau>, Stop> {
        match command {
            Command::SetTau(tau) => {
                let valid = match Tau::new(tau) {
                    Ok(valid) => valid,
                    Err(e) => {
                        self.log(Command::SetTau(tau), format!("rejected: {e}"));
                        return Ok(None);
                    }
                };
                let old = self.snapshot.config.tau;
                self.snapshot.apply(Update::Tau(tau));
                self.log(
                    Command::SetTau(tau),
                    format!("τ {} → {}", tau_text(old), tau_text(tau)),
                );
                Ok(Some(valid))
            }
            Command::Export => {
                let outcome = match snapshot::export(&self.snapshot, &self.out_dir) {
                    Ok(path) => format!("exported to {}", path.display()),
                    Err(e) => format!("export failed: {e}"),
                };
                self.log(Command::Export, outcome);
                Ok(None)
            }
            Command::SetPace(pace) => {
                let old = self.pace;
                self.pace = pace;
                self.next_sweep_at = None;
                self.log(Command::SetPace(pace), format!("pace {old} → {pace}"));
                Ok(None)
            }
            Command::NewTask(request) => {
                let refused = if !self.serves_new_tasks {
                    Some(format!(
                        "rejected: the {} scenario draws no new tasks",
                        self.snapshot.config.scenario.name()
                    ))
                } else {
                    Samples::new(request.samples)
                        .err()
                        .map(|e| format!("rejected: {e}"))
                };
                match refused {
                    Some(outcome) => self.log(command, outcome),
                    None => self.requests.push(request),
                }
                Ok(None)
            }
            Command::Quit => Err(Stop::Quit),
            Command::Pause | Command::Resume | Command::Step => Ok(None),
            restart @ (Command::SetSamples(_) | Command::Restart | Command::ToggleModel) => {
                let mut next = NextRun {
                    seed: self.snapshot.seed,
                    config: self.snapshot.config.clone(),
                };
                if self.plan(restart, &mut next) {
                    Err(self.coalesce(next))
                } else {
                    Ok(None)
                }
            }
        }
    }

    /// Changes `next` as a restart-kind command asks and logs it; false when the command
    /// was rejected (an N out of range), so nothing restarts.
    fn plan(&mut self, command: Command, next: &mut NextRun) -> bool {
        let outcome = match command.clone() {
            Command::SetSamples(n) => {
                if let Err(e) = next.config.check_samples(n) {
                    self.log(command, format!("rejected: {e}"));
                    return false;
                }
                let old = std::mem::replace(&mut next.config.samples_per_task, n);
                format!("N {old} → {n}, restarting")
            }
            Command::ToggleModel => {
                let old = next.config.model;
                next.config.model = if old.is_paper() {
                    ModelSettings::extended()
                } else {
                    ModelSettings::paper()
                };
                format!(
                    "model {} → {}, restarting",
                    old.label(),
                    next.config.model.label()
                )
            }
            _ => {
                next.seed = next.seed.wrapping_add(1);
                format!("restarting with seed {}", next.seed)
            }
        };
        self.log(command, outcome);
        true
    }

    /// Folds the restarts queued right behind one into `next`: a burst of them starts one
    /// run, the one the last asks for; a `Quit` in the queue wins over all of them.
    fn coalesce(&mut self, mut next: NextRun) -> Stop {
        loop {
            if let Err(stop) = self.drain() {
                return stop;
            }
            let restarts = matches!(
                self.pending.front(),
                Some(Command::SetSamples(_) | Command::Restart | Command::ToggleModel)
            );
            if !restarts {
                return Stop::Restart(Box::new(next));
            }
            if let Ok(Some(command)) = self.next_command(false) {
                self.plan(command, &mut next);
            }
        }
    }
}

//! The messages from the UI to the worker: a leaf module that both sides import (snapshots,
//! the other direction, live in [`crate::dashboard::snapshot`]).

use std::fmt;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// How fast the worker runs Gibbs sweeps. Pacing only waits between sweeps: the numbers of
/// a run are the same at every pace.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// As fast as the machine goes (`--headless` always runs so).
    Full,
    /// At most this many sweeps per second.
    PerSecond(u32),
}

impl Pace {
    /// The paces `<` and `>` step through, fastest first.
    pub const LADDER: [Pace; 5] = [
        Pace::Full,
        Pace::PerSecond(2000),
        Pace::PerSecond(500),
        Pace::PerSecond(100),
        Pace::PerSecond(20),
    ];

    /// The dashboard's default: the default pendulum run (20 000 sweeps) lasts about a minute.
    pub const DEFAULT: Pace = Pace::PerSecond(500);

    /// Allowed sweeps per second of [`Pace::PerSecond`].
    pub const RATE_RANGE: std::ops::RangeInclusive<u32> = 1..=100_000;

    /// The shortest time between two sweeps, `None` at full speed.
    pub fn interval(self) -> Option<Duration> {
        match self {
            Pace::Full => None,
            Pace::PerSecond(rate) => Some(Duration::from_secs_f64(1.0 / f64::from(rate.max(1)))),
        }
    }

    /// Sweeps per second, `None` at full speed.
    fn rate(self) -> Option<u32> {
        match self {
            Pace::Full => None,
            Pace::PerSecond(rate) => Some(rate),
        }
    }

    /// The next slower pace of [`Pace::LADDER`]; the slowest stays.
    pub fn slower(self) -> Pace {
        Self::LADDER
            .into_iter()
            .find(|p| p.rate().is_some_and(|r| self.rate().is_none_or(|s| r < s)))
            .unwrap_or(self)
    }

    /// The next faster pace of [`Pace::LADDER`]; full speed stays.
    pub fn faster(self) -> Pace {
        Self::LADDER
            .into_iter()
            .rev()
            .find(|p| match (p.rate(), self.rate()) {
                (None, Some(_)) => true,
                (Some(r), Some(s)) => r > s,
                _ => false,
            })
            .unwrap_or(self)
    }
}

impl fmt::Display for Pace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Pace::Full => write!(f, "full speed"),
            Pace::PerSecond(rate) => write!(f, "{rate} sweeps/s"),
        }
    }
}

/// What the UI asks of the worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Command {
    /// Stop computing at the next sweep boundary.
    Pause,
    /// Continue after [`Command::Pause`].
    Resume,
    /// While paused: run to the next boundary (one Gibbs sweep, or one step of policy
    /// iteration outside Gibbs) and pause again.
    Step,
    /// Run Gibbs sweeps at this pace from now on.
    SetPace(Pace),
    /// Set the DP concentration τ from the next sweep on.
    SetTau(f64),
    /// Restart policy iteration on the same tasks with N samples per task (keeps history).
    SetSamples(usize),
    /// Write the current snapshot to the output directory.
    Export,
    /// Start over with the next seed.
    Restart,
    /// Restart on the same tasks and samples with the other model: the paper's if the run
    /// uses an extended one, else `extended` (docs/model.md §10); keeps the history.
    ToggleModel,
    /// Draw a new pendulum task and learn its policy alone and under the prior transferred
    /// from the training tasks' classes (docs/model.md §10.14), between training steps.
    NewTask(NewTaskRequest),
    /// Stop the worker.
    Quit,
}

/// What [`Command::NewTask`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewTaskRequest {
    /// The scenario's class to draw it from (0-based); `None` for a class drawn at random.
    pub class: Option<usize>,
    /// Its samples N_new.
    pub samples: usize,
}

/// N_new of a new task when `--new-samples` is not given.
pub const NEW_SAMPLES_DEFAULT: usize = 50;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pace_steps_through_the_ladder_and_stops_at_its_ends() {
        let mut pace = Pace::Full;
        let mut seen = vec![pace];
        for _ in 0..5 {
            pace = pace.slower();
            seen.push(pace);
        }
        assert_eq!(&seen[..5], Pace::LADDER);
        assert_eq!(seen[5], Pace::PerSecond(20), "the slowest stays");
        assert_eq!(Pace::PerSecond(20).faster(), Pace::PerSecond(100));
        assert_eq!(Pace::PerSecond(2000).faster(), Pace::Full);
        assert_eq!(Pace::Full.faster(), Pace::Full);
        // A pace off the ladder (from --pace) moves to its neighbours on it.
        assert_eq!(Pace::PerSecond(300).faster(), Pace::PerSecond(500));
        assert_eq!(Pace::PerSecond(300).slower(), Pace::PerSecond(100));
        assert_eq!(Pace::PerSecond(5).slower(), Pace::PerSecond(5));
        assert_eq!(
            Pace::PerSecond(500).interval(),
            Some(Duration::from_millis(2))
        );
        assert_eq!(Pace::Full.interval(), None);
        assert_eq!(Pace::PerSecond(20).to_string(), "20 sweeps/s");
    }
}

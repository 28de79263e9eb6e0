//! The kept-draws flags shared by `fit` and `reproduce regression` (docs/model.md §10.5):
//! burn-in and thinning of the last outer iteration, and the partition MCMTL returns.

use bmtl::inference::{AveragingSettings, PointPartition};
use clap::{Args, ValueEnum};

/// Kept-draws flags; the defaults are [`AveragingSettings::default`].
#[derive(Debug, Clone, Args)]
pub struct AveragingArgs {
    /// Fraction of the last outer iteration's sweeps discarded before draws are kept, in [0, 1).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    burn_in: f64,
    /// Keep every this-many-th sweep after the burn-in (the last sweep always), ≥ 1.
    #[arg(long, default_value_t = 1)]
    thin: usize,
    /// The returned partition: the kept draw of least Binder loss, or the last draw (paper).
    #[arg(long, value_enum, default_value_t = PartitionArg::Binder)]
    partition: PartitionArg,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PartitionArg {
    Binder,
    LastDraw,
}

impl AveragingArgs {
    /// The settings these flags describe (checked by the library).
    pub fn settings(&self) -> AveragingSettings {
        AveragingSettings {
            burn_in: self.burn_in,
            thin: self.thin,
            point: match self.partition {
                PartitionArg::Binder => PointPartition::Binder,
                PartitionArg::LastDraw => PointPartition::LastDraw,
            },
        }
    }
}

/// The flag of an averaging field named in a library error.
pub fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "averaging.burn_in" => "--burn-in",
        "averaging.thin" => "--thin",
        _ => return None,
    })
}

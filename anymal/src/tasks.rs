//! The registry of tasks: builds the [`Task`] for a [`TaskKind`].

use crate::config::{Config, TaskKind};
use crate::locomotion::Locomotion;
use crate::recovery::{SELF_RIGHTING, STAND_UP};
use crate::task::Task;
use std::sync::Arc;

/// A task that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The behaviour selector cannot load its behaviours or estimator.
    #[error(transparent)]
    Selector(#[from] crate::selector::SelectorError),
    /// The rough-terrain task's configuration does not fit its terrain.
    #[error(transparent)]
    Rough(#[from] crate::rough::RoughError),
}

/// The task of `kind` for `config`.
/// The behaviour selector loads its frozen behaviours here (from `selector.policies`).
pub fn make(kind: TaskKind, config: &Config) -> Result<Arc<dyn Task>, TaskError> {
    Ok(match kind {
        TaskKind::Locomotion => Arc::new(Locomotion),
        TaskKind::SelfRighting => Arc::new(SELF_RIGHTING),
        TaskKind::StandUp => Arc::new(STAND_UP),
        TaskKind::BehaviorSelector => Arc::new(crate::selector::Selector::new(config)?),
        TaskKind::LocomotionRough => Arc::new(crate::rough::RoughLocomotion::new(config)?),
    })
}

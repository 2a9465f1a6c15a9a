//! The registry of tasks: builds the [`Task`] for a [`TaskKind`].

use crate::config::{Config, TaskKind};
use crate::locomotion::Locomotion;
use crate::recovery::{SELF_RIGHTING, STAND_UP};
use crate::task::Task;
use std::sync::Arc;

/// A task that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The task is not part of this build.
    #[error("task `{0}` is not available in this build (available: locomotion, self-righting, stand-up)")]
    Unavailable(&'static str),
}

/// The task of `kind` for `config`.
pub fn make(kind: TaskKind, _config: &Config) -> Result<Arc<dyn Task>, TaskError> {
    match kind {
        TaskKind::Locomotion => Ok(Arc::new(Locomotion)),
        TaskKind::SelfRighting => Ok(Arc::new(SELF_RIGHTING)),
        TaskKind::StandUp => Ok(Arc::new(STAND_UP)),
        other => Err(TaskError::Unavailable(other.name())),
    }
}

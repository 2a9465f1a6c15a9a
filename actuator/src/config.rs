//! Selecting an actuator model from a configuration file.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::ActuatorError;
use crate::interface::{Actuator, StepInput};
use crate::limits::Limits;
use crate::lstm::AnydriveLstm;
use crate::pd::{Pd, PdGains};
use crate::sea::{SeaParams, SeriesElastic};

/// Which actuator model a simulation uses, as written in a configuration file (JSON, TOML, ...),
/// tagged by `model`:
///
/// ```toml
/// [actuator]
/// model = "series_elastic"            # or "pd", "net", "anydrive-lstm"
/// gains = { kp = 80.0, kd = 2.0 }     # the joint position loop (pd, series_elastic): required
/// [actuator.drive]                    # SeaParams fields, all optional
/// spring_stiffness = 200.0
/// ```
///
/// `{"model": "pd", "gains": {"kp": 80, "kd": 2}}`, `{"model": "net", "path": "actuator.safetensors"}`.
///
/// The joint gains have no default here: they are the robot's and its policies' choice, not the
/// drive's (a robot crate fills them in, as `anymal` does for ANYmal C). There is no default
/// model either, for the same reason.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActuatorConfig {
    /// The ideal PD drive ([`Pd`]).
    Pd {
        /// Joint gains.
        gains: PdGains,
        /// Torque and velocity limits.
        #[serde(default)]
        limits: Limits,
    },
    /// The series-elastic reference drive ([`SeriesElastic`]).
    SeriesElastic {
        /// Gains of the outer joint position loop.
        gains: PdGains,
        /// Drive parameters.
        #[serde(default)]
        drive: SeaParams,
    },
    /// A trained actuator network ([`crate::ActuatorNet`]) read from a file written by
    /// `actuator-net train`.
    Net {
        /// The network file (safetensors).
        path: PathBuf,
    },
    /// The ANYdrive v3 drive network ([`crate::AnydriveLstm`]), trained on data of real
    /// ANYdrive v3 drives: `model = "anydrive-lstm"`. Without `path` the network embedded in
    /// the binary is used.
    #[serde(rename = "anydrive-lstm", alias = "anydrive_lstm")]
    AnydriveLstm {
        /// A network file with the same tensors, instead of the embedded one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        path: Option<PathBuf>,
        /// Torque and velocity limits applied to the network's torque.
        #[serde(default)]
        limits: Limits,
    },
}

/// The models selectable by name alone, given the joint gains ([`ActuatorConfig::named`]).
pub const DEFAULT_MODELS: [&str; 3] = ["pd", "series_elastic", "anydrive-lstm"];

/// The models whose configuration carries joint gains (`gains`).
pub const MODELS_WITH_GAINS: [&str; 2] = ["pd", "series_elastic"];

impl ActuatorConfig {
    /// The model tagged `model` (one of [`DEFAULT_MODELS`]) with its default drive parameters
    /// and, for the drives with a joint position loop ([`MODELS_WITH_GAINS`]), the gains
    /// `gains`; `None` for another name (the `net` model needs its file).
    pub fn named(model: &str, gains: PdGains) -> Option<Self> {
        match model {
            "pd" => Some(Self::Pd {
                gains,
                limits: Limits::default(),
            }),
            "series_elastic" => Some(Self::SeriesElastic {
                gains,
                drive: SeaParams::default(),
            }),
            "anydrive-lstm" => Some(Self::AnydriveLstm {
                path: None,
                limits: Limits::default(),
            }),
            _ => None,
        }
    }

    /// The joint gains of the drives that have a position loop.
    pub fn gains(&self) -> Option<PdGains> {
        match self {
            Self::Pd { gains, .. } | Self::SeriesElastic { gains, .. } => Some(*gains),
            Self::Net { .. } | Self::AnydriveLstm { .. } => None,
        }
    }

    /// The torque and velocity limits of the drive (the series-elastic drive's output
    /// limits); `None` for a trained network of `actuator-net train`, which has none.
    pub fn limits(&self) -> Option<Limits> {
        match self {
            Self::Pd { limits, .. } | Self::AnydriveLstm { limits, .. } => Some(*limits),
            Self::SeriesElastic { drive, .. } => Some(drive.limits),
            Self::Net { .. } => None,
        }
    }

    /// The limits of [`ActuatorConfig::limits`], to change them.
    pub fn limits_mut(&mut self) -> Option<&mut Limits> {
        match self {
            Self::Pd { limits, .. } | Self::AnydriveLstm { limits, .. } => Some(limits),
            Self::SeriesElastic { drive, .. } => Some(&mut drive.limits),
            Self::Net { .. } => None,
        }
    }

    /// The `model` tag of this configuration (`pd`, `series_elastic`, `net`, `anydrive-lstm`).
    pub fn model_name(&self) -> &'static str {
        match self {
            Self::Pd { .. } => "pd",
            Self::SeriesElastic { .. } => "series_elastic",
            Self::Net { .. } => "net",
            Self::AnydriveLstm { .. } => "anydrive-lstm",
        }
    }

    /// Builds the model for `num_joints` joints stepped every `dt` seconds; `seed` seeds the
    /// model's noise (the series-elastic drive's sensors). A network file is read here, once:
    /// clone the returned model for every robot (the weights are shared, the state is not).
    pub fn build(
        &self,
        num_joints: usize,
        dt: f64,
        seed: u64,
    ) -> Result<ActuatorModel, ActuatorError> {
        Ok(match self {
            Self::Pd { gains, limits } => {
                ActuatorModel::Pd(Pd::new(num_joints, dt, *gains, *limits)?)
            }
            Self::SeriesElastic { gains, drive } => ActuatorModel::SeriesElastic(
                SeriesElastic::new(num_joints, dt, *drive, *gains, seed)?,
            ),
            Self::Net { path } => {
                ActuatorModel::Net(crate::net::ActuatorNet::load(path, num_joints, dt)?)
            }
            Self::AnydriveLstm { path, limits } => ActuatorModel::AnydriveLstm(match path {
                None => AnydriveLstm::new(num_joints, dt, *limits)?,
                Some(p) => AnydriveLstm::load(p, num_joints, dt, *limits)?,
            }),
        })
    }
}

/// One of the crate's actuator models, chosen at run time (see [`ActuatorConfig`]).
///
/// `Clone + Send`: every robot of a parallel environment gets its own clone (its own motor
/// states, histories and noise stream; the network's weights are shared through an `Arc`).
// One model per robot: the size difference (the drive's noise generator) costs nothing, while
// boxing would add an indirection on the per-step path.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum ActuatorModel {
    /// Ideal PD.
    Pd(Pd),
    /// Series-elastic drive.
    SeriesElastic(SeriesElastic),
    /// Actuator network.
    Net(crate::net::ActuatorNet),
    /// The ANYdrive v3 LSTM.
    AnydriveLstm(AnydriveLstm),
}

/// The internal state of an [`ActuatorModel`] between two steps (motor states, histories,
/// recurrent states, noise generators), without its parameters or weights: what a training
/// checkpoint saves so that a resumed simulation continues bit-identically. Serializable with
/// serde (use a binary format: the values must round-trip exactly).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ActuatorState {
    /// The ideal PD drive has no state.
    Pd,
    /// Series-elastic drive: per joint the motor (angle, velocity, torque) and the last sensor
    /// readings (position, velocity, torque), and the noise generator
    /// ([`rl::envs::rng_state`] bytes).
    SeriesElastic {
        /// Motor angle, velocity and torque per joint.
        motors: Vec<[f64; 3]>,
        /// Sensor readings per joint.
        measured: Vec<[f64; 3]>,
        /// The noise generator.
        rng: Vec<u8>,
    },
    /// Actuator network: its history buffer.
    Net {
        /// Position errors, row-major by lag slot.
        errors: Vec<f64>,
        /// Velocities, row-major by lag slot.
        velocities: Vec<f64>,
        /// The newest slot.
        head: usize,
        /// Whether nothing was pushed since the last reset.
        empty: bool,
    },
    /// ANYdrive LSTM: the recurrent state, the held torques and the phase in the network's
    /// period.
    AnydriveLstm {
        /// Hidden and cell states, in [`AnydriveLstm`]'s block order.
        recurrent: Vec<f32>,
        /// Torques of the last network call (N·m).
        held: Vec<f64>,
        /// Physics steps since the last network call.
        phase: u32,
    },
}

impl ActuatorModel {
    /// The model's internal state (see [`ActuatorState`]).
    pub fn state(&self) -> ActuatorState {
        match self {
            Self::Pd(_) => ActuatorState::Pd,
            Self::SeriesElastic(a) => a.state(),
            Self::Net(a) => a.state(),
            Self::AnydriveLstm(a) => a.state(),
        }
    }

    /// Restores a state from [`ActuatorModel::state`] of the same kind of model with as many
    /// joints; otherwise [`ActuatorError::State`] and the model is unchanged.
    pub fn set_state(&mut self, state: &ActuatorState) -> Result<(), ActuatorError> {
        match (self, state) {
            (Self::Pd(_), ActuatorState::Pd) => Ok(()),
            (Self::SeriesElastic(a), s @ ActuatorState::SeriesElastic { .. }) => a.set_state(s),
            (Self::Net(a), s @ ActuatorState::Net { .. }) => a.set_state(s),
            (Self::AnydriveLstm(a), s @ ActuatorState::AnydriveLstm { .. }) => a.set_state(s),
            (m, s) => Err(ActuatorError::State(format!(
                "a state of {} cannot be restored into {}",
                s.kind(),
                m.state().kind()
            ))),
        }
    }

    /// Gives a clone made for robot `index` its own noise stream (derived from `seed` and
    /// `index`); models without noise are unaffected.
    pub fn reseed(&mut self, seed: u64, index: u64) {
        if let Self::SeriesElastic(d) = self {
            d.reseed(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        }
    }

    fn inner(&self) -> &dyn Actuator {
        match self {
            Self::Pd(a) => a,
            Self::SeriesElastic(a) => a,
            Self::Net(a) => a,
            Self::AnydriveLstm(a) => a,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Actuator {
        match self {
            Self::Pd(a) => a,
            Self::SeriesElastic(a) => a,
            Self::Net(a) => a,
            Self::AnydriveLstm(a) => a,
        }
    }
}

impl ActuatorState {
    /// The model's name.
    fn kind(&self) -> &'static str {
        match self {
            Self::Pd => "the PD drive",
            Self::SeriesElastic { .. } => "the series-elastic drive",
            Self::Net { .. } => "the actuator network",
            Self::AnydriveLstm { .. } => "the ANYdrive LSTM",
        }
    }
}

/// Checks that a saved per-joint vector has `expected` entries.
pub(crate) fn state_len(what: &str, found: usize, expected: usize) -> Result<(), ActuatorError> {
    if found == expected {
        Ok(())
    } else {
        Err(ActuatorError::State(format!(
            "`{what}` has {found} entries, the model needs {expected}"
        )))
    }
}

impl Actuator for ActuatorModel {
    fn num_joints(&self) -> usize {
        self.inner().num_joints()
    }

    fn dt(&self) -> f64 {
        self.inner().dt()
    }

    fn limits(&self) -> Limits {
        self.inner().limits()
    }

    fn reset(&mut self, position: &[f64], velocity: &[f64]) -> Result<(), ActuatorError> {
        self.inner_mut().reset(position, velocity)
    }

    #[inline]
    fn step(&mut self, input: &StepInput<'_>, torque: &mut [f64]) -> Result<(), ActuatorError> {
        match self {
            Self::Pd(a) => a.step(input, torque),
            Self::SeriesElastic(a) => a.step(input, torque),
            Self::Net(a) => a.step(input, torque),
            Self::AnydriveLstm(a) => a.step(input, torque),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_are_read_and_changed_where_the_drive_has_them() {
        let gains = PdGains { kp: 80.0, kd: 2.0 };
        for model in DEFAULT_MODELS {
            let mut c = ActuatorConfig::named(model, gains).unwrap();
            assert_eq!(c.limits(), Some(Limits::default()), "{model}");
            c.limits_mut().unwrap().max_torque = 80.0;
            assert_eq!(c.limits().unwrap().max_torque, 80.0, "{model}");
            assert_ne!(c, ActuatorConfig::named(model, gains).unwrap(), "{model}");
        }
        let mut net = ActuatorConfig::Net {
            path: "drive.safetensors".into(),
        };
        assert_eq!(net.limits(), None);
        assert!(net.limits_mut().is_none());
    }
}

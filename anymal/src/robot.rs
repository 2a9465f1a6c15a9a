//! The ANYmal C robot as this project simulates it: the embedded description
//! (`anymal/assets/anymal_c.urdf`), its joint order, feet, body classes and the reference
//! configurations (nominal stance, sitting) used by the tasks.

use actuator::PdGains;
use dynamics::{BaseJoint, FrameId, JointId, Model};

/// The embedded ANYmal C description (see `anymal/assets/README.md`).
pub const ANYMAL_C_URDF: &str = include_str!("../assets/anymal_c.urdf");

/// Number of actuated joints.
pub const NJ: usize = 12;
/// Number of legs.
pub const NLEGS: usize = 4;

/// The actuated joints in `v` order (depth-first, children sorted by joint name).
pub const JOINT_NAMES: [&str; NJ] = [
    "LF_HAA", "LF_HFE", "LF_KFE", "LH_HAA", "LH_HFE", "LH_KFE", "RF_HAA", "RF_HFE", "RF_KFE",
    "RH_HAA", "RH_HFE", "RH_KFE",
];

/// Leg prefixes in joint order.
pub const LEGS: [&str; NLEGS] = ["LF", "LH", "RF", "RH"];

/// The nominal standing configuration of the joints (rad, joint order): HAA 0, HFE ±0.4,
/// KFE ∓0.8 with the front legs' knees pointing backwards and the hind legs' forwards.
pub const NOMINAL_JOINTS: [f64; NJ] = [
    0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8,
];

/// The sitting configuration (the goal of self-righting, the start of standing up): legs
/// folded under the body with the feet on the ground and the belly just above it.
pub const SITTING_JOINTS: [f64; NJ] = [
    0.0, 1.2, -2.4, 0.0, -1.2, 2.4, 0.0, 1.2, -2.4, 0.0, -1.2, 2.4,
];

/// Joint PD gains of ANYmal C's position-target policies: 80 N·m/rad and 2 N·m·s/rad, the
/// gains commonly used for ANYmal C (e.g. legged_gym's ANYmal C configuration). The PD drive of
/// the configurations, the series-elastic drive's position loop and the benchmark scenarios use
/// them.
pub const PD_GAINS: PdGains = PdGains { kp: 80.0, kd: 2.0 };

/// The drive named `model` (one of [`actuator::config::DEFAULT_MODELS`]) with its default
/// parameters and, where it has a joint position loop, ANYmal C's gains [`PD_GAINS`].
pub fn drive_named(model: &str) -> Option<actuator::ActuatorConfig> {
    actuator::ActuatorConfig::named(model, PD_GAINS)
}

/// Nominal base height above flat ground in the nominal stance [m] (measured, see tests).
pub const NOMINAL_BASE_HEIGHT: f64 = 0.5;

/// What a moving body is, for costs and terminations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyClass {
    /// The floating base (trunk).
    Base,
    /// A hip (HAA output) link.
    Hip,
    /// A thigh.
    Thigh,
    /// A shank, carrying the foot.
    Shank,
}

/// The ANYmal C model with its named parts resolved once.
#[derive(Clone, Debug)]
pub struct Robot {
    /// The dynamics model (free-flyer base, 13 bodies).
    pub model: Model,
    /// Joint id of each actuated joint, in joint order.
    pub joints: [JointId; NJ],
    /// Foot frames `LF_FOOT`, `LH_FOOT`, `RF_FOOT`, `RH_FOOT`.
    pub feet: [FrameId; NLEGS],
    /// Shank joint id carrying each foot.
    pub foot_joint: [JointId; NLEGS],
    /// Class of each joint's body, indexed by joint id (entry 0, the universe, is `Base`).
    pub body_class: Vec<BodyClass>,
    /// Radius of the foot spheres [m].
    pub foot_radius: f64,
}

/// Mass of the base body of the embedded ANYmal C (kg; the trunk with the parts rigidly
/// attached to it), what `randomization.added_mass` may not take away.
pub fn base_mass() -> f64 {
    static MASS: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *MASS.get_or_init(|| {
        let r = Robot::anymal_c();
        r.model.inertias()[r.base_joint()].mass
    })
}

impl Robot {
    /// Joint id of the floating base (the free-flyer joint, owner of velocity index 0).
    pub fn base_joint(&self) -> JointId {
        self.model.dof_joint(0)
    }

    /// The ANYmal C of this project, from the embedded description.
    pub fn anymal_c() -> Self {
        let model = Model::from_urdf_str(ANYMAL_C_URDF, BaseJoint::FreeFlyer)
            .expect("the embedded ANYmal C description is valid (tested)");
        Self::from_model(model)
            .expect("the embedded ANYmal C description has ANYmal's parts (tested)")
    }

    /// Resolves the named parts of an ANYmal-like model (same joint and foot names).
    pub fn from_model(model: Model) -> Result<Self, String> {
        let mut joints = [0; NJ];
        for (k, name) in JOINT_NAMES.iter().enumerate() {
            let id = model
                .joint_id(name)
                .ok_or_else(|| format!("model has no joint '{name}'"))?;
            let j = model.joint(id);
            if j.nv != 1 || j.idx_v != 6 + k {
                return Err(format!(
                    "joint '{name}' must be the 1-dof joint at velocity index {} (found nv {} at {})",
                    6 + k,
                    j.nv,
                    j.idx_v
                ));
            }
            joints[k] = id;
        }
        if model.nq() != 19 || model.nv() != 18 {
            return Err(format!(
                "expected nq 19 and nv 18 (free-flyer + 12 joints), found {} and {}",
                model.nq(),
                model.nv()
            ));
        }
        let mut feet = [0; NLEGS];
        let mut foot_joint = [0; NLEGS];
        for (k, leg) in LEGS.iter().enumerate() {
            let name = format!("{leg}_FOOT");
            feet[k] = model
                .frame_id(&name)
                .ok_or_else(|| format!("model has no frame '{name}'"))?;
            foot_joint[k] = model.frame(feet[k]).parent_joint;
            if foot_joint[k] != joints[3 * k + 2] {
                return Err(format!("frame '{name}' must be on the {leg}_KFE body"));
            }
        }
        let mut body_class = vec![BodyClass::Base; model.njoints()];
        for k in 0..NJ {
            body_class[joints[k]] = match k % 3 {
                0 => BodyClass::Hip,
                1 => BodyClass::Thigh,
                _ => BodyClass::Shank,
            };
        }
        let foot_radius = model
            .geometries()
            .iter()
            .filter(|g| foot_joint.contains(&g.parent_joint))
            .filter_map(|g| match g.shape {
                dynamics::Shape::Sphere { radius } => Some(radius),
                _ => None,
            })
            .fold(0.0, f64::max);
        Ok(Self {
            model,
            joints,
            feet,
            foot_joint,
            body_class,
            foot_radius,
        })
    }

    /// The full configuration `q` (19) with the base at `(x, y, z)`, identity orientation and
    /// the given joint angles.
    pub fn configuration(&self, base: [f64; 3], joints: &[f64; NJ]) -> [f64; 19] {
        let mut q = [0.0; 19];
        q[..3].copy_from_slice(&base);
        q[6] = 1.0;
        q[7..].copy_from_slice(joints);
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_description_has_anymal_parts() {
        let r = Robot::anymal_c();
        assert_eq!(r.model.njoints(), 14);
        assert_eq!(r.foot_radius, 0.03);
        assert_eq!(r.body_class[r.joints[4]], BodyClass::Thigh);
        assert_eq!(r.body_class[1], BodyClass::Base);
    }
}

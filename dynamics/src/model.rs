//! The immutable [`Model`]: kinematic tree, inertias, frames, limits and collision geometry,
//! and the [`ModelBuilder`] that constructs one programmatically (the URDF loader uses it too).

use crate::joint::{Joint, JointId, JointType, Kernel};
use crate::spatial::{Inertia, SE3};
use nalgebra::{DVector, Vector3};
use std::collections::HashSet;
use thiserror::Error;

/// Index of a frame in a [`Model`].
pub type FrameId = usize;

/// Marks "no parent" in [`Model::dof_parent`].
pub const NO_PARENT: usize = usize::MAX;

/// What a frame stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// The frame of a moving joint (placement identity in that joint), or the universe.
    Joint,
    /// The frame of a URDF `fixed` joint (merged away).
    FixedJoint,
    /// The frame of a URDF link.
    Body,
}

/// A named frame rigidly attached to a joint.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Name (URDF link or joint name).
    pub name: String,
    /// The joint whose body carries the frame (`0` = world).
    pub parent_joint: JointId,
    /// Placement of the frame in the joint frame (`jointMframe`).
    pub placement: SE3,
    /// What the frame stands for.
    pub kind: FrameKind,
}

/// A collision shape, in its own frame ([`CollisionGeometry::placement`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Box centred at the origin with the given half side lengths.
    Box {
        /// Half extents along x, y, z [m].
        half_extents: Vector3<f64>,
    },
    /// Sphere centred at the origin.
    Sphere {
        /// Radius [m].
        radius: f64,
    },
    /// Cylinder along z, centred at the origin.
    Cylinder {
        /// Radius [m].
        radius: f64,
        /// Half length along z [m].
        half_length: f64,
    },
    /// Capsule along z (cylinder of half length `half_length` plus two hemispheres).
    Capsule {
        /// Radius [m].
        radius: f64,
        /// Half length of the cylindrical part along z [m].
        half_length: f64,
    },
    /// A mesh file: recorded, never read; unsupported by the contact crate.
    Mesh {
        /// The filename as written in the URDF.
        filename: String,
        /// Scale factors.
        scale: Vector3<f64>,
    },
}

impl Shape {
    /// Whether the shape is a primitive (everything but [`Shape::Mesh`]).
    pub fn is_primitive(&self) -> bool {
        !matches!(self, Shape::Mesh { .. })
    }
}

/// A collision geometry attached to a body.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionGeometry {
    /// The URDF link it was declared in.
    pub link: String,
    /// The joint whose body carries it.
    pub parent_joint: JointId,
    /// Placement of the shape frame in the joint frame.
    pub placement: SE3,
    /// The shape.
    pub shape: Shape,
}

/// Position, velocity and effort limits of a one-degree-of-freedom joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m; `-inf` if none).
    pub lower: f64,
    /// Upper position limit (`+inf` if none).
    pub upper: f64,
    /// Velocity limit (`+inf` if none).
    pub velocity: f64,
    /// Effort limit (`+inf` if none).
    pub effort: f64,
}

impl JointLimits {
    /// No limits at all.
    pub fn unbounded() -> Self {
        Self {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            effort: f64::INFINITY,
        }
    }
}

impl Default for JointLimits {
    fn default() -> Self {
        Self::unbounded()
    }
}

/// Errors from building a model programmatically (the URDF loader wraps them with the file).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A joint refers to a parent joint id that does not exist yet.
    #[error(
        "joint `{joint}`: parent joint id {parent} does not exist (ids must be added parent first)"
    )]
    UnknownParent {
        /// Joint name.
        joint: String,
        /// The offending parent id.
        parent: JointId,
    },
    /// A frame or geometry refers to a joint id that does not exist.
    #[error("{what} `{name}`: joint id {joint} does not exist")]
    UnknownJoint {
        /// "frame" or "geometry".
        what: &'static str,
        /// Frame or link name.
        name: String,
        /// The offending joint id.
        joint: JointId,
    },
    /// Two joints with the same name.
    #[error("joint name `{0}` is used twice")]
    DuplicateJoint(String),
    /// Two frames of the same kind with the same name.
    #[error("frame name `{0}` is used twice for frames of the same kind")]
    DuplicateFrame(String),
    /// A free-flyer joint whose parent is not the universe.
    #[error("joint `{0}`: a free-flyer joint must be a child of the universe (joint 0)")]
    FreeFlyerNotRoot(String),
    /// An axis that is not a finite unit vector.
    #[error("joint `{joint}`: axis {axis:?} is not a finite unit vector (|axis| = {norm})")]
    InvalidAxis {
        /// Joint name.
        joint: String,
        /// The axis given.
        axis: [f64; 3],
        /// Its norm.
        norm: f64,
    },
    /// A universe joint added explicitly.
    #[error("joint `{0}`: only joint 0 may be of type Universe")]
    ExtraUniverse(String),
    /// A NaN or infinite number where a finite one is required.
    #[error("{what}: value {value} is not finite")]
    NonFinite {
        /// Which quantity.
        what: String,
        /// The value.
        value: f64,
    },
    /// A negative mass.
    #[error("body of joint `{joint}`: mass {mass} is negative")]
    NegativeMass {
        /// Joint name.
        joint: String,
        /// The mass.
        mass: f64,
    },
    /// Inconsistent limits (lower > upper, or a negative velocity/effort limit).
    #[error("joint `{joint}`: invalid limits {limits:?} (need lower <= upper, velocity >= 0, effort >= 0)")]
    InvalidLimits {
        /// Joint name.
        joint: String,
        /// The limits.
        limits: JointLimits,
    },
}

/// An immutable rigid-body model: a kinematic tree of joints (index 0 is the universe), one
/// body per joint (fixed links already merged), frames, limits, gravity and collision
/// geometry. Build one with [`Model::from_urdf_file`] / [`Model::from_urdf_str`] or
/// [`ModelBuilder`]; then create a [`Data`](crate::Data) workspace for the algorithms.
///
/// Joint ids always satisfy `parent < id`; configuration and velocity indices are assigned in
/// joint order.
#[derive(Clone, Debug)]
pub struct Model {
    name: String,
    nq: usize,
    nv: usize,
    joints: Vec<Joint>,
    inertias: Vec<Inertia>,
    frames: Vec<Frame>,
    geometries: Vec<CollisionGeometry>,
    gravity: Vector3<f64>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    velocity_limit: DVector<f64>,
    effort_limit: DVector<f64>,
    // Derived, flat data for the algorithms (structure of arrays, indexed by joint id).
    pub(crate) parents: Vec<JointId>,
    pub(crate) kernels: Vec<Kernel>,
    pub(crate) placements: Vec<SE3>,
    pub(crate) idx_q: Vec<usize>,
    pub(crate) idx_v: Vec<usize>,
    pub(crate) nvs: Vec<usize>,
    /// `support_flat[support_ranges[i]]`: joints from the first below the universe down to
    /// `i` (inclusive). A joint whose parent's support ends the flat array (the parent was
    /// the last joint added, as along a chain) shares the parent's entries, so a chain of n
    /// joints stores n entries, not n²/2.
    support_flat: Vec<JointId>,
    support_ranges: Vec<std::ops::Range<usize>>,
    children: Vec<Vec<JointId>>,
    /// Per velocity index: the velocity index of its parent degree of freedom, or NO_PARENT.
    pub(crate) dof_parent: Vec<usize>,
    /// Per velocity index: the joint owning it.
    dof_joint: Vec<JointId>,
    total_mass: f64,
}

impl Model {
    /// Model name (the URDF robot name).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Size of the configuration vector `q`.
    pub fn nq(&self) -> usize {
        self.nq
    }
    /// Size of the velocity, acceleration and torque vectors.
    pub fn nv(&self) -> usize {
        self.nv
    }
    /// Number of joints including the universe (joint 0).
    pub fn njoints(&self) -> usize {
        self.joints.len()
    }
    /// All joints; index 0 is the universe.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// One joint.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id]
    }
    /// Body inertias, one per joint, in the joint frame (index 0: zero).
    pub fn inertias(&self) -> &[Inertia] {
        &self.inertias
    }
    /// All frames (frame 0 is `universe`).
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }
    /// One frame.
    pub fn frame(&self, id: FrameId) -> &Frame {
        &self.frames[id]
    }
    /// Collision geometries.
    pub fn geometries(&self) -> &[CollisionGeometry] {
        &self.geometries
    }
    /// Gravity in the world frame [m/s²].
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }
    /// Changes gravity (for example to switch it off in a test).
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }
    /// Replaces the inertia of the body of `joint` (in the joint frame, as
    /// [`Model::inertias`]) and updates [`Model::total_mass`] (summed in joint order, as
    /// when the model was built, so restoring the original inertias restores it to the bit).
    /// Nothing else depends on the inertias: a [`Data`](crate::Data) workspace stays valid,
    /// the algorithms read the inertias at every call. Errors: `joint` is the universe (0) or
    /// does not exist ([`ModelError::UnknownJoint`]), a non-finite value
    /// ([`ModelError::NonFinite`]) or a negative mass ([`ModelError::NegativeMass`]); the
    /// model is then unchanged.
    pub fn set_body_inertia(&mut self, joint: JointId, inertia: Inertia) -> Result<(), ModelError> {
        if joint == 0 || joint >= self.joints.len() {
            return Err(ModelError::UnknownJoint {
                what: "body inertia",
                name: String::new(),
                joint,
            });
        }
        check_inertia(&self.joints[joint].name, &inertia)?;
        self.inertias[joint] = inertia;
        self.total_mass = self.inertias.iter().skip(1).map(|y| y.mass).sum();
        Ok(())
    }
    /// Lower position limits (`nq`; `-inf` where none, and for the free-flyer).
    pub fn lower_position_limit(&self) -> &DVector<f64> {
        &self.lower
    }
    /// Upper position limits (`nq`; `+inf` where none).
    pub fn upper_position_limit(&self) -> &DVector<f64> {
        &self.upper
    }
    /// Velocity limits (`nv`; `+inf` where none).
    pub fn velocity_limit(&self) -> &DVector<f64> {
        &self.velocity_limit
    }
    /// Effort limits (`nv`; `+inf` where none).
    pub fn effort_limit(&self) -> &DVector<f64> {
        &self.effort_limit
    }
    /// Total mass of all bodies [kg].
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
    /// The joints from the root down to `joint` (inclusive), excluding the universe.
    pub fn support(&self, joint: JointId) -> &[JointId] {
        &self.support_flat[self.support_ranges[joint].clone()]
    }
    /// The child joints of `joint`.
    pub fn children(&self, joint: JointId) -> &[JointId] {
        &self.children[joint]
    }
    /// For each velocity index, the velocity index of its parent degree of freedom in the
    /// tree ([`NO_PARENT`] for the first degree of freedom of a root joint). This is the
    /// sparsity pattern of the mass matrix factorisation.
    pub fn dof_parent(&self) -> &[usize] {
        &self.dof_parent
    }
    /// The joint owning velocity index `iv`.
    pub fn dof_joint(&self, iv: usize) -> JointId {
        self.dof_joint[iv]
    }

    /// The id of the joint named `name`.
    pub fn joint_id(&self, name: &str) -> Option<JointId> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The id of the first frame named `name` (frames are ordered as the tree is traversed:
    /// for a URDF link and a joint of the same name, the link's frame comes first).
    pub fn frame_id(&self, name: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// The id of the frame named `name` of the given kind.
    pub fn frame_id_of_kind(&self, name: &str, kind: FrameKind) -> Option<FrameId> {
        self.frames
            .iter()
            .position(|f| f.name == name && f.kind == kind)
    }

    /// The neutral configuration: zeros, with identity quaternions for free-flyers.
    pub fn neutral_configuration(&self) -> DVector<f64> {
        let mut q = DVector::zeros(self.nq);
        crate::configuration::neutral(self, q.as_mut_slice());
        q
    }
}

/// Builds a [`Model`] joint by joint.
///
/// ```
/// use dynamics::{ModelBuilder, JointType, JointLimits, Inertia, SE3};
/// use nalgebra::Vector3;
/// let mut b = ModelBuilder::new("pendulum");
/// let j = b.add_joint(0, "hinge", JointType::Revolute { axis: Vector3::y() },
///     SE3::identity(), Inertia::new(1.0, Vector3::new(0.0, 0.0, -1.0), nalgebra::Matrix3::identity() * 1e-3),
///     JointLimits::unbounded()).unwrap();
/// b.add_frame("tip", j, SE3::from_translation(Vector3::new(0.0, 0.0, -1.0)), dynamics::FrameKind::Body).unwrap();
/// let model = b.build().unwrap();
/// assert_eq!((model.nq(), model.nv()), (1, 1));
/// ```
#[derive(Clone, Debug)]
pub struct ModelBuilder {
    name: String,
    joints: Vec<Joint>,
    inertias: Vec<Inertia>,
    limits: Vec<JointLimits>,
    frames: Vec<Frame>,
    geometries: Vec<CollisionGeometry>,
    gravity: Vector3<f64>,
    nq: usize,
    nv: usize,
    /// Names taken, so that adding a joint or a frame costs O(1) (a 10,000-link chain builds
    /// in linear time).
    joint_names: HashSet<String>,
    frame_names: HashSet<(String, FrameKind)>,
}

fn check_finite(what: impl Fn() -> String, values: &[f64]) -> Result<(), ModelError> {
    for &v in values {
        if !v.is_finite() {
            return Err(ModelError::NonFinite {
                what: what(),
                value: v,
            });
        }
    }
    Ok(())
}

fn check_inertia(joint: &str, y: &Inertia) -> Result<(), ModelError> {
    let what = || format!("inertia of the body of joint `{joint}`");
    check_finite(what, &[y.mass])?;
    check_finite(what, y.com.as_slice())?;
    check_finite(what, y.inertia.as_slice())?;
    if y.mass < 0.0 {
        return Err(ModelError::NegativeMass {
            joint: joint.to_string(),
            mass: y.mass,
        });
    }
    Ok(())
}

fn check_se3(what: impl Fn() -> String, m: &SE3) -> Result<(), ModelError> {
    check_finite(&what, m.rotation.as_slice())?;
    check_finite(&what, m.translation.as_slice())
}

impl ModelBuilder {
    /// An empty model (just the universe) with gravity `(0, 0, -9.81)`.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            joints: vec![Joint {
                name: "universe".to_string(),
                jtype: JointType::Universe,
                parent: 0,
                idx_q: 0,
                idx_v: 0,
                nq: 0,
                nv: 0,
                placement: SE3::identity(),
            }],
            inertias: vec![Inertia::zero()],
            limits: vec![JointLimits::unbounded()],
            frames: vec![Frame {
                name: "universe".to_string(),
                parent_joint: 0,
                placement: SE3::identity(),
                kind: FrameKind::Joint,
            }],
            geometries: Vec::new(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
            nq: 0,
            nv: 0,
            joint_names: HashSet::from(["universe".to_string()]),
            frame_names: HashSet::from([("universe".to_string(), FrameKind::Joint)]),
        }
    }

    /// Number of joints so far, including the universe.
    pub fn njoints(&self) -> usize {
        self.joints.len()
    }

    /// Sets gravity (world frame).
    pub fn set_gravity(&mut self, g: Vector3<f64>) -> &mut Self {
        self.gravity = g;
        self
    }

    /// Adds a joint below `parent` with its body inertia (in the new joint's frame) and
    /// limits (used for one-degree-of-freedom joints; a free-flyer is always unbounded).
    /// Also adds a [`FrameKind::Joint`] frame of the same name. Returns the new joint id
    /// (ids are consecutive, so `parent < id`).
    pub fn add_joint(
        &mut self,
        parent: JointId,
        name: &str,
        jtype: JointType,
        placement: SE3,
        inertia: Inertia,
        limits: JointLimits,
    ) -> Result<JointId, ModelError> {
        if parent >= self.joints.len() {
            return Err(ModelError::UnknownParent {
                joint: name.to_string(),
                parent,
            });
        }
        if self.joint_names.contains(name) {
            return Err(ModelError::DuplicateJoint(name.to_string()));
        }
        let jtype = match jtype {
            JointType::Universe => return Err(ModelError::ExtraUniverse(name.to_string())),
            JointType::FreeFlyer if parent != 0 => {
                return Err(ModelError::FreeFlyerNotRoot(name.to_string()))
            }
            JointType::Revolute { axis } | JointType::Prismatic { axis } => {
                let norm = axis.norm();
                if !norm.is_finite() || (norm - 1.0).abs() > 1e-9 {
                    return Err(ModelError::InvalidAxis {
                        joint: name.to_string(),
                        axis: [axis.x, axis.y, axis.z],
                        norm,
                    });
                }
                jtype
            }
            t => t,
        };
        check_se3(|| format!("placement of joint `{name}`"), &placement)?;
        self.check_inertia(name, &inertia)?;
        let limits = if jtype == JointType::FreeFlyer {
            JointLimits::unbounded()
        } else {
            if limits.lower.is_nan()
                || limits.upper.is_nan()
                || limits.lower > limits.upper
                || limits.velocity.is_nan()
                || limits.velocity < 0.0
                || limits.effort.is_nan()
                || limits.effort < 0.0
            {
                return Err(ModelError::InvalidLimits {
                    joint: name.to_string(),
                    limits,
                });
            }
            limits
        };
        let id = self.joints.len();
        self.joint_names.insert(name.to_string());
        self.frame_names
            .insert((name.to_string(), FrameKind::Joint));
        let (nq, nv) = (jtype.nq(), jtype.nv());
        self.joints.push(Joint {
            name: name.to_string(),
            jtype,
            parent,
            idx_q: self.nq,
            idx_v: self.nv,
            nq,
            nv,
            placement,
        });
        self.nq += nq;
        self.nv += nv;
        self.inertias.push(inertia);
        self.limits.push(limits);
        self.frames.push(Frame {
            name: name.to_string(),
            parent_joint: id,
            placement: SE3::identity(),
            kind: FrameKind::Joint,
        });
        Ok(id)
    }

    fn check_inertia(&self, joint: &str, y: &Inertia) -> Result<(), ModelError> {
        check_inertia(joint, y)
    }

    /// Adds a rigidly attached inertia, given in frame `placement` of `joint`, to the body of
    /// `joint` (this is how fixed links are merged).
    pub fn append_body_inertia(
        &mut self,
        joint: JointId,
        placement: &SE3,
        inertia: &Inertia,
    ) -> Result<(), ModelError> {
        if joint >= self.joints.len() {
            return Err(ModelError::UnknownJoint {
                what: "inertia",
                name: String::new(),
                joint,
            });
        }
        let name = self.joints[joint].name.clone();
        self.check_inertia(&name, inertia)?;
        check_se3(
            || format!("placement of an inertia merged into `{name}`"),
            placement,
        )?;
        self.inertias[joint] += placement.act_inertia(inertia);
        Ok(())
    }

    /// The current inertia of the body of `joint`.
    pub fn body_inertia(&self, joint: JointId) -> Option<&Inertia> {
        self.inertias.get(joint)
    }

    /// Adds a frame attached to `parent_joint`.
    pub fn add_frame(
        &mut self,
        name: &str,
        parent_joint: JointId,
        placement: SE3,
        kind: FrameKind,
    ) -> Result<FrameId, ModelError> {
        if parent_joint >= self.joints.len() {
            return Err(ModelError::UnknownJoint {
                what: "frame",
                name: name.to_string(),
                joint: parent_joint,
            });
        }
        if self.frame_names.contains(&(name.to_string(), kind)) {
            return Err(ModelError::DuplicateFrame(name.to_string()));
        }
        check_se3(|| format!("placement of frame `{name}`"), &placement)?;
        self.frame_names.insert((name.to_string(), kind));
        self.frames.push(Frame {
            name: name.to_string(),
            parent_joint,
            placement,
            kind,
        });
        Ok(self.frames.len() - 1)
    }

    /// Adds a collision geometry.
    pub fn add_geometry(&mut self, g: CollisionGeometry) -> Result<(), ModelError> {
        if g.parent_joint >= self.joints.len() {
            return Err(ModelError::UnknownJoint {
                what: "geometry",
                name: g.link.clone(),
                joint: g.parent_joint,
            });
        }
        check_se3(
            || format!("placement of a collision geometry of `{}`", g.link),
            &g.placement,
        )?;
        self.geometries.push(g);
        Ok(())
    }

    /// Finishes the model: computes the derived tree data.
    pub fn build(self) -> Result<Model, ModelError> {
        let n = self.joints.len();
        let parents: Vec<JointId> = self.joints.iter().map(|j| j.parent).collect();
        let mut support_flat: Vec<JointId> = Vec::with_capacity(n);
        let mut support_ranges: Vec<std::ops::Range<usize>> = vec![0..0; n];
        let mut children: Vec<Vec<JointId>> = vec![Vec::new(); n];
        for i in 1..n {
            let p = parents[i];
            let parent_range = support_ranges[p].clone();
            let start = if parent_range.end == support_flat.len() {
                // The parent's support ends the array: extend it in place.
                parent_range.start
            } else {
                let start = support_flat.len();
                support_flat.extend_from_within(parent_range);
                start
            };
            support_flat.push(i);
            support_ranges[i] = start..support_flat.len();
            children[p].push(i);
        }
        let mut dof_parent = vec![NO_PARENT; self.nv];
        let mut dof_joint = vec![0; self.nv];
        for i in 1..n {
            let j = &self.joints[i];
            for k in 0..j.nv {
                dof_joint[j.idx_v + k] = i;
                dof_parent[j.idx_v + k] = if k > 0 {
                    j.idx_v + k - 1
                } else {
                    // Last degree of freedom of the nearest ancestor that has one.
                    let mut a = j.parent;
                    loop {
                        if a == 0 {
                            break NO_PARENT;
                        }
                        let aj = &self.joints[a];
                        if aj.nv > 0 {
                            break aj.idx_v + aj.nv - 1;
                        }
                        a = aj.parent;
                    }
                };
            }
        }
        let mut lower = DVector::from_element(self.nq, f64::NEG_INFINITY);
        let mut upper = DVector::from_element(self.nq, f64::INFINITY);
        let mut velocity_limit = DVector::from_element(self.nv, f64::INFINITY);
        let mut effort_limit = DVector::from_element(self.nv, f64::INFINITY);
        for (j, l) in self.joints.iter().zip(&self.limits) {
            if j.nq == 1 && j.nv == 1 {
                lower[j.idx_q] = l.lower;
                upper[j.idx_q] = l.upper;
                velocity_limit[j.idx_v] = l.velocity;
                effort_limit[j.idx_v] = l.effort;
            }
        }
        let total_mass = self.inertias.iter().skip(1).map(|y| y.mass).sum();
        Ok(Model {
            kernels: self
                .joints
                .iter()
                .map(|j| Kernel::from_type(&j.jtype))
                .collect(),
            placements: self.joints.iter().map(|j| j.placement).collect(),
            idx_q: self.joints.iter().map(|j| j.idx_q).collect(),
            idx_v: self.joints.iter().map(|j| j.idx_v).collect(),
            nvs: self.joints.iter().map(|j| j.nv).collect(),
            parents,
            support_flat,
            support_ranges,
            children,
            dof_parent,
            dof_joint,
            total_mass,
            name: self.name,
            nq: self.nq,
            nv: self.nv,
            joints: self.joints,
            inertias: self.inertias,
            frames: self.frames,
            geometries: self.geometries,
            gravity: self.gravity,
            lower,
            upper,
            velocity_limit,
            effort_limit,
        })
    }
}

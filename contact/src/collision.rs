//! Collision detection: the model's primitive shapes against the ground (a plane or a height
//! field) and, optionally, against each other (self-collision), with `parry3d-f64`.
//!
//! Shape-vs-plane contacts are computed analytically (box corners, sphere and capsule-end
//! lowest points, cylinder rim points) rather than through parry: it is the hot path of every
//! step (about 30 shapes on ANYmal), an analytic plane test is a handful of flops per feature
//! point, and it yields the several points a resting box or cylinder needs (parry's
//! `query::contact` returns one point per pair). The analytic results are cross-checked against
//! parry's `query::contact` (half-space passed first, see the parry 0.31 caveat in the issue) and
//! `query::distance` in the tests. Height fields and self-collision go through parry (height
//! fields with a broad phase of their own and reused EPA buffers, see [`heightfield_contacts`]).
//!
//! Math types: the public API uses nalgebra (`Vector3`, the `dynamics` crate's `SE3`); parry
//! 0.31's glam types are converted at this boundary only.

use crate::{ContactError, ContactFrame};
use dynamics::{JointId, Model, Shape, SE3};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::math::{Matrix as PMat3, Pose, Rotation, Vector as PVec};
use parry3d_f64::query::details;
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{
    Ball, Capsule, Cuboid, Cylinder, HeightField, SharedShape, SupportMap, Triangle,
};
use parry3d_f64::utils::Array2;
use std::cell::RefCell;
use std::collections::HashSet;

/// nalgebra vector to parry (glam) vector.
#[inline]
pub fn to_parry_vec(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

/// parry (glam) vector to nalgebra vector.
#[inline]
pub fn from_parry_vec(v: PVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// `SE3` (rotation matrix + translation) to a parry pose.
pub fn to_parry_pose(m: &SE3) -> Pose {
    let r = &m.rotation;
    let mat = PMat3::from_cols(
        PVec::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        PVec::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        PVec::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    Pose::from_parts(
        to_parry_vec(&m.translation),
        Rotation::from_mat3(&mat).normalize(),
    )
}

/// Rotation about x by +90 degrees: maps y to z (parry's cylinders and height fields are built
/// around y, ours around z).
fn rot_x90() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
}

/// One primitive collision shape attached to a body.
#[derive(Debug, Clone)]
pub struct CollisionShape {
    /// Joint whose body carries the shape.
    pub joint: JointId,
    /// Placement of the shape in the joint frame.
    pub placement: SE3,
    /// The shape (box, sphere, cylinder or capsule; axes along z).
    pub shape: Shape,
    /// Radius of a sphere about the shape origin that contains it (broad phase).
    pub bounding_radius: f64,
    /// Half of the axis segment of a capsule that contains the shape (shape frame; zero for a
    /// sphere): the mid phase of the self-collision test, much tighter than the bounding
    /// sphere for the long, thin leg shapes.
    pub capsule_half_axis: Vector3<f64>,
    /// Radius of that capsule.
    pub capsule_radius: f64,
    /// The same shape for parry, in parry's axis convention (see [`CollisionShape::parry_pose`]).
    pub parry: SharedShape,
}

impl CollisionShape {
    /// A shape on the body of `joint`. Fails for meshes and non-positive or non-finite sizes.
    pub fn new(joint: JointId, placement: SE3, shape: Shape) -> Result<Self, ContactError> {
        let bad =
            |what: &str| ContactError::Model(format!("collision shape on joint {joint}: {what}"));
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let (bounding_radius, parry) = match &shape {
            Shape::Box { half_extents: h } => {
                if !(pos(h.x) && pos(h.y) && pos(h.z)) {
                    return Err(bad("box half extents must be finite and positive"));
                }
                (h.norm(), SharedShape::new(Cuboid::new(to_parry_vec(h))))
            }
            Shape::Sphere { radius } => {
                if !pos(*radius) {
                    return Err(bad("sphere radius must be finite and positive"));
                }
                (*radius, SharedShape::new(Ball::new(*radius)))
            }
            Shape::Cylinder {
                radius,
                half_length,
            } => {
                if !(pos(*radius) && pos(*half_length)) {
                    return Err(bad(
                        "cylinder radius and half length must be finite and positive",
                    ));
                }
                (
                    radius.hypot(*half_length),
                    SharedShape::new(Cylinder::new(*half_length, *radius)),
                )
            }
            Shape::Capsule {
                radius,
                half_length,
            } => {
                if !(pos(*radius) && half_length.is_finite() && *half_length >= 0.0) {
                    return Err(bad(
                        "capsule radius must be positive and half length non-negative",
                    ));
                }
                (
                    radius + half_length,
                    SharedShape::new(Capsule::new_z(*half_length, *radius)),
                )
            }
            Shape::Mesh { filename, .. } => {
                return Err(bad(&format!(
                    "mesh `{filename}` is not supported (primitives only)"
                )));
            }
        };
        let (capsule_half_axis, capsule_radius) = match &shape {
            Shape::Box { half_extents: h } => {
                // Along the longest axis, with the other two half extents as radius.
                let k = h.imax();
                let mut axis = Vector3::zeros();
                axis[k] = h[k];
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                (axis, h[i].hypot(h[j]))
            }
            Shape::Sphere { radius } => (Vector3::zeros(), *radius),
            Shape::Cylinder {
                radius,
                half_length,
            }
            | Shape::Capsule {
                radius,
                half_length,
            } => (Vector3::new(0.0, 0.0, *half_length), *radius),
            Shape::Mesh { .. } => unreachable!("meshes were refused above"),
        };
        Ok(Self {
            joint,
            placement,
            shape,
            bounding_radius,
            capsule_half_axis,
            capsule_radius,
            parry,
        })
    }

    /// World placement of the shape for the body placement `o_m_i`.
    #[inline]
    pub fn world_placement(&self, o_m_i: &SE3) -> SE3 {
        o_m_i.compose(&self.placement)
    }

    /// Parry pose of the parry shape for a world placement of this shape (cylinders are
    /// rotated so that parry's y axis is our z axis).
    pub fn parry_pose(&self, world: &SE3) -> Pose {
        match self.shape {
            Shape::Cylinder { .. } => {
                to_parry_pose(&SE3::new(world.rotation * rot_x90(), world.translation))
            }
            _ => to_parry_pose(world),
        }
    }
}

/// A ground plane `{x : n . x = height}`; the solid is below (`n . x < height`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal pointing out of the ground.
    pub normal: Vector3<f64>,
    /// Offset along the normal (m): for `n = z` the ground height.
    pub height: f64,
    /// Friction coefficient.
    pub mu: f64,
}

impl Plane {
    /// Horizontal plane at height `height` with friction `mu`.
    pub fn horizontal(height: f64, mu: f64) -> Self {
        Self {
            normal: Vector3::z(),
            height,
            mu,
        }
    }

    /// Plane through `point` with normal `normal` (normalised here) and friction `mu`.
    pub fn new(normal: Vector3<f64>, point: Vector3<f64>, mu: f64) -> Result<Self, ContactError> {
        let n = normal.norm();
        let ok = n.is_finite() && n > 0.0 && mu.is_finite() && mu >= 0.0;
        if !ok {
            return Err(ContactError::InvalidInput {
                what: "plane".into(),
                detail: format!(
                    "expected a non-zero finite normal and mu >= 0, got {normal:?}, mu {mu}"
                ),
            });
        }
        let normal = normal / n;
        Ok(Self {
            normal,
            height: normal.dot(&point),
            mu,
        })
    }

    /// Signed distance of a point above the plane.
    #[inline]
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) - self.height
    }
}

/// A height-field ground: a regular grid of heights over a rectangle of the world xy plane.
#[derive(Debug, Clone)]
pub struct HeightFieldGround {
    field: HeightField,
    /// Pose of the parry height field (local y up) in the world (z up).
    pose: Pose,
    /// Friction coefficient.
    pub mu: f64,
    nx: usize,
    ny: usize,
    center: [f64; 2],
    size: [f64; 2],
}

impl HeightFieldGround {
    /// Height field from `heights` (row-major, `ny` rows of `nx` values):
    /// `heights[iy * nx + ix]` is the ground height at
    /// `x = cx - lx/2 + ix lx/(nx-1)`, `y = cy - ly/2 + iy ly/(ny-1)`, with `center = (cx, cy)`
    /// and `size = (lx, ly)`. Between samples the surface is made of two triangles per cell.
    pub fn new(
        heights: &[f64],
        nx: usize,
        ny: usize,
        center: [f64; 2],
        size: [f64; 2],
        mu: f64,
    ) -> Result<Self, ContactError> {
        if nx < 2 || ny < 2 {
            return Err(ContactError::InvalidInput {
                what: "height field".into(),
                detail: format!("expected at least 2 x 2 samples, got {nx} x {ny}"),
            });
        }
        if heights.len() != nx * ny {
            return Err(ContactError::Dimension {
                what: "height field heights",
                expected: nx * ny,
                got: heights.len(),
            });
        }
        if let Some(i) = heights.iter().position(|h| !h.is_finite()) {
            return Err(ContactError::InvalidInput {
                what: format!("height field heights[{i}]"),
                detail: format!("expected a finite height, got {}", heights[i]),
            });
        }
        let ok = size[0] > 0.0
            && size[1] > 0.0
            && size[0].is_finite()
            && size[1].is_finite()
            && mu >= 0.0
            && mu.is_finite();
        if !ok {
            return Err(ContactError::InvalidInput {
                what: "height field".into(),
                detail: format!(
                    "expected positive finite sizes and mu >= 0, got {size:?}, mu {mu}"
                ),
            });
        }
        // parry: row i advances along local z (= world -y), column j along local x (= world x).
        let data = Array2::from_fn(ny, nx, |i, j| heights[(ny - 1 - i) * nx + j]);
        let field = HeightField::new(data, PVec::new(size[0], 1.0, size[1]));
        let pose = to_parry_pose(&SE3::new(
            rot_x90(),
            Vector3::new(center[0], center[1], 0.0),
        ));
        Ok(Self {
            field,
            pose,
            mu,
            nx,
            ny,
            center,
            size,
        })
    }

    /// Highest sample over the world rectangle `[x0, x1] x [y0, y1]`, widened to the samples
    /// around it (the surface between samples never rises above them); `None` when the
    /// rectangle lies wholly outside the field (no ground there).
    pub fn max_height_in(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> Option<f64> {
        let (dx, dy) = (
            self.size[0] / (self.nx - 1) as f64,
            self.size[1] / (self.ny - 1) as f64,
        );
        let (ox, oy) = (
            self.center[0] - 0.5 * self.size[0],
            self.center[1] - 0.5 * self.size[1],
        );
        let (fx0, fx1) = (((x0 - ox) / dx).floor(), ((x1 - ox) / dx).ceil());
        let (fy0, fy1) = (((y0 - oy) / dy).floor(), ((y1 - oy) / dy).ceil());
        let (mx, my) = ((self.nx - 1) as f64, (self.ny - 1) as f64);
        // Also rejects NaN bounds (every comparison with NaN is false).
        if !(fx1 >= 0.0 && fy1 >= 0.0 && fx0 <= mx && fy0 <= my) {
            return None;
        }
        let (ix0, ix1) = (fx0.max(0.0) as usize, fx1.min(mx) as usize);
        let (iy0, iy1) = (fy0.max(0.0) as usize, fy1.min(my) as usize);
        // parry's heights, column-major: column `ix`, row `ny - 1 - iy` (see `new`), so the
        // samples of one `ix` between `iy0` and `iy1` are contiguous.
        let h = self.field.heights();
        let (r0, r1) = (self.ny - 1 - iy1, self.ny - 1 - iy0);
        let mut top = f64::NEG_INFINITY;
        for ix in ix0..=ix1 {
            for &v in &h.data()[h.flat_index(r0, ix)..=h.flat_index(r1, ix)] {
                top = top.max(v);
            }
        }
        Some(top)
    }

    /// The parry height field (local frame: y up) and its world pose.
    pub fn parry(&self) -> (&HeightField, &Pose) {
        (&self.field, &self.pose)
    }

    /// Grid size `(nx, ny)`, centre and extent.
    pub fn grid(&self) -> (usize, usize, [f64; 2], [f64; 2]) {
        (self.nx, self.ny, self.center, self.size)
    }
}

/// What the robot stands on.
#[derive(Debug, Clone)]
pub enum Ground {
    /// Nothing (free fall).
    None,
    /// An infinite plane.
    Plane(Plane),
    /// A height field (rough terrain).
    HeightField(Box<HeightFieldGround>),
}

/// What a contact is against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactKind {
    /// The ground.
    Ground,
    /// Another body of the same robot (self-collision); the impulse acts on `body` along the
    /// normal and on this body in the opposite direction.
    SelfCollision {
        /// The other body's joint.
        other: JointId,
        /// The other shape's index in the collision model.
        other_shape: usize,
    },
}

/// One contact point found by detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Joint whose body is touched.
    pub body: JointId,
    /// Index of the body's shape in [`CollisionModel::shapes`].
    pub shape: usize,
    /// Feature of the shape (corner, rim point, triangle ...), stable from step to step so
    /// warm starts can follow the contact.
    pub feature: u32,
    /// Against what.
    pub kind: ContactKind,
    /// World point (on the body's surface; for self-collisions the midpoint of the witnesses).
    pub point: Vector3<f64>,
    /// World unit normal, from the obstacle into the body.
    pub normal: Vector3<f64>,
    /// Signed gap along the normal (m): negative when penetrating.
    pub gap: f64,
    /// Friction coefficient.
    pub mu: f64,
}

/// The collision shapes of a model and the self-collision pairs to test.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    shapes: Vec<CollisionShape>,
    pairs: Vec<(usize, usize)>,
    /// Contacts are reported when the gap is below this margin (m); positive margins make
    /// speculative contacts that the position-error term lets close without bouncing.
    pub margin: f64,
    /// Friction coefficient used for self-collisions.
    pub self_mu: f64,
    /// Number of rim points per cylinder cap (at least 3) for the plane test.
    cylinder_rim_points: usize,
    skipped_meshes: usize,
}

/// Feature ids per shape: up to this many features per shape in the plane test.
const HF_FEATURE_BASE: u32 = 1 << 16;

impl CollisionModel {
    /// Collision model from the model's collision geometry (meshes are skipped and counted).
    /// Self-collision is off until [`CollisionModel::set_self_collision`] is called.
    pub fn from_model(model: &Model) -> Result<Self, ContactError> {
        let mut shapes = Vec::new();
        let mut skipped = 0;
        for g in model.geometries() {
            if !g.shape.is_primitive() {
                skipped += 1;
                continue;
            }
            shapes.push(CollisionShape::new(
                g.parent_joint,
                g.placement,
                g.shape.clone(),
            )?);
        }
        Ok(Self {
            shapes,
            pairs: Vec::new(),
            margin: 0.02,
            self_mu: 0.5,
            cylinder_rim_points: 4,
            skipped_meshes: skipped,
        })
    }

    /// Collision model from explicit shapes.
    pub fn from_shapes(shapes: Vec<CollisionShape>) -> Self {
        Self {
            shapes,
            pairs: Vec::new(),
            margin: 0.02,
            self_mu: 0.5,
            cylinder_rim_points: 4,
            skipped_meshes: 0,
        }
    }

    /// The shapes.
    pub fn shapes(&self) -> &[CollisionShape] {
        &self.shapes
    }

    /// Number of mesh geometries of the model that were skipped.
    pub fn skipped_meshes(&self) -> usize {
        self.skipped_meshes
    }

    /// Self-collision pairs currently tested (shape indices).
    pub fn self_collision_pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// Enables self-collision between shapes of bodies that are neither the same body nor
    /// parent and child, and for which `filter(body_a, body_b)` returns true (called once per
    /// body pair with `body_a < body_b`). Pass `|_, _| false` to disable self-collision.
    pub fn set_self_collision(
        &mut self,
        model: &Model,
        mut filter: impl FnMut(JointId, JointId) -> bool,
    ) {
        self.pairs.clear();
        let mut decided: HashSet<(JointId, JointId)> = HashSet::new();
        let mut allowed: HashSet<(JointId, JointId)> = HashSet::new();
        for a in 0..self.shapes.len() {
            for b in a + 1..self.shapes.len() {
                let (ja, jb) = (self.shapes[a].joint, self.shapes[b].joint);
                if ja == jb {
                    continue;
                }
                let key = (ja.min(jb), ja.max(jb));
                let adjacent =
                    model.joint(key.1).parent == key.0 || model.joint(key.0).parent == key.1;
                if adjacent {
                    continue;
                }
                if decided.insert(key) && filter(key.0, key.1) {
                    allowed.insert(key);
                }
                if allowed.contains(&key) {
                    self.pairs.push((a, b));
                }
            }
        }
    }

    /// Upper bound on the number of ground contacts one shape can produce on a plane.
    pub fn max_plane_contacts_per_shape(&self) -> usize {
        (2 * self.cylinder_rim_points).max(8)
    }

    /// Detects all contacts for the body placements `o_m_i` (indexed by joint id, e.g.
    /// `dynamics::Data::oMi`) and appends them to `out` while it has capacity (never
    /// reallocates); returns the number of contacts dropped because `out` was full.
    pub fn detect(&self, ground: &Ground, o_m_i: &[SE3], out: &mut Vec<Contact>) -> usize {
        let mut dropped = 0;
        let mut push = |c: Contact, out: &mut Vec<Contact>| {
            if out.len() < out.capacity() {
                out.push(c);
            } else {
                dropped += 1;
            }
        };
        // With self-collision pairs every shape's world placement is needed: compute each once
        // per call (on the stack, up to 64 shapes) for both phases. Without pairs the ground
        // phase forms a shape's rotation only when its bounding sphere is near the ground.
        const MAX_CACHED: usize = 64;
        let mut cache = [SE3::identity(); MAX_CACHED];
        let cached = !self.pairs.is_empty() && self.shapes.len() <= MAX_CACHED;
        if cached {
            for (c, s) in cache.iter_mut().zip(&self.shapes) {
                *c = s.world_placement(&o_m_i[s.joint]);
            }
        }
        match ground {
            Ground::None => {}
            Ground::Plane(plane) => {
                for (si, s) in self.shapes.iter().enumerate() {
                    // Bounding-sphere test on the shape centre before forming its rotation
                    // (`compose` computes the same centre, so both paths agree to the bit).
                    let body = &o_m_i[s.joint];
                    let centre = if cached {
                        cache[si].translation
                    } else {
                        body.act_point(&s.placement.translation)
                    };
                    if plane.signed_distance(&centre) - s.bounding_radius > self.margin {
                        continue;
                    }
                    let w = if cached {
                        cache[si]
                    } else {
                        SE3::new(body.rotation * s.placement.rotation, centre)
                    };
                    plane_contacts(
                        s,
                        &w,
                        plane,
                        self.margin,
                        self.cylinder_rim_points,
                        &mut |feature, point, gap| {
                            push(
                                Contact {
                                    body: s.joint,
                                    shape: si,
                                    feature,
                                    kind: ContactKind::Ground,
                                    point,
                                    normal: plane.normal,
                                    gap,
                                    mu: plane.mu,
                                },
                                out,
                            )
                        },
                    );
                }
            }
            Ground::HeightField(hf) => {
                for (si, s) in self.shapes.iter().enumerate() {
                    let w = if cached {
                        cache[si]
                    } else {
                        s.world_placement(&o_m_i[s.joint])
                    };
                    heightfield_contacts(
                        s,
                        &w,
                        hf,
                        self.margin,
                        &mut |feature, point, normal, gap| {
                            push(
                                Contact {
                                    body: s.joint,
                                    shape: si,
                                    feature,
                                    kind: ContactKind::Ground,
                                    point,
                                    normal,
                                    gap,
                                    mu: hf.mu,
                                },
                                out,
                            )
                        },
                    );
                }
            }
        }
        for &(a, b) in &self.pairs {
            let (sa, sb) = (&self.shapes[a], &self.shapes[b]);
            // Broad phase: bounding spheres (squared distances, no root).
            let reach = sa.bounding_radius + sb.bounding_radius + self.margin;
            let (wa, wb) = if cached {
                let d = cache[a].translation - cache[b].translation;
                if d.norm_squared() > reach * reach {
                    continue;
                }
                (cache[a], cache[b])
            } else {
                let wa = sa.world_placement(&o_m_i[sa.joint]);
                let wb = sb.world_placement(&o_m_i[sb.joint]);
                if (wa.translation - wb.translation).norm_squared() > reach * reach {
                    continue;
                }
                (wa, wb)
            };
            // Mid phase: the enclosing capsules.
            let (ha, hb) = (
                wa.rotation * sa.capsule_half_axis,
                wb.rotation * sb.capsule_half_axis,
            );
            let (pa, pb) = closest_points_segments(
                wa.translation - ha,
                wa.translation + ha,
                wb.translation - hb,
                wb.translation + hb,
            );
            if (pa - pb).norm() - sa.capsule_radius - sb.capsule_radius > self.margin {
                continue;
            }
            if let Some((point, normal, gap)) = shape_contact(sa, &wa, sb, &wb, self.margin) {
                push(
                    Contact {
                        body: sa.joint,
                        shape: a,
                        feature: b as u32,
                        kind: ContactKind::SelfCollision {
                            other: sb.joint,
                            other_shape: b,
                        },
                        point,
                        normal,
                        gap,
                        mu: self.self_mu,
                    },
                    out,
                );
            }
        }
        dropped
    }
}

/// Contact between two shapes at world placements `wa` and `wb` if their signed distance is
/// below `margin`: `(point, normal, gap)` with the midpoint of the two witness points, the unit
/// normal pointing from `b` into `a`, and the signed distance (negative when penetrating).
///
/// Spheres and capsules (a segment swept by a radius) are handled exactly from the closest
/// points of their segments: parry's GJK-based `contact` is only accurate to about 1e-5 m for
/// two capsules. Every other pair goes through parry's `query::contact`.
pub fn shape_contact(
    sa: &CollisionShape,
    wa: &SE3,
    sb: &CollisionShape,
    wb: &SE3,
    margin: f64,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    if let (Some((a0, a1, ra)), Some((b0, b1, rb))) = (segment(sa, wa), segment(sb, wb)) {
        let (pa, pb) = closest_points_segments(a0, a1, b0, b1);
        let d = pa - pb;
        let dist = d.norm();
        let gap = dist - ra - rb;
        if gap >= margin {
            return None;
        }
        let normal = if dist > 1e-12 {
            d / dist
        } else {
            // Axes intersect: any direction normal to the first axis.
            let axis = a1 - a0;
            ContactFrame::from_normal(if axis.norm() > 0.0 {
                axis
            } else {
                Vector3::z()
            })
            .t1
        };
        let point = ((pa - normal * ra) + (pb + normal * rb)) * 0.5;
        return Some((point, normal, gap));
    }
    let (pa, pb) = (sa.parry_pose(wa), sb.parry_pose(wb));
    match parry3d_f64::query::contact(&pa, &*sa.parry, &pb, &*sb.parry, margin) {
        // normal1 points from a towards b: the obstacle b pushes a along -normal1.
        Ok(Some(c)) => Some((
            (from_parry_vec(c.point1) + from_parry_vec(c.point2)) * 0.5,
            -from_parry_vec(c.normal1),
            c.dist,
        )),
        _ => None,
    }
}

/// World end points and radius of a sphere (a zero-length segment) or capsule.
fn segment(s: &CollisionShape, w: &SE3) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    match s.shape {
        Shape::Sphere { radius } => Some((w.translation, w.translation, radius)),
        Shape::Capsule {
            radius,
            half_length,
        } => {
            let h = w.rotation.column(2) * half_length;
            Some((w.translation - h, w.translation + h, radius))
        }
        _ => None,
    }
}

/// Closest points of segments `[a0, a1]` and `[b0, b1]` (either may be a point): minimises
/// `|a0 + s (a1 - a0) - b0 - t (b1 - b0)|` over `s, t` in `[0, 1]`, solving for one parameter
/// and clamping, then re-solving the other (exact for convex segments).
pub fn closest_points_segments(
    a0: Vector3<f64>,
    a1: Vector3<f64>,
    b0: Vector3<f64>,
    b1: Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (u, v, w) = (a1 - a0, b1 - b0, a0 - b0);
    let (a, b, c, d, e) = (u.dot(&u), u.dot(&v), v.dot(&v), u.dot(&w), v.dot(&w));
    let eps = 1e-300;
    let (s, t) = if a <= eps && c <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (e / c).clamp(0.0, 1.0))
    } else if c <= eps {
        ((-d / a).clamp(0.0, 1.0), 0.0)
    } else {
        let den = a * c - b * b;
        let mut s = if den > 1e-14 * a * c {
            ((b * e - c * d) / den).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut t = (b * s + e) / c;
        if t < 0.0 {
            t = 0.0;
            s = (-d / a).clamp(0.0, 1.0);
        } else if t > 1.0 {
            t = 1.0;
            s = ((b - d) / a).clamp(0.0, 1.0);
        }
        (s, t)
    };
    (a0 + u * s, b0 + v * t)
}

/// Analytic contacts of one shape (world placement `w`) with a plane: calls
/// `f(feature, world point on the shape, gap)` for every feature point whose gap is below
/// `margin`. Features: box corners (8); sphere lowest point (1); capsule end-sphere lowest
/// points (2); cylinder: for each cap, the lowest rim point and `rim - 1` more rim points
/// evenly spaced from it (so a cylinder standing on a cap gets a stable support polygon).
pub fn plane_contacts(
    s: &CollisionShape,
    w: &SE3,
    plane: &Plane,
    margin: f64,
    rim: usize,
    f: &mut impl FnMut(u32, Vector3<f64>, f64),
) {
    let n = plane.normal;
    let r = &w.rotation;
    let c = w.translation;
    match &s.shape {
        Shape::Box { half_extents: h } => {
            for k in 0..8u32 {
                let sx = if k & 1 == 0 { -h.x } else { h.x };
                let sy = if k & 2 == 0 { -h.y } else { h.y };
                let sz = if k & 4 == 0 { -h.z } else { h.z };
                let p = c + r.column(0) * sx + r.column(1) * sy + r.column(2) * sz;
                let gap = plane.signed_distance(&p);
                if gap < margin {
                    f(k, p, gap);
                }
            }
        }
        Shape::Sphere { radius } => {
            let p = c - n * *radius;
            let gap = plane.signed_distance(&c) - radius;
            if gap < margin {
                f(0, p, gap);
            }
        }
        Shape::Capsule {
            radius,
            half_length,
        } => {
            let axis = r.column(2).into_owned();
            for (k, sgn) in [(0u32, -1.0), (1, 1.0)] {
                let e = c + axis * (sgn * half_length);
                let gap = plane.signed_distance(&e) - radius;
                if gap < margin {
                    f(k, e - n * *radius, gap);
                }
            }
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => {
            let axis = r.column(2).into_owned();
            // Direction in the cap plane pointing most against the plane normal.
            let down = -(n - axis * axis.dot(&n));
            let dn = down.norm();
            let (e1, e2) = if dn > 1e-9 {
                let e1 = down / dn;
                (e1, axis.cross(&e1))
            } else {
                (r.column(0).into_owned(), r.column(1).into_owned())
            };
            let rim = rim.max(3);
            // Rim directions by rotating (1, 0) by 2 pi / rim (exact for 4 points).
            let (sr, cr) = if rim == 4 {
                (1.0, 0.0)
            } else {
                (std::f64::consts::TAU / rim as f64).sin_cos()
            };
            let (e1r, e2r) = (e1 * *radius, e2 * *radius);
            for (cap, sgn) in [(0u32, -1.0), (1, 1.0)] {
                let cc = c + axis * (sgn * half_length);
                // The whole cap circle is farther than its radius from its centre.
                if plane.signed_distance(&cc) - radius >= margin {
                    continue;
                }
                let (mut ca, mut sa) = (1.0, 0.0);
                for k in 0..rim {
                    let p = cc + e1r * ca + e2r * sa;
                    let gap = plane.signed_distance(&p);
                    if gap < margin {
                        f(cap * rim as u32 + k as u32, p, gap);
                    }
                    (ca, sa) = (ca * cr - sa * sr, sa * cr + ca * sr);
                }
            }
        }
        Shape::Mesh { .. } => {}
    }
}

/// Contacts of one shape with a height field: one contact query per triangle of the field under
/// the shape's bounding box (grown by `margin`); nearly coincident results of neighbouring
/// triangles are merged, keeping the deepest. Calls
/// `f(feature, world point on the shape, world normal, gap)`.
///
/// Broad phase first: a shape whose bounding sphere is higher than `margin` above the highest
/// sample beneath it touches nothing, and is rejected from a few grid lookups (most shapes of a
/// standing robot; without it the parry bounding box and triangle walk dominated the rough-
/// terrain step). Spheres against triangles are a point projection (parry's ball path);
/// boxes, cylinders and capsules go through GJK, and EPA when they penetrate, with a per-thread
/// EPA whose buffers are kept between calls: parry's `query::contact` builds a fresh EPA per
/// call, which allocates on every penetrating pair of a simulation step.
pub fn heightfield_contacts(
    s: &CollisionShape,
    w: &SE3,
    hf: &HeightFieldGround,
    margin: f64,
    f: &mut impl FnMut(u32, Vector3<f64>, Vector3<f64>, f64),
) {
    let c = w.translation;
    let r = s.bounding_radius;
    match hf.max_height_in(c.x - r, c.x + r, c.y - r, c.y + r) {
        Some(top) if c.z - r - top <= margin => {}
        _ => return,
    }
    let (field, hf_pose) = hf.parry();
    let shape_pose = s.parry_pose(w);
    let local = hf_pose.inv_mul(&shape_pose);
    let aabb = s.parry.compute_aabb(&local).loosened(margin);
    // A few contacts per shape at most; merge duplicates on a small stack buffer.
    const MAX: usize = 16;
    let mut found: [(u32, Vector3<f64>, Vector3<f64>, f64); MAX] =
        [(0, Vector3::zeros(), Vector3::zeros(), 0.0); MAX];
    let mut count = 0;
    let ball = s.parry.as_ball();
    let support = s.parry.as_support_map();
    EPA_SCRATCH.with(|scratch| {
        let (simplex, epa) = &mut *scratch.borrow_mut();
        field.map_elements_in_local_aabb(&aabb, &mut |id, tri| {
            // (point on the shape, normal out of the triangle, signed distance), field frame.
            let hit = if let Some(b) = ball {
                details::contact_convex_polyhedron_ball(&local, tri, b, margin)
                    .map(|c| (local.transform_point(c.point2), c.normal1, c.dist))
            } else if let Some(g) = support {
                triangle_support_map_contact(tri, &local, g, margin, simplex, epa)
            } else {
                None
            };
            let Some((p, n, dist)) = hit else {
                return;
            };
            let point = from_parry_vec(hf_pose.transform_point(p));
            let normal = from_parry_vec(hf_pose.transform_vector(n));
            for e in found[..count].iter_mut() {
                if (e.1 - point).norm() < 1e-3 && e.2.dot(&normal) > 0.99 {
                    if dist < e.3 {
                        *e = (HF_FEATURE_BASE + id, point, normal, dist);
                    }
                    return;
                }
            }
            if count < MAX {
                found[count] = (HF_FEATURE_BASE + id, point, normal, dist);
                count += 1;
            }
        });
    });
    for &(id, p, n, g) in &found[..count] {
        f(id, p, n, g);
    }
}

thread_local! {
    /// GJK simplex and EPA buffers reused by [`heightfield_contacts`] on each thread. EPA's
    /// buffers (polytope vertices, faces, silhouette, heap) grow to the largest polytope seen
    /// and are then kept; [`primed_epa`] grows them up front, so that a simulation step does not
    /// allocate when a shape first sinks deeper than before.
    static EPA_SCRATCH: RefCell<(VoronoiSimplex, EPA)> = RefCell::new(primed_epa());
}

/// A simplex and an EPA whose buffers have grown on deep penetrations of curved and flat shapes
/// (a cylinder and a box sunk into a triangle at a range of tilts): larger polytopes than
/// contact resolution leaves in a step.
fn primed_epa() -> (VoronoiSimplex, EPA) {
    let mut simplex = VoronoiSimplex::new();
    let mut epa = EPA::new();
    let tri = Triangle::new(
        PVec::new(-1.0, 0.0, -1.0),
        PVec::new(1.0, 0.0, -0.5),
        PVec::new(0.0, 0.0, 1.0),
    );
    let mut touch = |g: &dyn SupportMap, at: [f64; 3], axis: [f64; 3]| {
        let pose = Pose::from_parts(PVec::from(at), Rotation::from_scaled_axis(PVec::from(axis)));
        let _ = triangle_support_map_contact(&tri, &pose, g, 0.0, &mut simplex, &mut epa);
    };
    // Bodies sunk below the triangle's plane (y = 0) at a range of tilts.
    let cylinder = Cylinder::new(0.3, 0.2);
    let cuboid = Cuboid::new(PVec::new(0.3, 0.1, 0.2));
    let leg = Capsule::new_z(0.15, 0.05);
    for depth in [0.05, 0.15, 0.3] {
        for k in 0..24 {
            let tilt = 0.13 * k as f64;
            let shapes: [&dyn SupportMap; 3] = [&cylinder, &cuboid, &leg];
            for g in shapes {
                touch(g, [0.01 * k as f64, -depth, 0.02], [tilt, 0.7 * tilt, 0.3]);
            }
        }
    }
    // A leg (ANYmal's shanks and thighs) lying along a triangle, sunk less than its radius:
    // the flat configuration-space obstacle makes EPA build polytopes of hundreds of faces.
    for depth in [0.0, 0.01, 0.025, 0.04] {
        for g in [Capsule::new_z(0.15, 0.05), Capsule::new_z(0.12, 0.04)] {
            for a in 0..12 {
                for tilt in [0.0, 0.05, 0.2] {
                    touch(
                        &g,
                        [-0.5 + 0.09 * a as f64, -depth, 0.0],
                        [tilt, 0.26 * a as f64, 0.0],
                    );
                }
            }
        }
    }
    // Large balls deep in a triangle: a smooth obstacle on which EPA runs to its limit of
    // 100 iterations.
    for r in [0.5, 2.0, 8.0] {
        for depth in [0.1, 0.5] {
            for k in 0..6 {
                touch(
                    &Ball::new(r),
                    [0.1 * k as f64, r - depth, 0.05 * k as f64],
                    [0.0; 3],
                );
            }
        }
    }
    // Thin plates and discs parallel to a triangle: a new support point sees many faces at
    // once, the widest silhouettes.
    let plates: [&dyn SupportMap; 2] = [
        &Cuboid::new(PVec::new(1.0, 0.01, 1.0)),
        &Cylinder::new(0.01, 0.8),
    ];
    for g in plates {
        for depth in [0.002, 0.005, 0.015] {
            for k in 0..6 {
                touch(
                    g,
                    [0.05 * k as f64, 0.01 - depth, 0.0],
                    [0.01 * k as f64, 0.3 * k as f64, 0.0],
                );
            }
        }
    }
    (simplex, epa)
}

/// Contact of a triangle (at the identity) with a support-mapped shape at `pos12`, within
/// `prediction`: GJK's closest points, or EPA's penetration when GJK finds them overlapping.
/// Returns `(point on the shape, unit normal out of the triangle, signed distance)` in the
/// triangle's frame. The same computation as parry's `contact_support_map_support_map`, with
/// the caller's simplex and EPA instead of fresh ones.
fn triangle_support_map_contact(
    tri: &Triangle,
    pos12: &Pose,
    g: &dyn SupportMap,
    prediction: f64,
    simplex: &mut VoronoiSimplex,
    epa: &mut EPA,
) -> Option<(PVec, PVec, f64)> {
    let dir = pos12.translation.try_normalize().unwrap_or(PVec::X);
    simplex.reset(CsoPoint::from_shapes(pos12, tri, g, dir));
    let closest = match gjk::closest_points(pos12, tri, g, prediction, true, simplex) {
        GJKResult::ClosestPoints(p1, p2, n1) => Some((p1, p2, n1)),
        GJKResult::Intersection => epa.closest_points(pos12, tri, g, simplex),
        _ => None,
    };
    closest.map(|(p1, p2, n1)| (p2, n1, (p2 - p1).dot(n1)))
}

/// Rotation of `angle` about x (helper for tests and examples).
pub fn rotation_x(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

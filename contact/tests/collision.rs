//! Collision detection cross-checked against parry: the analytic plane contacts against
//! `query::contact` (half-space first) and `query::distance`, and `contact` against `distance`
//! for every shape pair the crate uses (half-space, triangle and shape-shape pairs).

use contact::collision::{
    from_parry_vec, heightfield_contacts, plane_contacts, shape_contact, to_parry_pose,
};
use contact::{CollisionShape, HeightFieldGround, Plane};
use dynamics::{Shape, SE3};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use parry3d_f64::math::{Pose, Vector as PVec};
use parry3d_f64::query;
use parry3d_f64::shape::{HalfSpace, Shape as PShape, Triangle};
use proptest::prelude::*;

fn shapes() -> Vec<CollisionShape> {
    vec![
        CollisionShape::new(
            1,
            SE3::identity(),
            Shape::Box {
                half_extents: Vector3::new(0.3, 0.1, 0.05),
            },
        )
        .unwrap(),
        CollisionShape::new(1, SE3::identity(), Shape::Sphere { radius: 0.07 }).unwrap(),
        CollisionShape::new(
            1,
            SE3::identity(),
            Shape::Cylinder {
                radius: 0.09,
                half_length: 0.07,
            },
        )
        .unwrap(),
        CollisionShape::new(
            1,
            SE3::identity(),
            Shape::Capsule {
                radius: 0.03,
                half_length: 0.12,
            },
        )
        .unwrap(),
    ]
}

fn rotation(ax: f64, ay: f64, az: f64, angle: f64) -> Matrix3<f64> {
    let axis = Vector3::new(ax, ay, az);
    if axis.norm() < 1e-6 {
        return Matrix3::identity();
    }
    Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle).into_inner()
}

/// End points (in the shape frame) and radius of a sphere or capsule of `shapes()`.
fn segment_of(i: usize) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    match shapes().get(i)?.shape {
        Shape::Sphere { radius } => Some((Vector3::zeros(), Vector3::zeros(), radius)),
        Shape::Capsule {
            radius,
            half_length,
        } => Some((
            Vector3::new(0.0, 0.0, -half_length),
            Vector3::new(0.0, 0.0, half_length),
            radius,
        )),
        _ => None,
    }
}

/// Minimum over a segment `[a0, a1]` of `dist(p)`, a convex function of the point (the
/// distance to a convex set): golden-section search to round-off.
fn min_along(a0: Vector3<f64>, a1: Vector3<f64>, dist: impl Fn(Vector3<f64>) -> f64) -> f64 {
    let at = |s: f64| dist(a0 + (a1 - a0) * s);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let (m1, m2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
        if at(m1) <= at(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    at(0.5 * (lo + hi)).min(at(0.0)).min(at(1.0))
}

/// Distance between two segments.
fn segment_distance(a: [Vector3<f64>; 2], b: [Vector3<f64>; 2]) -> f64 {
    let to_b = |p: Vector3<f64>| {
        let d = b[1] - b[0];
        let t = if d.norm_squared() > 0.0 {
            ((p - b[0]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (b[0] + d * t)).norm()
    };
    min_along(a[0], a[1], to_b)
}

/// Distance from a point (in the shape frame) to a solid box or cylinder of `shapes()`
/// (zero inside).
fn solid_distance(i: usize, p: Vector3<f64>) -> Option<f64> {
    match shapes()[i].shape {
        Shape::Box { half_extents: h } => {
            let q = p.abs() - h;
            Some(q.sup(&Vector3::zeros()).norm())
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => {
            let dr = (p.x.hypot(p.y) - radius).max(0.0);
            let dz = (p.z.abs() - half_length).max(0.0);
            Some(dr.hypot(dz))
        }
        _ => None,
    }
}

/// The exact distance between shape `a` (at the identity) and shape `b` (at `w`) of `shapes()`
/// when one of them is a sphere or capsule (a segment swept by a radius), else `None`.
fn exact_distance(a: usize, b: usize, w: &SE3) -> Option<f64> {
    match (segment_of(a), segment_of(b)) {
        (Some(sa), Some(sb)) => Some(
            segment_distance([sa.0, sa.1], [w.act_point(&sb.0), w.act_point(&sb.1)]) - sa.2 - sb.2,
        ),
        (Some(sa), None) => {
            solid_distance(b, Vector3::zeros())?;
            let (p0, p1) = (w.act_inv_point(&sa.0), w.act_inv_point(&sa.1));
            Some(min_along(p0, p1, |p| solid_distance(b, p).unwrap()) - sa.2)
        }
        (None, Some(sb)) => {
            solid_distance(a, Vector3::zeros())?;
            let (p0, p1) = (w.act_point(&sb.0), w.act_point(&sb.1));
            Some(min_along(p0, p1, |p| solid_distance(a, p).unwrap()) - sb.2)
        }
        (None, None) => None,
    }
}

fn halfspace_pose(plane: &Plane) -> Pose {
    to_parry_pose(&SE3::new(Matrix3::identity(), plane.normal * plane.height))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// The deepest analytic plane feature has the signed distance parry reports (half-space
    /// first), for every shape, random poses and tilted planes, separated or penetrating.
    #[test]
    fn analytic_plane_matches_parry(
        which in 0usize..4,
        ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in -1.0..1.0f64, angle in -3.2..3.2f64,
        h in -0.1..0.3f64, tilt in 0.0..0.4f64,
    ) {
        let s = &shapes()[which];
        let plane = Plane::new(Vector3::new(tilt, 0.0, 1.0), Vector3::new(0.0, 0.0, 0.01), 0.8).unwrap();
        let w = SE3::new(rotation(ax, ay, az, angle), Vector3::new(0.1, -0.2, h));
        let mut min_gap = f64::INFINITY;
        plane_contacts(s, &w, &plane, 10.0, 64, &mut |_, p, gap| {
            // Each feature point lies on the shape surface at its gap above the plane.
            assert!((plane.signed_distance(&p) - gap).abs() < 1e-12);
            min_gap = min_gap.min(gap);
        });
        let hs = HalfSpace::new(PVec::new(plane.normal.x, plane.normal.y, plane.normal.z));
        let c = query::contact(&halfspace_pose(&plane), &hs, &s.parry_pose(&w), &*s.parry, 10.0).unwrap().unwrap();
        // Cylinders are sampled with 64 rim points here: exact up to 1 - cos(pi/64) of the radius
        // when the lowest point falls between samples (it does not: the lowest rim point is
        // always sampled), so the tolerance is tight for every shape.
        prop_assert!((min_gap - c.dist).abs() < 1e-9, "shape {which}: analytic {min_gap} parry {}", c.dist);
        let d = query::distance(&halfspace_pose(&plane), &hs, &s.parry_pose(&w), &*s.parry).unwrap().distance;
        prop_assert!((d - min_gap.max(0.0)).abs() < 1e-6, "shape {which}: distance {d} vs {min_gap}");
    }

    /// `query::contact` agrees with `query::distance` for separated pairs, for every pair used:
    /// half-space (first) against each shape, triangle (first) against each shape (height
    /// fields), and shape against shape (self-collision). GJK on curved shapes is accurate to
    /// about 1e-6 m (but up to ~1e-5 m with a capsule, so pairs with a sphere or capsule are
    /// compared with the exact distance instead); the known parry 0.31 defect (ball or capsule first, half-space second) is
    /// off by centimetres.
    #[test]
    fn parry_contact_agrees_with_distance(
        a in 0usize..6, b in 0usize..4,
        ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in -1.0..1.0f64, angle in -3.2..3.2f64,
        x in -0.3..0.3f64, y in -0.3..0.3f64, z in 0.0..0.6f64,
    ) {
        let all = shapes();
        let sb = &all[b];
        let w = SE3::new(rotation(ax, ay, az, angle), Vector3::new(x, y, z));
        let pose_b = sb.parry_pose(&w);
        let tri = Triangle::new(PVec::new(-1.0, -1.0, 0.0), PVec::new(1.0, -0.5, 0.05), PVec::new(0.0, 1.0, -0.05));
        let hs = HalfSpace::new(PVec::new(0.0, 0.0, 1.0));
        let (g1, p1): (&dyn PShape, Pose) = match a {
            0..=3 => (&*all[a].parry, all[a].parry_pose(&SE3::identity())),
            4 => (&hs, Pose::IDENTITY),
            _ => (&tri, Pose::IDENTITY),
        };
        // Reference: the exact distance when one shape is a sphere or capsule (GJK's `distance`
        // is off by up to ~1e-5 m for a capsule against a capsule or a cylinder), parry's
        // `distance` otherwise.
        let exact = if a <= 3 { exact_distance(a, b, &w) } else { None };
        let d = match exact {
            Some(d) => d,
            None => query::distance(&p1, g1, &pose_b, &*sb.parry).unwrap().distance,
        };
        prop_assume!(d > 1e-4);
        let c = match a {
            // Shape pairs (self-collision) go through `shape_contact` (exact for spheres and
            // capsules, parry otherwise); its witness point and normal must be consistent.
            0..=3 => {
                let (_, normal, gap) = shape_contact(&all[a], &SE3::identity(), sb, &w, 10.0).unwrap();
                prop_assert!((normal.norm() - 1.0).abs() < 1e-12);
                gap
            }
            _ => query::contact(&p1, g1, &pose_b, &*sb.parry, 10.0).unwrap().unwrap().dist,
        };
        // 1e-5 m when both sides are exact (a pair of spheres and capsules); 3e-5 m when one goes
        // through parry's GJK (a box against a capsule was seen 1.9e-5 m off).
        let exact_pair = a <= 3 && segment_of(a).is_some() && segment_of(b).is_some();
        let tol = if exact_pair { 1e-5 } else { 3e-5 };
        prop_assert!((c - d).abs() < tol * (1.0 + d), "pair ({a},{b}): contact {c} distance {d}");
    }
}

#[test]
fn flat_height_field_matches_plane_and_slope_tilts_normal() {
    let s = &shapes()[1];
    let flat = HeightFieldGround::new(&[0.0; 16], 4, 4, [0.0, 0.0], [2.0, 2.0], 0.7).unwrap();
    let w = SE3::new(Matrix3::identity(), Vector3::new(0.13, -0.21, 0.065));
    let mut got = Vec::new();
    heightfield_contacts(s, &w, &flat, 0.02, &mut |_, p, n, g| got.push((p, n, g)));
    assert_eq!(got.len(), 1, "{got:?}");
    let (p, n, g) = got[0];
    assert!(
        (g - (0.065 - 0.07)).abs() < 1e-9 && (n - Vector3::z()).norm() < 1e-9,
        "{got:?}"
    );
    assert!((p - Vector3::new(0.13, -0.21, -0.005)).norm() < 1e-9);
    // A slope z = 0.5 x: heights rise with x (column index), not with y.
    let (nx, ny) = (5, 3);
    let heights: Vec<f64> = (0..ny)
        .flat_map(|_| (0..nx).map(|ix| 0.5 * (-1.0 + 0.5 * ix as f64)))
        .collect();
    let slope = HeightFieldGround::new(&heights, nx, ny, [0.0, 0.0], [2.0, 2.0], 0.7).unwrap();
    let w = SE3::new(
        Matrix3::identity(),
        Vector3::new(0.2, 0.1, 0.1 + 0.07 * 1.25f64.sqrt() - 0.001),
    );
    let mut got = Vec::new();
    heightfield_contacts(s, &w, &slope, 0.02, &mut |_, p, n, g| got.push((p, n, g)));
    assert!(!got.is_empty());
    let expect = Vector3::new(-0.5, 0.0, 1.0).normalize();
    for (_, n, g) in &got {
        assert!((n - expect).norm() < 1e-6, "normal {n:?}");
        assert!((g + 0.001 / 1.25f64.sqrt()).abs() < 1e-6, "gap {g}");
    }
}

#[test]
fn resting_box_and_upright_cylinder_get_a_support_polygon() {
    let plane = Plane::horizontal(0.0, 0.8);
    let all = shapes();
    let mut n = 0;
    plane_contacts(
        &all[0],
        &SE3::from_translation(Vector3::new(0.0, 0.0, 0.05)),
        &plane,
        1e-3,
        4,
        &mut |_, _, g| {
            assert!(g.abs() < 1e-12);
            n += 1;
        },
    );
    assert_eq!(n, 4);
    let mut n = 0;
    plane_contacts(
        &all[2],
        &SE3::from_translation(Vector3::new(0.0, 0.0, 0.07)),
        &plane,
        1e-3,
        4,
        &mut |_, _, _| n += 1,
    );
    assert_eq!(n, 4);
    // Lying on its side: the two lowest rim points (one per cap).
    let side = SE3::new(
        rotation(1.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2),
        Vector3::new(0.0, 0.0, 0.09),
    );
    let mut pts = Vec::new();
    plane_contacts(&all[2], &side, &plane, 1e-3, 4, &mut |_, p, _| pts.push(p));
    assert_eq!(pts.len(), 2, "{pts:?}");
    let _ = from_parry_vec(PVec::ZERO);
}

#[test]
fn invalid_inputs_are_rejected() {
    assert!(CollisionShape::new(1, SE3::identity(), Shape::Sphere { radius: -1.0 }).is_err());
    assert!(CollisionShape::new(
        1,
        SE3::identity(),
        Shape::Mesh {
            filename: "a.stl".into(),
            scale: Vector3::zeros()
        }
    )
    .is_err());
    assert!(HeightFieldGround::new(&[0.0; 3], 2, 2, [0.0, 0.0], [1.0, 1.0], 0.5).is_err());
    assert!(HeightFieldGround::new(
        &[0.0, f64::NAN, 0.0, 0.0],
        2,
        2,
        [0.0, 0.0],
        [1.0, 1.0],
        0.5
    )
    .is_err());
    assert!(Plane::new(Vector3::zeros(), Vector3::zeros(), 0.5).is_err());
}

/// A bumpy height field (8 x 6 samples over 1.4 m x 1.0 m, heights within +-0.1 m).
fn bumpy_field(seed: u64) -> (Vec<f64>, HeightFieldGround) {
    let (nx, ny) = (8, 6);
    let mut x = seed as f64 * 0.618_033_988 + 0.1;
    let heights: Vec<f64> = (0..nx * ny)
        .map(|_| {
            x = (x * 3.7 + 0.29).fract();
            0.2 * x - 0.1
        })
        .collect();
    let hf = HeightFieldGround::new(&heights, nx, ny, [0.1, -0.1], [1.4, 1.0], 0.8).unwrap();
    (heights, hf)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// `heightfield_contacts` (broad phase, ball projection, GJK/EPA with reused buffers) finds
    /// the same contacts as parry's `query::contact` on every triangle of the field, merged the
    /// same way: the deepest gap agrees, and no contact is lost to the broad phase.
    #[test]
    fn height_field_contacts_match_parry_per_triangle(
        which in 0usize..4, seed in 0u64..50,
        ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in -1.0..1.0f64, angle in -3.2..3.2f64,
        x in -0.4..0.6f64, y in -0.4..0.3f64, z in -0.05..0.5f64,
    ) {
        let s = &shapes()[which];
        let (_, hf) = bumpy_field(seed);
        let w = SE3::new(rotation(ax, ay, az, angle), Vector3::new(x, y, z));
        let margin = 0.02;
        let mut got = Vec::new();
        heightfield_contacts(s, &w, &hf, margin, &mut |_, p, n, g| got.push((p, n, g)));
        // Reference: every triangle through parry's dispatcher.
        let (field, hf_pose) = hf.parry();
        let local = hf_pose.inv_mul(&s.parry_pose(&w));
        let mut deepest = f64::INFINITY;
        for tri in field.triangles() {
            if let Ok(Some(c)) = query::contact(&Pose::IDENTITY, &tri, &local, &*s.parry, margin) {
                deepest = deepest.min(c.dist);
            }
        }
        let ours = got.iter().map(|g| g.2).fold(f64::INFINITY, f64::min);
        if deepest.is_finite() {
            prop_assert!((ours - deepest).abs() < 1e-6, "shape {which}: ours {ours} parry {deepest} ({got:?})");
        } else {
            prop_assert!(got.is_empty(), "shape {which}: parry finds none, ours {got:?}");
        }
        for (p, n, g) in &got {
            prop_assert!((n.norm() - 1.0).abs() < 1e-9 && *g < margin && p.iter().all(|v| v.is_finite()));
        }
    }

    /// The broad phase's `max_height_in` is the highest sample in the rectangle widened to the
    /// surrounding samples, and `None` outside the field.
    #[test]
    fn max_height_in_bounds_the_samples(
        seed in 0u64..50, x0 in -1.0..1.0f64, w in 0.0..0.5f64, y0 in -1.0..1.0f64, h in 0.0..0.5f64,
    ) {
        let (heights, hf) = bumpy_field(seed);
        let (nx, ny) = (8usize, 6usize);
        let got = hf.max_height_in(x0, x0 + w, y0, y0 + h);
        let (dx, dy) = (1.4 / 7.0, 1.0 / 5.0);
        let (ox, oy) = (0.1 - 0.7, -0.1 - 0.5);
        let mut expect: Option<f64> = None;
        for iy in 0..ny {
            for ix in 0..nx {
                let (px, py) = (ox + ix as f64 * dx, oy + iy as f64 * dy);
                // Samples within one cell of the rectangle.
                if px > x0 - dx - 1e-9 && px < x0 + w + dx + 1e-9 && py > y0 - dy - 1e-9 && py < y0 + h + dy + 1e-9 {
                    let v = heights[iy * nx + ix];
                    expect = Some(expect.map_or(v, |e: f64| e.max(v)));
                }
            }
        }
        let overlaps = x0 + w >= ox && x0 <= ox + 1.4 && y0 + h >= oy && y0 <= oy + 1.0;
        if overlaps {
            // Never below the samples strictly inside, never above those within a cell.
            let top = got.unwrap();
            prop_assert!(top <= expect.unwrap() + 1e-12);
            for iy in 0..ny {
                for ix in 0..nx {
                    let (px, py) = (ox + ix as f64 * dx, oy + iy as f64 * dy);
                    if px >= x0 && px <= x0 + w && py >= y0 && py <= y0 + h {
                        prop_assert!(top >= heights[iy * nx + ix]);
                    }
                }
            }
        } else {
            prop_assert!(got.is_none() || expect.is_some());
        }
    }
}

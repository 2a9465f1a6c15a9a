//! The world's ground-friction override (`World::set_ground_friction`): a box on an incline
//! sticks when the override is above `tan(theta)` and slides when it is below, whatever the
//! plane's own coefficient; `None` restores the plane's coefficient; bad values are refused.

use contact::{ContactError, Ground, Plane, World, WorldSettings};
use dynamics::{CollisionGeometry, Inertia, JointLimits, JointType, ModelBuilder, Shape, SE3};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use std::sync::Arc;

const THETA: f64 = 0.4; // tan = 0.423
const HALF: [f64; 3] = [0.1, 0.1, 0.05];

fn incline_world(plane_mu: f64) -> World {
    let h = Vector3::from(HALF);
    let mut b = ModelBuilder::new("box");
    let j = b
        .add_joint(
            0,
            "root",
            JointType::FreeFlyer,
            SE3::identity(),
            Inertia::solid_box(2.0, 2.0 * h.x, 2.0 * h.y, 2.0 * h.z),
            JointLimits::unbounded(),
        )
        .unwrap();
    b.add_geometry(CollisionGeometry {
        link: "box".into(),
        parent_joint: j,
        placement: SE3::identity(),
        shape: Shape::Box { half_extents: h },
    })
    .unwrap();
    let n = Vector3::new(-THETA.sin(), 0.0, THETA.cos());
    let plane = Plane::new(n, Vector3::zeros(), plane_mu).unwrap();
    let settings = WorldSettings {
        dt: 0.001,
        ..WorldSettings::default()
    };
    World::new(Arc::new(b.build().unwrap()), Ground::Plane(plane), settings).unwrap()
}

/// Downhill displacement of the box after 1 s, starting at rest on the incline, and the
/// friction coefficient of the ground contacts of the last step (report and problem).
fn slide(w: &mut World) -> (f64, f64) {
    let n = Vector3::new(-THETA.sin(), 0.0, THETA.cos());
    let rot = Rotation3::from_axis_angle(&Vector3::y_axis(), -THETA);
    let quat = UnitQuaternion::from_rotation_matrix(&rot);
    let p0 = n * HALF[2];
    let mut q = vec![p0.x, p0.y, p0.z, quat.i, quat.j, quat.k, quat.w];
    let mut v = vec![0.0; 6];
    let tau = vec![0.0; 6];
    w.reset_warm_start();
    for _ in 0..1000 {
        w.step(&mut q, &mut v, &tau).unwrap();
    }
    let downhill = -Vector3::new(THETA.cos(), 0.0, THETA.sin());
    let d = (Vector3::new(q[0], q[1], q[2]) - p0).dot(&downhill);
    let report = w.report();
    assert!(!report.contacts.is_empty(), "the box touches the incline");
    let mu = report.contacts[0].contact.mu;
    assert!(report.contacts.iter().all(|c| c.contact.mu == mu));
    assert!(w.problem().mu().iter().all(|&m| m == mu));
    (d, mu)
}

#[test]
fn the_override_decides_sticking_and_sliding_and_none_restores_the_plane() {
    assert!(THETA.tan() > 0.2 && THETA.tan() < 0.8);
    // A slippery plane: the box slides; an override above tan(theta) makes it stick.
    let mut w = incline_world(0.2);
    let (d, mu) = slide(&mut w);
    assert_eq!(mu, 0.2);
    assert!(d > 0.1, "mu 0.2 slides: {d}");
    w.set_ground_friction(Some(0.8)).unwrap();
    assert_eq!(w.ground_friction(), Some(0.8));
    let (d, mu) = slide(&mut w);
    assert_eq!(mu, 0.8);
    assert!(d.abs() < 1e-4, "override 0.8 sticks: {d}");
    w.set_ground_friction(None).unwrap();
    let (d, mu) = slide(&mut w);
    assert_eq!(mu, 0.2, "None restores the plane's coefficient");
    assert!(d > 0.1, "restored plane slides: {d}");

    // A rough plane: the box sticks; an override below tan(theta) makes it slide with
    // Coulomb's acceleration g (sin - mu cos) (displacement a t^2 / 2 after 1 s, within 5 %).
    let mut w = incline_world(0.8);
    let (d, _) = slide(&mut w);
    assert!(d.abs() < 1e-4, "mu 0.8 sticks: {d}");
    w.set_ground_friction(Some(0.2)).unwrap();
    let (d, mu) = slide(&mut w);
    assert_eq!(mu, 0.2);
    let expect = 0.5 * 9.81 * (THETA.sin() - 0.2 * THETA.cos());
    assert!(
        (d - expect).abs() < 0.05 * expect,
        "override 0.2: slid {d}, expected {expect}"
    );
    // A clone keeps the setting.
    assert_eq!(w.clone().ground_friction(), Some(0.2));
    // The setting is not part of the state: restoring a state keeps it.
    let s = w.state();
    w.set_state(&s);
    assert_eq!(w.ground_friction(), Some(0.2));
}

#[test]
fn bad_coefficients_are_refused_and_leave_the_setting() {
    let mut w = incline_world(0.5);
    w.set_ground_friction(Some(0.3)).unwrap();
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = w.set_ground_friction(Some(bad)).unwrap_err();
        assert!(
            matches!(&e, ContactError::InvalidInput { what, detail }
                if what == "ground friction" && detail.contains(">= 0")),
            "{bad}: {e}"
        );
        assert_eq!(w.ground_friction(), Some(0.3));
    }
    w.set_ground_friction(Some(0.0)).unwrap();
}

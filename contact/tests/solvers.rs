//! Solvers on synthetic problems: random SPD Delassus matrices `G = J M^-1 J^T` of 1-8 contacts
//! (plus one-sided rows) whose exact solution is constructed first (each contact opening,
//! sticking or sliding), then the free velocity `c = u - G lambda` that makes it a solution.

use contact::{
    evaluate, BisectionSettings, BisectionSolver, ClarabelSolver, ContactProblem, ContactSolver,
    CONTACT_DIM,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Opening,
    Sticking,
    Sliding,
}

struct Case {
    problem: ContactProblem,
    truth: Vec<f64>,
}

/// Random problem with `nc` contacts, `nl` one-sided rows, modes drawn at random (or forced).
#[allow(clippy::needless_range_loop)]
fn random_case(seed: u64, nc: usize, nl: usize, force: Option<Mode>) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dim = CONTACT_DIM * nc + nl;
    // Well-conditioned like a legged robot's feet (more joints than contact rows).
    let nv = 2 * dim + rng.random_range(6..12);
    let b = DMatrix::from_fn(nv, nv, |_, _| rng.random_range(-1.0..1.0));
    let m = &b * b.transpose() + DMatrix::identity(nv, nv) * 0.5;
    let jac = DMatrix::from_fn(dim, nv, |_, _| rng.random_range(-1.0..1.0));
    let minv = m.clone().cholesky().unwrap().inverse();
    let g = &jac * &minv * jac.transpose();
    let g = (&g + g.transpose()) * 0.5;
    let mut mu = vec![0.0; nc];
    let mut lam = DVector::zeros(dim);
    let mut u = DVector::zeros(dim);
    for i in 0..nc {
        let r = 3 * i;
        mu[i] = rng.random_range(0.1..1.2);
        let mode = force.unwrap_or(match rng.random_range(0..3) {
            0 => Mode::Opening,
            1 => Mode::Sticking,
            _ => Mode::Sliding,
        });
        let th: f64 = rng.random_range(-3.2..3.2);
        let ln: f64 = rng.random_range(0.2..2.0);
        match mode {
            Mode::Opening => {
                u[r] = rng.random_range(-1.0..1.0);
                u[r + 1] = rng.random_range(-1.0..1.0);
                u[r + 2] = rng.random_range(0.05..1.0);
            }
            Mode::Sticking => {
                let k: f64 = rng.random_range(0.0..0.9);
                lam[r] = k * mu[i] * ln * th.cos();
                lam[r + 1] = k * mu[i] * ln * th.sin();
                lam[r + 2] = ln;
            }
            Mode::Sliding => {
                let s: f64 = rng.random_range(0.05..1.0);
                lam[r] = mu[i] * ln * th.cos();
                lam[r + 1] = mu[i] * ln * th.sin();
                lam[r + 2] = ln;
                u[r] = -s * th.cos();
                u[r + 1] = -s * th.sin();
            }
        }
    }
    for l in 0..nl {
        let r = 3 * nc + l;
        if rng.random_range(0..2) == 0 {
            lam[r] = rng.random_range(0.1..1.0);
        } else {
            u[r] = rng.random_range(0.05..1.0);
        }
    }
    let c = &u - &g * &lam;
    let gflat: Vec<f64> = (0..dim)
        .flat_map(|i| (0..dim).map(move |j| (i, j)))
        .map(|(i, j)| g[(i, j)])
        .collect();
    let problem = ContactProblem::from_dense(&gflat, c.as_slice(), &mu, nl).unwrap();
    Case {
        problem,
        truth: lam.as_slice().to_vec(),
    }
}

/// Largest difference relative to the larger of `|b|_inf` and the problem's impulse scale.
fn rel_diff(a: &[f64], b: &[f64], p: &ContactProblem) -> f64 {
    let gmax = (0..p.dim()).map(|i| p.g_at(i, i)).fold(0.0, f64::max);
    let cmax = p.c().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let scale = b.iter().fold(cmax / gmax, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn tight_bisection() -> BisectionSolver {
    BisectionSolver::new(BisectionSettings {
        max_iterations: 20_000,
        tolerance: 1e-10,
        ..Default::default()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// The bisection solver meets the exact conditions (relative to the problem's velocity
    /// scale) on random problems with mixed modes, whenever it reports convergence, and it
    /// converges on most of them.
    #[test]
    fn bisection_meets_exact_conditions(seed in any::<u64>(), nc in 1usize..=8, nl in 0usize..3) {
        let case = random_case(seed, nc, nl, None);
        let mut lam = vec![0.0; case.problem.dim()];
        let st = tight_bisection().solve(&case.problem, &mut lam).unwrap();
        prop_assume!(st.converged);
        let mut u = vec![0.0; case.problem.dim()];
        let m = evaluate(&case.problem, &lam, &mut u);
        prop_assert!(m.worst() <= 1e-9 * m.scale, "{m:?} after {st:?}");
    }

    /// Sticking problems (every contact strictly inside its cone): the solution is unique and
    /// is found, contact velocities are zero.
    #[test]
    fn bisection_finds_unique_sticking_solution(seed in any::<u64>(), nc in 1usize..=8) {
        let case = random_case(seed, nc, 0, Some(Mode::Sticking));
        let mut lam = vec![0.0; case.problem.dim()];
        let st = tight_bisection().solve(&case.problem, &mut lam).unwrap();
        prop_assert!(st.converged, "{st:?}");
        prop_assert!(rel_diff(&lam, &case.truth, &case.problem) < 1e-7, "{lam:?} vs {:?}", case.truth);
        let mut u = vec![0.0; case.problem.dim()];
        let m = evaluate(&case.problem, &lam, &mut u);
        prop_assert!(m.max_slip <= 1e-9 * m.scale);
    }

    /// Single sliding contact: the solver returns a solution that meets the exact conditions
    /// (with large friction and strong normal-tangential coupling the single-contact problem can
    /// have several, so the constructed one is not required), and the constructed one when the
    /// friction is small enough for the solution to be unique in practice.
    #[test]
    fn bisection_single_sliding_contact(seed in any::<u64>()) {
        let case = random_case(seed, 1, 0, Some(Mode::Sliding));
        let mut lam = vec![0.0; 3];
        let st = tight_bisection().solve(&case.problem, &mut lam).unwrap();
        prop_assert!(st.converged);
        let mut u = vec![0.0; 3];
        let m = evaluate(&case.problem, &lam, &mut u);
        prop_assert!(m.worst() <= 1e-9 * m.scale, "{m:?}");
        if case.problem.mu()[0] < 0.3 {
            prop_assert!(rel_diff(&lam, &case.truth, &case.problem) < 1e-8, "{lam:?} vs {:?}", case.truth);
        }
    }

    /// Warm starting from the solution converges at once and keeps it.
    #[test]
    fn warm_start_at_solution_is_a_fixed_point(seed in any::<u64>(), nc in 1usize..=8) {
        let case = random_case(seed, nc, 1, None);
        let mut lam = vec![0.0; case.problem.dim()];
        let st = tight_bisection().solve(&case.problem, &mut lam).unwrap();
        prop_assume!(st.converged);
        let before = lam.clone();
        let mut solver = BisectionSolver::new(BisectionSettings { tolerance: 1e-9, ..Default::default() });
        let st2 = solver.solve(&case.problem, &mut lam).unwrap();
        prop_assert!(st2.converged && st2.iterations <= 2, "{st2:?}");
        prop_assert!(rel_diff(&lam, &before, &case.problem) < 1e-8);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Staggered projections (Clarabel) and the bisection solver agree within 1e-6 relative
    /// wherever both converge, and both meet the exact conditions.
    #[test]
    fn staggered_agrees_with_bisection(seed in any::<u64>(), nc in 1usize..=8, nl in 0usize..2) {
        let case = random_case(seed, nc, nl, None);
        let dim = case.problem.dim();
        let mut lb = vec![0.0; dim];
        let sb = tight_bisection().solve(&case.problem, &mut lb).unwrap();
        let mut ls = vec![0.0; dim];
        let ss = ClarabelSolver::staggered().solve(&case.problem, &mut ls).unwrap();
        prop_assume!(sb.converged && ss.converged);
        let mut u = vec![0.0; dim];
        let mb = evaluate(&case.problem, &lb, &mut u);
        let ms = evaluate(&case.problem, &ls, &mut u);
        prop_assert!(mb.worst() <= 1e-6 * mb.scale, "{mb:?}");
        prop_assert!(ms.worst() <= 1e-6 * ms.scale, "{ms:?}");
        prop_assert!(rel_diff(&ls, &lb, &case.problem) < 1e-6, "staggered {ls:?}\nbisection {lb:?}");
    }

    /// The convex relaxation solves its own problem: impulses in the cones, velocities in the
    /// dual cones (`u_n >= mu |u_t|`), complementarity; it matches the exact solution when every
    /// contact sticks, and gains a normal velocity `mu |u_t|` on sliding contacts.
    #[test]
    fn ccp_meets_its_own_conditions(seed in any::<u64>(), nc in 1usize..=6) {
        let case = random_case(seed, nc, 1, None);
        let dim = case.problem.dim();
        let mut l = vec![0.0; dim];
        let st = ClarabelSolver::ccp().solve(&case.problem, &mut l).unwrap();
        // Clarabel occasionally stops at reduced accuracy ("almost solved").
        prop_assume!(st.converged);
        let mut u = vec![0.0; dim];
        let m = evaluate(&case.problem, &l, &mut u);
        let tol = 1e-6 * m.scale;
        prop_assert!(m.coulomb <= tol);
        for i in 0..nc {
            let r = 3 * i;
            let mu = case.problem.mu()[i];
            prop_assert!(u[r + 2] >= mu * u[r].hypot(u[r + 1]) - tol, "dual cone, contact {i}");
            let comp: f64 = (0..3).map(|k| l[r + k] * u[r + k]).sum::<f64>();
            prop_assert!(comp.abs() <= tol * (1.0 + l[r + 2].abs()), "complementarity {comp}");
        }
    }
}

#[test]
fn ccp_equals_exact_solution_when_everything_sticks() {
    for seed in 0..10 {
        let case = random_case(seed, 4, 0, Some(Mode::Sticking));
        let mut l = vec![0.0; case.problem.dim()];
        ClarabelSolver::ccp().solve(&case.problem, &mut l).unwrap();
        assert!(
            rel_diff(&l, &case.truth, &case.problem) < 1e-6,
            "seed {seed}"
        );
    }
}

#[test]
fn ccp_slides_with_spurious_normal_velocity() {
    // One unit-mass point sliding: the exact solution stops the normal velocity, the relaxation
    // leaves u_n = mu |u_t| > 0.
    let g = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let p = ContactProblem::from_dense(&g, &[2.0, 0.0, -1.0], &[0.5], 0).unwrap();
    let mut l = vec![0.0; 3];
    ClarabelSolver::ccp().solve(&p, &mut l).unwrap();
    let mut u = vec![0.0; 3];
    let m = evaluate(&p, &l, &mut u);
    assert!(u[0] > 0.0 && (u[2] - 0.5 * u[0]).abs() < 1e-6, "{u:?}");
    assert!(m.signorini > 0.1, "{m:?}");
    let mut lb = vec![0.0; 3];
    BisectionSolver::default().solve(&p, &mut lb).unwrap();
    let mb = evaluate(&p, &lb, &mut u);
    assert!(mb.worst() < 1e-12 && (u[0] - 1.5).abs() < 1e-9, "{u:?}");
}

#[test]
fn solvers_reject_wrong_lambda_length() {
    let case = random_case(1, 2, 0, None);
    let mut l = vec![0.0; 5];
    assert!(BisectionSolver::default()
        .solve(&case.problem, &mut l)
        .is_err());
    assert!(ClarabelSolver::staggered()
        .solve(&case.problem, &mut l)
        .is_err());
}

/// A point mass wedged between two penetrating contacts with opposite normals (a shank
/// pinched between two links of another leg): both ask to separate at 1 m/s, which no impulse
/// can give, and `G` is singular along equal normal impulses. Without the cap the sweeps grow
/// the opposing impulses without bound; with it no normal impulse exceeds
/// `max_velocity_change / G_nn`, and the net velocity change stays bounded.
#[test]
fn the_impulse_cap_bounds_a_wedge() {
    let m = 0.5;
    // Rows: contact A (t1 = y, t2 = z, n = +x), contact B (t1 = y, t2 = -z, n = -x), one
    // point mass of mass m: G = J J^T / m.
    let jac = DMatrix::from_row_slice(
        6,
        3,
        &[
            0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0,
        ],
    );
    let g = &jac * jac.transpose() / m;
    let gflat: Vec<f64> = g.transpose().iter().copied().collect();
    let c = [0.0, 0.0, -1.0, 0.0, 0.0, -1.0];
    let problem = ContactProblem::from_dense(&gflat, &c, &[0.8, 0.8], 0).unwrap();
    let solve = |cap: f64| {
        let mut lam = vec![0.0; 6];
        let mut s = BisectionSolver::new(BisectionSettings {
            max_velocity_change: cap,
            ..Default::default()
        });
        s.solve(&problem, &mut lam).unwrap();
        lam
    };
    let capped = solve(BisectionSettings::default().max_velocity_change);
    let bound = BisectionSettings::default().max_velocity_change / g[(2, 2)];
    for k in [2, 5] {
        assert!(capped[k].is_finite() && capped[k] <= bound * (1.0 + 1e-12));
    }
    let dv = (jac.transpose() * DVector::from_column_slice(&capped)) / m;
    assert!(dv.norm() <= 2.0 * BisectionSettings::default().max_velocity_change);
    let free = solve(f64::INFINITY);
    assert!(
        free[2] > 2.0 * bound,
        "without the cap the wedge's impulses grow past it: {free:?}"
    );
}

/// A cap of zero, below zero or NaN is refused with an error naming the setting.
#[test]
fn a_non_positive_impulse_cap_is_refused() {
    let problem = ContactProblem::from_dense(
        &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        &[0.0, 0.0, -1.0],
        &[0.5],
        0,
    )
    .unwrap();
    for cap in [0.0, -1.0, f64::NAN] {
        let mut s = BisectionSolver::new(BisectionSettings {
            max_velocity_change: cap,
            ..Default::default()
        });
        let err = s.solve(&problem, &mut [0.0; 3]).unwrap_err().to_string();
        assert!(err.contains("max_velocity_change"), "{err}");
    }
}

//! RaiSim's per-contact iteration method (Hwangbo, Lee, Hutter, "Per-contact iteration method
//! for solving contact dynamics", RA-L 2018), written here because it is this project's own
//! contact science and the hot path of every simulation step.
//!
//! Gauss-Seidel sweeps over the contacts. For contact `i`, with every other impulse fixed, the
//! contact velocity is `u_i = G_ii lambda_i + c~_i` (3x3 block `G_ii`, `c~_i = u_i - G_ii lambda_i`)
//! and the single-contact problem is solved exactly:
//! 1. **opening**: `c~_n >= 0` -> `lambda_i = 0` (the contact separates by itself);
//! 2. **sticking**: `lambda* = -G_ii^-1 c~_i` (zero contact velocity) if it lies in the friction
//!    cone;
//! 3. **sliding**: otherwise the impulse lies on the cone boundary,
//!    `lambda(theta) = r(theta) (mu cos theta, mu sin theta, 1)`, with `r(theta)` chosen so that
//!    the normal velocity is zero (the boundary of the cone intersected with the plane
//!    `u_n = 0`, an ellipse). Maximal dissipation requires the tangential velocity to be
//!    anti-parallel to the tangential impulse: the angle is a root of
//!    `h(theta) = d(theta) x u_t(theta)` with `d . u_t <= 0` (the other roots, where friction
//!    would push along the slip, are passed over). It is found by a bracketing search that keeps
//!    a sign change of `h` like bisection, accelerated by Newton steps: Newton from the warm-start
//!    direction first (the previous impulse if it was sliding, otherwise the sticking impulse),
//!    accepted only at a stable root; otherwise a bracket grown from there towards `-u_t` and
//!    refined by bisection-safeguarded Newton steps to `angle_tolerance` (see `Slide` for the
//!    details, written without trigonometric functions in the inner loops).
//!
//! Two couplings drive the same sweeps: the dense Delassus matrix of a [`ContactProblem`]
//! ([`ContactSolver::solve`]) and the factored rows of a world step
//! ([`BisectionSolver::solve_factored`], which never forms `G`).
//!
//! The update is relaxed, `lambda_i += alpha (lambda_i^new - lambda_i)`, with `alpha` starting at
//! `alpha_init` and decaying geometrically (`alpha_decay` per sweep) to the floor `alpha_min`.
//! Sweeps alternate direction (forward, backward). One-sided rows (joint limits) are scalar
//! projections `lambda = max(0, -c~ / G_ll)` in the same sweeps. The impulses passed in are the
//! warm start.

use super::{check_lambda_len, ContactSolver, SolveStats};
use crate::problem::CONTACT_DIM;
use crate::rows::SparseRows;
use crate::{ContactError, ContactProblem};
use std::f64::consts::PI;

/// Parameters of the per-contact bisection solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BisectionSettings {
    /// Maximum number of Gauss-Seidel sweeps.
    pub max_iterations: usize,
    /// Convergence: the largest impulse change of a sweep, times the diagonal of `G` (m/s).
    pub tolerance: f64,
    /// Initial relaxation factor.
    pub alpha_init: f64,
    /// Floor of the relaxation factor.
    pub alpha_min: f64,
    /// Factor applied to the relaxation factor after every sweep.
    pub alpha_decay: f64,
    /// Angular tolerance of the bisection on the cone boundary (rad).
    pub angle_tolerance: f64,
    /// Maximum number of bisection halvings per contact update.
    pub max_bisections: usize,
    /// Cap on a contact's impulse (m/s): no contact update gives a normal impulse larger than
    /// `max_velocity_change / G_nn`, the impulse that by itself would change that contact's
    /// normal velocity by `max_velocity_change`; a larger one is scaled down along its own
    /// direction (so it stays in the friction cone). Infinite: no cap (the method as
    /// published).
    ///
    /// Why: a shank wedged between the thigh and the shank of another leg has self-collision
    /// contacts with nearly opposite normals, both penetrating. Their position corrections ask
    /// for separation in both directions at once; the Gauss-Seidel sweeps then grow opposing
    /// impulses of 10^4 N s without converging, and their imperfect cancellation launched a
    /// self-righting robot 5 m up with a joint at 23,590 rad/s (docs/contact.md, "Impulse
    /// cap"). A landing or an impact needs a few m/s; the default of 50 m/s binds only in such
    /// wedges.
    pub max_velocity_change: f64,
}

impl Default for BisectionSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 1e-9,
            alpha_init: 1.0,
            alpha_min: 0.9,
            alpha_decay: 0.99,
            angle_tolerance: 1e-12,
            max_bisections: 64,
            max_velocity_change: 50.0,
        }
    }
}

/// RaiSim-style per-contact bisection solver with preallocated workspaces.
#[derive(Debug, Clone, Default)]
pub struct BisectionSolver {
    /// Parameters.
    pub settings: BisectionSettings,
    u: Vec<f64>,
    w: Vec<f64>,
    ginv: Vec<[f64; 9]>,
    /// Diagonal blocks of the contacts, then the diagonal entries of the one-sided rows (first
    /// element).
    blocks: Vec<[f64; 9]>,
    /// Number of sliding-case updates in the last solve (diagnostic).
    sliding_updates: usize,
}

impl BisectionSolver {
    /// Solver with the given settings.
    pub fn new(settings: BisectionSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Preallocates workspaces for problems up to `max_contacts` contacts and `max_limits` rows,
    /// so that later solves allocate nothing.
    pub fn reserve(&mut self, max_contacts: usize, max_limits: usize) {
        let dim = CONTACT_DIM * max_contacts + max_limits;
        if self.u.len() < dim {
            self.u.resize(dim, 0.0);
        }
        if self.ginv.len() < max_contacts {
            self.ginv.resize(max_contacts, [0.0; 9]);
        }
        if self.blocks.len() < max_contacts + max_limits {
            self.blocks.resize(max_contacts + max_limits, [0.0; 9]);
        }
    }

    /// Number of sliding-case (bisection) updates in the last solve.
    pub fn sliding_updates(&self) -> usize {
        self.sliding_updates
    }
}

/// Inverse of a symmetric 3x3 block (row-major), slightly regularised when near-singular (a
/// contact whose point can move in fewer than three directions).
fn inverse3(m: &[f64; 9]) -> [f64; 9] {
    let scale = m[0].max(m[4]).max(m[8]);
    let mut a = *m;
    let det = |a: &[f64; 9]| {
        a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6])
            + a[2] * (a[3] * a[7] - a[4] * a[6])
    };
    let mut d = det(&a);
    if d.abs() <= 1e-12 * scale * scale * scale {
        let eps = 1e-10 * scale;
        a[0] += eps;
        a[4] += eps;
        a[8] += eps;
        d = det(&a);
    }
    let inv_d = 1.0 / d;
    [
        (a[4] * a[8] - a[5] * a[7]) * inv_d,
        (a[2] * a[7] - a[1] * a[8]) * inv_d,
        (a[1] * a[5] - a[2] * a[4]) * inv_d,
        (a[5] * a[6] - a[3] * a[8]) * inv_d,
        (a[0] * a[8] - a[2] * a[6]) * inv_d,
        (a[2] * a[3] - a[0] * a[5]) * inv_d,
        (a[3] * a[7] - a[4] * a[6]) * inv_d,
        (a[1] * a[6] - a[0] * a[7]) * inv_d,
        (a[0] * a[4] - a[1] * a[3]) * inv_d,
    ]
}

/// Outcome of one single-contact solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mode {
    Opening,
    Sticking,
    Sliding,
}

/// Exact solution of the single-contact problem `u = G lambda + ct` (see the module doc), by
/// case: opening, sticking, frictionless, sliding ([`Slide::solve`]). `g` is the 3x3 block
/// (row-major), `ginv` its inverse, `prev` the current impulse (warm start of the angle).
pub(crate) fn solve_single(
    g: &[f64; 9],
    ginv: &[f64; 9],
    ct: &[f64; 3],
    mu: f64,
    prev: &[f64; 3],
    settings: &BisectionSettings,
) -> ([f64; 3], Mode) {
    // Opening: the contact separates by itself.
    if ct[2] >= 0.0 {
        return ([0.0; 3], Mode::Opening);
    }
    // Sticking: zero contact velocity, if that impulse is inside the cone.
    let stick = [
        -(ginv[0] * ct[0] + ginv[1] * ct[1] + ginv[2] * ct[2]),
        -(ginv[3] * ct[0] + ginv[4] * ct[1] + ginv[5] * ct[2]),
        -(ginv[6] * ct[0] + ginv[7] * ct[1] + ginv[8] * ct[2]),
    ];
    let st = (stick[0] * stick[0] + stick[1] * stick[1]).sqrt();
    if stick[2] > 0.0 && st <= mu * stick[2] {
        return (stick, Mode::Sticking);
    }
    // Frictionless: only the normal impulse that stops the normal velocity.
    if mu == 0.0 {
        return ([0.0, 0.0, -ct[2] / g[8]], Mode::Sliding);
    }
    Slide::new(g, ct, mu, stick, settings).solve(prev, st)
}

/// The sliding case of [`solve_single`]: the impulse on the cone boundary,
/// `lambda(d) = r (mu d, 1)` with `u_n = 0`, i.e. `r = -c~_n / den(d)`,
/// `den(d) = g_n + mu b . d`, and `u_t(d) den(d) = -c~_n (mu A d + b) + den(d) c~_t =: q(d)`
/// (`A` the tangential 2x2 block of `G`, `b` its tangent-normal column).
///
/// The angle equation `h(d) = d x u_t(d) = 0` has the sign of `d x q(d)` wherever `den > 0`,
/// and `d . q(d)` tells the stable root (`u_t` anti-parallel to `d`: maximal dissipation) from
/// the unstable one (`u_t` parallel to `d`: friction that would accelerate the slip). Evaluated
/// on non-unit vectors `v = |v| d` in the degree-2 homogeneous form (`|v|` multiplies the
/// degree-0 terms), neither needs a division, and the sign does not depend on `|v|`.
///
/// Directions are unit vectors `d = (cos theta, sin theta)`, never angles, so that no
/// trigonometric function is evaluated (they dominated the cost of a step with sliding
/// contacts). [`Slide::solve`]:
/// 1. a start direction: the previous impulse's if it was sliding, else the sticking
///    impulse's, else `-c~_t` (replaced by the direction of `b` if it has no boundary
///    impulse);
/// 2. fast path: up to 5 Newton steps on the tangent line through the start ([`Line`]),
///    accepted only when they converge (to `angle_tolerance`) within `|t| <= 0.5` at a stable
///    root with `den > 0`;
/// 3. otherwise a bracket search ([`Slide::search`]) towards `-u_t`, then the other way: the
///    direction is rotated by `v <- v + step perp(v)` (a rotation by `atan(step)`, at most
///    `pi/4`), the step doubling from a first step scaled by the distance to the root, until
///    `h` changes sign; the root inside is found by [`Line::refine`] (Newton steps safeguarded
///    by bisection, on the tangent line of the bracket's start); an unstable root is passed
///    over and the search continues in the same direction, for at most `2.5 pi`;
/// 4. if neither search finds a stable root (only for extreme coupling, where some directions
///    have no boundary impulse with a positive normal component), the sticking impulse scaled
///    into the cone.
struct Slide<'a> {
    g: &'a [f64; 9],
    ct: &'a [f64; 3],
    mu: f64,
    stick: [f64; 3],
    settings: &'a BisectionSettings,
    /// Tangential block `A` (`a00, a01, a11`), tangent-normal column `b`, normal diagonal.
    a00: f64,
    a01: f64,
    a11: f64,
    b0: f64,
    b1: f64,
    gn: f64,
    /// `-c~_n > 0`.
    cn: f64,
}

impl<'a> Slide<'a> {
    fn new(
        g: &'a [f64; 9],
        ct: &'a [f64; 3],
        mu: f64,
        stick: [f64; 3],
        settings: &'a BisectionSettings,
    ) -> Self {
        Self {
            g,
            ct,
            mu,
            stick,
            settings,
            a00: g[0],
            a01: g[1],
            a11: g[4],
            b0: g[2],
            b1: g[5],
            gn: g[8],
            cn: -ct[2],
        }
    }

    /// Steps 1-4 of the type's doc; `st` is the sticking impulse's tangential norm.
    fn solve(&self, prev: &[f64; 3], st: f64) -> ([f64; 3], Mode) {
        let (xa, ya) = self.start(prev, st);
        if let Some(l) = self.newton(xa, ya) {
            return (l, Mode::Sliding);
        }
        let (h_a, dot_a, den_a) = self.eval(xa, ya);
        if !(den_a > 0.0 && den_a.is_finite()) {
            return self.project();
        }
        if h_a == 0.0 && dot_a < 0.0 {
            return self.boundary(xa, ya);
        }
        // First step: near a stable root (q anti-parallel to d) the angle to -q, |d x q| / |q|,
        // is the scale of the distance to the root; otherwise the root is far.
        let step0 = if dot_a < 0.0 {
            let qn = (h_a * h_a + dot_a * dot_a).sqrt();
            (1.5 * h_a.abs() / qn).clamp(1e-12, 1.0)
        } else {
            0.1
        };
        // Towards -u_t first: counter-clockwise when h < 0.
        let dir = if h_a < 0.0 { 1.0 } else { -1.0 };
        match self
            .search(xa, ya, h_a, step0, dir)
            .or_else(|| self.search(xa, ya, h_a, step0, -dir))
        {
            Some((x, y)) => self.boundary(x, y),
            None => self.project(),
        }
    }

    /// Step 1: the unit start direction.
    fn start(&self, prev: &[f64; 3], st: f64) -> (f64, f64) {
        let (mu, stick, ct) = (self.mu, &self.stick, self.ct);
        let prev_t = (prev[0] * prev[0] + prev[1] * prev[1]).sqrt();
        let start = if prev[2] > 0.0 && prev_t > 0.5 * mu * prev[2] {
            unit(prev[0], prev[1])
        } else if st > 0.0 {
            unit(stick[0], stick[1])
        } else {
            unit(-ct[0], -ct[1])
        };
        let (xa, ya) = start.unwrap_or((1.0, 0.0));
        let den_start = self.gn + mu * (self.b0 * xa + self.b1 * ya);
        if den_start.is_nan() || den_start <= 0.0 {
            // The start has no boundary impulse; the direction of b always has one.
            return unit(self.b0, self.b1).unwrap_or((1.0, 0.0));
        }
        (xa, ya)
    }

    /// Step 2: Newton's method on the tangent line through the start direction (the warm start
    /// of later sweeps is next to the root); the impulse if it converges nearby to a stable
    /// root with a positive normal impulse.
    fn newton(&self, xa: f64, ya: f64) -> Option<[f64; 3]> {
        let tol = self.settings.angle_tolerance;
        let line = Line::new(xa, ya, self.g, self.ct, self.mu);
        let mut t = 0.0;
        let mut dt_prev = f64::INFINITY;
        for it in 0..5 {
            // At t = 0 (the start) F and F' need no square root.
            let (f, df) = if it == 0 { line.f_df0() } else { line.f_df(t) };
            let dt = f / df;
            if df == 0.0 || !dt.is_finite() {
                return None;
            }
            t -= dt;
            if t.abs() > 0.5 {
                return None;
            }
            // Converged, or converging quadratically (error after this step about
            // |dt|^2 |dt| / |dt_prev|^2) to below the tolerance: no further evaluation needed.
            let next = if dt_prev.is_finite() {
                dt.abs() * (dt / dt_prev).powi(2)
            } else {
                f64::INFINITY
            };
            dt_prev = dt;
            if dt.abs() <= tol || (next <= tol && dt.abs() < 1e-3) {
                let (x, y) = line.point(t);
                return self.stable_boundary(x, y);
            }
        }
        None
    }

    /// Step 3: from the unit direction `(xa, ya)` with `h = h_a`, the bracket grown in
    /// direction `dir` (+1 counter-clockwise) and refined; the first stable root, if any.
    /// Only directions with `den > 0` have a boundary impulse (an arc around `b` when the
    /// coupling is strong): if the search leaves that arc, the root is on the other side of
    /// the start.
    fn search(&self, xa: f64, ya: f64, h_a: f64, step0: f64, dir: f64) -> Option<(f64, f64)> {
        let (mut xa, mut ya, mut h_a) = (xa, ya, h_a);
        let mut travelled = 0.0;
        loop {
            let mut step: f64 = step0;
            let (mut xb, mut yb, mut h_b);
            loop {
                xb = xa - dir * step * ya;
                yb = ya + dir * step * xa;
                let (h, _, den_b) = self.eval(xb, yb);
                h_b = h;
                if !(den_b > 0.0 && den_b.is_finite()) {
                    // Past the end of the arc: approach it with shorter steps (the root may lie
                    // just before it), give up once the steps are negligible.
                    if step < 1e-9 {
                        return None;
                    }
                    step *= 0.25;
                    continue;
                }
                // atan(step) to within 0.5% for step <= 1.
                travelled += step / (1.0 + 0.28 * step * step);
                if travelled > 2.5 * PI {
                    return None;
                }
                if h_b == 0.0 || (h_b > 0.0) != (h_a > 0.0) || h_a == 0.0 {
                    break;
                }
                // Keep the vectors near unit length.
                let n = (xb * xb + yb * yb).sqrt();
                (xa, ya, h_a) = (xb / n, yb / n, h_b / (n * n));
                step = (2.0 * step).min(1.0);
            }
            let (xm, ym) = if h_b == 0.0 {
                (xb, yb)
            } else if h_a == 0.0 {
                (xa, ya)
            } else {
                // b = a + dir step perp(a): the bracket is t in [0, dir step] on a's tangent
                // line.
                let line = Line::new(xa, ya, self.g, self.ct, self.mu);
                line.point(line.refine(dir * step, h_a > 0.0, self.settings))
            };
            let (_, dot, den) = self.eval(xm, ym);
            if dot <= 0.0 && den > 0.0 {
                return Some((xm, ym));
            }
            // An unstable root: continue past it in the same direction.
            let n = (xb * xb + yb * yb).sqrt();
            (xa, ya, h_a) = (xb / n, yb / n, h_b / (n * n));
        }
    }

    /// `(v x q(v), v . q(v), den(v))` of a direction `v`, all scaled by positive powers of
    /// `|v|`.
    #[inline]
    fn eval(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let (mu, ct, cn) = (self.mu, self.ct, self.cn);
        let nv = (x * x + y * y).sqrt();
        let den = self.gn * nv + mu * (self.b0 * x + self.b1 * y);
        let q0 = cn * (mu * (self.a00 * x + self.a01 * y) + nv * self.b0) + den * ct[0];
        let q1 = cn * (mu * (self.a01 * x + self.a11 * y) + nv * self.b1) + den * ct[1];
        (x * q1 - y * q0, x * q0 + y * q1, den)
    }

    /// The boundary impulse of direction `v`.
    fn boundary(&self, x: f64, y: f64) -> ([f64; 3], Mode) {
        let mu = self.mu;
        let n = (x * x + y * y).sqrt();
        let (c, s) = (x / n, y / n);
        let r = self.cn / (self.gn + mu * (self.b0 * c + self.b1 * s));
        ([r * mu * c, r * mu * s, r], Mode::Sliding)
    }

    /// The boundary impulse of direction `v` if it is a stable root candidate (`den > 0` and
    /// `d . u_t <= 0`), with one square root.
    fn stable_boundary(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let (mu, ct, cn) = (self.mu, self.ct, self.cn);
        let inv = 1.0 / (x * x + y * y).sqrt();
        let (c, s) = (x * inv, y * inv);
        let den = self.gn + mu * (self.b0 * c + self.b1 * s);
        let q0 = cn * (mu * (self.a00 * c + self.a01 * s) + self.b0) + den * ct[0];
        let q1 = cn * (mu * (self.a01 * c + self.a11 * s) + self.b1) + den * ct[1];
        if !(den > 0.0 && c * q0 + s * q1 <= 0.0) {
            return None;
        }
        let r = cn / den;
        Some([r * mu * c, r * mu * s, r])
    }

    /// Step 4: the sticking impulse scaled into the cone.
    fn project(&self) -> ([f64; 3], Mode) {
        let (mu, stick) = (self.mu, &self.stick);
        let n = stick[2].max(self.cn / self.gn);
        let t = (stick[0] * stick[0] + stick[1] * stick[1]).sqrt();
        let k = if t > mu * n { mu * n / t } else { 1.0 };
        ([stick[0] * k, stick[1] * k, n], Mode::Sliding)
    }
}

/// `(x, y)` normalised, if it has a positive finite length.
fn unit(x: f64, y: f64) -> Option<(f64, f64)> {
    let n = (x * x + y * y).sqrt();
    (n > 0.0 && n.is_finite()).then(|| (x / n, y / n))
}

/// The angle equation of a sliding contact on the tangent line `v(t) = a + t perp(a)` through
/// a unit direction `a` (`t = tan` of the angle from `a`):
/// `F(t) = |v|^2 den(d) (d x u_t(d))` for `d = v / |v|`, which is
/// `F(t) = c0 + c1 t + c2 t^2 + s (e0 + e1 t)` with `s = sqrt(1 + t^2)` (see [`Slide`];
/// `den(d) > 0` on the cone boundary with a positive normal impulse). A closed form with an
/// exact derivative, so that Newton steps need one square root and one division.
struct Line {
    a: (f64, f64),
    c: [f64; 3],
    e: [f64; 2],
}

impl Line {
    fn new(a0: f64, a1: f64, g: &[f64; 9], ct: &[f64; 3], mu: f64) -> Self {
        let n = (a0 * a0 + a1 * a1).sqrt();
        let (a0, a1) = (a0 / n, a1 / n);
        let (p0, p1) = (-a1, a0);
        let (a00, a01, a11, b0, b1, gn) = (g[0], g[1], g[4], g[2], g[5], g[8]);
        let cn = -ct[2];
        let cross = |x: (f64, f64), y: (f64, f64)| x.0 * y.1 - x.1 * y.0;
        let (a, p, b, c) = ((a0, a1), (p0, p1), (b0, b1), (ct[0], ct[1]));
        let aa = (a00 * a0 + a01 * a1, a01 * a0 + a11 * a1);
        let ap = (a00 * p0 + a01 * p1, a01 * p0 + a11 * p1);
        let q = [cross(a, aa), cross(a, ap) + cross(p, aa), cross(p, ap)];
        let l1 = (cross(a, b), cross(p, b));
        let l2 = (b0 * a0 + b1 * a1, b0 * p0 + b1 * p1);
        let l3 = (cross(a, c), cross(p, c));
        Self {
            a,
            c: [
                cn * mu * q[0] + mu * l2.0 * l3.0,
                cn * mu * q[1] + mu * (l2.0 * l3.1 + l2.1 * l3.0),
                cn * mu * q[2] + mu * l2.1 * l3.1,
            ],
            e: [cn * l1.0 + gn * l3.0, cn * l1.1 + gn * l3.1],
        }
    }

    /// `(F(0), F'(0))`.
    #[inline]
    fn f_df0(&self) -> (f64, f64) {
        (self.c[0] + self.e[0], self.c[1] + self.e[1])
    }

    /// `(F(t), F'(t))`.
    #[inline]
    fn f_df(&self, t: f64) -> (f64, f64) {
        let s = (1.0 + t * t).sqrt();
        let p1 = self.e[0] + self.e[1] * t;
        let f = self.c[0] + t * (self.c[1] + t * self.c[2]) + s * p1;
        let df = self.c[1] + 2.0 * self.c[2] * t + t / s * p1 + s * self.e[1];
        (f, df)
    }

    /// The point `a + t perp(a)`.
    #[inline]
    fn point(&self, t: f64) -> (f64, f64) {
        (self.a.0 - t * self.a.1, self.a.1 + t * self.a.0)
    }

    /// A root of `F` in the bracket between `0` (where `F > 0` iff `pos0`) and `tb` (opposite
    /// sign), by Newton steps safeguarded by bisection (a step leaving the bracket, or not
    /// halving it, is replaced by a bisection): keeps a sign change like bisection, converges
    /// quadratically near the root. Stops when the step is below `angle_tolerance`.
    fn refine(&self, tb: f64, pos0: bool, settings: &BisectionSettings) -> f64 {
        let (mut lo, mut hi) = if tb > 0.0 { (0.0, tb) } else { (tb, 0.0) };
        // Sign of F at lo.
        let pos_lo = if tb > 0.0 { pos0 } else { !pos0 };
        let mut t = 0.5 * (lo + hi);
        let mut dt_old = hi - lo;
        for _ in 0..settings.max_bisections {
            let (f, df) = self.f_df(t);
            if f == 0.0 {
                return t;
            }
            if (f > 0.0) == pos_lo {
                lo = t;
            } else {
                hi = t;
            }
            let newton = t - f / df;
            let next = if newton > lo && newton < hi && (newton - t).abs() < 0.5 * dt_old {
                newton
            } else {
                0.5 * (lo + hi)
            };
            dt_old = (next - t).abs();
            t = next;
            if dt_old <= settings.angle_tolerance || hi - lo <= settings.angle_tolerance {
                break;
            }
        }
        t
    }
}

/// How the sweeps see the coupling between constraints: the current velocity of a group of
/// rows and the effect of an impulse change on all others. Two implementations: the dense
/// Delassus matrix of a [`ContactProblem`] (velocities of all rows kept up to date, each update
/// touches `dim` entries), and the factored rows `Yh` of a world step (the impulse response
/// `w = Yh^T lambda` in the `nv`-dimensional whitened velocity space is kept up to date, each
/// update touches only the support of the constraint; `G` itself is never formed).
trait Coupling {
    /// `u = G lambda + c` on rows `r..r + 3` of contact group `i`.
    fn velocity3(&self, i: usize, r: usize) -> [f64; 3];
    /// `u` on the single row `r` of group `i` (a limit row), or on the first row of a group.
    fn velocity1(&self, i: usize, r: usize) -> f64;
    /// The normal velocity `u[r + 2]` of contact group `i`.
    fn velocity_normal(&self, i: usize, r: usize) -> f64;
    /// The impulse of contact group `i` (rows `r..r + 3`) changed by `delta`.
    fn apply3(&mut self, i: usize, r: usize, delta: [f64; 3]);
    /// The impulse of single-row group `i` (row `r`) changed by `delta`.
    fn apply1(&mut self, i: usize, r: usize, delta: f64);
}

struct Dense<'a> {
    g: &'a [f64],
    dim: usize,
    u: &'a mut [f64],
}

impl Coupling for Dense<'_> {
    #[inline]
    fn velocity3(&self, _: usize, r: usize) -> [f64; 3] {
        [self.u[r], self.u[r + 1], self.u[r + 2]]
    }
    #[inline]
    fn velocity1(&self, _: usize, r: usize) -> f64 {
        self.u[r]
    }
    #[inline]
    fn velocity_normal(&self, _: usize, r: usize) -> f64 {
        self.u[r + 2]
    }
    #[inline]
    fn apply3(&mut self, _: usize, r: usize, delta: [f64; 3]) {
        // u += G[:, r..r+3] delta (G symmetric: use rows r..r+3).
        let (g, dim) = (self.g, self.dim);
        let (r0, r1, r2) = (
            &g[r * dim..(r + 1) * dim],
            &g[(r + 1) * dim..(r + 2) * dim],
            &g[(r + 2) * dim..(r + 3) * dim],
        );
        for (j, uj) in self.u.iter_mut().enumerate() {
            *uj += r0[j] * delta[0] + r1[j] * delta[1] + r2[j] * delta[2];
        }
    }
    #[inline]
    fn apply1(&mut self, _: usize, r: usize, delta: f64) {
        let row = &self.g[r * self.dim..(r + 1) * self.dim];
        for (uj, gj) in self.u.iter_mut().zip(row) {
            *uj += gj * delta;
        }
    }
}

struct Factored<'a> {
    rows: &'a SparseRows,
    c: &'a [f64],
    w: &'a mut [f64],
}

impl Coupling for Factored<'_> {
    #[inline]
    fn velocity3(&self, i: usize, r: usize) -> [f64; 3] {
        let y = self.rows.group_dot(i, self.w);
        [self.c[r] + y[0], self.c[r + 1] + y[1], self.c[r + 2] + y[2]]
    }
    #[inline]
    fn velocity1(&self, i: usize, r: usize) -> f64 {
        self.c[r] + self.rows.row_dot(i, 0, self.w)
    }
    #[inline]
    fn velocity_normal(&self, i: usize, r: usize) -> f64 {
        self.c[r + 2] + self.rows.row_dot(i, 2, self.w)
    }
    #[inline]
    fn apply3(&mut self, i: usize, _: usize, delta: [f64; 3]) {
        self.rows.group_add(i, delta, self.w);
    }
    #[inline]
    fn apply1(&mut self, i: usize, _: usize, delta: f64) {
        self.rows.group_add(i, [delta, 0.0, 0.0], self.w);
    }
}

impl BisectionSolver {
    /// Solves the contact problem of a world step given by its factored rows
    /// (`rows` after [`SparseRows::transform`], so that `G = Yh Yh^T`): `n_contacts` groups of
    /// three rows followed by `n_limits` single-row groups, free velocity `c` and friction
    /// coefficients `mu`. Same iteration and result as [`ContactSolver::solve`] on the dense
    /// problem, without forming `G`: each update costs the support of one constraint instead of
    /// the size of the problem.
    pub fn solve_factored(
        &mut self,
        rows: &SparseRows,
        c: &[f64],
        mu: &[f64],
        n_limits: usize,
        lambda: &mut [f64],
    ) -> Result<SolveStats, ContactError> {
        let nc = mu.len();
        let dim = CONTACT_DIM * nc + n_limits;
        if rows.rows() != dim || rows.groups_len() != nc + n_limits || c.len() != dim {
            return Err(ContactError::Dimension {
                what: "factored rows",
                expected: dim,
                got: rows.rows(),
            });
        }
        if lambda.len() != dim {
            return Err(ContactError::Dimension {
                what: "lambda",
                expected: dim,
                got: lambda.len(),
            });
        }
        self.sliding_updates = 0;
        if dim == 0 {
            return Ok(SolveStats {
                iterations: 0,
                residual: 0.0,
                converged: true,
            });
        }
        self.reserve(nc, n_limits);
        let nv = rows.nv();
        if self.w.len() < nv {
            self.w.resize(nv, 0.0);
        }
        for i in 0..nc + n_limits {
            self.blocks[i] = rows.diag_block(i);
            if i < nc {
                self.ginv[i] = inverse3(&self.blocks[i]);
            }
        }
        let w = &mut self.w[..nv];
        rows.transpose_apply(lambda, w);
        let mut coupling = Factored { rows, c, w };
        sweep(
            &mut coupling,
            &self.blocks,
            &self.ginv,
            mu,
            n_limits,
            lambda,
            &self.settings,
            &mut self.sliding_updates,
        )
    }
}

/// The Gauss-Seidel sweeps shared by the dense and factored solves (see the module doc).
#[allow(clippy::too_many_arguments)]
fn sweep(
    coupling: &mut impl Coupling,
    blocks: &[[f64; 9]],
    ginv: &[[f64; 9]],
    mu: &[f64],
    nl: usize,
    lambda: &mut [f64],
    s: &BisectionSettings,
    sliding_updates: &mut usize,
) -> Result<SolveStats, ContactError> {
    let nc = mu.len();
    // A cap of zero or below would flip or erase every normal impulse.
    if s.max_velocity_change.is_nan() || s.max_velocity_change <= 0.0 {
        return Err(ContactError::InvalidInput {
            what: "BisectionSettings::max_velocity_change".into(),
            detail: format!(
                "{} m/s: expected a positive cap (or infinity for none)",
                s.max_velocity_change
            ),
        });
    }
    let mut alpha = s.alpha_init;
    let mut residual = f64::INFINITY;
    let mut iterations = 0;
    let total = nc + nl;
    while iterations < s.max_iterations {
        let forward = iterations % 2 == 0;
        let mut max_change: f64 = 0.0;
        for k in 0..total {
            let idx = if forward { k } else { total - 1 - k };
            if idx < nc {
                let r = CONTACT_DIM * idx;
                let blk = &blocks[idx];
                let lam = [lambda[r], lambda[r + 1], lambda[r + 2]];
                // An inactive contact that keeps opening stays inactive: one row is enough to
                // tell (exactly the opening case of `solve_single`, c~ = u when lambda = 0).
                if lam == [0.0; 3] && coupling.velocity_normal(idx, r) >= 0.0 {
                    continue;
                }
                let u = coupling.velocity3(idx, r);
                let ct = [
                    u[0] - (blk[0] * lam[0] + blk[1] * lam[1] + blk[2] * lam[2]),
                    u[1] - (blk[3] * lam[0] + blk[4] * lam[1] + blk[5] * lam[2]),
                    u[2] - (blk[6] * lam[0] + blk[7] * lam[1] + blk[8] * lam[2]),
                ];
                let (mut new, mode) = solve_single(blk, &ginv[idx], &ct, mu[idx], &lam, s);
                if mode == Mode::Sliding {
                    *sliding_updates += 1;
                }
                let cap = s.max_velocity_change / blk[8];
                if new[2] > cap {
                    let k = cap / new[2];
                    new = new.map(|x| x * k);
                }
                let scale = blk[0].max(blk[4]).max(blk[8]);
                let mut delta = [0.0; 3];
                for j in 0..3 {
                    let full = new[j] - lam[j];
                    max_change = max_change.max(full.abs() * scale);
                    delta[j] = alpha * full;
                    lambda[r + j] += delta[j];
                }
                if delta != [0.0; 3] {
                    coupling.apply3(idx, r, delta);
                }
            } else {
                let r = CONTACT_DIM * nc + (idx - nc);
                let gll = blocks[idx][0];
                let ct = coupling.velocity1(idx, r) - gll * lambda[r];
                let new = (-ct / gll).max(0.0);
                let full = new - lambda[r];
                max_change = max_change.max(full.abs() * gll);
                let delta = alpha * full;
                if delta != 0.0 {
                    lambda[r] += delta;
                    coupling.apply1(idx, r, delta);
                }
            }
        }
        iterations += 1;
        residual = max_change;
        if !residual.is_finite() {
            return Err(ContactError::InvalidInput {
                what: "bisection solver".into(),
                detail: "impulses became non-finite (is G positive semi-definite and finite?)"
                    .into(),
            });
        }
        if residual <= s.tolerance {
            break;
        }
        alpha = (alpha * s.alpha_decay).max(s.alpha_min);
    }
    Ok(SolveStats {
        iterations,
        residual,
        converged: residual <= s.tolerance,
    })
}

impl ContactSolver for BisectionSolver {
    fn solve(
        &mut self,
        problem: &ContactProblem,
        lambda: &mut [f64],
    ) -> Result<SolveStats, ContactError> {
        check_lambda_len(problem, lambda)?;
        let dim = problem.dim();
        let nc = problem.num_contacts();
        let nl = problem.num_limits();
        let g = problem.g();
        self.sliding_updates = 0;
        if dim == 0 {
            return Ok(SolveStats {
                iterations: 0,
                residual: 0.0,
                converged: true,
            });
        }
        // Workspaces (fixed-length buffers: no allocation once reserved, also after a clone).
        self.reserve(nc, nl);
        for i in 0..nc {
            let blk = block3(g, dim, CONTACT_DIM * i);
            self.ginv[i] = inverse3(&blk);
            self.blocks[i] = blk;
        }
        for l in 0..nl {
            let r = CONTACT_DIM * nc + l;
            self.blocks[nc + l] = [g[r * dim + r], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        }
        let u = &mut self.u[..dim];
        problem.velocity(lambda, u);
        let mut coupling = Dense { g, dim, u };
        sweep(
            &mut coupling,
            &self.blocks,
            &self.ginv,
            problem.mu(),
            nl,
            lambda,
            &self.settings,
            &mut self.sliding_updates,
        )
    }
}

#[inline]
fn block3(g: &[f64], dim: usize, r: usize) -> [f64; 9] {
    [
        g[r * dim + r],
        g[r * dim + r + 1],
        g[r * dim + r + 2],
        g[(r + 1) * dim + r],
        g[(r + 1) * dim + r + 1],
        g[(r + 1) * dim + r + 2],
        g[(r + 2) * dim + r],
        g[(r + 2) * dim + r + 1],
        g[(r + 2) * dim + r + 2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point_mass(m: f64, c: [f64; 3], mu: f64) -> [f64; 3] {
        let g = [1.0 / m, 0.0, 0.0, 0.0, 1.0 / m, 0.0, 0.0, 0.0, 1.0 / m];
        let p = ContactProblem::from_dense(&g, &c, &[mu], 0).unwrap();
        let mut lam = [0.0; 3];
        let st = BisectionSolver::default().solve(&p, &mut lam).unwrap();
        assert!(st.converged);
        lam
    }

    #[test]
    fn point_mass_opening_sticking_sliding() {
        // Moving away: no impulse.
        assert_eq!(point_mass(2.0, [1.0, 0.0, 0.5], 0.5), [0.0; 3]);
        // Inside the cone: stops completely.
        let l = point_mass(2.0, [0.3, -0.1, -1.0], 0.5);
        for (a, b) in l.iter().zip([-0.6, 0.2, 2.0]) {
            assert!((a - b).abs() < 1e-12, "{l:?}");
        }
        // Outside the cone: normal stops, friction opposes the slip at mu lambda_n.
        let l = point_mass(2.0, [3.0, 4.0, -1.0], 0.5);
        let expect = [-0.5 * 2.0 * 0.6, -0.5 * 2.0 * 0.8, 2.0];
        for (a, b) in l.iter().zip(expect) {
            assert!((a - b).abs() < 1e-9, "{l:?}");
        }
    }

    /// A contact from a random box drop (world_box proptest): warm-started from the previous
    /// sliding impulse, whose direction lies next to the unstable root of the angle equation
    /// (slip parallel to friction). The solver must pass it and return the maximal-dissipation
    /// solution, the same as from a cold start.
    #[test]
    fn warm_start_next_to_the_unstable_root_still_maximises_dissipation() {
        let g = [
            3.407877684814797,
            -1.0238071583134682,
            -0.4971637346892408,
            -1.0238071583134682,
            2.7488443162331686,
            -1.1732615171358034,
            -0.4971637346892408,
            -1.1732615171358034,
            1.843277998951736,
        ];
        let c = [
            0.01834316721600482,
            0.030908602073506763,
            -0.03273641964289992,
        ];
        let mu = 1.1177828911083223;
        let warm = [0.6113954519582055, 1.1064539407021556, 1.843063409770098];
        let ginv = inverse3(&g);
        let s = BisectionSettings::default();
        for prev in [warm, [0.0; 3]] {
            let (l, mode) = solve_single(&g, &ginv, &c, mu, &prev, &s);
            assert_eq!(mode, Mode::Sliding);
            let u: Vec<f64> = (0..3)
                .map(|i| c[i] + (0..3).map(|j| g[i * 3 + j] * l[j]).sum::<f64>())
                .collect();
            let (lt, ut) = (l[0].hypot(l[1]), u[0].hypot(u[1]));
            assert!(u[2].abs() < 1e-15, "{u:?}");
            assert!((lt - mu * l[2]).abs() < 1e-15, "{l:?}");
            // Friction opposes the slip: lambda_t / |lambda_t| = -u_t / |u_t|.
            assert!((l[0] / lt + u[0] / ut).abs() < 1e-9, "{l:?} {u:?}");
            assert!((l[1] / lt + u[1] / ut).abs() < 1e-9, "{l:?} {u:?}");
            let p = ContactProblem::from_dense(&g, &c, &[mu], 0).unwrap();
            let mut uu = [0.0; 3];
            assert!(crate::evaluate(&p, &l, &mut uu).worst() < 1e-12);
        }
    }

    /// Strong normal-tangential coupling (random problem of the solver tests): only an arc of
    /// directions has a boundary impulse (`g_n + mu b . d > 0`), and the stable root lies next
    /// to the end of that arc, so a long first step leaves it. The search must approach the end
    /// and find the root (the constructed solution).
    #[test]
    fn sliding_root_next_to_the_end_of_the_admissible_arc() {
        let g = [
            3.898326721473402,
            2.872228776375407,
            3.352255569483173,
            2.872228776375407,
            3.274516086989051,
            3.199526924757586,
            3.352255569483173,
            3.199526924757586,
            4.823731815041666,
        ];
        let c = [1.128298530301834, 2.353341354688722, -0.8082003005999479];
        let truth = [-0.26205422411016255, -1.839793222727095, 1.5699755449435757];
        let mu = 1.1836888776728964;
        let ginv = inverse3(&g);
        let (l, mode) = solve_single(&g, &ginv, &c, mu, &[0.0; 3], &BisectionSettings::default());
        assert_eq!(mode, Mode::Sliding);
        for (a, b) in l.iter().zip(truth) {
            assert!((a - b).abs() < 1e-9, "{l:?} vs {truth:?}");
        }
    }

    #[test]
    fn inverse3_inverts() {
        let m = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let i = inverse3(&m);
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..3).map(|k| m[r * 3 + k] * i[k * 3 + c]).sum();
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}

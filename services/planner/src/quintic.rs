//! Quintic polynomials: the paper's eqs. 12–14, the choice of velocities and accelerations at
//! interior nodes, and exact extremes of a segment.
//!
//! A segment of duration `T` is `θ(τ) = a0 + a1 τ + … + a5 τ⁵`, `τ ∈ [0, T]` (eq. 12), fixed by
//! position, velocity and acceleration at both ends (eq. 13). [`coefficients`] is eq. 14 — with
//! the sign of `a4` corrected: the paper prints `a4 = [30θf − 30θ0 + (14θ̇f + 16θ̇0)T − (3θ̈0 −
//! 2θ̈f)T²] / (2T⁴)`, which does not satisfy its own eq. 13 (a rest-to-rest segment would end at
//! `θ0 + 2(θf − θ0)` with it); the position and acceleration terms have the opposite sign.
//!
//! Because every segment matches the shared position, velocity and acceleration at a node,
//! q, q̇ and q̈ are continuous at interior nodes whatever values are chosen there. The choice
//! decides how smooth and how fast the path is ([`InteriorRule`]):
//! - [`InteriorRule::MinimumJerk`] (default): the interior velocities and accelerations that
//!   minimise `Σ ∫ jerk² dt` over the whole path, given the node positions, the durations and
//!   rest at both ends. The optimum is the quintic spline with continuous jerk and snap (C⁴)
//!   at interior nodes. It is one linear solve per joint, all joints sharing one Cholesky
//!   factor (the matrix depends only on the durations).
//! - [`InteriorRule::Heuristic`]: the via-point rule of `notes/controller.md`: velocity 0 where
//!   the neighbouring segment slopes change sign (or one is zero), their mean otherwise; the
//!   acceleration by the same rule applied to the velocity slopes.
//! - [`InteriorRule::Monotone`]: velocity 0 where the slopes change sign (or one is zero),
//!   their harmonic mean otherwise (as in monotone cubic interpolation); acceleration 0. Each
//!   segment is then monotone, so the path never leaves the range of its nodes: a quintic
//!   with zero end accelerations is monotone whenever both end velocities lie between 0 and
//!   twice the segment's slope, and a harmonic mean is at most twice the smaller slope. The
//!   planner falls back to it, per joint, when the chosen rule would overshoot a position
//!   limit (the paper's Table 2 needs it on joint 3, which dwells 1.2° below its 45° limit).
//!
//! Both rules are equivariant under a uniform time scaling (all durations × s gives velocities
//! ÷ s and accelerations ÷ s²), which the planner uses to guarantee that stretching ends.

use nalgebra::{DMatrix, DVector};

/// Number of coefficients of one quintic, `a0..a5`.
pub const N_COEFFS: usize = 6;

/// One quintic's coefficients: `c[k]` multiplies `τᵏ` (rad/sᵏ).
pub type Coeffs = [f64; N_COEFFS];

/// Position, velocity and acceleration at a node (rad, rad/s, rad/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeState {
    /// Position, rad.
    pub q: f64,
    /// Velocity, rad/s.
    pub v: f64,
    /// Acceleration, rad/s².
    pub a: f64,
}

/// How the planner chooses velocity and acceleration at interior nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteriorRule {
    /// Minimise the integrated squared jerk of the whole path (a C⁴ quintic spline).
    #[default]
    MinimumJerk,
    /// Zero where the neighbouring slopes change sign, their mean otherwise.
    Heuristic,
    /// Zero at sign changes, harmonic mean otherwise, zero acceleration: never overshoots.
    Monotone,
}

impl InteriorRule {
    /// The name used in task files and reports.
    pub fn name(self) -> &'static str {
        match self {
            InteriorRule::MinimumJerk => "minimum-jerk",
            InteriorRule::Heuristic => "heuristic",
            InteriorRule::Monotone => "monotone",
        }
    }
}

/// Eq. 14 (sign of `a4` corrected, see the module doc): the quintic of duration `t` (s) from
/// `start` to `end`.
pub fn coefficients(start: NodeState, end: NodeState, t: f64) -> Coeffs {
    let (q0, v0, a0) = (start.q, start.v, start.a);
    let (qf, vf, af) = (end.q, end.v, end.a);
    let t2 = t * t;
    let t3 = t2 * t;
    let h = qf - q0;
    [
        q0,
        v0,
        a0 / 2.0,
        (20.0 * h - (8.0 * vf + 12.0 * v0) * t - (3.0 * a0 - af) * t2) / (2.0 * t3),
        (-30.0 * h + (14.0 * vf + 16.0 * v0) * t + (3.0 * a0 - 2.0 * af) * t2) / (2.0 * t3 * t),
        (12.0 * h - 6.0 * (vf + v0) * t - (a0 - af) * t2) / (2.0 * t3 * t2),
    ]
}

/// Evaluates a polynomial of any degree (`c[k]` multiplies `xᵏ`) by Horner's scheme.
pub fn eval(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * x + ck)
}

/// The derivative's coefficients (one fewer) written into `out`; returns how many.
fn derivative(c: &[f64], out: &mut [f64; N_COEFFS]) -> usize {
    let n = c.len().saturating_sub(1);
    for k in 0..n {
        out[k] = c[k + 1] * (k + 1) as f64;
    }
    n
}

/// Real roots of the polynomial `c` (degree ≤ 5) strictly inside `(lo, hi)`, ascending,
/// written into `out`; returns how many. Exact up to bisection round-off: the roots of the
/// derivative split the interval into monotone pieces, each holding at most one root.
pub fn roots_in(c: &[f64], lo: f64, hi: f64, out: &mut [f64; N_COEFFS]) -> usize {
    let mut deg = c.len();
    while deg > 0 && c[deg - 1] == 0.0 {
        deg -= 1;
    }
    if deg <= 1 {
        return 0; // a constant: no isolated root
    }
    let c = &c[..deg];
    if deg == 2 {
        let x = -c[0] / c[1];
        if x > lo && x < hi {
            out[0] = x;
            return 1;
        }
        return 0;
    }
    let mut d = [0.0; N_COEFFS];
    let nd = derivative(c, &mut d);
    let mut crit = [0.0; N_COEFFS];
    let ncrit = roots_in(&d[..nd], lo, hi, &mut crit);
    let mut n = 0;
    let mut a = lo;
    for (i, &b) in crit[..ncrit].iter().chain(std::iter::once(&hi)).enumerate() {
        let (fa, fb) = (eval(c, a), eval(c, b));
        if fb == 0.0 && i < ncrit {
            if n == 0 || out[n - 1] != b {
                out[n] = b;
                n += 1;
            }
        } else if fa * fb < 0.0 {
            // Newton's method kept inside the bracket (bisection when a step leaves it or
            // converges too slowly): a handful of evaluations per root.
            let (mut lo_x, mut hi_x) = if fa < 0.0 { (a, b) } else { (b, a) };
            let mut x = 0.5 * (a + b);
            let mut last_dx = (b - a).abs();
            let mut dx = last_dx;
            for _ in 0..100 {
                let f = eval(c, x);
                if f == 0.0 {
                    break;
                }
                if f < 0.0 {
                    lo_x = x;
                } else {
                    hi_x = x;
                }
                let df = eval(&d[..nd], x);
                let newton = x - f / df;
                let inside = (newton - lo_x) * (newton - hi_x) < 0.0;
                if df != 0.0 && inside && (2.0 * f / df).abs() <= last_dx.abs() {
                    last_dx = dx;
                    dx = f / df;
                    x = newton;
                } else {
                    last_dx = dx;
                    dx = 0.5 * (hi_x - lo_x);
                    x = lo_x + dx;
                }
                if dx.abs() <= 4.0 * f64::EPSILON * (1.0 + x.abs()) {
                    break;
                }
            }
            out[n] = x;
            n += 1;
        }
        a = b;
    }
    n
}

/// Extremes of one segment's quintic over `[0, t]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentExtremes {
    /// Lowest position, rad.
    pub q_min: f64,
    /// Highest position, rad.
    pub q_max: f64,
    /// Largest |velocity|, rad/s.
    pub qd_peak: f64,
    /// Largest |acceleration|, rad/s².
    pub qdd_peak: f64,
}

/// The exact extremes of position, |velocity| and |acceleration| of `c` over `[0, t]`: each
/// is taken at an end or at a root of the next derivative.
pub fn extremes(c: &Coeffs, t: f64) -> SegmentExtremes {
    let mut v = [0.0; N_COEFFS];
    let nv = derivative(c, &mut v);
    let mut a = [0.0; N_COEFFS];
    let na = derivative(&v[..nv], &mut a);
    let mut j = [0.0; N_COEFFS];
    let nj = derivative(&a[..na], &mut j);
    let mut roots = [0.0; N_COEFFS];

    let (q0, q1) = (eval(c, 0.0), eval(c, t));
    let mut ex = SegmentExtremes {
        q_min: q0.min(q1),
        q_max: q0.max(q1),
        qd_peak: eval(&v[..nv], 0.0).abs().max(eval(&v[..nv], t).abs()),
        qdd_peak: eval(&a[..na], 0.0).abs().max(eval(&a[..na], t).abs()),
    };
    let nr = roots_in(&v[..nv], 0.0, t, &mut roots);
    for &r in &roots[..nr] {
        let q = eval(c, r);
        ex.q_min = ex.q_min.min(q);
        ex.q_max = ex.q_max.max(q);
    }
    let nr = roots_in(&a[..na], 0.0, t, &mut roots);
    for &r in &roots[..nr] {
        ex.qd_peak = ex.qd_peak.max(eval(&v[..nv], r).abs());
    }
    let nr = roots_in(&j[..nj], 0.0, t, &mut roots);
    for &r in &roots[..nr] {
        ex.qdd_peak = ex.qdd_peak.max(eval(&a[..na], r).abs());
    }
    ex
}

/// Chooses the velocity and acceleration at every node of one joint's path: rest at the first
/// and last node, `rule` at interior ones. `q`: node positions (rad, at least 2); `durations`:
/// one per segment (s, `q.len() − 1`, all > 0).
pub fn node_states(q: &[f64], durations: &[f64], rule: InteriorRule) -> Vec<NodeState> {
    NodeSolver::new(durations, rule).solve(q)
}

/// Interior-node solver for a fixed set of durations, reused across joints (the minimum-jerk
/// matrix depends only on the durations, so it is factored once).
#[derive(Debug, Clone)]
pub struct NodeSolver {
    durations: Vec<f64>,
    rule: InteriorRule,
    /// Cholesky factor of the minimum-jerk Hessian over the interior (v, a) unknowns.
    factor: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    /// `Q_k` of each segment (jerk energy of its boundary vector), for the right-hand side.
    q_forms: Vec<[[f64; 6]; 6]>,
}

/// `c = A b` for (a3, a4, a5) from the boundary vector `b = (q0, v0, a0, q1, v1, a1)` (eq. 14).
fn high_coeff_map(t: f64) -> [[f64; 6]; 3] {
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    let t5 = t4 * t;
    [
        [
            -20.0 / (2.0 * t3),
            -12.0 / (2.0 * t2),
            -3.0 / (2.0 * t),
            20.0 / (2.0 * t3),
            -8.0 / (2.0 * t2),
            1.0 / (2.0 * t),
        ],
        [
            30.0 / (2.0 * t4),
            16.0 / (2.0 * t3),
            3.0 / (2.0 * t2),
            -30.0 / (2.0 * t4),
            14.0 / (2.0 * t3),
            -2.0 / (2.0 * t2),
        ],
        [
            -12.0 / (2.0 * t5),
            -6.0 / (2.0 * t4),
            -1.0 / (2.0 * t3),
            12.0 / (2.0 * t5),
            -6.0 / (2.0 * t4),
            1.0 / (2.0 * t3),
        ],
    ]
}

/// The jerk energy `∫₀ᵀ θ'''² dτ = bᵀ Q b` of a segment as a 6×6 form in its boundary vector.
fn jerk_form(t: f64) -> [[f64; 6]; 6] {
    // jerk = 6 a3 + 24 a4 τ + 60 a5 τ²; G = ∫ φ φᵀ with φ = (6, 24τ, 60τ²).
    let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
    let g = [
        [36.0 * t, 72.0 * t2, 120.0 * t3],
        [72.0 * t2, 192.0 * t3, 360.0 * t4],
        [120.0 * t3, 360.0 * t4, 720.0 * t5],
    ];
    let a = high_coeff_map(t);
    let mut q = [[0.0; 6]; 6];
    for (i, qi) in q.iter_mut().enumerate() {
        for (j, qij) in qi.iter_mut().enumerate() {
            let mut s = 0.0;
            for r in 0..3 {
                for c in 0..3 {
                    s += a[r][i] * g[r][c] * a[c][j];
                }
            }
            *qij = s;
        }
    }
    q
}

impl NodeSolver {
    /// Prepares the solver for these segment durations (s, all > 0).
    pub fn new(durations: &[f64], rule: InteriorRule) -> Self {
        let n_seg = durations.len();
        let n_unknown = 2 * n_seg.saturating_sub(1);
        let mut solver = NodeSolver {
            durations: durations.to_vec(),
            rule,
            factor: None,
            q_forms: Vec::new(),
        };
        if rule == InteriorRule::MinimumJerk && n_unknown > 0 {
            solver.q_forms = durations.iter().map(|&t| jerk_form(t)).collect();
            let mut h = DMatrix::<f64>::zeros(n_unknown, n_unknown);
            for (k, qk) in solver.q_forms.iter().enumerate() {
                // Boundary slots 1,2 are (v_k, a_k); 4,5 are (v_{k+1}, a_{k+1}).
                for (si, ui) in slot_unknowns(k, n_seg) {
                    for (sj, uj) in slot_unknowns(k, n_seg) {
                        h[(ui, uj)] += qk[si][sj];
                    }
                }
            }
            solver.factor = h.cholesky();
        }
        solver
    }

    /// Node states for one joint's node positions `q` (rad, `durations.len() + 1` values).
    pub fn solve(&self, q: &[f64]) -> Vec<NodeState> {
        let n_nodes = q.len();
        assert_eq!(
            n_nodes,
            self.durations.len() + 1,
            "one duration per segment"
        );
        let mut out: Vec<NodeState> = q.iter().map(|&q| NodeState { q, v: 0.0, a: 0.0 }).collect();
        if n_nodes <= 2 {
            return out;
        }
        match (self.rule, &self.factor) {
            (InteriorRule::MinimumJerk, Some(factor)) => {
                let n_seg = self.durations.len();
                let mut g = DVector::<f64>::zeros(2 * (n_seg - 1));
                for (k, qk) in self.q_forms.iter().enumerate() {
                    // Known slots: 0 (q_k) and 3 (q_{k+1}); end v, a are zero.
                    for (si, ui) in slot_unknowns(k, n_seg) {
                        g[ui] -= qk[si][0] * q[k] + qk[si][3] * q[k + 1];
                    }
                }
                let x = factor.solve(&g);
                for i in 1..n_nodes - 1 {
                    out[i].v = x[2 * (i - 1)];
                    out[i].a = x[2 * (i - 1) + 1];
                }
            }
            (InteriorRule::Monotone, _) => {
                let t = &self.durations;
                for i in 1..n_nodes - 1 {
                    let (l, r) = ((q[i] - q[i - 1]) / t[i - 1], (q[i + 1] - q[i]) / t[i]);
                    out[i].v = if l * r > 0.0 {
                        2.0 * l * r / (l + r)
                    } else {
                        0.0
                    };
                }
            }
            _ => {
                let t = &self.durations;
                let slope: Vec<f64> = (0..n_nodes - 1).map(|k| (q[k + 1] - q[k]) / t[k]).collect();
                for i in 1..n_nodes - 1 {
                    out[i].v = via_rule(slope[i - 1], slope[i]);
                }
                let vs: Vec<f64> = (0..n_nodes - 1)
                    .map(|k| (out[k + 1].v - out[k].v) / t[k])
                    .collect();
                for i in 1..n_nodes - 1 {
                    out[i].a = via_rule(vs[i - 1], vs[i]);
                }
            }
        }
        out
    }
}

/// 0 when the slopes differ in sign or one is 0, their mean otherwise.
fn via_rule(left: f64, right: f64) -> f64 {
    if left * right > 0.0 {
        0.5 * (left + right)
    } else {
        0.0
    }
}

/// The boundary slots of segment `k` that are unknowns, with their unknown index: slots 1, 2
/// (start v, a) unless the start is node 0, slots 4, 5 unless the end is the last node.
fn slot_unknowns(k: usize, n_seg: usize) -> impl Iterator<Item = (usize, usize)> + Clone {
    let start = (k > 0).then(|| [(1, 2 * (k - 1)), (2, 2 * (k - 1) + 1)]);
    let end = (k + 1 < n_seg).then(|| [(4, 2 * k), (5, 2 * k + 1)]);
    start.into_iter().flatten().chain(end.into_iter().flatten())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq14_meets_all_six_boundary_conditions() {
        let s = NodeState {
            q: 0.3,
            v: -0.7,
            a: 2.0,
        };
        let e = NodeState {
            q: -1.1,
            v: 0.4,
            a: -3.0,
        };
        let t = 1.7;
        let c = coefficients(s, e, t);
        let mut d = [0.0; N_COEFFS];
        let nd = derivative(&c, &mut d);
        let mut dd = [0.0; N_COEFFS];
        let ndd = derivative(&d[..nd], &mut dd);
        for (got, want) in [
            (eval(&c, 0.0), s.q),
            (eval(&d[..nd], 0.0), s.v),
            (eval(&dd[..ndd], 0.0), s.a),
            (eval(&c, t), e.q),
            (eval(&d[..nd], t), e.v),
            (eval(&dd[..ndd], t), e.a),
        ] {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn roots_of_a_product_of_known_factors_are_found() {
        // (x − 0.2)(x − 0.5)(x − 0.9) = x³ − 1.6x² + 0.73x − 0.09
        let c = [-0.09, 0.73, -1.6, 1.0];
        let mut r = [0.0; N_COEFFS];
        let n = roots_in(&c, 0.0, 1.0, &mut r);
        assert_eq!(n, 3);
        for (got, want) in r[..n].iter().zip([0.2, 0.5, 0.9]) {
            assert!((got - want).abs() < 1e-12);
        }
    }

    #[test]
    fn rest_to_rest_peaks_match_the_closed_form() {
        let c = coefficients(
            NodeState::default(),
            NodeState {
                q: 1.0,
                v: 0.0,
                a: 0.0,
            },
            2.0,
        );
        let ex = extremes(&c, 2.0);
        assert!((ex.qd_peak - 15.0 / 8.0 / 2.0).abs() < 1e-12);
        assert!((ex.qdd_peak - 10.0 / 3f64.sqrt() / 4.0).abs() < 1e-12);
        assert_eq!((ex.q_min, ex.q_max), (0.0, 1.0));
    }

    #[test]
    fn minimum_jerk_values_make_jerk_continuous() {
        let q = [0.0, 1.0, 0.5, 2.0, 2.0];
        let t = [1.0, 0.7, 1.3, 0.9];
        let nodes = node_states(&q, &t, InteriorRule::MinimumJerk);
        let segs: Vec<Coeffs> = (0..4)
            .map(|k| coefficients(nodes[k], nodes[k + 1], t[k]))
            .collect();
        for k in 0..3 {
            let jerk_end =
                6.0 * segs[k][3] + 24.0 * segs[k][4] * t[k] + 60.0 * segs[k][5] * t[k] * t[k];
            let jerk_start = 6.0 * segs[k + 1][3];
            assert!((jerk_end - jerk_start).abs() < 1e-8, "node {}", k + 2);
            let snap_end = 24.0 * segs[k][4] + 120.0 * segs[k][5] * t[k];
            let snap_start = 24.0 * segs[k + 1][4];
            assert!((snap_end - snap_start).abs() < 1e-8, "node {}", k + 2);
        }
    }

    #[test]
    fn monotone_rule_never_leaves_the_node_range() {
        let q = [0.0, 0.9, 1.0, 1.0, -0.5, -0.45];
        let t = [1.0, 1.0, 0.3, 2.0, 0.5];
        let nodes = node_states(&q, &t, InteriorRule::Monotone);
        for k in 0..5 {
            let ex = extremes(&coefficients(nodes[k], nodes[k + 1], t[k]), t[k]);
            let (lo, hi) = (q[k].min(q[k + 1]), q[k].max(q[k + 1]));
            assert!(
                ex.q_min >= lo - 1e-12 && ex.q_max <= hi + 1e-12,
                "segment {}",
                k + 1
            );
        }
    }

    #[test]
    fn heuristic_stops_where_the_path_turns_back() {
        let nodes = node_states(&[0.0, 1.0, 0.0], &[1.0, 1.0], InteriorRule::Heuristic);
        assert_eq!(nodes[1].v, 0.0);
        let nodes = node_states(&[0.0, 1.0, 3.0], &[1.0, 1.0], InteriorRule::Heuristic);
        assert_eq!(nodes[1].v, 1.5);
    }
}

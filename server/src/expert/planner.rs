//! The synthetic drivers' path planner: the smoothest lateral path y(x)
//! through a course's free corridor (`expert::corridor`) that the tyres can
//! hold at the speed being driven, found as a convex QP solved by clarabel.
//!
//! Variables: y at the corridor's stations (spacing h = 0.5 m). Objective
//! (discretised integrals over x):
//!
//! * ∫ y''² — curvature, the driver's effort: Σ (Δ²y)²/h³;
//! * L² ∫ y'''² — curvature rate (steering rate), with the driver's
//!   smoothing length L: Σ (Δ³y)²·L²/h⁵;
//! * w_c ∫ (y − c)² where both sides of the corridor are bounded by cones,
//!   c the corridor's centre there: keeps clear where there is room.
//!
//! Constraints: y and y' at the first station (where the car, or the plan
//! it had, is); every corridor bound, `y_k + lever·y'_k ≥ lo` or `≤ hi` with
//! y'_k the central difference; and the curvature bound
//! |Δ²y_k| ≤ κ_max·h², κ_max = min(a_max / v², κ_steer), a_max a fraction of
//! μ·g. All are linear, so the problem is a QP; clarabel is deterministic,
//! so the same request gives the same path.
//!
//! [`diagnose`] says why a corridor admits no path: where it is narrower
//! than the car, or (an LP over the same constraints) the least peak
//! curvature any path through it needs and where.
//!
//! Pure computation: no I/O, no randomness. Must not know about the human
//! layers that track the path (`expert::driver`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};

use super::corridor::{Bound, Corridor, STATION_SPACING_M, Source};
use super::path::SampledPath;

/// Largest share of μ·g the planner lets a path ask of the tyres: the rest
/// is the tracking's headroom (the human layers overshoot a little).
pub const LATERAL_ACCEL_SHARE: f64 = 0.8;

/// Iterations the solver may take (a path converges in a few dozen).
const MAX_ITERATIONS: u32 = 100;

/// A stalled solution within this of every constraint is accepted, m.
const FEASIBILITY_TOL_M: f64 = 1e-6;

/// What the solver is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Smoothing length L of the curvature-rate term, m.
    pub smoothing_m: f64,
    /// Weight of the pull towards the corridor's centre, 1/m⁴.
    pub centre: f64,
}

/// A request to the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// Lateral position at the corridor's first station, m.
    pub y_start_m: f64,
    /// Slope dy/dx there.
    pub slope_start: f64,
    /// Largest curvature the path may have, 1/m.
    pub curvature_max_per_m: f64,
    /// Objective weights.
    pub weights: Weights,
}

/// Why there is no path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The solver found the constraints contradictory.
    #[error("no path through the corridor within the curvature bound")]
    Infeasible,
    /// The solver failed for another reason (status in words).
    #[error("the path solver stopped without a solution ({0})")]
    Solver(String),
    /// The corridor has fewer than four stations.
    #[error("the corridor is too short to plan in")]
    TooShort,
}

/// Triplets of a sparse matrix.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, row: usize, col: usize, val: f64) {
        self.rows.push(row);
        self.cols.push(col);
        self.vals.push(val);
    }
}

/// The linear form of the slope at station k: (index, coefficient) pairs.
fn slope_terms(k: usize, n: usize) -> [(usize, f64); 2] {
    let h = STATION_SPACING_M;
    if k == 0 {
        [(0, -1.0 / h), (1, 1.0 / h)]
    } else if k + 1 >= n {
        [(n - 2, -1.0 / h), (n - 1, 1.0 / h)]
    } else {
        [(k - 1, -0.5 / h), (k + 1, 0.5 / h)]
    }
}

/// Inequality rows `a·y ≤ b`: the corridor's bounds, then the curvature
/// bound.
struct Rows {
    a: Triplets,
    b: Vec<f64>,
}

impl Rows {
    fn corridor(corridor: &Corridor) -> Self {
        let n = corridor.stations.len();
        let mut rows = Self {
            a: Triplets::default(),
            b: Vec::new(),
        };
        for (k, st) in corridor.stations.iter().enumerate() {
            for (bounds, sign) in [(&st.lower, -1.0), (&st.upper, 1.0)] {
                for b in prune(bounds, sign < 0.0) {
                    let r = rows.b.len();
                    rows.a.push(r, k, sign);
                    for (j, c) in slope_terms(k, n) {
                        rows.a.push(r, j, sign * b.lever_m * c);
                    }
                    rows.b.push(sign * b.y_m);
                }
            }
        }
        rows
    }

    /// |Δ²y_k| ≤ limit (+ t if `t_col`), k = 1..n−2.
    fn curvature(&mut self, n: usize, limit: f64, t_col: Option<usize>) {
        for k in 1..n.saturating_sub(1) {
            for sign in [1.0, -1.0] {
                let r = self.b.len();
                self.a.push(r, k - 1, sign);
                self.a.push(r, k, -2.0 * sign);
                self.a.push(r, k + 1, sign);
                if let Some(t) = t_col {
                    self.a.push(r, t, -1.0);
                }
                self.b.push(limit);
            }
        }
    }
}

/// The bounds worth a row: per lever, the tightest (several cones of a row
/// share levers at the car's ends).
fn prune(bounds: &[Bound], lower: bool) -> Vec<Bound> {
    let mut out: Vec<Bound> = Vec::with_capacity(bounds.len());
    for b in bounds {
        match out
            .iter_mut()
            .find(|o| (o.lever_m - b.lever_m).abs() < 1e-9)
        {
            Some(o) => {
                let tighter = if lower { b.y_m > o.y_m } else { b.y_m < o.y_m };
                if tighter {
                    *o = *b;
                }
            }
            None => out.push(*b),
        }
    }
    out
}

/// Runs clarabel on `min ½xᵀPx + qᵀx, A_eq x = b_eq, A x ≤ b`.
fn solve(
    n: usize,
    p: Triplets,
    q: &[f64],
    eq: &[(Vec<(usize, f64)>, f64)],
    rows: Rows,
) -> Result<Vec<f64>, PlanError> {
    let mut a = Triplets::default();
    let mut b = Vec::with_capacity(eq.len() + rows.b.len());
    for (r, (terms, rhs)) in eq.iter().enumerate() {
        for &(j, c) in terms {
            a.push(r, j, c);
        }
        b.push(*rhs);
    }
    let offset = eq.len();
    for ((r, c), v) in rows.a.rows.iter().zip(&rows.a.cols).zip(&rows.a.vals) {
        a.push(r + offset, *c, *v);
    }
    b.extend_from_slice(&rows.b);
    let m = b.len();
    let p = CscMatrix::new_from_triplets(n, n, p.rows, p.cols, p.vals);
    let a = CscMatrix::new_from_triplets(m, n, a.rows, a.cols, a.vals);
    let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(eq.len()), NonnegativeConeT(rows.b.len())];
    let settings = DefaultSettings {
        verbose: false,
        max_iter: MAX_ITERATIONS,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, q, &a, &b, &cones, settings)
        .map_err(|e| PlanError::Solver(e.to_string()))?;
    solver.solve();
    let x = solver.solution.x.clone();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(x),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(PlanError::Infeasible)
        }
        // A stalled interior point is still a path if it keeps every
        // constraint (a trivial problem, such as a straight road, can
        // stall on its degenerate optimum).
        _ if violation(&a, &b, eq.len(), &x) <= FEASIBILITY_TOL_M => Ok(x),
        other => Err(PlanError::Solver(format!("{other:?}"))),
    }
}

/// Largest violation of `A x = b` (first `n_eq` rows) and `A x ≤ b`.
fn violation(a: &CscMatrix<f64>, b: &[f64], n_eq: usize, x: &[f64]) -> f64 {
    let mut ax = vec![0.0; b.len()];
    for (col, &xj) in x.iter().enumerate().take(a.n) {
        for idx in a.colptr[col]..a.colptr[col + 1] {
            ax[a.rowval[idx]] += a.nzval[idx] * xj;
        }
    }
    ax.iter()
        .zip(b)
        .enumerate()
        .map(|(r, (l, rhs))| {
            if r < n_eq {
                (l - rhs).abs()
            } else {
                (l - rhs).max(0.0)
            }
        })
        .fold(0.0, f64::max)
}

/// The start conditions as equality rows.
fn start_rows(request: &Request) -> Vec<(Vec<(usize, f64)>, f64)> {
    let h = STATION_SPACING_M;
    vec![
        (vec![(0, 1.0)], request.y_start_m),
        (vec![(0, -1.0), (1, 1.0)], h * request.slope_start),
    ]
}

/// The smoothest path through `corridor` for `request`.
pub fn plan(corridor: &Corridor, request: &Request) -> Result<SampledPath, PlanError> {
    let n = corridor.stations.len();
    if n < 4 {
        return Err(PlanError::TooShort);
    }
    let h = STATION_SPACING_M;
    let mut p = Triplets::default();
    // ½xᵀPx = Σ w (aᵀx)²  ⇒  P += 2w·aaᵀ (upper triangle only).
    let mut add = |terms: &[(usize, f64)], w: f64| {
        for &(i, ci) in terms {
            for &(j, cj) in terms {
                if i <= j {
                    p.push(i, j, 2.0 * w * ci * cj);
                }
            }
        }
    };
    // The objective times h³ (the same minimiser; entries near 1 keep the
    // interior point well conditioned).
    let w2 = 1.0;
    let l = request.weights.smoothing_m;
    let w3 = l * l / (h * h);
    for k in 1..n - 1 {
        add(&[(k - 1, 1.0), (k, -2.0), (k + 1, 1.0)], w2);
    }
    for k in 1..n - 2 {
        add(&[(k - 1, -1.0), (k, 3.0), (k + 1, -3.0), (k + 2, 1.0)], w3);
    }
    let mut q = vec![0.0; n];
    let wc = request.weights.centre * h.powi(4);
    for (k, st) in corridor.stations.iter().enumerate() {
        let (lo, hi) = st.limits(0.0);
        let (bl, bh) = st.binding(0.0);
        let coned = |b: Option<&Bound>| {
            b.is_some_and(|b| !matches!(b.source, Source::RoadLeft | Source::RoadRight))
        };
        if wc > 0.0 && coned(bl) && coned(bh) && lo <= hi {
            add(&[(k, 1.0)], wc);
            q[k] -= 2.0 * wc * 0.5 * (lo + hi);
        }
    }
    let mut rows = Rows::corridor(corridor);
    rows.curvature(n, request.curvature_max_per_m * h * h, None);
    let y = solve(n, p, &q, &start_rows(request), rows)?;
    Ok(SampledPath::new(corridor.stations[0].x_m, h, y))
}

/// Why a corridor admits no path, in numbers.
#[derive(Debug, Clone, PartialEq)]
pub enum Diagnosis {
    /// At `x_m` the corridor is narrower than the car (even straight):
    /// the lower limit (from `lower`) is above the upper one (from `upper`).
    NoRoom {
        /// Where, m.
        x_m: f64,
        /// How much room is missing, m.
        short_m: f64,
        /// The obstacle on the right.
        lower: Option<Source>,
        /// The obstacle on the left.
        upper: Option<Source>,
    },
    /// Every path through it needs at least this curvature somewhere,
    /// first at `x_m` (1/m).
    Curvature {
        /// Least peak curvature, 1/m.
        needed_per_m: f64,
        /// Where a least-curvature path first needs it, m.
        x_m: f64,
    },
    /// The solver failed on the diagnosis too.
    Unknown(String),
}

/// Why `corridor` admits no path from the start in `request`.
pub fn diagnose(corridor: &Corridor, request: &Request) -> Diagnosis {
    for st in &corridor.stations {
        let (lo, hi) = st.limits(0.0);
        if lo > hi {
            let (bl, bh) = st.binding(0.0);
            return Diagnosis::NoRoom {
                x_m: st.x_m,
                short_m: lo - hi,
                lower: bl.map(|b| b.source),
                upper: bh.map(|b| b.source),
            };
        }
    }
    match least_peak_curvature(corridor, request) {
        Ok((kappa, x_m)) => Diagnosis::Curvature {
            needed_per_m: kappa,
            x_m,
        },
        Err(e) => Diagnosis::Unknown(e.to_string()),
    }
}

/// The least peak curvature of any path through `corridor` from the start
/// of `request`, and where a path achieving it first reaches it: the LP
/// min t subject to the corridor and |Δ²y| ≤ t·h².
pub fn least_peak_curvature(
    corridor: &Corridor,
    request: &Request,
) -> Result<(f64, f64), PlanError> {
    let n = corridor.stations.len();
    if n < 4 {
        return Err(PlanError::TooShort);
    }
    let h = STATION_SPACING_M;
    let t = n;
    let mut q = vec![0.0; n + 1];
    q[t] = 1.0 / (h * h);
    // A whisper of curvature cost keeps the LP's solution unique.
    let mut p = Triplets::default();
    for k in 1..n - 1 {
        let terms = [(k - 1, 1.0), (k, -2.0), (k + 1, 1.0)];
        for &(i, ci) in &terms {
            for &(j, cj) in &terms {
                if i <= j {
                    p.push(i, j, 1e-6 * ci * cj);
                }
            }
        }
    }
    let mut rows = Rows::corridor(corridor);
    rows.curvature(n, 0.0, Some(t));
    let x = solve(n + 1, p, &q, &start_rows(request), rows)?;
    let peak = x.get(t).copied().unwrap_or(0.0) / (h * h);
    let at = (1..n - 1)
        .find(|&k| {
            let d2 = x[k - 1] - 2.0 * x[k] + x[k + 1];
            d2.abs() / (h * h) >= 0.98 * peak
        })
        .map_or(corridor.stations[0].x_m, |k| corridor.stations[k].x_m);
    Ok((peak, at))
}

#[cfg(test)]
#[path = "planner_tests.rs"]
mod tests;

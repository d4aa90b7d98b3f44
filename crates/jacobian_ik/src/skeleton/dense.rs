//! The update rules on the dense stacked task (`f64`, nalgebra), and the row-block helpers.

use glam::{DVec3, Quat};
use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use crate::solver::update::{UpdateRules, update};
use crate::svd::sdls_scale;
use crate::{DAMPING_FLOOR, SDLS_MAX_ANGLE, SINGULAR_CUTOFF, SolverSettings};

/// The method's `Δθ` for the (weighted, transposed) task Jacobian `jt` and error `e`, into
/// `delta`; `jjt` and `y` are scratch (`m × m` and `m`). A step that is not finite is zero.
pub(super) fn dense_step(
    settings: &SolverSettings,
    lambda: f32,
    jt: &DMatrix<f64>,
    e: &DVector<f64>,
    jjt: &mut DMatrix<f64>,
    y: &mut DVector<f64>,
    delta: &mut DVector<f64>,
) {
    update(
        &mut Dense {
            jt,
            e,
            jjt,
            y,
            delta,
        },
        settings,
        lambda,
    );
    if delta.iter().any(|d| !d.is_finite()) {
        delta.fill(0.0);
    }
}

/// The dense stacked task as [`UpdateRules`] see it: `Jᵀ`, the error, scratch, and `Δθ`.
struct Dense<'a> {
    jt: &'a DMatrix<f64>,
    e: &'a DVector<f64>,
    jjt: &'a mut DMatrix<f64>,
    y: &'a mut DVector<f64>,
    delta: &'a mut DVector<f64>,
}

/// Which rule [`Dense::filtered`] applies to the singular directions of the task.
#[derive(Clone, Copy, PartialEq)]
enum Filter {
    /// Damping `λ²` on every direction (0: the pseudo-inverse).
    Damped(f64),
    /// Chiaverini's rule: `λ` rises from 0 as the smallest singular value falls below the
    /// threshold.
    Adaptive { lambda: f64, threshold: f64 },
    /// Buss and Kim's per-direction clamp.
    Selective,
}

impl UpdateRules for Dense<'_> {
    fn transpose(&mut self) {
        // Δθ = α Jᵀe, α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩.
        let (jt, e, _, y, delta) = self.parts();
        delta.gemv(1.0, jt, e, 0.0);
        y.gemv_tr(1.0, jt, delta, 0.0);
        let denominator = y.norm_squared();
        let alpha = if denominator > f64::MIN_POSITIVE && denominator.is_finite() {
            e.dot(y) / denominator
        } else {
            0.0
        };
        *delta *= alpha;
    }

    fn damped(&mut self, lambda: f32) {
        // Δθ = Jᵀ (JJᵀ + λ²I)⁻¹ e, λ² floored as in `damped_least_squares_step`.
        let (jt, e, jjt, y, delta) = self.parts();
        let m = e.len();
        jjt.gemm_tr(1.0, jt, jt, 0.0);
        let trace = jjt.trace();
        let lambda2 = f64::from(lambda)
            .powi(2)
            .max(f64::from(DAMPING_FLOOR) * trace / m as f64);
        for i in 0..m {
            jjt[(i, i)] += lambda2;
        }
        y.copy_from(e);
        let matrix = core::mem::replace(jjt, DMatrix::zeros(0, 0));
        let solved = trace > f64::MIN_POSITIVE && trace.is_finite();
        match Cholesky::new(matrix).filter(|_| solved) {
            Some(cholesky) => {
                cholesky.solve_mut(y);
                *jjt = cholesky.unpack_dirty();
                delta.gemv(1.0, jt, y, 0.0);
            }
            None => {
                *jjt = DMatrix::zeros(m, m);
                delta.fill(0.0);
            }
        }
    }

    fn adaptive(&mut self, lambda: f32, threshold: f32) {
        self.filtered(Filter::Adaptive {
            lambda: f64::from(lambda),
            threshold: f64::from(threshold),
        });
    }

    fn selective(&mut self) {
        self.filtered(Filter::Selective);
    }

    fn pseudo_inverse(&mut self) {
        self.filtered(Filter::Damped(0.0));
    }
}

/// What a rule reads (`Jᵀ`, the error) and writes (the scratch, `Δθ`).
type Parts<'s> = (
    &'s DMatrix<f64>,
    &'s DVector<f64>,
    &'s mut DMatrix<f64>,
    &'s mut DVector<f64>,
    &'s mut DVector<f64>,
);

impl Dense<'_> {
    fn parts(&mut self) -> Parts<'_> {
        (self.jt, self.e, self.jjt, self.y, self.delta)
    }
    /// The rules that read the task's singular values: `JJᵀ`'s eigen-decomposition, the
    /// directions whose singular value counts (above [`SINGULAR_CUTOFF`] of the largest), and
    /// `filter`'s step along them.
    fn filtered(&mut self, filter: Filter) {
        let (jt, e, jjt, y, delta) = self.parts();
        let m = e.len();
        jjt.gemm_tr(1.0, jt, jt, 0.0);
        let eigen = SymmetricEigen::new(jjt.clone());
        let sigma: Vec<f64> = eigen
            .eigenvalues
            .iter()
            .map(|v| v.max(0.0).sqrt())
            .collect();
        let largest = sigma.iter().copied().fold(0.0, f64::max);
        let counts =
            |s: f64| s > f64::from(SINGULAR_CUTOFF) * largest && s > f64::from(f32::MIN_POSITIVE);
        let lambda2 = match filter {
            Filter::Selective => {
                selectively_damped(jt, e, &eigen.eigenvectors, &sigma, counts, delta);
                return;
            }
            Filter::Damped(lambda2) => lambda2,
            Filter::Adaptive { lambda, threshold } => {
                // Chiaverini's rule on the smallest singular value of the task (zero when there
                // are more task rows than joints).
                let smallest = if jt.nrows() < m {
                    0.0
                } else {
                    sigma.iter().copied().fold(f64::INFINITY, f64::min)
                };
                if smallest < threshold {
                    lambda.powi(2) * (1.0 - (smallest / threshold).powi(2))
                } else {
                    0.0
                }
            }
        };
        y.fill(0.0);
        for (i, &s) in sigma.iter().enumerate() {
            if counts(s) {
                let u = eigen.eigenvectors.column(i);
                y.axpy(u.dot(e) / (s * s + lambda2), &u, 1.0);
            }
        }
        delta.gemv(1.0, jt, y, 0.0);
    }
}

/// Buss & Kim's selectively damped least squares on a task of 3-row blocks (one per effector
/// position or orientation): `Nᵢ = Σ_blocks ‖uᵢ‖`, `Mᵢ = σᵢ⁻¹ Σⱼ |vᵢⱼ| Σ_blocks ‖cⱼ‖`,
/// `γᵢ = min(1, Nᵢ/Mᵢ) γ_max`; each direction's step is clamped to `γᵢ`, the sum to `γ_max`.
fn selectively_damped(
    jt: &DMatrix<f64>,
    e: &DVector<f64>,
    u: &DMatrix<f64>,
    sigma: &[f64],
    counts: impl Fn(f64) -> bool,
    delta: &mut DVector<f64>,
) {
    let (n, m) = jt.shape();
    let blocks = m / 3;
    let gamma_max = f64::from(SDLS_MAX_ANGLE);
    delta.fill(0.0);
    // ρⱼ: how far joint j moves all the task blocks together.
    let rho: Vec<f64> = (0..n)
        .map(|j| {
            (0..blocks)
                .map(|b| jt.fixed_view::<1, 3>(j, 3 * b).norm())
                .sum()
        })
        .collect();
    // Column i of `jt · u` is σᵢ vᵢ: every joint's share of singular direction i.
    let jtu = jt * u;
    for (i, &s) in sigma.iter().enumerate() {
        if !counts(s) {
            continue;
        }
        let ui = u.column(i);
        let alpha = ui.dot(e);
        let big_n: f64 = (0..blocks).map(|b| ui.fixed_rows::<3>(3 * b).norm()).sum();
        let v = jtu.column(i) / s;
        let big_m = v.iter().zip(&rho).map(|(v, r)| v.abs() * r).sum::<f64>() / s;
        let largest = v.amax() * (alpha / s).abs();
        let scale = sdls_scale(big_m, big_n, largest);
        if !scale.is_finite() {
            continue;
        }
        delta.axpy(scale * alpha / s, &v, 1.0);
    }
    let largest = delta.amax();
    if largest > gamma_max {
        *delta *= gamma_max / largest;
    }
}

/// The rotation that takes `current` to `goal`, as a rotation vector (axis × angle, the short
/// way round), in `f64`.
pub(super) fn rotation_error(goal: Quat, current: Quat) -> DVec3 {
    let mut q = (goal * current.inverse()).as_dquat();
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

pub(super) fn set_block(vector: &mut DVector<f64>, row: usize, value: DVec3) {
    vector[row] = value.x;
    vector[row + 1] = value.y;
    vector[row + 2] = value.z;
}

pub(super) fn set_row_block(matrix: &mut DMatrix<f64>, row: usize, column: usize, value: DVec3) {
    matrix[(row, column)] = value.x;
    matrix[(row, column + 1)] = value.y;
    matrix[(row, column + 2)] = value.z;
}

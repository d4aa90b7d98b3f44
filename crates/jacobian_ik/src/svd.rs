//! Updates from the singular value decomposition of the positional Jacobian: the pseudo-inverse,
//! damped least squares with damping that grows only near singular poses, and selectively damped
//! least squares (Buss & Kim 2005).
//!
//! A positional Jacobian has three rows, so its SVD `J = U Σ Vᵀ` comes from the eigen-
//! decomposition of the 3×3 `JJᵀ = U Σ² Uᵀ` (nalgebra's symmetric eigensolver, in `f64` so that
//! small singular values keep their digits), with `vᵢ = Jᵀuᵢ / σᵢ`. Nothing allocates: the `vᵢ`
//! are never stored, each use recomputes `vᵢⱼ = cⱼ·uᵢ / σᵢ` from the columns.

use glam::{DVec3, Vec3};
use nalgebra::{Matrix3, SymmetricEigen};

/// Singular values below this fraction of the largest are treated as zero (the directions the
/// chain cannot move in at all).
pub const SINGULAR_CUTOFF: f32 = 1e-4;

/// Buss & Kim's largest joint change per iteration for selectively damped least squares
/// (radians).
pub const SDLS_MAX_ANGLE: f32 = core::f32::consts::FRAC_PI_4;

/// The SVD of a 3-row Jacobian given as its columns: singular values, largest first, and the
/// matching left singular vectors (task-space directions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskSvd {
    /// `σ₁ ≥ σ₂ ≥ σ₃ ≥ 0`.
    pub sigma: [f32; 3],
    /// `uᵢ`, unit and orthogonal.
    pub u: [Vec3; 3],
}

impl TaskSvd {
    /// The decomposition of the Jacobian whose columns are `columns`.
    #[must_use]
    pub fn new(columns: &[Vec3]) -> Self {
        let mut jjt = Matrix3::<f64>::zeros();
        for c in columns {
            let c = c.as_dvec3();
            let c = nalgebra::Vector3::new(c.x, c.y, c.z);
            jjt += c * c.transpose();
        }
        let eigen = SymmetricEigen::new(jjt);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let sigma = order.map(|k| eigen.eigenvalues[k].max(0.0).sqrt() as f32);
        let u = order.map(|k| {
            let v = eigen.eigenvectors.column(k);
            DVec3::new(v[0], v[1], v[2]).normalize_or_zero().as_vec3()
        });
        Self { sigma, u }
    }

    /// Whether singular value `i` counts (is above the cutoff relative to `σ₁`).
    #[inline]
    fn counts(&self, i: usize) -> bool {
        self.sigma[i] > SINGULAR_CUTOFF * self.sigma[0] && self.sigma[i] > f32::MIN_POSITIVE
    }

    /// `Δθ = Jᵀ Σᵢ uᵢ (uᵢ·e) f(σᵢ)` for a filter `f` on the singular values: the common form
    /// of the pseudo-inverse (`f = 1/σ²`) and of damped least squares (`f = 1/(σ² + λ²)`).
    fn filtered_step(&self, columns: &[Vec3], e: Vec3, delta: &mut [f32], f: impl Fn(f32) -> f32) {
        let mut y = Vec3::ZERO;
        for i in 0..3 {
            if self.counts(i) {
                y += self.u[i] * (self.u[i].dot(e) * f(self.sigma[i]));
            }
        }
        if !y.is_finite() {
            y = Vec3::ZERO;
        }
        for (d, c) in delta[..columns.len()].iter_mut().zip(columns) {
            *d = c.dot(y);
        }
    }
}

/// The pseudo-inverse step `Δθ = J⁺e` (least squares, minimum norm), with singular values below
/// [`SINGULAR_CUTOFF`] × `σ₁` dropped. Near a singular pose the step grows like `1/σ`: this is
/// the method the damped ones improve on, kept for completeness and comparison.
///
/// # Panics
/// If `delta` is shorter than `columns`.
///
/// # Example
/// ```
/// use jacobian_ik::{pseudo_inverse_step, glam::Vec3};
///
/// let mut delta = [0.0; 2];
/// pseudo_inverse_step(&[Vec3::X, Vec3::X], Vec3::new(1.0, 5.0, 0.0), &mut delta);
/// // The Y part cannot be done; X is shared equally.
/// assert!((delta[0] - 0.5).abs() < 1e-6 && (delta[1] - 0.5).abs() < 1e-6);
/// ```
pub fn pseudo_inverse_step(columns: &[Vec3], error: Vec3, delta: &mut [f32]) {
    TaskSvd::new(columns).filtered_step(columns, error, delta, |s| 1.0 / (s * s));
}

/// Damped least squares whose damping grows only near a singular pose (Chiaverini's rule, as in
/// KDL's weighted DLS solver): with `σ_min` the smallest singular value,
/// `λ² = λ_max² (1 − (σ_min/ε)²)` when `σ_min < ε`, and `0` (the pseudo-inverse) otherwise.
/// Returns the `λ` it used.
///
/// # Panics
/// If `delta` is shorter than `columns`.
///
/// # Example
/// ```
/// use jacobian_ik::{adaptive_damped_step, glam::Vec3};
///
/// let mut delta = [0.0; 3];
/// let well = [Vec3::X, Vec3::Y, Vec3::Z];
/// assert_eq!(adaptive_damped_step(&well, Vec3::X, 0.5, 0.1, &mut delta), 0.0);
/// let singular = [Vec3::X, Vec3::Y, Vec3::Z * 0.01];
/// assert!(adaptive_damped_step(&singular, Vec3::Z, 0.5, 0.1, &mut delta) > 0.4);
/// ```
pub fn adaptive_damped_step(
    columns: &[Vec3],
    error: Vec3,
    max_damping: f32,
    threshold: f32,
    delta: &mut [f32],
) -> f32 {
    let svd = TaskSvd::new(columns);
    // The smallest singular value the task has: with fewer than three joints (or a degenerate
    // chain) it is zero, and that is a singular pose too.
    let smallest = svd.sigma[2];
    let lambda2 = if smallest < threshold {
        let r = smallest / threshold;
        max_damping * max_damping * (1.0 - r * r)
    } else {
        0.0
    };
    // Zero singular values stay out (`counts`), so λ = 0 is safe.
    svd.filtered_step(columns, error, delta, |s| 1.0 / (s * s + lambda2));
    lambda2.sqrt()
}

/// Selectively damped least squares (Buss & Kim 2005): each singular direction gets its own
/// clamp, `γᵢ = min(1, Nᵢ/Mᵢ) γ_max`, from how far a unit move along it would swing the
/// effector (`Mᵢ = σᵢ⁻¹ Σⱼ |vᵢⱼ| ‖cⱼ‖`) against how far the task moves (`Nᵢ = ‖uᵢ‖ = 1` with one
/// effector); each direction's step `σᵢ⁻¹ (uᵢ·e) vᵢ` is scaled so no joint turns more than `γᵢ`,
/// and their sum so none turns more than `γ_max` ([`SDLS_MAX_ANGLE`]). No damping constant to
/// tune: it damps exactly the directions that are near-singular.
///
/// # Panics
/// If `delta` is shorter than `columns`.
///
/// # Example
/// ```
/// use jacobian_ik::{selectively_damped_step, glam::Vec3};
///
/// let mut delta = [0.0];
/// selectively_damped_step(&[Vec3::Y * 2.0], Vec3::Y * 0.1, &mut delta);
/// assert!((delta[0] - 0.05).abs() < 1e-6); // small and well-conditioned: the exact step
/// ```
pub fn selectively_damped_step(columns: &[Vec3], error: Vec3, delta: &mut [f32]) {
    let delta = &mut delta[..columns.len()];
    delta.fill(0.0);
    let svd = TaskSvd::new(columns);
    for i in 0..3 {
        if !svd.counts(i) {
            continue;
        }
        let (sigma, u) = (svd.sigma[i], svd.u[i]);
        let alpha = u.dot(error);
        // vᵢⱼ = cⱼ·uᵢ / σᵢ; Mᵢ and the largest component of φᵢ = (αᵢ/σᵢ) vᵢ.
        let (mut m, mut largest) = (0.0f32, 0.0f32);
        for c in columns.iter() {
            let v = c.dot(u) / sigma;
            m += v.abs() * c.length();
            largest = largest.max((alpha / sigma * v).abs());
        }
        let scale = sdls_scale(f64::from(m / sigma), 1.0, f64::from(largest)) as f32;
        if !scale.is_finite() {
            continue;
        }
        for (d, c) in delta.iter_mut().zip(columns) {
            *d += scale * alpha / sigma * (c.dot(u) / sigma);
        }
    }
    let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
    if largest > SDLS_MAX_ANGLE {
        let scale = SDLS_MAX_ANGLE / largest;
        delta.iter_mut().for_each(|d| *d *= scale);
    }
    if delta.iter().any(|d| !d.is_finite()) {
        delta.fill(0.0);
    }
}

/// Buss & Kim's clamp for one singular direction: with `Mᵢ` (how far a unit move along it swings
/// the effectors), `Nᵢ` (how far the task moves) and the direction's largest joint change, the
/// factor that keeps that change within `γᵢ = min(1, Nᵢ/Mᵢ) γ_max`. Not finite for a degenerate
/// direction (the caller skips it).
pub(crate) fn sdls_scale(big_m: f64, big_n: f64, largest: f64) -> f64 {
    let gamma_max = f64::from(SDLS_MAX_ANGLE);
    let gamma = if big_m > big_n {
        gamma_max * big_n / big_m
    } else {
        gamma_max
    };
    if largest > gamma {
        gamma / largest
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::tests::columns;

    #[test]
    fn the_svd_reconstructs_jjt() {
        let cols = columns();
        let svd = TaskSvd::new(&cols);
        assert!(svd.sigma[0] >= svd.sigma[1] && svd.sigma[1] >= svd.sigma[2]);
        for a in 0..3 {
            for b in 0..3 {
                let direct: f32 = cols.iter().map(|c| c[a] * c[b]).sum();
                let rebuilt: f32 = (0..3)
                    .map(|i| svd.sigma[i].powi(2) * svd.u[i][a] * svd.u[i][b])
                    .sum();
                assert!(
                    (direct - rebuilt).abs() < 1e-5,
                    "({a},{b}): {direct} vs {rebuilt}"
                );
            }
        }
    }

    #[test]
    fn the_pseudo_inverse_solves_a_full_rank_task_exactly() {
        let cols = columns();
        let e = Vec3::new(0.4, -0.3, 0.8);
        let mut delta = [0.0; 4];
        pseudo_inverse_step(&cols, e, &mut delta);
        let moved: Vec3 = cols.iter().zip(&delta).map(|(c, d)| *c * *d).sum();
        assert!(moved.abs_diff_eq(e, 1e-5), "J Δθ = {moved}, e = {e}");
        // The minimum-norm solution lies in the row space: Δθ = Jᵀy for some y; the DLS form at
        // λ → 0 gives the same step.
        let mut dls = [0.0; 4];
        crate::damped_least_squares_step(&cols, e, 0.0, &mut dls);
        for (p, d) in delta.iter().zip(dls) {
            assert!((p - d).abs() < 1e-4, "{delta:?} vs {dls:?}");
        }
    }

    #[test]
    fn adaptive_damping_equals_dls_with_its_lambda() {
        let cols = [Vec3::X, Vec3::Y * 0.5, Vec3::new(0.0, 0.5, 0.02)];
        let e = Vec3::new(0.1, 0.2, 0.3);
        let mut delta = [0.0; 3];
        let lambda = adaptive_damped_step(&cols, e, 0.3, 0.2, &mut delta);
        assert!(
            lambda > 0.0 && lambda < 0.3,
            "near-singular: some damping, {lambda}"
        );
        let mut dls = [0.0; 3];
        crate::damped_least_squares_step(&cols, e, lambda, &mut dls);
        for (a, d) in delta.iter().zip(dls) {
            assert!((a - d).abs() < 1e-4, "{delta:?} vs {dls:?}");
        }
    }

    #[test]
    fn sdls_clamps_near_singular_directions_only() {
        // Nearly rank two: the Z direction needs a huge pseudo-inverse step.
        let cols = [Vec3::X, Vec3::Y, Vec3::new(0.0, 0.0, 1e-3)];
        let mut pinv = [0.0; 3];
        pseudo_inverse_step(&cols, Vec3::new(0.1, 0.1, 0.1), &mut pinv);
        assert!(pinv[2] > 50.0, "{pinv:?}");
        let mut sdls = [0.0; 3];
        selectively_damped_step(&cols, Vec3::new(0.1, 0.1, 0.1), &mut sdls);
        assert!(
            sdls.iter().all(|d| d.abs() <= SDLS_MAX_ANGLE + 1e-6),
            "{sdls:?}"
        );
        // The well-conditioned directions keep their exact step.
        assert!(
            (sdls[0] - 0.1).abs() < 1e-5 && (sdls[1] - 0.1).abs() < 1e-5,
            "{sdls:?}"
        );
    }

    #[test]
    fn every_method_is_finite_on_degenerate_jacobians() {
        let e = Vec3::new(1.0, -2.0, 0.5);
        for cols in [
            vec![Vec3::ZERO; 3],
            vec![Vec3::Y; 4],
            vec![],
            vec![Vec3::X * 1e-30],
        ] {
            let mut delta = vec![f32::NAN; cols.len()];
            pseudo_inverse_step(&cols, e, &mut delta);
            assert!(
                delta.iter().all(|d| d.is_finite()),
                "pinv {cols:?}: {delta:?}"
            );
            adaptive_damped_step(&cols, e, 0.1, 0.1, &mut delta);
            assert!(
                delta.iter().all(|d| d.is_finite()),
                "adaptive {cols:?}: {delta:?}"
            );
            selectively_damped_step(&cols, e, &mut delta);
            assert!(
                delta.iter().all(|d| d.is_finite()),
                "sdls {cols:?}: {delta:?}"
            );
        }
    }
}

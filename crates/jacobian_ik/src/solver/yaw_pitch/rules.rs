//! The update rules on the arm's Jacobian in its plane (see [`Planar`](super::Planar)): damped
//! least squares and the transpose in closed form, the others on the same columns as `Vec3`s.

use glam::Vec3;

use crate::DAMPING_FLOOR;
use crate::solver::update::{Columns, UpdateRules};

/// The arm's Jacobian in its plane: the yaw's column `t` (along the plane's normal), the
/// pitches' `dr`, `ds` (in the plane), the error split the same way, and where `Δθ` goes.
/// Damped least squares and the transpose are solved in closed form (a 2×2 block and the
/// yaw's 1×1, which is why a free arm runs here); the rules that read singular values take
/// the same columns as `Vec3`s in the plane's basis (they are unchanged by a rotation of it).
pub(super) struct PlanarRules<'a> {
    pub(super) t: f32,
    pub(super) dr: &'a [f32],
    pub(super) ds: &'a [f32],
    pub(super) e: (f32, f32, f32),
    pub(super) delta: &'a mut [f32],
}

impl PlanarRules<'_> {
    /// `rule` on the columns as `Vec3`s (radial, along the yaw axis, along the normal).
    fn on_columns(&mut self, rule: impl FnOnce(&mut Columns<'_>)) {
        let mut columns = [Vec3::ZERO; 5];
        columns[0] = Vec3::new(0.0, 0.0, self.t);
        for (c, (r, s)) in columns[1..].iter_mut().zip(self.dr.iter().zip(self.ds)) {
            *c = Vec3::new(*r, *s, 0.0);
        }
        let (er, ey, et) = self.e;
        rule(&mut Columns {
            columns: &columns[..=self.dr.len()],
            e: Vec3::new(er, ey, et),
            delta: self.delta,
        });
    }
}

impl UpdateRules for PlanarRules<'_> {
    #[inline(always)]
    fn transpose(&mut self) {
        jt_step(self.t, self.dr, self.ds, self.e, self.delta);
    }

    #[inline(always)]
    fn damped(&mut self, lambda: f32) {
        dls_step(self.t, self.dr, self.ds, self.e, lambda, self.delta);
    }

    fn adaptive(&mut self, lambda: f32, threshold: f32) {
        self.on_columns(|c| c.adaptive(lambda, threshold));
    }

    fn selective(&mut self) {
        self.on_columns(|c| c.selective());
    }

    fn pseudo_inverse(&mut self) {
        self.on_columns(|c| c.pseudo_inverse());
    }
}

/// [`damped_least_squares_step`](crate::damped_least_squares_step) for columns in the plane
/// basis: the yaw's tangential `t`, the pitches' `(dr, ds)`; `e` as (radial, vertical,
/// tangential). The same floor on `λ²` and the same zero step where the solve breaks down.
#[inline(always)]
fn dls_step(t: f32, dr: &[f32], ds: &[f32], e: (f32, f32, f32), damping: f32, delta: &mut [f32]) {
    let (er, ey, et) = e;
    let (mut a, mut b, mut d) = (0.0f32, 0.0f32, 0.0f32);
    for (r, s) in dr.iter().zip(ds) {
        a += r * r;
        b += r * s;
        d += s * s;
    }
    let tt = t * t;
    let trace = a + d + tt;
    let lambda2 = (damping * damping).max(DAMPING_FLOOR * trace / 3.0);
    // det(JJᵀ + λ²I) of the 2×2 block as `det(JJᵀ) + λ² tr(JJᵀ) + λ⁴`, with `det(JJᵀ)` from
    // Cauchy–Binet (the sum of the squared 2×2 minors): `ad − b²` would cancel catastrophically
    // where the pitch columns are nearly parallel (a nearly straight arm: there it was hundreds
    // of times the rounding of the general path's 3×3 cofactors).
    let mut minors = 0.0f32;
    for i in 0..dr.len() {
        for j in i + 1..dr.len() {
            let m = dr[i] * ds[j] - dr[j] * ds[i];
            minors += m * m;
        }
    }
    let det2 = minors + lambda2 * (a + d) + lambda2 * lambda2;
    let (a, d, tt) = (a + lambda2, d + lambda2, tt + lambda2);
    let det = det2 * tt;
    if !(trace > f32::MIN_POSITIVE
        && trace.is_finite()
        && det > f32::MIN_POSITIVE
        && det.is_finite())
    {
        delta.fill(0.0);
        return;
    }
    let ur = (d * er - b * ey) / det2;
    let uy = (a * ey - b * er) / det2;
    let ut = et / tt;
    if !(ur.is_finite() && uy.is_finite() && ut.is_finite()) {
        delta.fill(0.0);
        return;
    }
    delta[0] = t * ut;
    for ((out, r), s) in delta[1..].iter_mut().zip(dr).zip(ds) {
        *out = r * ur + s * uy;
    }
}

/// [`jacobian_transpose_step`](crate::jacobian_transpose_step) in the plane basis (see
/// [`dls_step`]).
#[inline(always)]
fn jt_step(t: f32, dr: &[f32], ds: &[f32], e: (f32, f32, f32), delta: &mut [f32]) {
    let (er, ey, et) = e;
    // g = Jᵀe, and JJᵀe = Σ cᵢ gᵢ.
    delta[0] = t * et;
    let jt = t * delta[0];
    let (mut jr, mut jy) = (0.0f32, 0.0f32);
    for ((out, r), s) in delta[1..].iter_mut().zip(dr).zip(ds) {
        *out = r * er + s * ey;
        jr += r * *out;
        jy += s * *out;
    }
    let numerator = er * jr + ey * jy + et * jt;
    let denominator = jr * jr + jy * jy + jt * jt;
    let alpha = if denominator > f32::MIN_POSITIVE && denominator.is_finite() {
        numerator / denominator
    } else {
        0.0
    };
    for out in delta.iter_mut() {
        *out *= alpha;
    }
}

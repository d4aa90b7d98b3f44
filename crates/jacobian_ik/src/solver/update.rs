//! The update rules of the Jacobian family, and the one place a [`Method`] picks its rule.
//!
//! Each kernel holds the Jacobian its own way: one `Vec3` column per degree of freedom (the
//! general path), the dense stacked task in `f64` (skeletons and 6D goals), the arm's columns in
//! its plane (the yaw-pitch kernel). Each computes every rule on what it holds
//! ([`UpdateRules`]); [`update`] maps the settings' method onto the rule, for all of them.

use glam::Vec3;

use super::settings::{Method, SolverSettings};
use crate::{
    adaptive_damped_step, damped_least_squares_step, jacobian_transpose_step, pseudo_inverse_step,
    selectively_damped_step,
};

/// The rules one representation of the Jacobian computes `Δθ` by, for the task error it holds.
pub(crate) trait UpdateRules {
    /// The Jacobian transpose with Buss's step size.
    fn transpose(&mut self);
    /// Damped least squares with damping `lambda`.
    fn damped(&mut self, lambda: f32);
    /// Damped least squares whose damping rises from 0 to `lambda` as the smallest singular
    /// value falls below `threshold`.
    fn adaptive(&mut self, lambda: f32, threshold: f32);
    /// Selectively damped least squares.
    fn selective(&mut self);
    /// The pseudo-inverse, near-zero singular values cut off.
    fn pseudo_inverse(&mut self);
}

/// `settings.method`'s update on `rules`, with the step's damping `lambda` (the settings'
/// damping as the solve has lowered it).
#[inline(always)]
pub(crate) fn update<R: UpdateRules>(rules: &mut R, settings: &SolverSettings, lambda: f32) {
    match settings.method {
        Method::JacobianTranspose => rules.transpose(),
        Method::DampedLeastSquares => rules.damped(lambda),
        Method::AdaptiveDampedLeastSquares => rules.adaptive(lambda, settings.singular_threshold),
        Method::SelectivelyDampedLeastSquares => rules.selective(),
        Method::PseudoInverse => rules.pseudo_inverse(),
    }
}

/// The Jacobian as one `Vec3` column per degree of freedom, the error `e`, and where `Δθ` goes:
/// the crate's public step functions.
pub(crate) struct Columns<'a> {
    pub(crate) columns: &'a [Vec3],
    pub(crate) e: Vec3,
    pub(crate) delta: &'a mut [f32],
}

impl UpdateRules for Columns<'_> {
    #[inline(always)]
    fn transpose(&mut self) {
        jacobian_transpose_step(self.columns, self.e, self.delta);
    }

    #[inline(always)]
    fn damped(&mut self, lambda: f32) {
        damped_least_squares_step(self.columns, self.e, lambda, self.delta);
    }

    fn adaptive(&mut self, lambda: f32, threshold: f32) {
        adaptive_damped_step(self.columns, self.e, lambda, threshold, self.delta);
    }

    fn selective(&mut self) {
        selectively_damped_step(self.columns, self.e, self.delta);
    }

    fn pseudo_inverse(&mut self) {
        pseudo_inverse_step(self.columns, self.e, self.delta);
    }
}

//! The general kernel: any chain, any method, limits and weights, the angles moved in place.

use glam::Vec3;

use super::reach::Kernel;
use super::settings::{Method, SolverSettings};
use super::solve_loop::{
    Poses, Progress, clamp_into_limits, has_limits, is_stuck, nudge, seed_pose, step_scale,
};
use super::yaw_pitch::YawPitch;
use crate::{
    Chain, Frame, adaptive_damped_step, damped_least_squares_step, jacobian_transpose_step,
    pseudo_inverse_step, selectively_damped_step,
};

/// A Jacobian column shorter than this share of the longest is treated as zero where the step
/// normalizes columns.
pub(crate) const NEGLIGIBLE_COLUMN: f32 = 1e-5;

/// The general path's buffers, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct Workspace {
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    delta: Vec<f32>,
    start: Vec<f32>,
    best: Vec<f32>,
    /// The best angles before a nudge left them.
    stash: Vec<f32>,
    scales: Vec<f32>,
    /// The columns a step solves with: weighted, normalized, zero for joints held at a limit.
    effective: Vec<Vec3>,
    /// Joints held at a limit for the rest of this step.
    held: Vec<bool>,
}

impl Workspace {
    fn reserve(&mut self, n: usize) {
        if self.frames.len() < n {
            self.frames.resize(n, Frame::IDENTITY);
            self.columns.resize(n, Vec3::ZERO);
            self.delta.resize(n, 0.0);
            self.start.resize(n, 0.0);
            self.best.resize(n, 0.0);
            self.stash.resize(n, 0.0);
            self.scales.resize(n, 0.0);
            self.effective.resize(n, Vec3::ZERO);
            self.held.resize(n, false);
        }
    }
}

/// The general path: any chain, any method, limits and weights, angles moved in place.
pub(super) struct General<'a> {
    chain: &'a mut Chain,
    work: &'a mut Workspace,
    /// The closed-form evaluation for a yaw-pitch chain (limited or weighted: the fixed-size
    /// kernel takes the free ones).
    yaw_pitch: Option<&'a YawPitch>,
}

impl<'a> General<'a> {
    /// The kernel for a solve of `chain` from its current angles. A start outside the limits
    /// (limits turned on with a joint past them) is brought inside first: the best pose the loop
    /// keeps must be one the limits allow. Frozen joints stay where they are.
    pub(super) fn new(
        chain: &'a mut Chain,
        work: &'a mut Workspace,
        yaw_pitch: Option<&'a YawPitch>,
        free_chain: bool,
    ) -> Self {
        if !free_chain {
            clamp_into_limits(&mut chain.joints);
        }
        let n = chain.len();
        work.reserve(n);
        chain.angles_into(&mut work.start[..n]);
        work.best[..n].copy_from_slice(&work.start[..n]);
        Self {
            chain,
            work,
            yaw_pitch,
        }
    }
}

impl Kernel for General<'_> {
    #[inline]
    fn evaluate(&mut self) -> Vec3 {
        let n = self.chain.len();
        match &self.yaw_pitch {
            Some(f) => f.evaluate(self.chain, &mut self.work.columns[..n]),
            None => self.chain.joint_frames(&mut self.work.frames[..n]),
        }
    }

    #[inline]
    fn jacobian(&mut self, effector: Vec3) {
        if self.yaw_pitch.is_none() {
            let n = self.chain.len();
            self.chain.jacobian(
                &self.work.frames[..n],
                effector,
                &mut self.work.columns[..n],
            );
        }
    }

    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool {
        is_stuck(&self.work.columns[..self.chain.len()], e, ratio)
    }

    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress) {
        general_step(self.chain, self.work, e, settings, progress);
    }
}

impl Poses for General<'_> {
    fn keep_best(&mut self) {
        self.chain.angles_into(&mut self.work.best);
    }

    fn restore_best(&mut self) {
        self.chain.set_angles(&self.work.best);
    }

    fn stash_best(&mut self) {
        let n = self.chain.len();
        self.work.stash[..n].copy_from_slice(&self.work.best[..n]);
    }

    fn restore_stash(&mut self) {
        self.chain.set_angles(&self.work.stash);
    }

    fn restore_start(&mut self) {
        self.chain.set_angles(&self.work.start);
    }

    fn nudge(&mut self, seed: &mut u32) {
        nudge(&mut self.chain.joints, seed);
    }

    fn limited(&self) -> bool {
        has_limits(&self.chain.joints)
    }

    fn reseed(&mut self, k: u32) -> bool {
        seed_pose(&mut self.chain.joints, k);
        true
    }
}

/// One update of the angles from the Jacobian in `work.columns` and the error `e`.
///
/// Joint limits act inside the step: a joint whose update would cross a limit is moved to
/// the limit and held there, the error is reduced by what that move does to first order, and
/// the update is recomputed for the joints still free (at most once per joint). Weights scale
/// the columns (`√w`) and the update (`√w`), the weighted least-norm step; a weight of 0
/// freezes the joint.
fn general_step(
    chain: &mut Chain,
    work: &mut Workspace,
    e: Vec3,
    settings: &SolverSettings,
    progress: &Progress,
) {
    let n = chain.len();
    if !progress.scaled && progress.free_chain {
        // Nothing to hold, weigh or rescale: the step on the columns as they are.
        let delta = &mut work.delta[..n];
        method_step(
            settings,
            &work.columns[..n],
            e,
            progress.control.lambda,
            delta,
        );
        let scale = step_scale(delta, progress.control.step_scale, settings.max_angle_step);
        for (joint, d) in chain.joints.iter_mut().zip(delta.iter()) {
            joint.angle = joint.admissible_angle(joint.angle + d * scale);
        }
        return;
    }
    let columns = &work.columns[..n];
    let scales = &mut work.scales[..n];
    let effective = &mut work.effective[..n];
    let held = &mut work.held[..n];
    let delta = &mut work.delta[..n];
    // A column below `NEGLIGIBLE_COLUMN` of the longest is rounding noise (a joint whose axis
    // passes through the effector), not a direction: normalized it would be blown up to unit
    // length, so it counts as zero.
    let floor = if progress.scaled {
        let longest = columns.iter().fold(0.0f32, |m, c| m.max(c.length()));
        (NEGLIGIBLE_COLUMN * longest).max(f32::MIN_POSITIVE)
    } else {
        0.0
    };
    for ((s, c), joint) in scales.iter_mut().zip(columns).zip(&chain.joints) {
        let normalize = if progress.scaled {
            let length = c.length();
            if length > floor { 1.0 / length } else { 0.0 }
        } else {
            1.0
        };
        *s = joint.weight.sqrt() * normalize;
    }
    held.fill(false);
    let mut remaining = e;
    for _ in 0..=n {
        for (((out, c), s), h) in effective.iter_mut().zip(columns).zip(&*scales).zip(&*held) {
            *out = if *h { Vec3::ZERO } else { *c * *s };
        }
        method_step(
            settings,
            effective,
            remaining,
            progress.control.lambda,
            delta,
        );
        delta.iter_mut().zip(&*scales).for_each(|(d, s)| *d *= s);
        let scale = step_scale(delta, progress.control.step_scale, settings.max_angle_step);
        let mut crossed = false;
        for (((joint, d), h), c) in chain
            .joints
            .iter_mut()
            .zip(delta.iter())
            .zip(held.iter_mut())
            .zip(columns)
        {
            let Some(limits) = joint.limits else { continue };
            if *h || joint.weight == 0.0 {
                // Frozen joints never move, not even into their limits.
                continue;
            }
            let wanted = joint.angle + d * scale;
            if !limits.contains(wanted) {
                let at_limit = limits.clamp(wanted);
                remaining -= *c * (at_limit - joint.angle);
                joint.angle = at_limit;
                *h = true;
                crossed = true;
            }
        }
        if !crossed {
            let mut residual = remaining;
            for (((joint, d), h), c) in chain
                .joints
                .iter_mut()
                .zip(delta.iter())
                .zip(&*held)
                .zip(columns)
            {
                if !*h && joint.weight > 0.0 {
                    let before = joint.angle;
                    joint.angle = joint.admissible_angle(joint.angle + d * scale);
                    residual -= *c * (joint.angle - before);
                }
            }
            // A joint held because the coupled step pushed it out may still be able to
            // help by moving in: the error left points inward for it. Then it takes its own
            // one-joint damped step inward (otherwise the solve could settle where the held
            // joint should have moved, short of a constrained minimum).
            let lambda2 = progress.control.lambda * progress.control.lambda;
            for ((joint, h), c) in chain.joints.iter_mut().zip(&*held).zip(columns) {
                let Some(limits) = joint.limits else { continue };
                if !*h || joint.weight == 0.0 {
                    continue;
                }
                let d = c.dot(residual) / (c.length_squared() + lambda2).max(f32::MIN_POSITIVE);
                let d = d.clamp(-settings.max_angle_step, settings.max_angle_step)
                    * progress.control.step_scale;
                let inward = (joint.angle >= limits.max && d < 0.0)
                    || (joint.angle <= limits.min && d > 0.0);
                if inward && d.is_finite() {
                    let before = joint.angle;
                    joint.angle = limits.clamp(joint.angle + d);
                    residual -= *c * (joint.angle - before);
                }
            }
            return;
        }
    }
}

/// The method's `Δθ` for `columns` and `e` into `delta`.
fn method_step(
    settings: &SolverSettings,
    columns: &[Vec3],
    e: Vec3,
    lambda: f32,
    delta: &mut [f32],
) {
    match settings.method {
        Method::JacobianTranspose => {
            jacobian_transpose_step(columns, e, delta);
        }
        Method::DampedLeastSquares => damped_least_squares_step(columns, e, lambda, delta),
        Method::AdaptiveDampedLeastSquares => {
            adaptive_damped_step(columns, e, lambda, settings.singular_threshold, delta);
        }
        Method::SelectivelyDampedLeastSquares => selectively_damped_step(columns, e, delta),
        Method::PseudoInverse => pseudo_inverse_step(columns, e, delta),
    }
}

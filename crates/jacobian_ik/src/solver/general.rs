//! The general kernel: any chain, any method, limits and weights, the angles moved in place.

use glam::{Mat3, Quat, Vec3};

use super::poses::PoseStore;
use super::reach::Kernel;
use super::rules::NEGLIGIBLE_COLUMN;
use super::seeds::{clamp_into_limits, has_limits, nudge, seed_pose};
use super::settings::SolverSettings;
use super::solve_loop::{Poses, Progress, is_stuck, step_scale};
use super::update::{Columns, update};
use super::yaw_pitch::YawPitch;
use crate::ball::{log, turned};
use crate::{Chain, Frame, Joint, JointKind};

/// The general path's buffers, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct Workspace {
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    delta: Vec<f32>,
    /// The start, the best pose and the best before a nudge.
    poses: PoseStore,
    scales: Vec<f32>,
    /// The columns a step solves with: weighted, normalized, zero for joints held at a limit.
    effective: Vec<Vec3>,
    /// Degrees of freedom held at a limit for the rest of this step.
    held: Vec<bool>,
    /// The ball joints' blocked directions during a step (one per joint).
    sliding: Vec<Sliding>,
}

impl Workspace {
    /// Room for `n` joints with `dofs` degrees of freedom (`dofs == n` without balls).
    fn reserve(&mut self, n: usize, dofs: usize) {
        if self.frames.len() < n {
            self.frames.resize(n, Frame::IDENTITY);
        }
        if self.columns.len() < dofs {
            self.columns.resize(dofs, Vec3::ZERO);
            self.delta.resize(dofs, 0.0);
            self.scales.resize(dofs, 0.0);
            self.effective.resize(dofs, Vec3::ZERO);
            self.held.resize(dofs, false);
        }
        if dofs > n && self.sliding.len() < n {
            self.sliding.resize(n, Sliding::default());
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
    /// The chain's degrees of freedom, when it has ball joints (more than its joints).
    balls: Option<usize>,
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
        let balls = chain.has_balls().then(|| chain.dofs());
        work.reserve(n, balls.unwrap_or(n));
        work.poses.begin(&chain.joints, balls.is_some());
        Self {
            chain,
            work,
            yaw_pitch,
            balls,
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
            let frames = &self.work.frames[..n];
            match self.balls {
                None => self
                    .chain
                    .hinge_jacobian(frames, effector, &mut self.work.columns[..n]),
                Some(dofs) => self
                    .chain
                    .jacobian(frames, effector, &mut self.work.columns[..dofs]),
            }
        }
    }

    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool {
        let dofs = self.balls.unwrap_or(self.chain.len());
        is_stuck(&self.work.columns[..dofs], e, ratio)
    }

    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress) {
        match self.balls {
            None => general_step(self.chain, self.work, e, settings, progress),
            Some(dofs) => ball_step(self.chain, self.work, dofs, e, settings, progress),
        }
    }
}

impl Poses for General<'_> {
    fn keep_best(&mut self) {
        (self.work.poses).keep_best(&self.chain.joints, self.balls.is_some());
    }

    fn restore_best(&mut self) {
        (self.work.poses).restore_best(&mut self.chain.joints, self.balls.is_some());
    }

    fn stash_best(&mut self) {
        (self.work.poses).stash_best(self.chain.len(), self.balls.is_some());
    }

    fn restore_stash(&mut self) {
        (self.work.poses).restore_stash(&mut self.chain.joints, self.balls.is_some());
    }

    fn restore_start(&mut self) {
        (self.work.poses).restore_start(&mut self.chain.joints, self.balls.is_some());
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
        update(
            &mut Columns {
                columns: &work.columns[..n],
                e,
                delta,
            },
            settings,
            progress.control.lambda,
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
    let floor = column_floor(columns, progress.scaled);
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
        update(
            &mut Columns {
                columns: effective,
                e: remaining,
                delta,
            },
            settings,
            progress.control.lambda,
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

/// The length below which a column counts as zero when the step normalizes columns (`scaled`;
/// otherwise 0). A column below `NEGLIGIBLE_COLUMN` of the longest is rounding noise (a joint
/// whose axis passes through the effector), not a direction: normalized it would be blown up to
/// unit length.
fn column_floor(columns: &[Vec3], scaled: bool) -> f32 {
    if scaled {
        let longest = columns.iter().fold(0.0f32, |m, c| m.max(c.length()));
        (NEGLIGIBLE_COLUMN * longest).max(f32::MIN_POSITIVE)
    } else {
        0.0
    }
}

/// [`general_step`] for a chain with ball joints: one entry of the step per degree of freedom.
///
/// A ball turns by the rotation vector of its three entries, `q ← q · exp(ω)`. Its limits act
/// inside the step, as a hinge's do, with one more case: a ball already on its swing cone or
/// at an end of its twist range whose step would push it out is not held still but slides.
/// The direction that leaves the limit (in `ω`, the cone's normal `a × q⁻¹a` or the twist axis
/// `a`) is projected out of its columns and of its step, and the step is recomputed, so that
/// it keeps moving along the cone and about the bone while the other joints take up the rest.
/// A ball that would cross a limit it is not on yet is moved onto it
/// ([`project_into_limits`](crate::project_into_limits)) and held for the rest of the step, the
/// error reduced by what that does to first order (its columns times `log(q⁻¹ q')`). Hinges are
/// handled as in [`general_step`], but for its one-joint step inward from a limit.
fn ball_step(
    chain: &mut Chain,
    work: &mut Workspace,
    dofs: usize,
    e: Vec3,
    settings: &SolverSettings,
    progress: &Progress,
) {
    let n = chain.len();
    let columns = &work.columns[..dofs];
    let scales = &mut work.scales[..dofs];
    let effective = &mut work.effective[..dofs];
    let held = &mut work.held[..dofs];
    let delta = &mut work.delta[..dofs];
    let sliding = &mut work.sliding[..n];
    let floor = column_floor(columns, progress.scaled);
    let mut d = 0;
    for joint in &chain.joints {
        for _ in 0..joint.dofs() {
            let normalize = if progress.scaled {
                let length = columns[d].length();
                if length > floor { 1.0 / length } else { 0.0 }
            } else {
                1.0
            };
            scales[d] = joint.weight.sqrt() * normalize;
            d += 1;
        }
    }
    held.fill(false);
    sliding.fill(Sliding::default());
    let mut remaining = e;
    // What a ball's turn by `ω` does to the effector to first order.
    let moved = |at: usize, omega: Vec3| {
        columns[at] * omega.x + columns[at + 1] * omega.y + columns[at + 2] * omega.z
    };
    // Each pass fixes at least one limit (a hinge or ball held, or a ball's direction blocked):
    // at most a hinge's one and a ball's three.
    for _ in 0..=3 * n {
        let mut at = 0;
        for (joint, slide) in chain.joints.iter().zip(&*sliding) {
            let k = joint.dofs();
            for d in at..at + k {
                effective[d] = if held[d] {
                    Vec3::ZERO
                } else {
                    columns[d] * scales[d]
                };
            }
            if slide.blocked > 0 {
                let projector = slide.projector();
                let c = Mat3::from_cols(effective[at], effective[at + 1], effective[at + 2])
                    * projector;
                effective[at..at + 3].copy_from_slice(&[c.x_axis, c.y_axis, c.z_axis]);
            }
            at += k;
        }
        update(
            &mut Columns {
                columns: effective,
                e: remaining,
                delta,
            },
            settings,
            progress.control.lambda,
        );
        let mut at = 0;
        for (joint, slide) in chain.joints.iter().zip(&*sliding) {
            if slide.blocked > 0 {
                let omega = slide.projector() * Vec3::from_slice(&delta[at..at + 3]);
                delta[at..at + 3].copy_from_slice(&omega.to_array());
            }
            at += joint.dofs();
        }
        delta.iter_mut().zip(&*scales).for_each(|(d, s)| *d *= s);
        let scale = step_scale(delta, progress.control.step_scale, settings.max_angle_step);
        let mut crossed = false;
        let mut at = 0;
        for (joint, slide) in chain.joints.iter_mut().zip(sliding.iter_mut()) {
            let here = at;
            at += joint.dofs();
            if held[here] || joint.weight == 0.0 || !joint.has_limits() {
                continue;
            }
            match joint.kind {
                JointKind::Hinge => {
                    let Some(limits) = joint.limits else { continue };
                    let wanted = joint.angle + delta[here] * scale;
                    if !limits.contains(wanted) {
                        let at_limit = limits.clamp(wanted);
                        remaining -= columns[here] * (at_limit - joint.angle);
                        joint.angle = at_limit;
                        held[here] = true;
                        crossed = true;
                    }
                }
                JointKind::Ball { rotation, swing } => {
                    let omega = Vec3::from_slice(&delta[here..here + 3]) * scale;
                    let wanted = turned(rotation, omega);
                    let allowed = joint.admissible_rotation(wanted);
                    if allowed == wanted {
                        continue;
                    }
                    crossed = true;
                    if let Some(normal) = slide.next_block(joint, rotation, swing, wanted) {
                        slide.block(normal);
                    } else {
                        remaining -= moved(here, log(rotation.conjugate() * allowed));
                        joint.set_rotation(allowed);
                        held[here..here + 3].fill(true);
                    }
                }
            }
        }
        if !crossed {
            let mut at = 0;
            for joint in &mut chain.joints {
                let here = at;
                at += joint.dofs();
                if held[here] || joint.weight == 0.0 {
                    continue;
                }
                match joint.kind {
                    JointKind::Hinge => {
                        joint.angle = joint.admissible_angle(joint.angle + delta[here] * scale);
                    }
                    JointKind::Ball { rotation, .. } => {
                        let omega = Vec3::from_slice(&delta[here..here + 3]) * scale;
                        joint.set_rotation(turned(rotation, omega));
                    }
                }
            }
            return;
        }
    }
}

/// A ball joint's directions of `ω` blocked for the rest of a step: the normals of the limits
/// it is on and pushing against (at most two: the cone and the twist range).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Sliding {
    normals: [Vec3; 2],
    blocked: usize,
    swing: bool,
    twist: bool,
}

impl Sliding {
    /// `I − Σ nnᵀ` over the blocked normals (made orthonormal).
    fn projector(&self) -> Mat3 {
        let mut p = Mat3::IDENTITY;
        for n in &self.normals[..self.blocked] {
            p -= Mat3::from_cols(*n * n.x, *n * n.y, *n * n.z);
        }
        p
    }

    fn block(&mut self, normal: Vec3) {
        // Orthogonal to the one already blocked, so that the projector stays a projector.
        let normal = match self.blocked {
            0 => normal,
            _ => (normal - self.normals[0] * self.normals[0].dot(normal)).normalize_or_zero(),
        };
        if normal != Vec3::ZERO && self.blocked < 2 {
            self.normals[self.blocked] = normal;
            self.blocked += 1;
        }
    }

    /// The normal (in `ω`) of a limit the ball is on now and that its `wanted` rotation
    /// leaves, not blocked yet; `None` when it crosses a limit it is not on (it is then moved
    /// onto it and held).
    fn next_block(
        &mut self,
        joint: &Joint,
        rotation: Quat,
        swing: Option<f32>,
        wanted: Quat,
    ) -> Option<Vec3> {
        const ON: f32 = 1e-4;
        let axis = joint.axis;
        let (now_swing, now_twist) = crate::swing_twist(rotation, axis);
        let (wanted_swing, wanted_twist) = crate::swing_twist(wanted, axis);
        if let Some(cone) = swing
            && !self.swing
            && now_swing >= cone - ON
            && wanted_swing > cone
        {
            self.swing = true;
            // The bone's direction in the turned frame is `q⁻¹a`'s counterpart: `ω` tilts the
            // bone away from the rest axis along `a × q⁻¹a` (to first order).
            return Some(axis.cross(rotation.conjugate() * axis).normalize_or_zero())
                .filter(|n| *n != Vec3::ZERO);
        }
        if let Some(range) = joint.limits
            && !self.twist
            && ((now_twist >= range.max - ON && wanted_twist > range.max)
                || (now_twist <= range.min + ON && wanted_twist < range.min))
        {
            self.twist = true;
            return Some(axis);
        }
        None
    }
}

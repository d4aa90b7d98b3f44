//! A closed-form fast path for the yaw-pitch kind of chain: a base yaw about +Y, then pitch
//! joints about +Z on bones along +X. Forward kinematics and the Jacobian come out of one pass
//! over cumulative pitch angles, `f = P + (cos θ0·R, S, −sin θ0·R)`, instead of a quaternion
//! product per joint; the solver uses it whenever a chain has exactly this shape.

use glam::{Mat3, Quat, Vec2, Vec3};

use super::reach::Kernel;
use super::rules::NEGLIGIBLE_COLUMN;
use super::seeds::nudge_free;
use super::settings::{Method, SolverSettings};
use super::solve_loop::{Poses, Progress, clamp_length, step_scale};
use super::update::update;
use crate::joint::{doubled, half_angle_sin_cos};
use crate::{Chain, wrap_angle};
use rules::PlanarRules;

/// How far (in units of the damping `λ`) the effector and the goal must be from the yaw axis for
/// a step to turn the yaw onto the goal in closed form (see [`Planar`]'s `turn_yaw`).
pub(crate) const AXIS_CLEARANCE: f32 = 1.0;

/// Most pitch joints the fast path handles (the arm has three).
const MAX_PITCH: usize = 15;

/// A yaw-pitch chain in its own frame: origin at joint 0's pivot, axes of the root.
#[derive(Clone, Copy, Debug)]
pub(crate) struct YawPitch {
    /// World rotation of the root as a matrix (the chain's frame turns with it), and its
    /// inverse, its transpose: a point is mapped with fewer operations than by the quaternion.
    pub(crate) to_world: Mat3,
    to_local: Mat3,
    /// World position of joint 0's pivot.
    pub(crate) pivot: Vec3,
    /// Bone length after each pitch joint (to the next joint, the last one to the effector).
    pub(crate) lengths: [f32; MAX_PITCH],
    pub(crate) pitches: usize,
}

impl YawPitch {
    /// The fast path for `chain`, if it has the yaw-then-pitch shape exactly. Its angles must
    /// also pass [`angles_fit`](Self::angles_fit) on each solve.
    pub(crate) fn detect(chain: &Chain) -> Option<Self> {
        let joints = &chain.joints;
        let pitches = joints.len().checked_sub(1)?;
        if !(1..=MAX_PITCH).contains(&pitches)
            || joints[0].axis != Vec3::Y
            || joints[1].offset != Vec3::ZERO
            || joints.iter().any(|j| j.rest != Quat::IDENTITY || j.is_ball())
            || joints[1..].iter().any(|j| j.axis != Vec3::Z)
            // Its sum-of-angles form wraps angles, which agrees with composing rotations only
            // for angles of ordinary size (found by the `solver` fuzz target: a start at 1e30
            // rad, and limits at 1e15 rad that clamp an angle there). Those solve on the general
            // path; a start far out is fast again from the next solve, once wrapped.
            // It maps targets into the root frame with the inverse rotation, which matches the
            // general path's forward rotation only for a unit quaternion (fuzzing found a
            // 2e-4 gap for |q|² = 0.9998); any root the solver accepts solves correctly on the
            // general path.
            || (chain.root.rotation.length_squared() - 1.0).abs() > 1e-6
            || joints
                .iter()
                .any(|j| j.limits.is_some_and(|l| big(l.min) || big(l.max)))
        {
            return None;
        }
        let along_x = |v: Vec3| (v.y == 0.0 && v.z == 0.0).then_some(v.x);
        let mut lengths = [0.0; MAX_PITCH];
        for (k, length) in lengths.iter_mut().enumerate().take(pitches) {
            let next = joints.get(k + 2).map_or(chain.effector, |j| j.offset);
            *length = along_x(next)?;
        }
        let to_world = Mat3::from_quat(chain.root.rotation);
        Some(Self {
            to_world,
            to_local: to_world.transpose(),
            pivot: chain.root.transform_point(joints[0].offset),
            lengths,
            pitches,
        })
    }

    /// Whether the chain's angles are of ordinary size, where the sum-of-angles form agrees with
    /// composing rotations (the part of [`detect`](Self::detect) that changes from solve to
    /// solve).
    #[inline]
    pub(crate) fn angles_fit(chain: &Chain) -> bool {
        !chain.joints.iter().any(|j| big(j.angle))
    }

    /// A point in the chain's frame in the world.
    #[inline]
    pub(crate) fn world_point(&self, local: Vec3) -> Vec3 {
        self.to_world * local + self.pivot
    }

    /// A world point in the chain's frame.
    #[inline]
    pub(crate) fn local_point(&self, world: Vec3) -> Vec3 {
        self.to_local * (world - self.pivot)
    }

    /// The effector in the chain's frame, and the Jacobian's columns in that frame.
    #[inline]
    pub(crate) fn evaluate(&self, chain: &Chain, columns: &mut [Vec3]) -> Vec3 {
        let n = self.pitches;
        let mut angles = [0.0f32; MAX_PITCH + 1];
        chain.angles_into(&mut angles[..=n]);
        let (mut dr, mut ds) = ([0.0f32; MAX_PITCH], [0.0f32; MAX_PITCH]);
        let arm = planar(
            &self.lengths[..n],
            &angles[..=n],
            &mut dr[..n],
            &mut ds[..n],
        );
        for k in 0..n {
            columns[k + 1] = arm.radial(dr[k]) + Vec3::Y * ds[k];
        }
        columns[0] = arm.yaw_column();
        arm.effector()
    }
}

/// A yaw-pitch pose in closed form: the yaw's sine and cosine, and the effector's radial
/// distance `R` from the yaw axis and height `S` above the pivot, in the chain's frame.
#[derive(Clone, Copy, Debug, Default)]
struct Plane {
    sin: f32,
    cos: f32,
    r: f32,
    s: f32,
}

impl Plane {
    /// The effector, `(cos θ0·R, S, −sin θ0·R)`.
    #[inline]
    fn effector(&self) -> Vec3 {
        Vec3::new(self.cos * self.r, self.s, -self.sin * self.r)
    }

    /// A distance along the arm's plane, away from the yaw axis, as a vector.
    #[inline]
    fn radial(&self, length: f32) -> Vec3 {
        Vec3::new(self.cos * length, 0.0, -self.sin * length)
    }

    /// The yaw's Jacobian column: `R` along the tangent `(−sin θ0, 0, −cos θ0)`.
    #[inline]
    fn yaw_column(&self) -> Vec3 {
        Vec3::new(-self.sin * self.r, 0.0, -self.cos * self.r)
    }

    /// `e` in the arm's plane basis: (radial, vertical, tangential).
    #[inline]
    fn split(&self, e: Vec3) -> (f32, f32, f32) {
        (
            self.cos * e.x - self.sin * e.z,
            e.y,
            -self.sin * e.x - self.cos * e.z,
        )
    }
}

/// Forward kinematics and the Jacobian of a yaw-pitch chain from its angles (`angles[0]` the yaw,
/// then one per bone in `lengths`): the pose, and in `dr[k]`, `ds[k]` pitch joint `k`'s column
/// in the arm's plane (radial and vertical parts; joint `k` moves every bone from `k` on, so these
/// are suffix sums over cumulative pitch angles).
#[inline(always)]
fn planar(lengths: &[f32], angles: &[f32], dr: &mut [f32], ds: &mut [f32]) -> Plane {
    let n = lengths.len();
    let (sin, cos) = doubled(half_angle_sin_cos(angles[0]));
    let mut phi = 0.0;
    for k in 0..n {
        phi = wrap_angle(phi + angles[k + 1]);
        let (s, c) = doubled(half_angle_sin_cos(phi));
        dr[k] = lengths[k] * s;
        ds[k] = lengths[k] * c;
    }
    let (mut r, mut s) = (0.0, 0.0);
    for k in (0..n).rev() {
        s += dr[k];
        r += ds[k];
        dr[k] = -s;
        ds[k] = r;
    }
    Plane { sin, cos, r, s }
}

/// A free yaw-pitch chain of `N` joints (no limits, unit weights) as the solve loop's kernel: its
/// angles in fixed-size arrays, the Jacobian in the arm's plane, and the damped least-squares or
/// transpose step in closed form. In the plane basis (radial, vertical, tangential) the yaw's
/// column is purely tangential and every pitch column lies in the plane, so `JJᵀ` is a 2×2 block
/// and a scalar: the 3×3 solve of the general path becomes a 2×2 one and a division, with the same
/// result up to rounding.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Planar<const N: usize> {
    /// Bone lengths after each pitch joint (the first `N − 1` are used).
    lengths: [f32; N],
    angles: [f32; N],
    best: [f32; N],
    /// The best angles before a nudge left them.
    stash: [f32; N],
    start: [f32; N],
    plane: Plane,
    /// Pitch joint `k`'s column: radial `dr[k]`, vertical `ds[k]` (the first `N − 1` are used).
    dr: [f32; N],
    ds: [f32; N],
}

impl<const N: usize> Planar<N> {
    /// The kernel for `chain`, whose fast path is `shape` (with `N − 1` pitch joints).
    pub(crate) fn new(shape: &YawPitch, chain: &Chain) -> Self {
        debug_assert_eq!(shape.pitches + 1, N);
        let mut lengths = [0.0; N];
        lengths[..N - 1].copy_from_slice(&shape.lengths[..N - 1]);
        let mut angles = [0.0; N];
        chain.angles_into(&mut angles);
        Self {
            lengths,
            angles,
            best: angles,
            stash: angles,
            start: angles,
            plane: Plane::default(),
            dr: [0.0; N],
            ds: [0.0; N],
        }
    }

    /// Writes the kernel's angles into `chain`.
    pub(crate) fn write(&self, chain: &mut Chain) {
        chain.set_angles(&self.angles);
    }

    /// [`Kernel::step`] for the error in the plane basis (radial, vertical, tangential).
    #[inline(always)]
    fn step_in_plane(
        &mut self,
        e: (f32, f32, f32),
        settings: &SolverSettings,
        progress: &Progress,
    ) {
        let mut delta = [0.0f32; N];
        if progress.scaled {
            // Each column scaled to unit length, the step solved for the scaled joints, then
            // turned back into angles. A column below `NEGLIGIBLE_COLUMN` of the longest (the
            // yaw's with the effector on its axis) is rounding noise and stays zero, as on the
            // general path.
            let mut lengths = [0.0f32; N];
            lengths[0] = self.plane.r.abs();
            for k in 0..N - 1 {
                lengths[k + 1] = self.dr[k].hypot(self.ds[k]);
            }
            let longest = lengths.iter().fold(0.0f32, |m, &l| m.max(l));
            let floor = (NEGLIGIBLE_COLUMN * longest).max(f32::MIN_POSITIVE);
            let inverse = |length: f32| if length > floor { 1.0 / length } else { 0.0 };
            let mut scales = [0.0f32; N];
            scales[0] = inverse(lengths[0]);
            let (mut dr, mut ds) = ([0.0f32; N], [0.0f32; N]);
            for k in 0..N - 1 {
                scales[k + 1] = inverse(lengths[k + 1]);
                dr[k] = self.dr[k] * scales[k + 1];
                ds[k] = self.ds[k] * scales[k + 1];
            }
            let t = self.plane.r * scales[0];
            update(
                &mut PlanarRules {
                    t,
                    dr: &dr[..N - 1],
                    ds: &ds[..N - 1],
                    e,
                    delta: &mut delta,
                },
                settings,
                progress.control.lambda,
            );
            for (d, s) in delta.iter_mut().zip(scales) {
                *d *= s;
            }
        } else {
            let (dr, ds) = (&self.dr[..N - 1], &self.ds[..N - 1]);
            update(
                &mut PlanarRules {
                    t: self.plane.r,
                    dr,
                    ds,
                    e,
                    delta: &mut delta,
                },
                settings,
                progress.control.lambda,
            );
        }
        let scale = step_scale(&delta, progress.control.step_scale, settings.max_angle_step);
        for (angle, d) in self.angles.iter_mut().zip(delta) {
            *angle = wrap_angle(*angle + d * scale);
        }
    }
}

impl<const N: usize> Kernel for Planar<N> {
    #[inline(always)]
    fn evaluate(&mut self) -> Vec3 {
        self.plane = planar(
            &self.lengths[..N - 1],
            &self.angles,
            &mut self.dr[..N - 1],
            &mut self.ds[..N - 1],
        );
        self.plane.effector()
    }

    #[inline(always)]
    fn jacobian(&mut self, _effector: Vec3) {}

    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool {
        let (er, ey, et) = self.plane.split(e);
        let r = self.plane.r;
        let (mut gradient, mut norm) = ((r * et) * (r * et), r * r);
        for k in 0..N - 1 {
            let d = self.dr[k] * er + self.ds[k] * ey;
            gradient += d * d;
            norm += self.dr[k] * self.dr[k] + self.ds[k] * self.ds[k];
        }
        gradient <= ratio * norm * e.length_squared()
    }

    #[inline(always)]
    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress) {
        self.step_in_plane(self.plane.split(e), settings, progress);
    }

    /// The damped least-squares step, with the yaw's part done in closed form when the goal is
    /// more than `max_angle_step` round the yaw axis from the effector (as from a random start):
    /// the linearised yaw step would take several clamped iterations to get there, while
    /// turning the yaw exactly onto the goal's side of the arm's plane is the best any yaw does
    /// for the error (the distance to the goal falls with the angle between them), so it
    /// happens in one. The pitches take the damped step toward the goal as it lies in the turned
    /// plane. Smaller gaps, as in tracking, take the plain step.
    #[inline(always)]
    fn turn_yaw(
        &mut self,
        e: Vec3,
        max_error: f32,
        settings: &SolverSettings,
        progress: &Progress,
    ) -> bool {
        if settings.method != Method::DampedLeastSquares {
            return false;
        }
        let (er, ey, et) = self.plane.split(e);
        // The goal in the plane basis, seen from the side of the axis the effector is on.
        let side = if self.plane.r < 0.0 { -1.0 } else { 1.0 };
        let (along, across) = (side * (self.plane.r + er), side * et);
        // Most steps (all but the first few from afar) are settled without the arctangent:
        // `tan² gap ≤ max²` means `gap ≤ atan(max) ≤ max`.
        let max = settings.max_angle_step;
        if along > 0.0 && across * across <= max * max * along * along {
            return false;
        }
        // Near the axis the damping decides: a goal passing over the base is followed by bending
        // the arm over it, not by spinning the base round (and the effector's side of the axis
        // is not well defined there).
        let distance = (along * along + across * across).sqrt();
        let near = AXIS_CLEARANCE * progress.control.lambda;
        if distance <= near || self.plane.r.abs() <= near {
            return false;
        }
        let gap = across.atan2(along);
        if !(gap.abs() > max && gap.is_finite()) {
            return false;
        }
        // The error left once the goal lies in the plane, clamped like any step's.
        let in_plane = Vec2::new(side * distance - self.plane.r, ey);
        let in_plane = clamp_length(in_plane.extend(0.0), in_plane.length(), max_error);
        self.step_in_plane((in_plane.x, in_plane.y, 0.0), settings, progress);
        self.angles[0] = wrap_angle(self.angles[0] + gap);
        true
    }
}

impl<const N: usize> Poses for Planar<N> {
    #[inline(always)]
    fn keep_best(&mut self) {
        self.best = self.angles;
    }

    #[inline(always)]
    fn restore_best(&mut self) {
        self.angles = self.best;
    }

    fn stash_best(&mut self) {
        self.stash = self.best;
    }

    fn restore_stash(&mut self) {
        self.angles = self.stash;
    }

    fn restore_start(&mut self) {
        self.angles = self.start;
    }

    fn nudge(&mut self, seed: &mut u32) {
        nudge_free(&mut self.angles, seed);
    }
}

/// An angle too large for the fast path (see [`YawPitch::detect`]).
#[inline]
fn big(angle: f32) -> bool {
    angle.abs() > 4.0 * core::f32::consts::TAU
}

mod rules;
#[cfg(test)]
mod tests;

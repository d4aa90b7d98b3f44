//! The closed form of a hinge pair (see `two_hinge`) written once for one limb (`f32`) and for
//! four side by side (`Vec4`, the lanes of
//! [`Solver::solve_many_preferring`](crate::Solver::solve_many_preferring)), as `limb_kernel`
//! is for a ball and a hinge: the common case (an exact second angle its limits allow, the
//! first hinge's turn within its limits), each lane the same operations as one limb alone; the
//! rest flagged for `two_hinge`'s general path.

use glam::{Quat, Vec3};

use super::lane_math::{LimbMath, Q, V3, wrap};
use super::limb_kernel::elbow;
use super::report::{SolveReport, StopReason};
use crate::{AngleLimits, Chain};

/// Below this, a length counts as zero (relative to the limb's reach), as in `two_hinge`.
const EPSILON: f32 = 1e-6;

/// A hinge pair as the kernel reads it, in the chain's space. Made by [`PairJob::new`] for a
/// chain that is a [hinge pair](Chain::is_hinge_pair).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairJob {
    target: Vec3,
    /// The first hinge's pivot, and its frame at angle 0.
    pivot: Vec3,
    frame: Quat,
    first_axis: Vec3,
    first_angle: f32,
    /// The first hinge's limits: `[min, max, 1]`, or `[0, 0, 0]` without.
    first_limits: [f32; 3],
    knee: Vec3,
    second_rest: Quat,
    second_axis: Vec3,
    second_angle: f32,
    second_limits: [f32; 3],
    effector: Vec3,
    /// The pole, and `1` where there is one.
    pole: Vec3,
    poled: f32,
}

fn limits(limits: Option<AngleLimits>) -> [f32; 3] {
    limits.map_or([0.0; 3], |l| [l.min, l.max, 1.0])
}

impl PairJob {
    /// The kernel's view of a hinge pair reaching for `target`, its bend toward `pole` (else
    /// the rest pose's side).
    pub(crate) fn new(chain: &Chain, target: Vec3, pole: Option<Vec3>) -> Self {
        let (first, second) = (&chain.joints[0], &chain.joints[1]);
        Self {
            target,
            pivot: chain.root.transform_point(first.offset),
            frame: chain.root.rotation * first.rest,
            first_axis: first.axis,
            first_angle: first.angle,
            first_limits: limits(first.limits),
            knee: second.offset,
            second_rest: second.rest,
            second_axis: second.axis,
            second_angle: second.angle,
            second_limits: limits(second.limits),
            effector: chain.effector,
            pole: pole.unwrap_or(Vec3::ZERO),
            poled: if pole.is_some() { 1.0 } else { 0.0 },
        }
    }
}

/// What the kernel found for each lane: the two angles, where they put the effector, whether
/// the lane's pair is one the kernel takes.
pub(crate) struct PairPose<T: LimbMath> {
    angles: [T; 2],
    effector: V3<T>,
    error: T,
    initial_error: T,
    converged: T::Mask,
    unreachable: T::Mask,
    taken: T::Mask,
}

/// Solves the hinge pairs of `lanes` (one per lane of `T`) in closed form, each within
/// `tolerance` converged.
#[inline(always)]
pub(crate) fn solve<T: LimbMath>(lanes: &[PairJob], tolerance: f32) -> PairPose<T> {
    let scalar = |field: fn(&PairJob) -> f32| T::from_lanes(|i| field(&lanes[i]));
    let triple =
        |field: fn(&PairJob) -> [f32; 3]| [0, 1, 2].map(|k| T::from_lanes(|i| field(&lanes[i])[k]));
    let (target, pivot) = (
        V3::<T>::gather(lanes, |j| j.target),
        V3::gather(lanes, |j| j.pivot),
    );
    let frame = Q::gather(lanes, |j| j.frame);
    let inverse = frame.conjugate();
    let axis = V3::gather(lanes, |j| j.first_axis);
    let k = axis.scale(T::splat(1.0) / axis.length());
    // Everything in the first hinge's frame at angle 0, flattened into the plane across `k`:
    // the knee at `u`, the effector at `u + R(a, θ) w`.
    let rest = Q::gather(lanes, |j| j.second_rest);
    let knee = V3::gather(lanes, |j| j.knee);
    let (a, lower) = (
        rest.rotate(V3::gather(lanes, |j| j.second_axis)),
        rest.rotate(V3::gather(lanes, |j| j.effector)),
    );
    let (u, w) = (knee.off(k), lower.off(k));
    let upper: T = knee.length();
    let length = V3::<T>::gather(lanes, |j| j.effector).length();
    let reach = upper + length;
    let inner_reach = (upper.max(length) * 2.0 - reach).max(T::splat(0.0));
    let tiny = reach * EPSILON;
    let (now, then) = (scalar(|j| j.first_angle), scalar(|j| j.second_angle));
    // The effector for the two angles: the chain's own forward kinematics.
    let place = |first: T, second: T| {
        let limb = knee.add(Q::from_axis_angle(a, second).rotate(lower));
        pivot.add(frame.rotate(Q::from_axis_angle(axis, first).rotate(limb)))
    };
    let initial_error = place(now, then).sub(target).length();

    // |u + R(a, θ) w|² in the plane = c + x cos θ + y sin θ.
    let c = u.dot(u) + w.dot(w);
    let (x, y) = (u.dot(w) * 2.0, u.dot(a.cross(w)) * 2.0);
    let swing = (x * x + y * y).sqrt();
    let goal = inverse.rotate(target.sub(pivot)).off(k);
    let distance = goal.length();
    let phase = y.atan2(x);
    // The bend's sign, `sin(θ − phase)`: toward the pole seen across the line from the pivot to
    // the goal (`−(k · a) (k · (goal × pole))`), else the rest pose's (`sin(−phase)`).
    let zero = T::splat(0.0);
    let pole = inverse
        .rotate(V3::gather(lanes, |j| j.pole).sub(pivot))
        .off(k);
    let across = k.dot(goal.cross(pole));
    let toward = -across * k.dot(a);
    let at_rest = -y / swing;
    let poled = scalar(|j| j.poled).gt(zero);
    let wanted = T::select(
        poled,
        T::select(across.abs().gt(tiny), toward, zero),
        T::select(at_rest.abs().gt(T::splat(EPSILON)), at_rest, zero),
    );
    let cosine = (distance * distance - c) / swing;
    let mut taken = swing.gt(reach * reach * EPSILON) & distance.gt(tiny);
    let (second, exact) = elbow(phase, cosine, then, triple(|j| j.second_limits), wanted);
    taken = taken & exact;
    // The first hinge turns the limb onto the goal.
    let limb = u.add(Q::from_axis_angle(a, second).rotate(w));
    let turn = k.dot(limb.cross(goal)).atan2(limb.dot(goal));
    let (step, near) = wrap(turn - now);
    let first = now + step;
    let [min, max, limited] = triple(|j| j.first_limits);
    let inside = !limited.gt(zero) | (min.le(first) & first.le(max));
    taken = taken & near & inside;
    let effector = place(first, second);
    let error = effector.sub(target).length();
    let span = target.sub(pivot).length();
    PairPose {
        angles: [first, second],
        effector,
        error,
        initial_error,
        converged: error.le(T::splat(tolerance)),
        unreachable: span.gt(reach) | span.lt(inner_reach),
        taken,
    }
}

impl<T: LimbMath> PairPose<T> {
    /// Whether lane `i`'s pair is one the kernel takes.
    pub(crate) fn took(&self, i: usize) -> bool {
        T::holds(self.taken, i)
    }

    /// Poses `chain` as lane `i` found (a lane the kernel [took](Self::took)) and reports it,
    /// as `two_bone::one_pass` does.
    pub(crate) fn pose(&self, i: usize, chain: &mut Chain) -> SolveReport {
        chain.joints[0].angle = self.angles[0].lane(i);
        chain.joints[1].angle = self.angles[1].lane(i);
        let stop = if T::holds(self.converged, i) {
            StopReason::Converged
        } else if T::holds(self.unreachable, i) {
            StopReason::Unreachable
        } else {
            StopReason::Stalled
        };
        SolveReport {
            iterations: 1,
            initial_error: self.initial_error.lane(i),
            error: self.error.lane(i),
            stop,
            effector: self.effector.lane(i),
            rotation_error: f32::NAN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Frame, Joint};

    /// The kernel is the path of most hinge pairs: of random pairs (random frames, the second
    /// axis either way round, limits on the second or none) reaching for targets in their
    /// plane, with a pole or the rest pose's bend, it takes nearly all and lands them on the
    /// target.
    #[test]
    fn the_kernel_takes_most_pairs_and_meets_their_targets() {
        let mut seed = 13u32;
        let mut uniform = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut direction = || {
            Vec3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5)
                .try_normalize()
                .unwrap_or(Vec3::X)
        };
        let (mut taken, mut worst, mut far_taken) = (0, 0.0f32, 0);
        let cases = 1_000;
        for case in 0..cases {
            let axis = direction();
            let turn = |d: Vec3| Quat::from_axis_angle(d, 2.0);
            let rest = turn(direction());
            let sign = if case % 2 == 0 { 1.0 } else { -1.0 };
            let upper = direction().reject_from(axis).normalize() * 0.4;
            let mut second = Joint::revolute(upper, rest.inverse() * (sign * axis)).with_rest(rest);
            if case % 4 < 2 {
                second = second.with_limits(0.0, 3.0);
            }
            let first = Joint::revolute(Vec3::ZERO, axis).with_rest(turn(direction()));
            let mut chain = Chain::new(vec![first, second], direction() * 0.3)
                .with_root(Frame::new(direction(), turn(direction())));
            let mut posed = chain.clone();
            posed.joints[0].angle = 1.0;
            posed.joints[1].angle = posed.joints[1].admissible_angle(1.5);
            let target = posed.effector_position();
            let pole = Some(chain.base() + direction()).filter(|_| case % 3 != 0);
            let pose = solve::<f32>(&[PairJob::new(&chain, target, pole)], 1e-5);
            if pose.took(0) {
                taken += 1;
                pose.pose(0, &mut chain);
                worst = worst.max(chain.effector_position().distance(target) / chain.reach());
            }
            // Out of reach: solved for the stretch toward its projection into the plane (where
            // the second hinge's limits allow the longest limb), reported out of reach.
            let far = chain.base() + direction() * 2.0 * chain.reach();
            let pose = solve::<f32>(&[PairJob::new(&chain, far, pole)], 1e-5);
            if pose.took(0) {
                far_taken += 1;
                let report = pose.pose(0, &mut chain.clone());
                assert_eq!(report.stop, StopReason::Unreachable, "case {case}");
            }
        }
        // Measured: 1,000 of 1,000 taken, 1.1e-6 of the reach at worst; 755 far targets.
        assert!(taken >= 950, "{taken} of {cases} taken");
        assert!(worst < 1e-5, "{worst} of the reach");
        assert!(far_taken > 500, "{far_taken} far targets taken");
    }
}

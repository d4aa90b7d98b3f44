//! The closed form of a ball-and-hinge limb (see `two_bone`) written once for one limb (`f32`)
//! and for four side by side (`Vec4`, the SIMD lanes of
//! [`Solver::solve_many_preferring`](crate::Solver::solve_many_preferring)).
//!
//! The kernel takes the common case: an exact elbow angle the hinge's limits allow, a knee off
//! the line from the ball to the target, a ball turn strictly inside its swing cone (or no
//! cone), no twist range. Every other limb is flagged, and `two_bone`'s general path solves it.
//! A lane does, lane by lane, the same IEEE operations in the same order as one limb does
//! alone, and the same transcendentals: the arctangents one polynomial written for both
//! (`LimbMath::atan2`), the sines and cosines of half-angles the shared half-angle polynomials
//! (libm's, lane by lane, for the rare half-angle beyond `±π/2`), and the arcs between
//! directions take no angle at all (`Q::arc`). So a limb solved in a lane ends to the bit as
//! it ends alone.

use glam::{Quat, Vec3};

use super::lane_math::{LimbMath, Q, V3, wrap};
use super::report::{SolveReport, StopReason};
use crate::{Chain, JointKind};

/// Below this, a length or an offset from a line counts as zero (in the chain's units, relative
/// to its reach), as in `two_bone`.
const EPSILON: f32 = 1e-6;

/// One limb as the kernel reads it: the chain's values it needs, in the chain's space. Made by
/// [`LimbJob::new`] for a limb `two_bone::fits` takes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LimbJob {
    target: Vec3,
    /// The ball's pivot.
    base: Vec3,
    /// The pole, and `1` where there is one (else `0`: the knee goes to the rest pose's side).
    pole: Vec3,
    poled: f32,
    root: Quat,
    ball_rest: Quat,
    ball_rotation: Quat,
    ball_axis: Vec3,
    /// The ball's swing cone (within `[0, π)`), `-1` for none.
    cone: f32,
    /// The hinge's offset from the ball.
    knee: Vec3,
    hinge_rest: Quat,
    hinge_axis: Vec3,
    effector: Vec3,
    angle: f32,
    /// The hinge's limits, and `1` where it has them (else `0`).
    min: f32,
    max: f32,
    limited: f32,
    /// The way the knee bends where its limits say (`bend::bend_sign`), else `0`.
    bend_sign: f32,
}

impl LimbJob {
    /// The kernel's view of a limb `two_bone::fits` takes, reaching for `target` with its knee
    /// toward `pole`, or without one toward the rest pose's side; `None` for a ball with a
    /// twist range (the general path's).
    pub(crate) fn new(chain: &Chain, target: Vec3, pole: Option<Vec3>) -> Option<Self> {
        let (ball, hinge) = (&chain.joints[0], &chain.joints[1]);
        let JointKind::Ball { rotation, swing } = ball.kind else {
            return None;
        };
        if ball.limits.is_some() {
            return None;
        }
        let cone = match swing {
            Some(cone) if cone < core::f32::consts::PI => cone,
            _ => -1.0,
        };
        let (min, max, limited) = hinge
            .limits
            .map_or((0.0, 0.0, 0.0), |l| (l.min, l.max, 1.0));
        Some(Self {
            target,
            base: chain.root.transform_point(ball.offset),
            pole: pole.unwrap_or(Vec3::ZERO),
            poled: if pole.is_some() { 1.0 } else { 0.0 },
            root: chain.root.rotation,
            ball_rest: ball.rest,
            ball_rotation: rotation,
            ball_axis: ball.axis,
            cone,
            knee: hinge.offset,
            hinge_rest: hinge.rest,
            hinge_axis: hinge.axis,
            effector: chain.effector,
            angle: hinge.angle,
            min,
            max,
            limited,
            bend_sign: super::bend::bend_sign(hinge).unwrap_or(0.0),
        })
    }
}

/// The side the rest pose's knee bends to, as `bend::limb_rest_side` finds it, in the ball's
/// rest frame: from the knee's offset `u`, the lower bone `w`, the knee's axis `a` and the way
/// it bends (`sign`, `0` for neither); and whether there is one (lengths below `tiny` count as
/// none).
#[inline(always)]
fn rest_side<T: LimbMath>(u: V3<T>, w: V3<T>, a: V3<T>, sign: T, tiny: T) -> (V3<T>, T::Mask) {
    let one = T::splat(1.0);
    let limb = u.add(w);
    let limb_length = limb.length();
    let out = u.off(limb.scale(one / limb_length));
    let out_length = out.length();
    let hinge = a.cross(w).scale(-sign);
    let hinge_length = hinge.length();
    let (has_out, has_hinge) = (out_length.gt(tiny), hinge_length.gt(tiny));
    // The knee's offset, fading into the hinge's side as the rest pose straightens.
    let share = (out_length / (u.length() * super::bend::CLEAR)).min(one);
    let (out, hinge) = (out.scale(one / out_length), hinge.scale(one / hinge_length));
    let mixed = out.scale(share).add(hinge.scale(one - share));
    let mixed_length = mixed.length();
    let side = V3::select(
        has_out & has_hinge,
        mixed.scale(one / mixed_length),
        V3::select(has_out, out.scale(share), hinge),
    );
    let found = limb_length.gt(tiny)
        & (has_out | has_hinge)
        & (!(has_out & has_hinge) | mixed_length.gt(tiny));
    (side, found)
}

/// What the kernel found for each lane: the ball's rotation (its sign nearest the last) and the
/// hinge's angle, where they put the effector, and whether the lane's limb is one the kernel
/// takes (`taken`; where not, the rest is meaningless).
pub(crate) struct LimbPose<T: LimbMath> {
    rotation: Q<T>,
    angle: T,
    effector: V3<T>,
    error: T,
    initial_error: T,
    converged: T::Mask,
    unreachable: T::Mask,
    pub(crate) taken: T::Mask,
}

/// Solves the limbs of `lanes` (one per lane of `T`; unused lanes may repeat one) in closed
/// form, each within `tolerance` converged.
#[inline(always)]
pub(crate) fn solve<T: LimbMath>(lanes: &[LimbJob], tolerance: f32) -> LimbPose<T> {
    let scalar = |field: fn(&LimbJob) -> f32| T::from_lanes(|i| field(&lanes[i]));
    let (target, base) = (
        V3::<T>::gather(lanes, |j| j.target),
        V3::gather(lanes, |j| j.base),
    );
    let parent = Q::<T>::gather(lanes, |j| j.root).mul(Q::gather(lanes, |j| j.ball_rest));
    let present = Q::gather(lanes, |j| j.ball_rotation);
    let hinge_rest = Q::gather(lanes, |j| j.hinge_rest);
    let (u, a, w) = (
        V3::gather(lanes, |j| j.knee),
        hinge_rest.rotate(V3::gather(lanes, |j| j.hinge_axis)),
        hinge_rest.rotate(V3::gather(lanes, |j| j.effector)),
    );
    let now = scalar(|j| j.angle);
    // The reach (no fixed joints: the two bones' lengths), and the hole round the base a long
    // bone leaves.
    let upper: T = u.length();
    let lower = V3::<T>::gather(lanes, |j| j.effector).length();
    let reach = upper + lower;
    let inner_reach = (upper.max(lower) * 2.0 - reach).max(T::splat(0.0));
    let tiny = reach * EPSILON;
    // The side the knee goes to: toward the pole, or the rest pose's side.
    let poled = scalar(|j| j.poled).gt(T::splat(0.0));
    let (rest, found) = rest_side(u, w, a, scalar(|j| j.bend_sign), tiny);
    let pole = V3::gather(lanes, |j| j.pole).sub(base);
    let side = V3::select(poled, pole, parent.rotate(rest));
    // The limb from the ball to the effector, in the ball's turned frame, at an elbow angle.
    let limb = |angle: T| u.add(Q::from_axis_angle(a, angle).rotate(w));
    let initial = base.add(parent.mul(present).rotate(limb(now)));
    let initial_error = initial.sub(target).length();

    // |u + R(a, θ) w|² = c + x cos θ + y sin θ = c + swing·cos(θ − phase).
    let along = a.scale(a.dot(w));
    let across = w.sub(along);
    let c = u.dot(u) + w.dot(w) + u.dot(along) * 2.0;
    let (x, y) = (u.dot(across) * 2.0, u.dot(a.cross(across)) * 2.0);
    let swing = (x * x + y * y).sqrt();
    let phase = y.atan2(x);
    let offset = target.sub(base);
    let distance = offset.length();
    let cosine = (distance * distance - c) / swing;
    let mut taken = (poled | found) & swing.gt(reach * reach * EPSILON);
    let limits = [scalar(|j| j.min), scalar(|j| j.max), scalar(|j| j.limited)];
    let (angle, exact) = elbow(phase, cosine, now, limits, T::splat(0.0));
    taken = taken & exact;

    // The limb's line turned onto the target's (the shortest arc), then round it so that the
    // knee lies toward `side`.
    let bent = limb(angle);
    let bent_length = bent.length();
    taken = taken & bent_length.gt(tiny) & distance.gt(tiny);
    let line = offset.scale(T::splat(1.0) / distance);
    let from = bent.scale(T::splat(1.0) / bent_length);
    let (aim, apart) = Q::arc(from, line);
    let (knee, wanted) = (aim.rotate(u).off(line), side.off(line));
    // Straight (the knee on the line): the side the knee would go to as it bends, so that a
    // stretched limb does not spin about its line (where the hinge's limits say which way).
    // (Each of these only where a lane needs it: a lane's values are the same either way.)
    let straight = knee.length().le(tiny);
    let bend = if T::any(straight) {
        let sign = scalar(|j| j.bend_sign);
        let bending = aim
            .rotate(a.cross(Q::from_axis_angle(a, angle).rotate(w)).scale(-sign))
            .off(line);
        V3::select(straight, bending, knee)
    } else {
        knee
    };
    let (bend_length, wanted_length) = (bend.length(), wanted.length());
    let sided = bend_length.gt(tiny) & wanted_length.gt(T::splat(EPSILON));
    // The roll: the arc from the knee's side to the wanted one, about the line itself; with no
    // side to turn to, the roll nearest the ball's present one (its present turn's twist about
    // the line).
    let one = T::splat(1.0);
    let (toward, across) = Q::arc(
        bend.scale(one / bend_length),
        wanted.scale(one / wanted_length),
    );
    let roll = if T::any(!sided) {
        let present_roll = parent.mul(present).mul(aim.conjugate());
        Q::select(sided, toward, present_roll)
    } else {
        toward
    };
    let roll = Q {
        v: line.scale(line.dot(roll.v)),
        w: roll.w,
    };
    let roll_length = roll.dot(roll);
    taken = taken & apart & (!sided | across) & roll_length.gt(T::splat(1e-12));
    let world = roll.normalize().mul(aim);
    let turn = parent.conjugate().mul(world).normalize();
    // Strictly inside the cone: a turn at its edge is the general path's (it projects).
    let axis = V3::gather(lanes, |j| j.ball_axis);
    // (The cone's cosine from the half-angle polynomials, a rounding or two from libm's: a turn
    // within 1e-6 of the edge is the general path's too.)
    let cone = scalar(|j| j.cone);
    let (sin, cos) = (cone * 0.5).sin_cos();
    let edge = (cos - sin) * (cos + sin) + T::splat(1e-6);
    let cone_cos = T::select(cone.lt(T::splat(0.0)), T::splat(-2.0), edge);
    taken = taken & turn.rotate(axis).dot(axis).ge(cone_cos);
    // The sign nearest the last (a blend reads it).
    let flip = turn.dot(present).lt(T::splat(0.0));
    let sign = T::select(flip, T::splat(-1.0), T::splat(1.0));
    let rotation = Q {
        v: turn.v.scale(sign),
        w: turn.w * sign,
    };
    let effector = base.add(parent.mul(rotation).rotate(bent));
    let error = effector.sub(target).length();
    LimbPose {
        rotation,
        angle,
        effector,
        error,
        initial_error,
        converged: error.le(T::splat(tolerance)),
        unreachable: distance.gt(reach) | distance.lt(inner_reach),
        taken,
    }
}

/// The elbow angle of `two_bone::elbow_angle` for a limb whose length is `√(c + swing·cos(θ −
/// phase))` and a target at `cosine = (d² − c) / swing`, where the hinge's limits (`[min, max,
/// limited]`, `limited` `1` where it has them) allow the angle that meets the target or, out
/// of reach, comes nearest it: within reach, one of the two exact ones, `phase ± acos(cosine)`
/// (of two, the one bending the `wanted` way, the sign of `sin(θ − phase)`, `0` for either,
/// else the nearer the present angle `now`); beyond, the longest limb (`phase`); inside the
/// inner reach, the shortest (`phase + π`). Each as the hinge holds it (inside its limits' turn,
/// or nearest `now`). Also whether there was one (and every angle within the kernel's `±3π`).
#[inline(always)]
pub(super) fn elbow<T: LimbMath>(
    phase: T,
    cosine: T,
    now: T,
    limits: [T; 3],
    wanted: T,
) -> (T, T::Mask) {
    let one = T::splat(1.0);
    let (exact, found) = exact_elbow(phase, cosine.acos(), now, limits, wanted);
    let (far, near) = (cosine.gt(one), cosine.lt(-one));
    // (Worked out only where a lane needs them: a lane's values are the same either way.)
    if !T::any(far | near) {
        return (exact, found);
    }
    let (longest, longest_found) = held_angle(phase, now, limits);
    let (shortest, shortest_found) =
        held_angle(phase + T::splat(core::f32::consts::PI), now, limits);
    let angle = T::select(far, longest, T::select(near, shortest, exact));
    let reachable = !far & !near;
    let found = (reachable & found) | (far & longest_found) | (near & shortest_found);
    (angle, found)
}

/// `theta` as the hinge holds it (see [`elbow`]), and whether its limits allow it.
#[inline(always)]
fn held_angle<T: LimbMath>(theta: T, now: T, [min, max, limited]: [T; 3]) -> (T, T::Mask) {
    let limited = limited.gt(T::splat(0.0));
    let middle = (min + max) * 0.5;
    let (from_middle, middle_ok) = wrap(theta - middle);
    let (from_now, now_ok) = wrap(theta - now);
    let angle = T::select(limited, middle + from_middle, now + from_now);
    let inside = !limited | (min.le(angle) & angle.le(max));
    let ok = (limited & middle_ok) | (!limited & now_ok);
    (angle, inside & ok)
}

/// [`elbow`] within reach: of `phase ± spread`, as there.
#[inline(always)]
fn exact_elbow<T: LimbMath>(
    phase: T,
    spread: T,
    now: T,
    [min, max, limited]: [T; 3],
    wanted: T,
) -> (T, T::Mask) {
    let zero = T::splat(0.0);
    let limited = limited.gt(zero);
    let middle = (min + max) * 0.5;
    let held = |theta: T| {
        let (from_middle, middle_ok) = wrap(theta - middle);
        let (from_now, now_ok) = wrap(theta - now);
        let angle = T::select(limited, middle + from_middle, now + from_now);
        let inside = !limited | (min.le(angle) & angle.le(max));
        (angle, inside, (limited & middle_ok) | (!limited & now_ok))
    };
    // (`first` bends the positive way, `second` the negative.)
    let (first, first_inside, first_ok) = held(phase + spread);
    let (second, second_inside, second_ok) = held(phase - spread);
    let (first_away, first_near) = wrap(first - now);
    let (second_away, second_near) = wrap(second - now);
    let both = first_inside & second_inside;
    let either = wanted.gt(zero) | wanted.lt(zero);
    let pick_second = (second_inside & !first_inside)
        | (both & wanted.lt(zero))
        | (both & !either & second_away.abs().lt(first_away.abs()));
    let found = first_ok & second_ok & first_near & second_near & (first_inside | second_inside);
    (T::select(pick_second, second, first), found)
}

impl<T: LimbMath> LimbPose<T> {
    /// Whether lane `i`'s limb is one the kernel takes.
    pub(crate) fn took(&self, i: usize) -> bool {
        T::holds(self.taken, i)
    }

    /// Poses `chain` as lane `i` found (a lane the kernel [took](Self::took)) and reports it:
    /// one pass, as `two_bone::one_pass` reports.
    pub(crate) fn pose(&self, i: usize, chain: &mut Chain) -> SolveReport {
        if let JointKind::Ball { rotation, .. } = &mut chain.joints[0].kind {
            *rotation = self.rotation.lane(i);
        }
        chain.joints[1].angle = self.angle.lane(i);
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

    /// The kernel is the path of most limbs, not a rare one: of random ball-and-hinge limbs
    /// (random frames, elbow limits or none) reaching for targets some pose reaches, with a
    /// random pole or the rest pose's bend, it takes nearly all, and lands them on the target;
    /// a target out of reach gets the stretch toward it.
    #[test]
    fn the_kernel_takes_most_reachable_limbs_and_meets_their_targets() {
        let mut seed = 11u32;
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
            let (upper, axis) = (direction() * 0.4, direction());
            let lower = direction().reject_from(axis).normalize() * 0.3;
            let turn = |d: Vec3| Quat::from_axis_angle(d, 2.0);
            let mut hinge = Joint::revolute(upper, axis).with_rest(turn(direction()));
            if case % 2 == 0 {
                hinge = hinge.with_limits(-3.0, 0.0);
            }
            let ball = Joint::ball(Vec3::ZERO, upper.normalize()).with_rest(turn(direction()));
            let mut chain = Chain::new(vec![ball, hinge], lower)
                .with_root(Frame::new(direction(), turn(direction())));
            let mut posed = chain.clone();
            posed.joints[0] = posed.joints[0].with_rotation(turn(direction()));
            posed.joints[1].angle = posed.joints[1].admissible_angle(-1.5);
            let target = posed.effector_position();
            // A pole, or (every third) the rest pose's bend.
            let pole = Some(chain.base() + direction()).filter(|_| case % 3 != 0);
            let job = LimbJob::new(&chain, target, pole).expect("no twist range");
            let pose = solve::<f32>(&[job], 1e-5);
            if pose.took(0) {
                taken += 1;
                pose.pose(0, &mut chain);
                worst = worst.max(chain.effector_position().distance(target) / chain.reach());
            }
            // Out of reach: the stretch toward it, reported out of reach, where the elbow's
            // limits allow the longest limb (else the general path's).
            let far = chain.base() + direction() * 2.0 * chain.reach();
            let job = LimbJob::new(&chain, far, pole).expect("no twist range");
            let pose = solve::<f32>(&[job], 1e-5);
            if pose.took(0) {
                far_taken += 1;
                let report = pose.pose(0, &mut chain);
                assert_eq!(report.stop, StopReason::Unreachable, "case {case}");
                let line = (far - chain.base()).normalize();
                let off = (report.effector - chain.base()).reject_from(line).length();
                assert!(off < 1e-5, "case {case}: {off} off the line to the target");
            }
        }
        // Measured: 1,000 of 1,000 taken, 5.8e-7 of the reach at worst; 747 far targets.
        assert!(taken >= 950, "{taken} of {cases} taken");
        assert!(worst < 1e-5, "{worst} of the reach");
        assert!(far_taken > 500, "{far_taken} far targets taken");
    }
}

//! [`Preference`]: what a solve prefers among the poses that reach its target.

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::Vec3;

use crate::IkError;

/// What a solve prefers among the poses that reach the target: objectives met in the null space
/// of the reach task ([`Solver::solve_preferring`](crate::Solver::solve_preferring)), so that they never cost the effector its
/// target (to first order, with the reach corrected every iteration).
///
/// # Example
/// ```
/// use jacobian_ik::{Chain, Joint, Preference, Solver, SolverSettings, glam::Vec3};
///
/// // A shoulder (a yaw, a pitch and a roll about the upper arm) and an elbow: four joints for a
/// // point, so the arm can swing round the line from the shoulder to the target without the
/// // hand moving. The pole decides where the elbow goes on that circle.
/// let mut arm = Chain::new(
///     vec![
///         Joint::revolute(Vec3::ZERO, Vec3::Y),
///         Joint::revolute(Vec3::ZERO, Vec3::Z),
///         Joint::revolute(Vec3::ZERO, Vec3::X),
///         Joint::revolute(Vec3::X, Vec3::Z).with_limits(0.0, 2.5),
///     ],
///     Vec3::X,
/// );
/// let target = Vec3::new(1.2, 0.0, 0.6);
/// let mut solver = Solver::new(SolverSettings::default());
/// let up = Preference::pole(Vec3::new(0.6, 2.0, 0.3));
/// let report = solver.solve_preferring(&mut arm, target, &up).unwrap();
/// assert!(report.converged(), "{report:?}");
/// let mut frames = vec![Default::default(); 4];
/// arm.joint_frames(&mut frames);
/// assert!(frames[3].translation.y > 0.5, "the elbow is up: {}", frames[3].translation);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub struct Preference {
    /// A point (world space, like the target) the limb's bend turns toward: the pivot of
    /// [`pole_joint`](Self::pole_joint) is pulled toward it (the knee forward, the elbow out).
    pub pole: Option<Vec3>,
    /// The joint whose pivot the pole pulls; `None`: the chain's knee, the joint pivot farthest
    /// from both the base and the effector at the current pose.
    pub pole_joint: Option<usize>,
    /// How strongly the joints are pulled back toward rest (angle 0, a ball's identity: for a
    /// chain layered over an animation, the animated pose), so that redundant joints do not
    /// wander: the share of the way back each iteration would go, in `[0, 1]`; `0` is off.
    pub rest_pull: f32,
    /// Where neither a pole nor a rest pull is asked for: keep the chain's spare freedom at its
    /// rest pose's, so that it does not drift from solve to solve. For a chain layered over an
    /// animation the rest pose is the animated pose: the limb keeps the bend the animation gives
    /// it.
    ///
    /// - A limb of exactly a ball and a hinge: solved in closed form, in one pass (the hinge's
    ///   angle from the triangle, the ball aiming the limb with the knee on that side): a
    ///   reachable target is met to rounding. The same holds with a [`pole`](Self::pole) for
    ///   the side. Where the ball's limits would cut the aim, the iterative solve runs instead.
    /// - Another chain with one ball above its knee: after the
    ///   solve, in closed form, the limb is swung round the line from the ball to its effector
    ///   (which leaves the effector exactly where it is) toward the side its rest pose bends to
    ///   (the rest knee's offset from the rest pose's own line; where the rest pose is nearly
    ///   straight, the side a one-way knee hinge bends to), at most 0.2 rad a solve.
    /// - A chain with two balls or more (a neck and a head): the null-space pass with a rest pull
    ///   of 0.2, holding the effector on the target, or where the stretch toward a target out of
    ///   reach left it; a solve that ends short otherwise takes the twist of each ball about the
    ///   line to the effector out, in closed form.
    /// - A limb of exactly two hinges about parallel axes (a planar limb): solved in closed form,
    ///   in one pass, its effector on the target's projection into the limb's plane, the knee
    ///   on the side the rest pose bends to (or the [`pole`](Self::pole)'s): a reachable target
    ///   in that plane is met to rounding. Where the first hinge's limits would cut the turn,
    ///   the iterative solve runs instead.
    /// - A lone ball (a neck aiming a point ahead of the face): aimed in closed form, by the
    ///   shortest arc from its rest pose onto the target's direction, so its roll about the
    ///   line of sight never wanders; clamped to its cone where its effector lies along its
    ///   axis, else, where the limits bind, the iterative solve runs.
    /// - Another chain of hinges is left as the solve leaves it.
    pub keep_bend: bool,
}

impl Preference {
    /// A pole and nothing else.
    #[must_use]
    pub fn pole(point: Vec3) -> Self {
        Self {
            pole: Some(point),
            ..Self::default()
        }
    }

    /// This preference with a pull toward rest (see [`rest_pull`](Self::rest_pull)).
    #[must_use]
    pub fn with_rest_pull(mut self, pull: f32) -> Self {
        self.rest_pull = pull;
        self
    }

    /// Only the bend kept (see [`keep_bend`](Self::keep_bend)).
    #[must_use]
    pub fn keeping_bend() -> Self {
        Self {
            keep_bend: true,
            ..Self::default()
        }
    }

    /// Whether it asks for anything.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pole.is_none() && self.rest_pull == 0.0 && !self.keep_bend
    }

    /// Whether it asks for the null-space pass (a pole or a rest pull), which overrides
    /// [`keep_bend`](Self::keep_bend).
    pub(super) fn needs_pass(&self) -> bool {
        self.pole.is_some() || self.rest_pull != 0.0
    }

    pub(super) fn validate(&self, joints: usize) -> Result<(), IkError> {
        let pole_ok =
            self.pole.is_none_or(|p| p.is_finite()) && self.pole_joint.is_none_or(|j| j < joints);
        if pole_ok && (0.0..=1.0).contains(&self.rest_pull) {
            Ok(())
        } else {
            Err(IkError::InvalidPreference)
        }
    }
}

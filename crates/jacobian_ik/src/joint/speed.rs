//! Bounded joint speed: a joint moved toward another pose of itself by at most an angle.

use glam::Quat;

use super::{Joint, JointKind};
use crate::bounds::wrap_angle;

impl Joint {
    /// This joint turned from its own angle (a hinge) or rotation (a ball) toward `solved`'s by
    /// at most `max_turn` radians: all the way when it is nearer than that, else that far along
    /// the shortest way (a hinge without limits the short way round the circle, a ball along
    /// the slerp). What a speed limit draws: `max_turn` is the speed times the step's time.
    /// Everything but the turn is `solved`'s.
    ///
    /// ```
    /// use jacobian_ik::{Joint, glam::Vec3};
    ///
    /// let before = Joint::revolute(Vec3::X, Vec3::Z).with_angle(0.1);
    /// let solved = before.with_angle(1.0);
    /// assert!((before.turned_toward(&solved, 0.25).angle - 0.35).abs() < 1e-6);
    /// assert_eq!(before.turned_toward(&solved, 2.0).angle, 1.0);
    /// ```
    #[must_use]
    pub fn turned_toward(&self, solved: &Joint, max_turn: f32) -> Joint {
        let max_turn = max_turn.max(0.0);
        match (self.kind, solved.kind) {
            (JointKind::Hinge, JointKind::Hinge) => {
                let delta = solved.angle - self.angle;
                let delta = if solved.limits.is_none() {
                    wrap_angle(delta)
                } else {
                    delta
                };
                if delta.abs() <= max_turn {
                    return *solved;
                }
                let angle = self.angle + max_turn.copysign(delta);
                solved.with_angle(solved.admissible_angle(angle))
            }
            (JointKind::Ball { rotation: from, .. }, JointKind::Ball { rotation: to, .. }) => {
                let turn = from.angle_between(to);
                if turn <= max_turn || turn.is_nan() {
                    return *solved;
                }
                let toward: Quat = from.slerp(to, max_turn / turn).normalize();
                // The sign nearest the last, as a solve keeps it (a blend reads it).
                let toward = if toward.dot(from) < 0.0 {
                    -toward
                } else {
                    toward
                };
                solved.with_rotation(solved.admissible_rotation(toward))
            }
            _ => *solved,
        }
    }
}

//! [`Solver::solve_preferring`]: a solve, then what the preference asks for among the poses
//! that reach the target (the null-space pass of `secondary`, or the kept bend of `bend`).

use glam::Vec3;

use super::limb_kernel::{self, LimbJob};
use super::limb_lanes::LaneLimb;
use super::pair_kernel::{self, PairJob};
use super::{Preference, SolveReport, Solver, StopReason, aim, bend, two_bone, two_hinge};
use crate::{Chain, IkError};

/// The rest pull [`Preference::keep_bend`] asks of a chain with two balls or more.
const KEPT_BEND_PULL: f32 = 0.2;

impl Solver {
    /// [`solve`](Self::solve), then, once the target is reached, the pose moved toward what
    /// `preference` asks for without leaving the target: every iteration the step
    /// `Δθ = J⁺e + (I − J⁺J) z`, where `z` moves the pole joint's pivot toward the pole and
    /// the joints toward rest, and `I − J⁺J` (with the damped pseudo-inverse `J⁺`) keeps only
    /// the part of it that does not move the effector to first order; `J⁺e` corrects what is
    /// left of the reach error. The pass runs in the same loop as every solve (its line
    /// search, stall test and budget of `max_iterations`), judging a pose by its distance to
    /// the target and what is left of the preference; it stops once the step is below `10⁻⁴`
    /// rad with the target met, or when no step improves the pose. Limits hold (a joint is
    /// clamped inside them). If the pose ended outside the tolerance (a limit cut the
    /// null-space motion short), the reach is solved again from there, so the report's error
    /// is never above the tolerance because of the preference. A chain that does not reach its
    /// target is left as [`solve`](Self::solve) left it: it has no motion to spare. The
    /// report's `iterations` count both passes.
    ///
    /// A preference with neither a pole nor a rest pull but with
    /// [`keep_bend`](Preference::keep_bend) runs no pass: after the solve (reached or not) the
    /// limb is swung round the line from its ball to its effector toward its rest pose's bend,
    /// in closed form, leaving the effector where the solve left it; the swing counts as one
    /// iteration when it turned the limb.
    ///
    /// # Errors
    /// As [`solve`](Self::solve), and [`IkError::InvalidPreference`] for a non-finite pole, a
    /// pole joint past the chain's end or a rest pull outside `[0, 1]`.
    pub fn solve_preferring(
        &mut self,
        chain: &mut Chain,
        target: Vec3,
        preference: &Preference,
    ) -> Result<SolveReport, IkError> {
        preference.validate(chain.len())?;
        if let Some(report) = self.two_bone(chain, target, preference)? {
            return Ok(report);
        }
        let mut report = self.solve(chain, target)?;
        let tolerance = self.settings.tolerance;
        let reached = report.stop == StopReason::Converged;
        let stretched = report.stop == StopReason::Unreachable;
        let balls = bend::moving_balls(chain);
        // The pass's preference and the point it holds the effector at.
        let (pass, hold) = if preference.needs_pass() {
            if !reached {
                return Ok(report);
            }
            (*preference, target)
        } else if preference.keep_bend && balls > 1 && (reached || stretched) {
            // More spare freedom than one swing: all of it kept near rest, in the null space of
            // holding the effector on the target, or where the stretch toward it left it.
            let pull = Preference::default().with_rest_pull(KEPT_BEND_PULL);
            (pull, if reached { target } else { report.effector })
        } else {
            let kept = preference.keep_bend
                && if balls > 1 {
                    self.bend.untwist(chain, target, tolerance)
                } else {
                    self.bend.keep(chain, target, tolerance)
                };
            if kept {
                report.iterations += 1;
                report.effector = chain.effector_position();
                report.error = report.effector.distance(target);
            }
            return Ok(report);
        };
        self.bend.save(chain);
        let iterations = self.secondary.prefer(&self.settings, chain, hold, &pass);
        let error = chain.effector_position().distance(target);
        if stretched {
            // Held near the stretch: kept unless it lost more than the tolerance of it.
            if error <= report.error + tolerance {
                report.iterations += iterations;
                report.error = error;
                report.effector = chain.effector_position();
            } else {
                self.bend.restore(chain);
            }
            return Ok(report);
        }
        report.iterations += iterations;
        report.error = error;
        report.effector = chain.effector_position();
        if error > self.settings.tolerance {
            let again = self.solve(chain, target)?;
            report = SolveReport {
                iterations: report.iterations + again.iterations,
                initial_error: report.initial_error,
                ..again
            };
        }
        Ok(report)
    }

    /// A limb of a ball and a hinge, or of two hinges about parallel axes, with a pole or a
    /// kept bend and nothing else asked: solved in closed form ([`two_bone`], [`two_hinge`]),
    /// its knee toward the pole or the rest pose's side; a lone ball aimed ([`aim`]). `None`
    /// where the closed form does not apply (another shape, a ball's limits in the way, no side
    /// to bend to): the iterative solve then runs.
    fn two_bone(
        &mut self,
        chain: &mut Chain,
        target: Vec3,
        preference: &Preference,
    ) -> Result<Option<SolveReport>, IkError> {
        if !asks_closed_form(preference) {
            return Ok(None);
        }
        if chain.len() == 1 && chain.is_closed_form_limb() {
            // A lone ball: aimed (a pole has nothing to bend).
            self.check_once(chain, target)?;
            return Ok(aim::solve(chain, target, self.settings.tolerance));
        }
        let base = chain.root.transform_point(chain.joints[0].offset);
        let tolerance = self.settings.tolerance;
        if chain.is_hinge_pair() {
            self.check_once(chain, target)?;
            // The common case: the kernel of the lanes, one limb wide.
            let pose = pair_kernel::solve::<f32>(
                &[PairJob::new(chain, target, preference.pole)],
                tolerance,
            );
            if pose.took(0) {
                return Ok(Some(pose.pose(0, chain)));
            }
            let side = preference.pole.map(|pole| pole - base);
            return Ok(two_hinge::solve(chain, target, side, tolerance));
        }
        if !two_bone::fits(chain) {
            return Ok(None);
        }
        self.check_once(chain, target)?;
        if let Some(job) = LimbJob::new(chain, target, preference.pole) {
            // The common case: the kernel of the lanes, one limb wide.
            let pose = limb_kernel::solve::<f32>(&[job], tolerance);
            if pose.took(0) {
                return Ok(Some(pose.pose(0, chain)));
            }
        }
        Ok(limb_side(chain, base, preference)
            .and_then(|side| two_bone::solve(chain, target, side, tolerance)))
    }

    /// What a kernel of the lanes needs to solve `chain` as
    /// [`solve_preferring`](Self::solve_preferring) would in closed form, when it would: with a
    /// pole or a kept bend and nothing else asked, a valid ball and hinge (`two_bone`) without
    /// a twist range on the ball, or a valid hinge pair (`two_hinge`). `None` for every other
    /// chain. Errors are `solve_preferring`'s, in its order.
    pub(super) fn limb_job(
        &self,
        chain: &Chain,
        target: Vec3,
        preference: &Preference,
    ) -> Result<Option<LaneLimb>, IkError> {
        preference.validate(chain.len())?;
        if !asks_closed_form(preference) || chain.len() != 2 {
            return Ok(None);
        }
        if chain.is_hinge_pair() {
            self.check_once(chain, target)?;
            return Ok(Some(LaneLimb::Pair(PairJob::new(
                chain,
                target,
                preference.pole,
            ))));
        }
        if !two_bone::fits(chain) {
            return Ok(None);
        }
        self.check_once(chain, target)?;
        Ok(LimbJob::new(chain, target, preference.pole).map(LaneLimb::Ball))
    }
}

/// Whether `preference` leaves a closed-form limb to its closed form: a pole (on the limb's
/// knee) or a kept bend, and nothing else.
fn asks_closed_form(preference: &Preference) -> bool {
    (preference.pole.is_some() || preference.keep_bend)
        && preference.rest_pull == 0.0
        && preference.pole_joint.is_none_or(|j| j == 1)
}

/// The side a ball-and-hinge limb's knee goes to: toward the pole (from the limb's `base`), or
/// the rest pose's.
fn limb_side(chain: &Chain, base: Vec3, preference: &Preference) -> Option<Vec3> {
    match preference.pole {
        Some(pole) => Some(pole - base),
        None => bend::limb_rest_side(chain),
    }
}

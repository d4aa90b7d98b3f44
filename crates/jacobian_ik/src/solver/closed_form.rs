//! Which chains [`Solver::solve_preferring`](crate::Solver::solve_preferring) solves in
//! closed form: the limbs of `two_bone`, `two_hinge` and `aim`.

use crate::{Chain, Joint};

impl Chain {
    /// Whether the chain is a limb that
    /// [`Solver::solve_preferring`](crate::Solver::solve_preferring) solves in closed form
    /// under a pole or a kept bend: a ball and then a hinge, both free to move (weight 1), a
    /// [hinge pair](Self::is_hinge_pair), or a lone ball (aimed). (A ball's limits may still
    /// send a ball and a hinge down the iterative path.)
    #[must_use]
    pub fn is_closed_form_limb(&self) -> bool {
        match self.joints.as_slice() {
            [ball] => ball.is_ball() && ball.weight == 1.0,
            [ball, hinge] if ball.is_ball() => {
                !hinge.is_ball() && ball.weight == 1.0 && hinge.weight == 1.0
            }
            _ => self.is_hinge_pair(),
        }
    }

    /// Whether the chain is two hinges about parallel axes, both free to move (weight 1): the
    /// second's axis, in the first's frame, along the first's own (either way round), whatever
    /// the first's angle. Such a limb moves in one plane, and
    /// [`Preference::keep_bend`](crate::Preference::keep_bend) or a pole solves it in closed
    /// form.
    #[must_use]
    pub fn is_hinge_pair(&self) -> bool {
        let [first, second] = self.joints.as_slice() else {
            return false;
        };
        let hinge = |j: &Joint| !j.is_ball() && !j.is_fixed() && j.weight == 1.0;
        hinge(first)
            && hinge(second)
            && (second.rest * second.axis).cross(first.axis).length() <= 1e-5
    }
}

//! [`Solver::solve_many_preferring`]: limbs of a ball and a hinge solved in closed form four at
//! a time, one limb per SIMD lane (`limb_kernel` on glam's `Vec4`), everything else one by one
//! with [`Solver::solve_preferring`].

use glam::{Vec3, Vec4};

use super::limb_kernel::{self, LimbJob};
use super::{Preference, SolveReport, Solver};
use crate::{Chain, IkError};

/// A limb waiting for its lane.
struct Slot<'c> {
    index: usize,
    chain: &'c mut Chain,
    target: Vec3,
    preference: &'c Preference,
    job: LimbJob,
}

impl Solver {
    /// Solves every `(chain, target, preference)` triple as
    /// [`solve_preferring`](Self::solve_preferring) would one after the other, and hands each
    /// result to `done` with the triple's index (each index once, not in order).
    ///
    /// The limbs `solve_preferring` solves in closed form as a ball and a hinge (a pole or a
    /// kept bend and nothing else asked, no twist range on the ball) run four at a time in SIMD
    /// lanes, and each ends as it would alone: the same pose and report to the bit (the lanes do
    /// the same operations in the same order, and a limb the lanes' kernel does not take, such
    /// as one whose target no elbow angle within the limits reaches, is solved alone from its
    /// start instead). Every other triple, and every error, is `solve_preferring`'s own.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Joint, Preference, Solver, glam::Vec3};
    ///
    /// // Legs: a hip ball, a knee hinge bending backward, shins of two lengths.
    /// let leg = |shin: f32| {
    ///     let knee = Joint::revolute(Vec3::new(0.0, -0.45, 0.0), Vec3::X).with_limits(0.0, 2.5);
    ///     Chain::new(vec![Joint::ball(Vec3::ZERO, Vec3::NEG_Y), knee], Vec3::new(0.0, -shin, 0.0))
    /// };
    /// let mut legs: Vec<Chain> = (0..6).map(|i| leg(0.4 + 0.01 * i as f32)).collect();
    /// let pole = Preference::pole(Vec3::new(0.0, -0.4, 1.0));
    /// let target = Vec3::new(0.1, -0.7, 0.2);
    /// let mut solver = Solver::default();
    /// solver.solve_many_preferring(legs.iter_mut().map(|leg| (leg, target, &pole)), |_, report| {
    ///     assert!(report.expect("valid limbs").converged());
    /// });
    /// for leg in &legs {
    ///     assert!(leg.effector_position().distance(target) < 1e-5);
    /// }
    /// ```
    pub fn solve_many_preferring<'c, I, F>(&mut self, jobs: I, mut done: F)
    where
        I: IntoIterator<Item = (&'c mut Chain, Vec3, &'c Preference)>,
        F: FnMut(usize, Result<SolveReport, IkError>),
    {
        let mut slots: [Option<Slot<'c>>; 4] = [None, None, None, None];
        let mut filled = 0;
        for (index, (chain, target, preference)) in jobs.into_iter().enumerate() {
            match self.limb_job(chain, target, preference) {
                Err(error) => done(index, Err(error)),
                Ok(None) => done(index, self.solve_preferring(chain, target, preference)),
                Ok(Some(job)) => {
                    slots[filled] = Some(Slot {
                        index,
                        chain,
                        target,
                        preference,
                        job,
                    });
                    filled += 1;
                    if filled == slots.len() {
                        self.run_limbs(&mut slots, &mut done);
                        filled = 0;
                    }
                }
            }
        }
        if filled > 0 {
            self.run_limbs(&mut slots, &mut done);
        }
    }

    /// Solves the limbs in `slots` (the first ones filled) in the lanes, empties the slots.
    fn run_limbs(
        &mut self,
        slots: &mut [Option<Slot<'_>>; 4],
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        let Some(first) = slots[0].as_ref().map(|slot| slot.job) else {
            return;
        };
        // An empty lane solves the first limb again, and its result is dropped.
        let jobs: [LimbJob; 4] =
            core::array::from_fn(|i| slots[i].as_ref().map_or(first, |slot| slot.job));
        let pose = limb_kernel::solve::<Vec4>(&jobs, self.settings.tolerance);
        for (lane, slot) in slots.iter_mut().enumerate() {
            let Some(Slot {
                index,
                chain,
                target,
                preference,
                ..
            }) = slot.take()
            else {
                continue;
            };
            if pose.took(lane) {
                done(index, Ok(pose.pose(lane, chain)));
            } else {
                // The chain still holds its start: this is the solve it would have had alone.
                done(index, self.solve_preferring(chain, target, preference));
            }
        }
    }
}

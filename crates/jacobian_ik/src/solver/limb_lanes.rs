//! [`Solver::solve_many_preferring`]: two-bone limbs solved in closed form four at a time, one
//! limb per SIMD lane (`limb_kernel` for a ball and a hinge, `pair_kernel` for a hinge pair, on
//! glam's `Vec4`), everything else one by one with [`Solver::solve_preferring`].

use glam::{Vec3, Vec4};

use super::limb_kernel::{self, LimbJob, LimbPose};
use super::pair_kernel::{self, PairJob, PairPose};
use super::{Preference, SolveReport, Solver};
use crate::{Chain, IkError};

/// A limb one of the lanes' kernels takes, as it reads it.
#[derive(Clone, Copy, Debug)]
pub(crate) enum LaneLimb {
    /// A ball and a hinge.
    Ball(LimbJob),
    /// Two hinges about parallel axes.
    Pair(PairJob),
}

/// A kernel of the lanes: its job, and what it found for four lanes.
trait Kernel: Copy {
    type Pose;
    fn solve(jobs: &[Self; 4], tolerance: f32) -> Self::Pose;
    fn took(pose: &Self::Pose, lane: usize) -> bool;
    fn pose(pose: &Self::Pose, lane: usize, chain: &mut Chain) -> SolveReport;
}

impl Kernel for LimbJob {
    type Pose = LimbPose<Vec4>;
    fn solve(jobs: &[Self; 4], tolerance: f32) -> Self::Pose {
        limb_kernel::solve(jobs, tolerance)
    }
    fn took(pose: &Self::Pose, lane: usize) -> bool {
        pose.took(lane)
    }
    fn pose(pose: &Self::Pose, lane: usize, chain: &mut Chain) -> SolveReport {
        pose.pose(lane, chain)
    }
}

impl Kernel for PairJob {
    type Pose = PairPose<Vec4>;
    fn solve(jobs: &[Self; 4], tolerance: f32) -> Self::Pose {
        pair_kernel::solve(jobs, tolerance)
    }
    fn took(pose: &Self::Pose, lane: usize) -> bool {
        pose.took(lane)
    }
    fn pose(pose: &Self::Pose, lane: usize, chain: &mut Chain) -> SolveReport {
        pose.pose(lane, chain)
    }
}

/// A limb waiting for its lane.
struct Slot<'c, J> {
    index: usize,
    chain: &'c mut Chain,
    target: Vec3,
    preference: &'c Preference,
    job: J,
}

/// Four lanes of one kernel, filled one limb at a time.
struct Lanes<'c, J> {
    slots: [Option<Slot<'c, J>>; 4],
    filled: usize,
}

impl<'c, J: Kernel> Lanes<'c, J> {
    fn new() -> Self {
        Self {
            slots: [None, None, None, None],
            filled: 0,
        }
    }

    /// Puts a limb in the next lane, and solves the four once they are full.
    fn add(
        &mut self,
        solver: &mut Solver,
        slot: Slot<'c, J>,
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        self.slots[self.filled] = Some(slot);
        self.filled += 1;
        if self.filled == self.slots.len() {
            self.run(solver, done);
        }
    }

    /// Solves the limbs in the lanes, and empties them.
    fn run(
        &mut self,
        solver: &mut Solver,
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        self.filled = 0;
        let Some(first) = self.slots[0].as_ref().map(|slot| slot.job) else {
            return;
        };
        // An empty lane solves the first limb again, and its result is dropped.
        let jobs: [J; 4] =
            core::array::from_fn(|i| self.slots[i].as_ref().map_or(first, |slot| slot.job));
        let pose = J::solve(&jobs, solver.settings.tolerance);
        for (lane, slot) in self.slots.iter_mut().enumerate() {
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
            if J::took(&pose, lane) {
                done(index, Ok(J::pose(&pose, lane, chain)));
            } else {
                // The chain still holds its start: this is the solve it would have had alone.
                done(index, solver.solve_preferring(chain, target, preference));
            }
        }
    }
}

impl Solver {
    /// Solves every `(chain, target, preference)` triple as
    /// [`solve_preferring`](Self::solve_preferring) would one after the other, and hands each
    /// result to `done` with the triple's index (each index once, not in order).
    ///
    /// The limbs `solve_preferring` solves in closed form as two bones (a pole or a kept bend
    /// and nothing else asked; a ball and a hinge without a twist range on the ball, or two
    /// hinges about parallel axes) run four at a time in SIMD lanes, and each ends as it would
    /// alone: the same pose and report to the bit (`solve_preferring` runs the same kernel one
    /// limb wide, so the lanes do the same operations in the same order; a limb the kernel does
    /// not take, such as one whose target no elbow angle within the limits reaches, is solved
    /// alone from its start instead). Every other triple, and every error, is
    /// `solve_preferring`'s own.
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
        let mut balls = Lanes::<LimbJob>::new();
        let mut pairs = Lanes::<PairJob>::new();
        for (index, (chain, target, preference)) in jobs.into_iter().enumerate() {
            match self.limb_job(chain, target, preference) {
                Err(error) => done(index, Err(error)),
                Ok(None) => done(index, self.solve_preferring(chain, target, preference)),
                Ok(Some(LaneLimb::Ball(job))) => {
                    let slot = Slot {
                        index,
                        chain,
                        target,
                        preference,
                        job,
                    };
                    balls.add(self, slot, &mut done);
                }
                Ok(Some(LaneLimb::Pair(job))) => {
                    let slot = Slot {
                        index,
                        chain,
                        target,
                        preference,
                        job,
                    };
                    pairs.add(self, slot, &mut done);
                }
            }
        }
        balls.run(self, &mut done);
        pairs.run(self, &mut done);
    }
}

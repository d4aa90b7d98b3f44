//! The iterative solve of one chain: [`Solver`], its settings and its report. The loop lives in
//! `solve_loop`, the kernels it runs in `general` (any chain) and `yaw_pitch` (the closed-form
//! arm), the SIMD lanes of [`Solver::solve_many`] in `batch`.

mod aim;
mod batch;
mod bend;
mod closed_form;
mod general;
mod lane_math;
mod limb_kernel;
mod limb_lanes;
mod pair_kernel;
mod poses;
mod preference;
mod preferring;
mod reach;
mod report;
mod rules;
mod secondary;
mod seeds;
mod settings;
mod solve_loop;
mod two_bone;
mod two_hinge;
pub(crate) mod update;
mod yaw_pitch;

use glam::Vec3;

use crate::bounds::MAX_COORDINATE;
use crate::{Chain, Goal, IkError, Skeleton, SkeletonSolver};
use general::{General, Workspace};
pub(crate) use poses::PoseStore;
pub use preference::Preference;
use reach::{Reach, ReachTask};
pub use report::{SolveReport, StopReason};
use secondary::SecondaryWork;
pub(crate) use seeds::{clamp_into_limits, has_limits, nudge, seed_pose};
pub use settings::{Method, SolverSettings};
use solve_loop::Outcome;
pub(crate) use solve_loop::{Objective, Poses, Progress, ReachLimits, Sample, clamp_length, run};
use yaw_pitch::{Planar, YawPitch};

/// An IK solver: its settings plus a workspace reused across solves.
///
/// After the first solve of a chain with `n` joints, solving chains of up to `n` joints allocates
/// nothing. Keep one `Solver` per thread (or per chain) and call [`solve`](Self::solve) every
/// frame; it warm-starts from the chain's current angles.
///
/// # Example
/// ```
/// use jacobian_ik::{Chain, Solver, SolverSettings, glam::Vec3};
///
/// let mut arm = Chain::arm([1.0, 0.8, 0.6]);
/// let mut solver = Solver::new(SolverSettings::damped_least_squares(0.1));
/// let target = Vec3::new(1.2, 0.9, -0.5);
/// let report = solver.solve(&mut arm, target).expect("finite input");
/// assert!(report.converged(), "{report:?}");
/// assert!(arm.effector_position().distance(target) <= 1e-4);
/// ```
#[derive(Clone, Debug, Default)]
pub struct Solver {
    /// The settings every solve uses.
    pub settings: SolverSettings,
    work: Workspace,
    /// The last chain's validated shape.
    shape: Shape,
    /// The shapes validated before it (at most [`SPARE_SHAPES`], the newest first): a solver
    /// that takes turns among a few kinds of chain (a crowd of two or three rigs) finds each
    /// one's again instead of validating it anew.
    spare_shapes: Vec<Shape>,
    /// [`solve_pose`](Self::solve_pose) solves the chain as a one-effector skeleton.
    pose: PoseWork,
    /// [`solve_preferring`](Self::solve_preferring)'s null-space pass.
    secondary: SecondaryWork,
    /// [`solve_preferring`](Self::solve_preferring)'s kept bend.
    bend: bend::BendWork,
}

/// The chain as a skeleton, and its solver, kept for the next pose solve.
#[derive(Clone, Debug, Default)]
struct PoseWork {
    skeleton: Skeleton,
    solver: SkeletonSolver,
}

/// What a solve works out from a chain's structure (everything but the angles), kept for the
/// next solve: a tracking chain is the same chain every frame, so its validation, fast-path
/// detection and reach need not be redone.
#[derive(Clone, Debug, Default)]
struct Shape {
    /// The chain these were worked out for; its angles are not compared.
    chain: Chain,
    reach: f32,
    /// [`Chain::inner_reach`].
    inner: f32,
    base: Vec3,
    /// The fast path, if the shape has one (whether today's angles allow it is checked anew).
    yaw_pitch: Option<YawPitch>,
    free_chain: bool,
    /// [`Chain::has_balls`].
    balls: bool,
}

/// How many shapes a [`Solver`] keeps besides the last chain's.
const SPARE_SHAPES: usize = 3;

/// Whether two joint kinds are the same structure: both hinges, or both balls with the same
/// swing cone (a ball's rotation is state, like an angle, and is not compared).
fn same_kind(a: &crate::JointKind, b: &crate::JointKind) -> bool {
    use crate::JointKind::{Ball, Hinge};
    match (a, b) {
        (Hinge, Hinge) => true,
        (Ball { swing: a, .. }, Ball { swing: b, .. }) => a == b,
        _ => false,
    }
}

impl Shape {
    /// Whether `chain` has this shape: bit-for-bit the same root, effector and joints but for
    /// their angles (a NaN never matches, so a broken chain is always validated anew).
    fn matches(&self, chain: &Chain) -> bool {
        let same = |a: &crate::Joint, b: &crate::Joint| {
            a.offset == b.offset
                && a.rest == b.rest
                && a.axis == b.axis
                && a.limits == b.limits
                && a.weight == b.weight
                && same_kind(&a.kind, &b.kind)
        };
        self.chain.len() == chain.len()
            && !chain.is_empty()
            && self.chain.root == chain.root
            && self.chain.effector == chain.effector
            && self
                .chain
                .joints
                .iter()
                .zip(&chain.joints)
                .all(|(a, b)| same(a, b))
    }
}

impl Solver {
    /// Validates a solve's input (the shape only when it differs from the last chain's, which
    /// it then keeps): the checks [`solve`](Self::solve) makes before it touches anything.
    #[inline]
    pub(crate) fn check(&mut self, chain: &Chain, target: Vec3) -> Result<(), IkError> {
        self.check_chain(chain, target)?;
        self.settings.validate()
    }

    /// The same checks as [`check`](Self::check), without keeping the chain's shape: for a
    /// solve that needs nothing worked out from it (the closed-form limb), whose chains over an
    /// animation have new rest rotations every frame, so that a kept shape would be compared,
    /// missed and copied anew each time.
    #[inline]
    pub(crate) fn check_once(&self, chain: &Chain, target: Vec3) -> Result<(), IkError> {
        if !target.is_finite() || target.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        chain.validate()?;
        self.settings.validate()
    }

    /// [`check`](Self::check) but for the settings (which [`solve_many`](Self::solve_many)
    /// checks once for all its pairs).
    #[inline]
    pub(crate) fn check_chain(&mut self, chain: &Chain, target: Vec3) -> Result<(), IkError> {
        if !target.is_finite() || target.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        if self.shape.matches(chain) || self.recall_shape(chain) {
            // The structure was validated before; only the angles are new.
            if let Some(index) = chain.joints.iter().position(|j| !j.angle.is_finite()) {
                return Err(IkError::NonFiniteJoint { index });
            }
            if self.shape.balls {
                // A ball's rotation is state, like an angle: checked every solve.
                for (index, joint) in chain.joints.iter().enumerate() {
                    joint.validate(index)?;
                }
            }
        } else {
            chain.validate()?;
            self.remember_shape(chain);
        }
        Ok(())
    }

    /// Keeps `chain`'s shape (validated) as the current one: the last one joins the spares, the
    /// oldest spare's buffers take the new one.
    fn remember_shape(&mut self, chain: &Chain) {
        // Every shape's buffer has room for the longest chain so far (made or grown
        // together), so that once the longest chain was solved, taking turns among shapes
        // allocates nothing.
        let least = core::iter::once(&self.shape)
            .chain(&self.spare_shapes)
            .map(|s| s.chain.joints.capacity())
            .min()
            .unwrap_or(0);
        if self.spare_shapes.len() < SPARE_SHAPES || least < chain.len() {
            self.spare_shapes.resize_with(SPARE_SHAPES, Shape::default);
            let most = core::iter::once(&self.shape)
                .chain(&self.spare_shapes)
                .map(|s| s.chain.joints.capacity())
                .max()
                .unwrap_or(0);
            let room = most.max(chain.len());
            for shape in core::iter::once(&mut self.shape).chain(&mut self.spare_shapes) {
                let joints = &mut shape.chain.joints;
                joints.reserve_exact(room - joints.len());
            }
        }
        // The last shape joins the spares; the oldest spare's buffers take the new one.
        let oldest = self.spare_shapes.pop().unwrap_or_default();
        let last = core::mem::replace(&mut self.shape, oldest);
        self.spare_shapes.insert(0, last);
        // Field by field: `Chain`'s derived `clone_from` would allocate a new `Vec`.
        self.shape.chain.root = chain.root;
        self.shape.chain.effector = chain.effector;
        self.shape.chain.joints.clone_from(&chain.joints);
        self.shape.reach = chain.reach();
        self.shape.inner = chain.inner_reach();
        self.shape.base = chain.base();
        self.shape.yaw_pitch = YawPitch::detect(chain);
        self.shape.free_chain = chain.is_free();
        self.shape.balls = chain.has_balls();
    }

    /// Makes the spare shape `chain` has, if one has it, the current one. Returns whether one had.
    fn recall_shape(&mut self, chain: &Chain) -> bool {
        let Some(at) = self.spare_shapes.iter().position(|s| s.matches(chain)) else {
            return false;
        };
        // The current shape takes the recalled one's place among the spares.
        core::mem::swap(&mut self.shape, &mut self.spare_shapes[at]);
        true
    }

    /// A solver with these settings and an empty workspace.
    #[must_use]
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Moves `chain`'s joint angles so that its effector reaches for `target` (world space).
    ///
    /// Each iteration: forward kinematics, the error `e = goal − effector` (clamped, see
    /// [`SolverSettings::max_error_step`]), the Jacobian, the method's `Δθ`, scaled down to
    /// [`SolverSettings::max_angle_step`], then the angles are moved; a joint whose update would
    /// cross one of its limits is held at the limit and the update recomputed for the others, so
    /// limits are never crossed and never cause a flip (unlimited angles are wrapped into
    /// `[-π, π]`). Joint [`weight`](crate::Joint::weight)s make the update the weighted
    /// least-norm one. A joint with limits that starts outside them is first brought inside
    /// (limits turned on with the pose past them); a joint of weight 0 never moves. The goal
    /// is the target itself, or, for a target beyond [`Chain::reach`], the point at full reach
    /// on the line from [`Chain::base`] to it (for one inside [`Chain::inner_reach`], the
    /// nearest point of that sphere): the radial part of the error could never be removed there
    /// and would only shake the stretched pose. Such a solve stops with
    /// [`StopReason::Unreachable`] once the effector is within the tolerance of the closest
    /// point of the reach sphere (worked out without cancelling the long distances, so it holds
    /// for targets out to [`MAX_COORDINATE`]), or once no joint can bring it nearer to first
    /// order with the misalignment left worth less than the tolerance, and a nudge from there
    /// finds nothing nearer (a chain whose bones cannot all line up never reaches `reach`; a
    /// chain stretched straight away from the target is at such a pose too, the farthest, and
    /// the nudge turns it round).
    ///
    /// When two iterations running each remove less than 30 % of the error, the solver adapts
    /// instead of giving up, in this order: damped least squares divides its `λ` by ten (down to
    /// `10⁻⁴ × reach`; a smaller `λ` converges faster where the solution sits near a singular
    /// pose); then every Jacobian column is normalized so that a joint with a short lever (the
    /// base yaw while the effector is near its axis) moves as readily as the others (a column
    /// below `10⁻⁵` of the longest, such as that of a joint whose axis passes through the
    /// effector, is rounding noise and counts as zero rather than being blown up); then, if no
    /// joint can move the effector along the error at all (`Jᵀe ≈ 0`, a saddle such as the arm
    /// stretched away from the target) or the best error has not improved for six iterations, the
    /// joints are nudged by a deterministic pseudo-random amount, at most eight times. An iteration
    /// that makes the error worse is undone and retried with half the step (a backtracking line
    /// search). The chain is left in the best pose seen, so the final error never exceeds the
    /// initial one. The solve is a deterministic function of its inputs.
    ///
    /// A joint limit can hold the chain away from a target it could reach by another way round,
    /// or leave it a slow path there. A chain with limits whose attempt ends short of the target
    /// (stalled, or out of its `max_iterations`) starts again from a seed pose inside the
    /// limits, with `max_iterations` of its own, up to [`SolverSettings::restarts`] times: the
    /// first seed is the middle of every joint's range, the next points of a Halton sequence
    /// over the ranges (frozen joints stay). It ends in the best pose of all; its `iterations`
    /// count every restart's. A chain without limits never restarts.
    ///
    /// [`StopReason::IterationBudget`] means that calling again continues, and the loop checks
    /// it: the attempt's best error, falling for another `max_iterations` at its rate over the
    /// last quarter of the budget or more, must fall below three quarters of what it is, and the
    /// pose returned must be that attempt's; otherwise the solve reports
    /// [`StopReason::Stalled`]. [`solve_many`](Self::solve_many)'s lanes apply the same rule.
    ///
    /// Chains shaped like [`Chain::arm`] (a yaw about +Y, then pitch joints about +Z on
    /// bones along +X, no rest rotations) take a closed-form path for forward kinematics and the
    /// Jacobian; other chains take the general one. Both give the same steps up to rounding,
    /// but for one: on such an arm with no limits and unit weights, a damped least-squares step
    /// whose goal is more than [`SolverSettings::max_angle_step`] round the yaw axis from the
    /// effector (seen from the side of the axis the effector is on; as from a random start, not
    /// in tracking) turns the yaw exactly onto it, the best any yaw does for that goal, and
    /// moves the pitches by the damped step toward the goal as it then lies in the arm's plane.
    /// The linearised step would spend several clamped iterations on that turn (from random
    /// starts this takes the mean from 8.5 iterations to 6.2). Where the goal or the effector is
    /// within `λ` of the yaw axis the damped step is taken as it is: a target passing over the
    /// base is followed by bending the arm over it, not by spinning the base round.
    ///
    /// # Errors
    /// [`IkError`] if the target, the chain or the settings are unusable (non-finite values,
    /// no joints, bad axes or limits); the chain is then not touched.
    pub fn solve(&mut self, chain: &mut Chain, target: Vec3) -> Result<SolveReport, IkError> {
        self.check(chain, target)?;
        let settings = self.settings;

        let (reach, inner, base) = (self.shape.reach, self.shape.inner, self.shape.base);
        let distance = target.distance(base);
        let reachable = (inner..=reach).contains(&distance);
        let goal = if reachable {
            target
        } else if distance > reach {
            base + (target - base) * (reach / distance)
        } else if distance > 0.0 {
            // In the hole round the base: the nearest point of its sphere.
            base + (target - base) * (inner / distance)
        } else {
            target
        };
        // The yaw-pitch fast path works in the chain's own frame; errors and steps are the same
        // there, since both methods are invariant under a rotation of the task space.
        let yaw_pitch = self
            .shape
            .yaw_pitch
            .as_ref()
            .filter(|_| YawPitch::angles_fit(chain));
        let (goal, target) = match yaw_pitch {
            Some(f) if reachable => {
                let local = f.local_point(target);
                (local, local)
            }
            Some(f) => (f.local_point(goal), f.local_point(target)),
            None => (goal, target),
        };
        let base = match yaw_pitch {
            Some(f) => f.local_point(base),
            None => base,
        };
        let task = ReachTask {
            goal,
            target,
            base,
            distance,
            reachable,
            reach,
            inner,
            limits: ReachLimits::new(&settings, reach),
        };
        let mut progress = Progress::new(settings.damping, self.shape.free_chain);
        // A free arm solved by damped least squares or the transpose runs on fixed-size arrays
        // ([`Chain::arm`] is the 4-joint case); everything else on the general path.
        let fixed = progress.free_chain
            && matches!(
                settings.method,
                Method::DampedLeastSquares | Method::JacobianTranspose
            );
        let planar = yaw_pitch.filter(|_| fixed);
        let outcome = match (planar, chain.len()) {
            (Some(f), 4) => run_planar::<4>(f, chain, &settings, &task, &mut progress),
            (Some(f), 2) => run_planar::<2>(f, chain, &settings, &task, &mut progress),
            (Some(f), 3) => run_planar::<3>(f, chain, &settings, &task, &mut progress),
            (Some(f), 5) => run_planar::<5>(f, chain, &settings, &task, &mut progress),
            _ => {
                let mut kernel =
                    General::new(chain, &mut self.work, yaw_pitch, progress.free_chain);
                run(
                    &mut Reach::new(&mut kernel, &task),
                    &settings,
                    &task.limits,
                    &mut progress,
                )
            }
        };
        Ok(SolveReport {
            iterations: outcome.iterations,
            initial_error: outcome.initial_error,
            error: outcome.error,
            stop: outcome.stop,
            effector: match yaw_pitch {
                Some(f) => f.world_point(outcome.point),
                None => outcome.point,
            },
            rotation_error: 0.0,
        })
    }
}

impl Solver {
    /// Moves `chain`'s joint angles so that its effector frame (the tool frame: position
    /// [`Chain::effector`], rotation [`Chain::effector_rotation`]) reaches `goal`: a position
    /// and, if the goal has one, a rotation (a 6D goal), met within
    /// [`SolverSettings::tolerance`] and the goal's
    /// [`angle_tolerance`](Goal::angle_tolerance). A position-only goal is
    /// [`solve`](Self::solve).
    ///
    /// A 6D goal runs the loop of [`solve`](Self::solve) (line search, damping schedule, limits
    /// inside the step, nudges, restarts out of limit traps) on the 6-row task of the chain as a
    /// one-effector [`Skeleton`]; the report's [`rotation_error`](SolveReport::rotation_error)
    /// is the angle left, its `error` the weighted task error (position and
    /// `rotation_weight × angle`).
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Goal, IkError, Joint, Solver, SolverSettings};
    /// use jacobian_ik::glam::{Quat, Vec3};
    ///
    /// // Six joints, a tool frame turned on the last: reach a pose another set of angles gives.
    /// let axes = [Vec3::Y, Vec3::Z, Vec3::Z, Vec3::X, Vec3::Z, Vec3::X];
    /// let joints = axes
    ///     .iter()
    ///     .enumerate()
    ///     .map(|(i, &a)| Joint::revolute(if i > 1 { Vec3::X * 0.5 } else { Vec3::ZERO }, a))
    ///     .collect();
    /// let mut chain = Chain::new(joints, Vec3::X * 0.2)
    ///     .with_effector_rotation(Quat::from_rotation_y(0.3));
    /// let mut posed = chain.clone();
    /// posed.set_angles(&[0.4, 0.3, -0.6, 0.5, 0.7, -0.2]);
    /// let aim = posed.effector_frame();
    ///
    /// let mut solver = Solver::new(SolverSettings::default());
    /// let goal = Goal::pose(aim.translation, aim.rotation).with_angle_tolerance(1e-3);
    /// let report = solver.solve_pose(&mut chain, &goal)?;
    /// assert!(report.converged(), "{report:?}");
    /// assert!(report.rotation_error <= 1e-3);
    /// assert!(chain.effector_position().distance(aim.translation) <= 1e-4);
    /// # Ok::<(), IkError>(())
    /// ```
    ///
    /// # Errors
    /// [`IkError`] if the goal, the chain or the settings are unusable; the chain is then not
    /// touched.
    pub fn solve_pose(&mut self, chain: &mut Chain, goal: &Goal) -> Result<SolveReport, IkError> {
        if goal.rotation.is_none() {
            goal.validate(0)?;
            return self.solve(chain, goal.position);
        }
        chain.validate()?;
        let work = &mut self.pose;
        work.skeleton.set_chain(chain);
        work.solver.settings = self.settings;
        let report = work
            .solver
            .solve(&mut work.skeleton, core::slice::from_ref(goal))?;
        for (joint, solved) in chain.joints.iter_mut().zip(&work.skeleton.joints) {
            joint.take_pose(solved);
        }
        Ok(report)
    }
}

/// A free yaw-pitch chain of `N` joints solved on fixed-size arrays, its angles written back.
fn run_planar<const N: usize>(
    shape: &YawPitch,
    chain: &mut Chain,
    settings: &SolverSettings,
    task: &ReachTask,
    progress: &mut Progress,
) -> Outcome<Vec3> {
    let mut kernel = Planar::<N>::new(shape, chain);
    let outcome = run(
        &mut Reach::new(&mut kernel, task),
        settings,
        &task.limits,
        progress,
    );
    kernel.write(chain);
    outcome
}

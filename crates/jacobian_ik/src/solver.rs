//! The iterative solve: settings, the reusable workspace, and the report.

use glam::Vec3;

use crate::batch::LaneJob;
use crate::yaw_pitch::{Planar, YawPitch};
use crate::{
    Chain, Frame, IkError, adaptive_damped_step, damped_least_squares_step,
    jacobian_transpose_step, pseudo_inverse_step, selectively_damped_step, wrap_angle,
};

/// How each iteration turns the error into joint updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// `Δθ = α Jᵀe` with Buss's `α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩`: cheap per iteration,
    /// converges linearly (slowly when the Jacobian is badly conditioned).
    JacobianTranspose,
    /// `Δθ = Jᵀ(JJᵀ + λ²I)⁻¹e` with `λ` = [`SolverSettings::damping`]: converges in few
    /// iterations and stays smooth near singular poses.
    #[default]
    DampedLeastSquares,
    /// Damped least squares with `λ` grown only near singular poses: `λ² = λ_max²(1 −
    /// (σ_min/ε)²)` below `ε` = [`SolverSettings::singular_threshold`], else 0, with `λ_max` =
    /// [`SolverSettings::damping`] (Chiaverini's rule, as in KDL's weighted DLS). Fast where the
    /// arm is well-conditioned, smooth where it is not. See [`adaptive_damped_step`](crate::adaptive_damped_step).
    AdaptiveDampedLeastSquares,
    /// Selectively damped least squares (Buss & Kim 2005): each singular direction clamped by
    /// how far it would swing the effector; no damping constant. See
    /// [`selectively_damped_step`](crate::selectively_damped_step).
    SelectivelyDampedLeastSquares,
    /// The pseudo-inverse `Δθ = J⁺e` (near-zero singular values cut off): the undamped
    /// reference, fast far from singular poses and jittery near them.
    PseudoInverse,
}

impl Method {
    /// Every method, for tools and tests that try them all.
    pub const ALL: [Method; 5] = [
        Method::JacobianTranspose,
        Method::DampedLeastSquares,
        Method::AdaptiveDampedLeastSquares,
        Method::SelectivelyDampedLeastSquares,
        Method::PseudoInverse,
    ];

    /// Whether [`SolverSettings::damping`] is this method's `λ` (or `λ_max`).
    #[must_use]
    pub fn is_damped(self) -> bool {
        matches!(
            self,
            Method::DampedLeastSquares | Method::AdaptiveDampedLeastSquares
        )
    }
}

/// What a solve does: method, damping, budget, tolerance and Buss's per-iteration clamps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings {
    /// The update rule.
    pub method: Method,
    /// `λ` for [`Method::DampedLeastSquares`], in the chain's length units. Larger is smoother
    /// and slower. `0` is allowed (the least-squares step, floored at singular poses). When a
    /// solve stops making progress it lowers `λ` for the rest of that solve (see
    /// [`Solver::solve`]).
    pub damping: f32,
    /// At most this many iterations (Jacobian evaluations) per solve.
    pub max_iterations: u32,
    /// Stop once the effector is this close to the target (absolute distance).
    pub tolerance: f32,
    /// Clamp the error vector to this length each iteration (Buss's `D_max`);
    /// `f32::INFINITY` turns it off. Whatever the setting, the error is also clamped to twice the
    /// chain's reach, which no reachable target exceeds.
    pub max_error_step: f32,
    /// Scale each update so that no joint turns more than this (radians) in one iteration. One
    /// exception: a free yaw-pitch arm solved by damped least squares turns its yaw onto a goal
    /// more than this far round the axis in one step (see [`Solver::solve`]), since that turn is
    /// exact, not a linearisation.
    pub max_angle_step: f32,
    /// `ε` of [`Method::AdaptiveDampedLeastSquares`]: below this smallest singular value of the
    /// Jacobian (chain length units), damping sets in.
    pub singular_threshold: f32,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            method: Method::DampedLeastSquares,
            damping: 0.1,
            max_iterations: 100,
            tolerance: 1e-4,
            max_error_step: f32::INFINITY,
            max_angle_step: 0.5,
            singular_threshold: 0.25,
        }
    }
}

impl SolverSettings {
    /// Damped least squares with damping `λ`, other settings default.
    #[must_use]
    pub fn damped_least_squares(damping: f32) -> Self {
        Self {
            method: Method::DampedLeastSquares,
            damping,
            ..Self::default()
        }
    }

    /// Jacobian transpose, other settings default.
    #[must_use]
    pub fn jacobian_transpose() -> Self {
        Self {
            method: Method::JacobianTranspose,
            ..Self::default()
        }
    }

    /// These settings with another tolerance.
    #[must_use]
    pub fn with_tolerance(mut self, tolerance: f32) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// These settings with another iteration budget.
    #[must_use]
    pub fn with_max_iterations(mut self, max_iterations: u32) -> Self {
        self.max_iterations = max_iterations;
        self
    }

    pub(crate) fn validate(&self) -> Result<(), IkError> {
        let non_negative = |v: f32| v >= 0.0; // false for NaN
        if non_negative(self.damping)
            && self.damping.is_finite()
            && non_negative(self.tolerance)
            && self.max_error_step > 0.0
            && self.max_angle_step > 0.0
            && self.singular_threshold > 0.0
            && self.singular_threshold.is_finite()
        {
            Ok(())
        } else {
            Err(IkError::InvalidSettings)
        }
    }
}

/// Why a solve stopped. The reason is checked against the pose the chain is left in (the best
/// one the solve saw), not the last one it tried.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// The effector is within the tolerance of the target (whether or not the target is within
    /// the reach sphere).
    Converged,
    /// The iteration budget ran out while the error was still falling. Calling again (next
    /// frame, warm-started) continues. A solve that used its budget without improving on its
    /// start is [`Stalled`](Self::Stalled) instead.
    IterationBudget,
    /// Neither within tolerance nor as close as the chain can get: the error stopped falling
    /// short of the target, and nudging the pose out of the stuck configuration did not help (a
    /// joint limit in the way, axes that cannot reach it).
    Stalled,
    /// The target is out of the chain's reach (farther from its base than [`Chain::reach`], or
    /// nearer than [`Chain::inner_reach`]) and the effector is within the tolerance of the
    /// closest any pose gets (`|t − base| − reach` from it for a chain that can stretch toward
    /// it), or, for a chain whose bones cannot all line up toward it, at a pose no joint can
    /// improve to first order and a nudge from which found nothing nearer.
    Unreachable,
}

/// What a solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Iterations taken (Jacobian evaluations); 0 when the chain started within tolerance.
    pub iterations: u32,
    /// Distance from the effector to the target at the start.
    pub initial_error: f32,
    /// Distance from the effector to the target at the end. Never larger than
    /// [`initial_error`](Self::initial_error): the solver keeps the best pose it saw. For an
    /// unreachable target it is at least the distance from the target to the reach sphere.
    pub error: f32,
    /// Why it stopped.
    pub stop: StopReason,
    /// Where the effector ended (world space, like the target): the position in the pose the
    /// chain was left in, as the solve computed it, so a caller need not run forward
    /// kinematics again.
    pub effector: Vec3,
}

impl SolveReport {
    /// Whether the effector ended within tolerance.
    #[inline]
    #[must_use]
    pub fn converged(&self) -> bool {
        self.stop == StopReason::Converged
    }
}

/// Largest absolute coordinate accepted for targets, roots and offsets. Beyond it squared
/// distances would overflow `f32`.
pub const MAX_COORDINATE: f32 = 1e15;

/// Iterations of too little progress before the solver reacts (lower `λ`, or nudge the pose).
pub(crate) const STALL_ITERATIONS: u32 = 2;
/// An iteration "makes progress" when it removes at least this fraction of the error.
pub(crate) const PROGRESS: f32 = 0.3;
/// Iterations without any improvement of the best error after which, with every other remedy
/// tried, the pose is nudged even if the gradient is not quite zero (a near-saddle).
pub(crate) const STAGNANT_ITERATIONS: u32 = 6;
/// The least damping a stalled solve lowers `λ` to, relative to the chain's reach.
pub(crate) const MIN_DAMPING: f32 = 1e-4;
/// How often one solve may nudge a pose out of a stuck configuration.
pub(crate) const MAX_NUDGES: u32 = 8;
/// Largest nudge per joint, radians.
const NUDGE: f32 = 0.3;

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
}

/// The general path's buffers, reused across solves.
#[derive(Clone, Debug, Default)]
struct Workspace {
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    delta: Vec<f32>,
    start: Vec<f32>,
    best: Vec<f32>,
    scales: Vec<f32>,
    /// The columns a step solves with: weighted, normalized, zero for joints held at a limit.
    effective: Vec<Vec3>,
    /// Joints held at a limit for the rest of this step.
    held: Vec<bool>,
}

impl Workspace {
    fn reserve(&mut self, n: usize) {
        if self.frames.len() < n {
            self.frames.resize(n, Frame::IDENTITY);
            self.columns.resize(n, Vec3::ZERO);
            self.delta.resize(n, 0.0);
            self.start.resize(n, 0.0);
            self.best.resize(n, 0.0);
            self.scales.resize(n, 0.0);
            self.effective.resize(n, Vec3::ZERO);
            self.held.resize(n, false);
        }
    }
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

/// Where the solve loop stands: the error it must beat and how it adapts.
pub(crate) struct Progress {
    best_error: f32,
    previous_error: f32,
    pub(crate) lambda: f32,
    pub(crate) step_scale: f32,
    /// Solve in column-normalized joint coordinates (each column scaled to unit length).
    pub(crate) scaled: bool,
    slow: u32,
    /// Iterations since the best error last improved at all.
    stagnant: u32,
    /// The last iteration was undone; this one starts again from the best pose.
    retrying: bool,
    nudges: u32,
    seed: u32,
    /// No joint has limits or a weight other than 1: every step is the method's step as it is.
    free_chain: bool,
}

impl Progress {
    /// A solve's start: damping `λ`, a full step, no remedies tried yet.
    pub(crate) fn new(lambda: f32, free_chain: bool) -> Self {
        Self {
            best_error: f32::INFINITY,
            previous_error: f32::INFINITY,
            lambda,
            step_scale: 1.0,
            scaled: false,
            slow: 0,
            stagnant: 0,
            retrying: false,
            nudges: 0,
            seed: 0x9E37_79B9,
            free_chain,
        }
    }
}

/// What one solve aims at, in the frame its kernel evaluates in.
struct Task {
    /// The target, or for one out of reach the nearest point at full reach.
    goal: Vec3,
    target: Vec3,
    /// The chain's base (joint 0's pivot).
    base: Vec3,
    /// From the base to the target.
    distance: f32,
    reachable: bool,
    reach: f32,
    /// [`Chain::inner_reach`].
    inner: f32,
    limits: ReachLimits,
}

impl Task {
    /// How much farther from the target than the closest point of the reach sphere the
    /// effector is (`|t − p| − (|t − b| − reach)`), worked out without cancelling the two long
    /// distances: with `u = t − b` and `w = p − b`, `|u − w| − |u| = (|w|² − 2u·w) / (|u − w| +
    /// |u|)`. Exact to rounding of the chain's size however far the target is (a subtraction of
    /// distances near 10⁷ would leave whole units of rounding, enough to call a chain pointing
    /// a radian off "stretched toward it").
    #[inline]
    fn excess(&self, effector: Vec3, target_error: f32) -> f32 {
        if self.distance < self.inner {
            // In the hole round the base, no pose is nearer than its sphere.
            return target_error - (self.inner - self.distance);
        }
        let (u, w) = (self.target - self.base, effector - self.base);
        let sum = target_error + self.distance;
        if sum > 0.0 {
            (w.length_squared() - 2.0 * u.dot(w)) / sum + self.reach
        } else {
            self.reach
        }
    }

    /// Whether a pose (its effector, its distance to the target and to the goal) is as far as
    /// the solve can go: within tolerance of the target, or, out of reach, within tolerance of
    /// the closest any pose gets.
    #[inline]
    fn arrived(
        &self,
        effector: Vec3,
        target_error: f32,
        goal_error: f32,
        tolerance: f32,
    ) -> Option<StopReason> {
        if target_error <= tolerance {
            Some(StopReason::Converged)
        } else if !self.reachable
            && (goal_error <= tolerance || self.excess(effector, target_error) <= tolerance)
        {
            Some(StopReason::Unreachable)
        } else {
            None
        }
    }
}

/// A change of the error smaller than this fraction of it (plus the reach's rounding noise)
/// is neither an improvement nor a worse pose.
pub(crate) const SIGNIFICANT: f32 = 1e-4;

/// Whether `error` improves on `on` by more than rounding.
#[inline]
pub(crate) fn improves(error: f32, on: f32, noise: f32) -> bool {
    error < on * (1.0 - SIGNIFICANT) - noise
}

/// Why a solve that used its `iterations` budget stopped: [`StopReason::IterationBudget`] while
/// its best error improved on its initial one, else [`StopReason::Stalled`], however many
/// iterations it was given.
#[inline]
pub(crate) fn budget_stop(iterations: u32, initial: f32, best: f32, noise: f32) -> StopReason {
    if iterations == 0 || improves(best, initial, noise) {
        StopReason::IterationBudget
    } else {
        StopReason::Stalled
    }
}

/// What a solve's loop derives from the chain's reach (the same for single solves and lanes).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ReachLimits {
    /// Longest error vector a step sees.
    pub(crate) max_error: f32,
    /// The least damping a stalled solve lowers `λ` to.
    pub(crate) min_lambda: f32,
    /// Changes of the error smaller than this are rounding, not a worse pose.
    pub(crate) noise: f32,
}

impl ReachLimits {
    #[inline]
    pub(crate) fn new(settings: &SolverSettings, reach: f32) -> Self {
        Self {
            max_error: settings
                .max_error_step
                .min(2.0 * reach.max(f32::MIN_POSITIVE)),
            min_lambda: settings.damping.min(MIN_DAMPING * reach),
            noise: 1e-7 * reach,
        }
    }
}

/// How a solve loop ended.
struct Outcome {
    stop: StopReason,
    iterations: u32,
    initial_error: f32,
    error: f32,
    /// The effector in the pose the kernel ended in (its frame).
    effector: Vec3,
}

/// The joint-space side of a solve: where the angles live while it runs, how the effector and
/// the Jacobian are evaluated, and how a step moves the angles. The loop in [`run`] is the same
/// for all of them; the general kernel works on a [`Chain`] in place, the yaw-pitch kernel on a
/// fixed-size copy of the arm's angles.
pub(crate) trait Kernel {
    /// The effector for the current angles (in the kernel's frame). Whatever the Jacobian needs
    /// is kept for [`jacobian`](Self::jacobian).
    fn evaluate(&mut self) -> Vec3;
    /// The Jacobian at the pose last evaluated, whose effector was `effector`.
    fn jacobian(&mut self, effector: Vec3);
    /// [`is_stuck`] for the Jacobian last computed.
    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool;
    /// One update of the angles toward removing `e`.
    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress);
    /// Remembers the current angles as the best so far.
    fn keep_best(&mut self);
    /// Goes back to the best angles.
    fn restore_best(&mut self);
    /// Goes back to the angles the solve started from.
    fn restore_start(&mut self);
    /// [`nudge`]s the angles.
    fn nudge(&mut self, seed: &mut u32);
    /// Instead of a step: turns the chain's yaw onto the goal, `e` away from the effector (not
    /// clamped), if the kernel has a free base yaw and the goal is far round it, and steps the
    /// rest of the joints with an error at most `max_error` long (see [`Planar`]). Whether it
    /// did.
    #[inline(always)]
    fn turn_yaw(
        &mut self,
        _e: Vec3,
        _max_error: f32,
        _settings: &SolverSettings,
        _progress: &Progress,
    ) -> bool {
        false
    }
}

/// The general path: any chain, any method, limits and weights, angles moved in place.
struct General<'a> {
    chain: &'a mut Chain,
    work: &'a mut Workspace,
    /// The closed-form evaluation for a yaw-pitch chain (limited or weighted: the fixed-size
    /// kernel takes the free ones).
    yaw_pitch: Option<&'a YawPitch>,
}

impl Kernel for General<'_> {
    #[inline]
    fn evaluate(&mut self) -> Vec3 {
        let n = self.chain.len();
        match &self.yaw_pitch {
            Some(f) => f.evaluate(self.chain, &mut self.work.columns[..n]),
            None => self.chain.joint_frames(&mut self.work.frames[..n]),
        }
    }

    #[inline]
    fn jacobian(&mut self, effector: Vec3) {
        if self.yaw_pitch.is_none() {
            let n = self.chain.len();
            self.chain.jacobian(
                &self.work.frames[..n],
                effector,
                &mut self.work.columns[..n],
            );
        }
    }

    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool {
        is_stuck(&self.work.columns[..self.chain.len()], e, ratio)
    }

    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress) {
        general_step(self.chain, self.work, e, settings, progress);
    }

    fn keep_best(&mut self) {
        self.chain.angles_into(&mut self.work.best);
    }

    fn restore_best(&mut self) {
        self.chain.set_angles(&self.work.best);
    }

    fn restore_start(&mut self) {
        self.chain.set_angles(&self.work.start);
    }

    fn nudge(&mut self, seed: &mut u32) {
        nudge(&mut self.chain.joints, seed);
    }
}

impl Solver {
    /// Validates a solve's input (the shape only when it differs from the last chain's, which
    /// it then keeps): the checks [`solve`](Self::solve) makes before it touches anything.
    #[inline]
    pub(crate) fn check(&mut self, chain: &Chain, target: Vec3) -> Result<(), IkError> {
        if !target.is_finite() || target.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        if self.shape.matches(chain) {
            // The structure was validated last time; only the angles are new.
            if let Some(index) = chain.joints.iter().position(|j| !j.angle.is_finite()) {
                return Err(IkError::NonFiniteJoint { index });
            }
        } else {
            chain.validate()?;
            // Field by field: `Chain`'s derived `clone_from` would allocate a new `Vec`.
            self.shape.chain.root = chain.root;
            self.shape.chain.effector = chain.effector;
            self.shape.chain.joints.clone_from(&chain.joints);
            self.shape.reach = chain.reach();
            self.shape.inner = chain.inner_reach();
            self.shape.base = chain.base();
            self.shape.yaw_pitch = YawPitch::detect(chain);
            self.shape.free_chain = chain
                .joints
                .iter()
                .all(|j| j.limits.is_none() && j.weight == 1.0);
        }
        self.settings.validate()
    }

    /// What a lane of [`solve_many`](Self::solve_many) needs of this solve, if one can take it:
    /// damped least squares on a free yaw-pitch chain of 2 to 5 joints whose angles are within
    /// `[-π, π]`, a reachable target, a step clamp of at most π. Call after [`check`](Self::check).
    pub(crate) fn lane_job(&self, chain: &Chain, target: Vec3) -> Option<LaneJob> {
        let settings = &self.settings;
        let shape = self.shape.yaw_pitch.as_ref()?;
        let fits = settings.method == Method::DampedLeastSquares
            && self.shape.free_chain
            && (2..=5).contains(&chain.len())
            && settings.max_angle_step <= core::f32::consts::PI
            && chain
                .joints
                .iter()
                .all(|j| (-core::f32::consts::PI..=core::f32::consts::PI).contains(&j.angle))
            && (self.shape.inner..=self.shape.reach).contains(&target.distance(self.shape.base));
        fits.then(|| LaneJob::new(shape, target, ReachLimits::new(settings, self.shape.reach)))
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
    /// base yaw while the effector is near its axis) moves as readily as the others; then, if no
    /// joint can move the effector along the error at all (`Jᵀe ≈ 0`, a saddle such as the arm
    /// stretched away from the target) or the best error has not improved for six iterations, the
    /// joints are nudged by a deterministic pseudo-random amount, at most eight times. An iteration
    /// that makes the error worse is undone and retried with half the step (a backtracking line
    /// search). The chain is left in the best pose seen, so the final error never exceeds the
    /// initial one. The solve is a deterministic function of its inputs.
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
        let task = Task {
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
                let n = chain.len();
                self.work.reserve(n);
                if !progress.free_chain {
                    // A start outside the limits (limits turned on with a joint past them) is
                    // brought inside first: the best pose the loop keeps must be one the limits
                    // allow. Frozen joints stay where they are.
                    for joint in &mut chain.joints {
                        if let Some(limits) = joint.limits
                            && joint.weight > 0.0
                        {
                            joint.angle = limits.clamp(joint.angle);
                        }
                    }
                }
                chain.angles_into(&mut self.work.start[..n]);
                self.work.best[..n].copy_from_slice(&self.work.start[..n]);
                let mut kernel = General {
                    chain,
                    work: &mut self.work,
                    yaw_pitch,
                };
                run(&mut kernel, &settings, &task, &mut progress)
            }
        };
        Ok(SolveReport {
            iterations: outcome.iterations,
            initial_error: outcome.initial_error,
            error: outcome.error,
            stop: outcome.stop,
            effector: match yaw_pitch {
                Some(f) => f.world_point(outcome.effector),
                None => outcome.effector,
            },
        })
    }
}

/// A free yaw-pitch chain of `N` joints solved on fixed-size arrays, its angles written back.
fn run_planar<const N: usize>(
    shape: &YawPitch,
    chain: &mut Chain,
    settings: &SolverSettings,
    task: &Task,
    progress: &mut Progress,
) -> Outcome {
    let mut kernel = Planar::<N>::new(shape, chain);
    let outcome = run(&mut kernel, settings, task, progress);
    kernel.write(chain);
    outcome
}

/// The solve loop (see [`Solver::solve`]): error, stop tests, line search, the remedies for a
/// slow solve, the step; the kernel ends in the best pose seen, and the stop reason is checked
/// against that pose.
#[inline]
fn run<K: Kernel>(
    kernel: &mut K,
    settings: &SolverSettings,
    task: &Task,
    progress: &mut Progress,
) -> Outcome {
    let mut initial_error = f32::NAN;
    let mut initial_goal_error = f32::NAN;
    let mut best_target_error = f32::INFINITY;
    let (mut initial_effector, mut best_effector) = (Vec3::NAN, Vec3::NAN);
    let mut iterations = 0;
    // The best error when the loop last nudged a pose stuck out of reach (see below).
    let mut probed = f32::INFINITY;
    let noise = task.limits.noise;
    let stop = loop {
        let effector = kernel.evaluate();
        let e = task.goal - effector;
        let error = e.length();
        let target_error = if task.reachable {
            error
        } else {
            task.target.distance(effector)
        };
        if initial_error.is_nan() {
            initial_error = target_error;
            initial_goal_error = error;
            initial_effector = effector;
        }
        let improved = error < progress.best_error * (1.0 - PROGRESS);
        if improves(error, progress.best_error, noise) {
            progress.stagnant = 0;
        } else {
            progress.stagnant += 1;
        }
        if error < progress.best_error {
            progress.best_error = error;
            best_target_error = target_error;
            best_effector = effector;
            kernel.keep_best();
        }
        // Out of reach, the best any pose can do is `|t − base| − reach` from the target;
        // within tolerance of that is as close as such a target gets (waiting for the goal
        // itself would spend every iteration creeping along the singular, fully stretched
        // pose).
        if let Some(stop) = task.arrived(effector, target_error, error, settings.tolerance) {
            break stop;
        }
        if iterations >= settings.max_iterations {
            break budget_stop(iterations, initial_goal_error, progress.best_error, noise);
        }
        iterations += 1;
        if error > progress.previous_error * (1.0 + SIGNIFICANT) + noise {
            // The linearisation overshot: undo, and retry a shorter step from the best pose
            // (a backtracking line search).
            progress.step_scale *= 0.5;
            kernel.restore_best();
            progress.previous_error = progress.best_error;
            progress.retrying = true;
            continue;
        }
        if progress.retrying {
            // Back at the best pose after an overshoot: not a sign of a stall.
            progress.retrying = false;
        } else {
            // The last step was accepted: let the next one be longer again.
            progress.step_scale = (progress.step_scale * 2.0).min(1.0);
            progress.slow = if improved { 0 } else { progress.slow + 1 };
        }
        progress.previous_error = error;

        kernel.jacobian(effector);
        // Out of reach, a pose where no joint can bring the effector nearer the target to
        // first order: every column's share along the error, relative to the columns' size,
        // below `tolerance / reach`. (A first-order test is loose along soft directions such
        // as an arm bent into a shallow Z, hence the square of the ratio, not the ratio: bends
        // left behind are then far below the tolerance.) That holds at the closest pose, but
        // also at the farthest (the chain stretched straight away from the target) and at
        // saddles (folded back): first order cannot tell them apart, a nudge can. The pose
        // is the closest once a nudge from it finds nothing better.
        if !task.reachable
            && kernel.is_stuck(
                task.target - effector,
                (settings.tolerance / task.reach).powi(2),
            )
        {
            if probed.is_finite() && !improves(progress.best_error, probed, noise) {
                break StopReason::Unreachable;
            }
            probed = progress.best_error;
            if !nudge_out(kernel, settings, progress) {
                break StopReason::Stalled;
            }
            continue;
        }
        let clamped = clamp_length(e, error, task.limits.max_error);
        if progress.slow >= STALL_ITERATIONS {
            progress.slow = 0;
            if settings.method.is_damped() && progress.lambda > task.limits.min_lambda {
                progress.lambda = (progress.lambda * 0.1).max(task.limits.min_lambda);
            } else if !progress.scaled {
                progress.scaled = true;
            } else if kernel.is_stuck(clamped, 1e-4) || progress.stagnant >= STAGNANT_ITERATIONS {
                if !nudge_out(kernel, settings, progress) {
                    break StopReason::Stalled;
                }
                continue;
            }
        }
        if !kernel.turn_yaw(e, task.limits.max_error, settings, progress) {
            kernel.step(clamped, settings, progress);
        }
    };
    kernel.restore_best();
    let (mut error, mut goal_error, mut effector) =
        (best_target_error, progress.best_error, best_effector);
    if error > initial_error {
        // Only possible out of reach, where the best pose for the goal can be a hair farther
        // from the target itself than the start was.
        kernel.restore_start();
        (error, goal_error, effector) = (initial_error, initial_goal_error, initial_effector);
    }
    // The reason is the pose's: the one the chain is left in, which is the best seen rather
    // than the last.
    let stop = match task.arrived(effector, error, goal_error, settings.tolerance) {
        Some(arrived) => arrived,
        None if stop == StopReason::Converged => StopReason::Stalled,
        None => stop,
    };
    Outcome {
        stop,
        iterations,
        initial_error,
        error,
        effector,
    }
}

/// Nudges the pose out of a stuck configuration and starts the solve's remedies afresh, unless
/// the solve has used its nudges (then `false`). The line search starts again from the nudged
/// pose: were the best pose kept as its anchor, the first step from the nudged pose that
/// overshot would go back to the stuck one (a saddle is the best pose seen until the solve gets
/// past it). The solve still ends no worse than it started.
fn nudge_out<K: Kernel>(
    kernel: &mut K,
    settings: &SolverSettings,
    progress: &mut Progress,
) -> bool {
    if progress.nudges == MAX_NUDGES {
        return false;
    }
    progress.nudges += 1;
    kernel.nudge(&mut progress.seed);
    progress.lambda = settings.damping;
    progress.scaled = false;
    progress.step_scale = 1.0;
    progress.previous_error = f32::INFINITY;
    progress.best_error = f32::INFINITY;
    true
}

/// One update of the angles from the Jacobian in `work.columns` and the error `e`.
///
/// Joint limits act inside the step: a joint whose update would cross a limit is moved to
/// the limit and held there, the error is reduced by what that move does to first order, and
/// the update is recomputed for the joints still free (at most once per joint). Weights scale
/// the columns (`√w`) and the update (`√w`), the weighted least-norm step; a weight of 0
/// freezes the joint.
fn general_step(
    chain: &mut Chain,
    work: &mut Workspace,
    e: Vec3,
    settings: &SolverSettings,
    progress: &Progress,
) {
    let n = chain.len();
    if !progress.scaled && progress.free_chain {
        // Nothing to hold, weigh or rescale: the step on the columns as they are.
        let delta = &mut work.delta[..n];
        method_step(settings, &work.columns[..n], e, progress.lambda, delta);
        let scale = step_scale(delta, progress.step_scale, settings.max_angle_step);
        for (joint, d) in chain.joints.iter_mut().zip(delta.iter()) {
            joint.angle = joint.admissible_angle(joint.angle + d * scale);
        }
        return;
    }
    let columns = &work.columns[..n];
    let scales = &mut work.scales[..n];
    let effective = &mut work.effective[..n];
    let held = &mut work.held[..n];
    let delta = &mut work.delta[..n];
    for ((s, c), joint) in scales.iter_mut().zip(columns).zip(&chain.joints) {
        let normalize = if progress.scaled {
            let length = c.length();
            if length > f32::MIN_POSITIVE {
                1.0 / length
            } else {
                0.0
            }
        } else {
            1.0
        };
        *s = joint.weight.sqrt() * normalize;
    }
    held.fill(false);
    let mut remaining = e;
    for _ in 0..=n {
        for (((out, c), s), h) in effective.iter_mut().zip(columns).zip(&*scales).zip(&*held) {
            *out = if *h { Vec3::ZERO } else { *c * *s };
        }
        method_step(settings, effective, remaining, progress.lambda, delta);
        delta.iter_mut().zip(&*scales).for_each(|(d, s)| *d *= s);
        let scale = step_scale(delta, progress.step_scale, settings.max_angle_step);
        let mut crossed = false;
        for (((joint, d), h), c) in chain
            .joints
            .iter_mut()
            .zip(delta.iter())
            .zip(held.iter_mut())
            .zip(columns)
        {
            let Some(limits) = joint.limits else { continue };
            if *h || joint.weight == 0.0 {
                // Frozen joints never move, not even into their limits.
                continue;
            }
            let wanted = joint.angle + d * scale;
            if !limits.contains(wanted) {
                let at_limit = limits.clamp(wanted);
                remaining -= *c * (at_limit - joint.angle);
                joint.angle = at_limit;
                *h = true;
                crossed = true;
            }
        }
        if !crossed {
            let mut residual = remaining;
            for (((joint, d), h), c) in chain
                .joints
                .iter_mut()
                .zip(delta.iter())
                .zip(&*held)
                .zip(columns)
            {
                if !*h && joint.weight > 0.0 {
                    let before = joint.angle;
                    joint.angle = joint.admissible_angle(joint.angle + d * scale);
                    residual -= *c * (joint.angle - before);
                }
            }
            // A joint held because the coupled step pushed it out may still be able to
            // help by moving in: the error left points inward for it. Then it takes its own
            // one-joint damped step inward (otherwise the solve could settle where the held
            // joint should have moved, short of a constrained minimum).
            let lambda2 = progress.lambda * progress.lambda;
            for ((joint, h), c) in chain.joints.iter_mut().zip(&*held).zip(columns) {
                let Some(limits) = joint.limits else { continue };
                if !*h || joint.weight == 0.0 {
                    continue;
                }
                let d = c.dot(residual) / (c.length_squared() + lambda2).max(f32::MIN_POSITIVE);
                let d = d.clamp(-settings.max_angle_step, settings.max_angle_step)
                    * progress.step_scale;
                let inward = (joint.angle >= limits.max && d < 0.0)
                    || (joint.angle <= limits.min && d > 0.0);
                if inward && d.is_finite() {
                    let before = joint.angle;
                    joint.angle = limits.clamp(joint.angle + d);
                    residual -= *c * (joint.angle - before);
                }
            }
            return;
        }
    }
}

/// The method's `Δθ` for `columns` and `e` into `delta`.
fn method_step(
    settings: &SolverSettings,
    columns: &[Vec3],
    e: Vec3,
    lambda: f32,
    delta: &mut [f32],
) {
    match settings.method {
        Method::JacobianTranspose => {
            jacobian_transpose_step(columns, e, delta);
        }
        Method::DampedLeastSquares => damped_least_squares_step(columns, e, lambda, delta),
        Method::AdaptiveDampedLeastSquares => {
            adaptive_damped_step(columns, e, lambda, settings.singular_threshold, delta);
        }
        Method::SelectivelyDampedLeastSquares => selectively_damped_step(columns, e, delta),
        Method::PseudoInverse => pseudo_inverse_step(columns, e, delta),
    }
}

/// The factor that applies the line search's `step_scale` and keeps every joint's turn within
/// `max_angle`.
#[inline]
pub(crate) fn step_scale(delta: &[f32], step_scale: f32, max_angle: f32) -> f32 {
    let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
    if largest > max_angle {
        step_scale * max_angle / largest
    } else {
        step_scale
    }
}

/// `e` shortened to at most `max`, given its length (which may be large but is finite).
#[inline]
pub(crate) fn clamp_length(e: Vec3, length: f32, max: f32) -> Vec3 {
    if length > max { e * (max / length) } else { e }
}

/// Whether no joint can move the effector along `e` to first order: `|Jᵀe|²` is at most
/// `ratio · |J|² |e|²` (a saddle or minimum of the error, as at a stretched or folded singular
/// pose; `ratio` is the squared sine of the misalignment allowed).
pub(crate) fn is_stuck(columns: &[Vec3], e: Vec3, ratio: f32) -> bool {
    let (gradient, norm) = columns.iter().fold((0.0f32, 0.0f32), |(g, n), c| {
        let d = c.dot(e);
        (g + d * d, n + c.length_squared())
    });
    gradient <= ratio * norm * e.length_squared()
}

/// Turns every joint by a deterministic pseudo-random angle in `[-NUDGE, NUDGE]` (scaled by its
/// weight when that is below 1; frozen joints stay put).
pub(crate) fn nudge(joints: &mut [crate::Joint], seed: &mut u32) {
    for joint in joints {
        let unit = nudge_unit(seed);
        if joint.weight > 0.0 {
            let turn = unit * NUDGE * joint.weight.min(1.0);
            joint.angle = joint.admissible_angle(joint.angle + turn);
        }
    }
}

/// [`nudge`] for free joints (no limits, weight 1) given as their angles.
pub(crate) fn nudge_free(angles: &mut [f32], seed: &mut u32) {
    for angle in angles {
        *angle = wrap_angle(*angle + nudge_unit(seed) * NUDGE);
    }
}

/// The next pseudo-random number in `[-1, 1]`: xorshift32, reproducible, no dependency, plenty
/// for a nudge.
#[inline]
fn nudge_unit(seed: &mut u32) -> f32 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 17;
    *seed ^= *seed << 5;
    (*seed as f32 / u32::MAX as f32) * 2.0 - 1.0
}

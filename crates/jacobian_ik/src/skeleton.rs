//! Trees of joints with several effectors, each reaching for a position and optionally an
//! orientation: the task Jacobian stacked over effectors and solved together, so joints that
//! several effectors share find a compromise.
//!
//! The task has 3 rows per position goal and 3 more per orientation goal. Row blocks are scaled
//! by `√weight` (and orientation rows also by the goal's rotation weight), which makes every
//! method minimize `Σₖ wₖ (|Δpₖ|² + rₖ² |Δφₖ|²)`. The linear algebra is dense, in `f64`, on
//! nalgebra: `JJᵀ` is `m × m` with `m` the task rows (12 for four position goals), whatever the
//! number of joints.

use glam::{DVec3, Quat, Vec3};
use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use crate::chain::{in_range, unit};
use crate::solver::{
    MAX_NUDGES, MIN_DAMPING, PROGRESS, STAGNANT_ITERATIONS, STALL_ITERATIONS, clamp_length, nudge,
};
use crate::svd::sdls_scale;
use crate::{
    Chain, DAMPING_FLOOR, Frame, IkError, Joint, MAX_COORDINATE, Method, SDLS_MAX_ANGLE,
    SINGULAR_CUTOFF, SolverSettings, StopReason,
};

/// A point (and a frame) fixed on one joint of a [`Skeleton`]: a hand, a foot, a tool tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effector {
    /// The joint it is fixed to (an index into [`Skeleton::joints`]).
    pub joint: usize,
    /// Its position in that joint's frame.
    pub position: Vec3,
    /// Its orientation in that joint's frame: what an orientation [`Goal`] aligns with the goal's
    /// rotation.
    pub rotation: Quat,
}

impl Effector {
    /// An effector at `position` on `joint`, oriented like the joint.
    #[must_use]
    pub fn new(joint: usize, position: Vec3) -> Self {
        Self {
            joint,
            position,
            rotation: Quat::IDENTITY,
        }
    }
}

/// What one effector reaches for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// The position (world space).
    pub position: Vec3,
    /// The orientation the effector's frame should have (world space), or `None` for a
    /// position-only goal.
    pub rotation: Option<Quat>,
    /// How much this goal counts against the others when not all can be met (`1` normal, `0`
    /// ignored). Finite and `>= 0`.
    pub weight: f32,
    /// Length units that one radian of orientation error counts as, against the position error
    /// (`1`: a radian weighs like one unit of distance). Also sets the orientation tolerance: the
    /// goal is met when `rotation_weight × angle` is within [`SolverSettings::tolerance`].
    pub rotation_weight: f32,
}

impl Goal {
    /// A position-only goal of weight 1.
    #[must_use]
    pub fn position(position: Vec3) -> Self {
        Self {
            position,
            rotation: None,
            weight: 1.0,
            rotation_weight: 1.0,
        }
    }

    /// A position and orientation goal of weight 1, a radian weighing like one length unit.
    #[must_use]
    pub fn pose(position: Vec3, rotation: Quat) -> Self {
        Self {
            rotation: Some(rotation),
            ..Self::position(position)
        }
    }

    /// This goal with another weight.
    #[must_use]
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }

    /// This goal with another rotation weight (length units per radian).
    #[must_use]
    pub fn with_rotation_weight(mut self, rotation_weight: f32) -> Self {
        self.rotation_weight = rotation_weight;
        self
    }

    /// Task rows this goal adds: 3 for a position, 6 with an orientation.
    #[inline]
    fn rows(&self) -> usize {
        if self.rotation.is_some() { 6 } else { 3 }
    }

    fn validate(&self, index: usize) -> Result<(), IkError> {
        if !self.position.is_finite() || self.position.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        let weight_ok = |w: f32| w.is_finite() && w >= 0.0;
        if !weight_ok(self.weight)
            || !weight_ok(self.rotation_weight)
            || self.rotation.is_some_and(|q| !q.is_finite() || !unit(q))
        {
            return Err(IkError::InvalidGoal { index });
        }
        Ok(())
    }
}

/// How far one effector is from its goal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EffectorError {
    /// Distance from the effector to the goal position.
    pub position: f32,
    /// Angle between the effector's frame and the goal rotation, radians (0 for a position-only
    /// goal).
    pub rotation: f32,
    /// Whether the goal position is within the effector's reach from the top joint of its path
    /// (see [`Skeleton::reach`]); out of reach, the effector stretches toward it.
    pub reachable: bool,
}

/// A tree of revolute joints with any number of effectors.
///
/// Joints are listed parent before child: [`parents`](Self::parents)`[i]` is `None` for a joint
/// hanging on [`root`](Self::root), else an index below `i`. A [`Chain`] is the special case of
/// one branch and one effector ([`Skeleton::from_chain`]).
///
/// # Example
/// ```
/// use jacobian_ik::{Effector, Goal, Joint, Skeleton, SkeletonSolver, SolverSettings};
/// use jacobian_ik::glam::Vec3;
///
/// // A torso joint with two one-bone arms: both hands share the torso.
/// let mut body = Skeleton::default();
/// let torso = body.add_joint(None, Joint::revolute(Vec3::ZERO, Vec3::Z));
/// let left = body.add_joint(Some(torso), Joint::revolute(Vec3::new(-0.5, 1.0, 0.0), Vec3::Z));
/// let right = body.add_joint(Some(torso), Joint::revolute(Vec3::new(0.5, 1.0, 0.0), Vec3::Z));
/// body.effectors.push(Effector::new(left, Vec3::new(-1.0, 0.0, 0.0)));
/// body.effectors.push(Effector::new(right, Vec3::new(1.0, 0.0, 0.0)));
///
/// // Goals both hands can reach together: where they are in another pose.
/// let mut posed = body.clone();
/// for (joint, angle) in posed.joints.iter_mut().zip([0.3, 0.5, -0.4]) {
///     joint.angle = angle;
/// }
/// let goals: Vec<Goal> = posed.effector_frames().iter().map(|f| Goal::position(f.translation)).collect();
/// let mut solver = SkeletonSolver::new(SolverSettings::default());
/// let report = solver.solve(&mut body, &goals)?;
/// assert!(report.converged(), "{report:?}");
/// assert!(solver.errors().iter().all(|e| e.position <= 1e-4));
/// # Ok::<(), jacobian_ik::IkError>(())
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Skeleton {
    /// World frame that the top joints hang on.
    pub root: Frame,
    /// The joints, every parent before its children.
    pub joints: Vec<Joint>,
    /// Each joint's parent: `None` for a top joint, else the index of an earlier joint.
    pub parents: Vec<Option<usize>>,
    /// The effectors; a solve takes one [`Goal`] per effector, in this order.
    pub effectors: Vec<Effector>,
}

impl Skeleton {
    /// Adds `joint` below `parent` (`None`: on the root) and returns its index.
    pub fn add_joint(&mut self, parent: Option<usize>, joint: Joint) -> usize {
        self.joints.push(joint);
        self.parents.push(parent);
        self.joints.len() - 1
    }

    /// The chain as a one-effector skeleton (its effector oriented like the last joint).
    #[must_use]
    pub fn from_chain(chain: &Chain) -> Self {
        let n = chain.len();
        Self {
            root: chain.root,
            joints: chain.joints.clone(),
            parents: (0..n).map(|i| i.checked_sub(1)).collect(),
            effectors: vec![Effector::new(n.saturating_sub(1), chain.effector)],
        }
    }

    /// Checks that the skeleton can be solved: what [`Chain::validate`] checks for every joint,
    /// parents before children, at least one effector, each on an existing joint.
    ///
    /// # Errors
    /// The first problem found, naming the joint or effector.
    pub fn validate(&self) -> Result<(), IkError> {
        if self.joints.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if !self.root.is_finite() || !in_range(self.root.translation) || !unit(self.root.rotation) {
            return Err(IkError::NonFiniteRoot);
        }
        if self.parents.len() != self.joints.len() {
            return Err(IkError::InvalidParent {
                index: self.parents.len().min(self.joints.len()),
            });
        }
        for (index, (joint, parent)) in self.joints.iter().zip(&self.parents).enumerate() {
            joint.validate(index)?;
            if parent.is_some_and(|p| p >= index) {
                return Err(IkError::InvalidParent { index });
            }
        }
        if self.effectors.is_empty() {
            return Err(IkError::InvalidEffector { index: 0 });
        }
        for (index, effector) in self.effectors.iter().enumerate() {
            if effector.joint >= self.joints.len()
                || !effector.position.is_finite()
                || !in_range(effector.position)
                || !effector.rotation.is_finite()
                || !unit(effector.rotation)
            {
                return Err(IkError::InvalidEffector { index });
            }
        }
        Ok(())
    }

    /// Forward kinematics: each joint's world frame into `frames` (as [`Chain::joint_frames`]).
    ///
    /// # Panics
    /// If `frames` is shorter than the joints, or a parent index is not an earlier joint.
    pub fn joint_frames(&self, frames: &mut [Frame]) {
        assert!(
            frames.len() >= self.joints.len(),
            "joint_frames needs one frame per joint"
        );
        for (i, (joint, parent)) in self.joints.iter().zip(&self.parents).enumerate() {
            let parent = match parent {
                Some(p) => frames[*p],
                None => self.root,
            };
            frames[i] = parent.mul_frame(&joint.local_frame());
        }
    }

    /// Effector `index`'s world frame, given the joint frames.
    #[must_use]
    pub fn effector_frame(&self, frames: &[Frame], index: usize) -> Frame {
        let effector = &self.effectors[index];
        frames[effector.joint].mul_frame(&Frame::new(effector.position, effector.rotation))
    }

    /// Every effector's world frame (allocates; for tools and tests).
    #[must_use]
    pub fn effector_frames(&self) -> Vec<Frame> {
        let mut frames = vec![Frame::IDENTITY; self.joints.len()];
        self.joint_frames(&mut frames);
        (0..self.effectors.len())
            .map(|k| self.effector_frame(&frames, k))
            .collect()
    }

    /// Whether turning `joint` moves effector `effector` (the joint is on its path to the root).
    #[must_use]
    pub fn moves(&self, joint: usize, effector: usize) -> bool {
        let mut node = Some(self.effectors[effector].joint);
        while let Some(i) = node {
            if i == joint {
                return true;
            }
            node = self.parents[i];
        }
        false
    }

    /// How effector `effector`'s frame moves per radian of `joint` at the pose in `frames`: its
    /// linear velocity `aⱼ × (p − pⱼ)` and angular velocity `aⱼ` (world axis `aⱼ`, pivot `pⱼ`,
    /// effector position `p`), both zero when the joint is not on the effector's path. These
    /// are the task Jacobian's columns.
    #[must_use]
    pub fn velocity(&self, frames: &[Frame], joint: usize, effector: usize) -> (Vec3, Vec3) {
        if !self.moves(joint, effector) {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        let frame = frames[joint];
        let axis = frame.rotation * self.joints[joint].axis;
        let tip = self.effector_frame(frames, effector).translation;
        (axis.cross(tip - frame.translation), axis)
    }

    /// Buss's "Y" test shape (from his IK demo and Buss & Kim 2005): a trunk joint, two
    /// branches of three joints each with an effector at each tip; 7 joints, 2 effectors, all
    /// at angle 0 in the plane `z = 0`.
    #[must_use]
    pub fn y_shape() -> Self {
        let unit1 = Vec3::new(14f32.sqrt() / 8.0, 1.0 / 8.0, 7.0 / 8.0);
        let z = Vec3::Z;
        let x = Vec3::X;
        Self::from_points(
            &[
                (None, Vec3::new(0.0, -0.5, 0.0), z),
                (Some(0), Vec3::new(0.0, 0.4, 0.0), z),
                (Some(0), Vec3::new(0.0, 0.4, 0.0), z),
                (Some(1), Vec3::new(0.5, 1.0, 0.0), x),
                (Some(2), Vec3::new(-0.5, 1.0, 0.0), x),
                (Some(3), Vec3::new(0.7, 1.3, 0.0), unit1),
                (Some(4), Vec3::new(-0.8, 1.5, 0.0), unit1),
            ],
            &[
                (5, Vec3::new(0.7, 2.0, 0.0)),
                (6, Vec3::new(-0.8, 1.9, 0.0)),
            ],
        )
    }

    /// Buss's "double Y" test shape: 25 joints branching twice, 4 effectors.
    #[must_use]
    pub fn double_y_shape() -> Self {
        let unit1 = Vec3::new(14f32.sqrt() / 8.0, 1.0 / 8.0, 7.0 / 8.0);
        let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
        let r = core::f32::consts::FRAC_1_SQRT_2 * 0.5;
        let h = 3f32.sqrt() / 2.0;
        let p = |px: f32, py: f32| Vec3::new(px, py, 0.0);
        let (p0, p1, p2) = (p(0.0, -1.5), p(0.0, -1.0), p(0.0, -0.5));
        let p3 = p(r, -0.5 + r);
        let right_low = |t: f32| p(r + t * h, -0.5 + r + t * 0.5);
        let right_high = |t: f32| p(r + t * h, -0.5 + r + t * h);
        let p10 = p(-r, -0.5 + r);
        let left_high = |t: f32| p(-r - t * h, -0.5 + r + t * h);
        let left_low = |t: f32| p(-r - t * h, -0.5 + r + t * 0.5);
        Self::from_points(
            &[
                (None, p0, unit1),              // 0
                (Some(0), p1, x),               // 1
                (Some(1), p1, z),               // 2
                (Some(2), p2, z),               // 3
                (Some(2), p2, z),               // 4
                (Some(3), p3, y),               // 5
                (Some(3), p3, y),               // 6
                (Some(5), p3, x),               // 7
                (Some(7), right_low(0.5), z),   // 8
                (Some(8), right_low(1.0), x),   // 9
                (Some(9), right_low(1.0), y),   // 10
                (Some(6), p3, x),               // 11
                (Some(11), right_high(0.5), z), // 12
                (Some(12), right_high(1.0), x), // 13
                (Some(13), right_high(1.0), y), // 14
                (Some(4), p10, y),              // 15
                (Some(15), p10, x),             // 16
                (Some(4), p10, y),              // 17
                (Some(16), left_high(0.5), z),  // 18
                (Some(18), left_high(1.0), x),  // 19
                (Some(19), left_high(1.0), y),  // 20
                (Some(17), p10, x),             // 21
                (Some(21), left_low(0.5), z),   // 22
                (Some(22), left_low(1.0), x),   // 23
                (Some(23), left_low(1.0), y),   // 24
            ],
            &[
                (10, right_low(1.5)),
                (14, right_high(1.5)),
                (20, left_high(1.5)),
                (24, left_low(1.5)),
            ],
        )
    }

    /// A skeleton at rest from world-space pivots and axes (Buss's way of writing his shapes):
    /// `(parent, pivot, axis)` per joint, `(joint, position)` per effector.
    fn from_points(joints: &[(Option<usize>, Vec3, Vec3)], effectors: &[(usize, Vec3)]) -> Self {
        let mut skeleton = Self::default();
        for &(parent, pivot, axis) in joints {
            let from = parent.map_or(Vec3::ZERO, |p| joints[p].1);
            skeleton.add_joint(parent, Joint::revolute(pivot - from, axis));
        }
        for &(joint, position) in effectors {
            skeleton
                .effectors
                .push(Effector::new(joint, position - joints[joint].1));
        }
        skeleton
    }

    /// The top joint of effector `index`'s path (where it reaches out from; its pivot does not
    /// move with the angles) and the effector's reach from that pivot: the bone lengths from
    /// there to the effector. A goal farther than this from the pivot cannot be met.
    #[must_use]
    pub fn reach(&self, index: usize) -> (usize, f32) {
        let effector = &self.effectors[index];
        let mut reach = effector.position.length();
        let mut top = effector.joint;
        while let Some(parent) = self.parents[top] {
            reach += self.joints[top].offset.length();
            top = parent;
        }
        (top, reach)
    }
}

/// What a skeleton solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkeletonReport {
    /// Iterations taken (Jacobian evaluations).
    pub iterations: u32,
    /// The weighted task error at the start: `√Σₖ wₖ (|Δpₖ|² + rₖ² φₖ²)` over the goals.
    pub initial_error: f32,
    /// The weighted task error at the end; never larger than
    /// [`initial_error`](Self::initial_error) (the solver keeps the best pose it saw).
    pub error: f32,
    /// Why it stopped. [`StopReason::Converged`]: every goal of non-zero weight is met within
    /// the tolerance. [`StopReason::Unreachable`]: some goal is out of its effector's reach and
    /// the skeleton stopped improving (or met the others and stretched toward it).
    /// [`StopReason::Stalled`]: reachable goals that cannot all be met together (the compromise
    /// is the weighted least-squares one) or limits in the way.
    pub stop: StopReason,
}

impl SkeletonReport {
    /// Whether every goal was met within tolerance.
    #[inline]
    #[must_use]
    pub fn converged(&self) -> bool {
        self.stop == StopReason::Converged
    }
}

/// One goal as the solve loop uses it.
#[derive(Clone, Copy, Debug)]
struct Task {
    /// First task row of this goal.
    row: usize,
    /// The position aimed at: the goal, or the nearest point within reach of the effector's
    /// top joint.
    aim: Vec3,
    reachable: bool,
    /// Most the position error is allowed per iteration.
    max_error: f32,
}

/// The solver for [`Skeleton`]s: settings plus a workspace reused across solves (after the first
/// solve of a shape, damped least squares and Jacobian transpose allocate nothing; the SVD
/// methods allocate their decomposition).
///
/// It runs the loop of [`Solver::solve`](crate::Solver::solve) on the stacked task: backtracking
/// when an iteration makes the weighted error worse, `λ` lowered when progress is slow, joint
/// limits held inside the step with the update recomputed for the free joints, weights, and the
/// same per-iteration clamps; a pose stuck in a local minimum is nudged (at most eight times per
/// solve). Out-of-reach goals aim at the nearest point within their effector's reach.
#[derive(Clone, Debug, Default)]
pub struct SkeletonSolver {
    /// The settings every solve uses.
    pub settings: SolverSettings,
    frames: Vec<Frame>,
    tips: Vec<Frame>,
    tasks: Vec<Task>,
    errors: Vec<EffectorError>,
    start: Vec<f32>,
    best: Vec<f32>,
    delta: DVector<f64>,
    scales: Vec<f64>,
    held: Vec<bool>,
    /// `moves[k * n + j]`: joint `j` moves effector `k`.
    moves: Vec<bool>,
    /// `Jᵀ`, `n × m`: row `j` is joint `j`'s column of the task Jacobian.
    jt: DMatrix<f64>,
    /// `Jᵀ` as one step solves with it: weighted, zero rows for held joints.
    effective: DMatrix<f64>,
    jjt: DMatrix<f64>,
    error: DVector<f64>,
    remaining: DVector<f64>,
    task: DVector<f64>,
}

impl SkeletonSolver {
    /// A solver with these settings and an empty workspace.
    #[must_use]
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Each effector's distance from its goal after the last solve, in goal order.
    #[must_use]
    pub fn errors(&self) -> &[EffectorError] {
        &self.errors
    }

    /// Moves the skeleton's joint angles so that effector `k` reaches for `goals[k]`, all
    /// together. See [`SkeletonSolver`] for the loop.
    ///
    /// # Errors
    /// [`IkError`] if the skeleton, a goal or the settings are unusable, or the goals do not
    /// match the effectors one for one; the skeleton is then not touched.
    pub fn solve(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
    ) -> Result<SkeletonReport, IkError> {
        skeleton.validate()?;
        self.settings.validate()?;
        if goals.len() != skeleton.effectors.len() {
            return Err(IkError::InvalidGoal {
                index: goals.len().min(skeleton.effectors.len()),
            });
        }
        for (index, goal) in goals.iter().enumerate() {
            goal.validate(index)?;
        }
        let settings = self.settings;
        self.prepare(skeleton, goals);
        angles_into(skeleton, &mut self.start);
        self.best.clone_from(&self.start);
        let scale = self
            .tasks
            .iter()
            .map(|t| t.max_error)
            .fold(0.0f32, f32::max)
            * 0.5;
        let noise = 1e-7 * f64::from(scale);
        let min_lambda = settings.damping.min(MIN_DAMPING * scale);
        let free_chain = skeleton
            .joints
            .iter()
            .all(|j| j.limits.is_none() && j.weight == 1.0);

        let mut initial_error = f32::NAN;
        let mut best_error = f64::INFINITY;
        let mut best_target_error = f32::INFINITY;
        let mut previous_error = f64::INFINITY;
        let mut lambda = settings.damping;
        let mut line_search = 1.0f32;
        let (mut slow, mut stagnant, mut retrying) = (0u32, 0u32, false);
        let (mut nudges, mut seed) = (0u32, 0x9E37_79B9u32);
        let all_reachable = self.tasks.iter().all(|t| t.reachable);
        let mut iterations = 0;
        let stop = loop {
            let (error, target_error, met) = self.evaluate(skeleton, goals);
            if initial_error.is_nan() {
                initial_error = target_error;
            }
            let improved = error < best_error * f64::from(1.0 - PROGRESS);
            if error < best_error * (1.0 - 1e-4) - noise {
                stagnant = 0;
            } else {
                stagnant += 1;
            }
            if error < best_error {
                best_error = error;
                best_target_error = target_error;
                angles_into(skeleton, &mut self.best);
            }
            if met {
                break if all_reachable {
                    StopReason::Converged
                } else {
                    StopReason::Unreachable
                };
            }
            if iterations >= settings.max_iterations {
                break StopReason::IterationBudget;
            }
            iterations += 1;
            if error > previous_error * (1.0 + 1e-4) + noise {
                line_search *= 0.5;
                set_angles(skeleton, &self.best);
                previous_error = best_error;
                retrying = true;
                continue;
            }
            if retrying {
                retrying = false;
            } else {
                line_search = (line_search * 2.0).min(1.0);
                slow = if improved { 0 } else { slow + 1 };
            }
            previous_error = error;
            if slow >= STALL_ITERATIONS {
                slow = 0;
                if settings.method.is_damped() && lambda > min_lambda {
                    lambda = (lambda * 0.1).max(min_lambda);
                } else if stagnant >= STAGNANT_ITERATIONS {
                    if nudges == MAX_NUDGES {
                        break if all_reachable {
                            StopReason::Stalled
                        } else {
                            StopReason::Unreachable
                        };
                    }
                    // Out of a local minimum or saddle: a deterministic nudge, then the
                    // full step again.
                    nudges += 1;
                    nudge(&mut skeleton.joints, &mut seed);
                    lambda = settings.damping;
                    line_search = 1.0;
                    previous_error = f64::INFINITY;
                    stagnant = 0;
                    continue;
                }
            }
            self.jacobian(skeleton, goals);
            self.step(skeleton, lambda, line_search, free_chain);
        };
        set_angles(skeleton, &self.best);
        let mut error = best_target_error;
        if error > initial_error {
            set_angles(skeleton, &self.start);
            error = initial_error;
        }
        // Leave the per-effector errors for the pose the skeleton ends in.
        self.evaluate(skeleton, goals);
        Ok(SkeletonReport {
            iterations,
            initial_error,
            error,
            stop,
        })
    }

    /// Sizes the workspace and works out each goal's rows, aim and clamp.
    fn prepare(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        let n = skeleton.joints.len();
        let k = goals.len();
        self.frames.resize(n, Frame::IDENTITY);
        self.tips.resize(k, Frame::IDENTITY);
        self.errors.resize(k, EffectorError::default());
        self.scales.resize(n, 1.0);
        self.held.resize(n, false);
        // One walk up each effector's path marks the joints that move it.
        self.moves.clear();
        self.moves.resize(n * k, false);
        for (e, effector) in skeleton.effectors.iter().enumerate() {
            let mut node = Some(effector.joint);
            while let Some(j) = node {
                self.moves[e * n + j] = true;
                node = skeleton.parents[j];
            }
        }
        skeleton.joint_frames(&mut self.frames);
        self.tasks.clear();
        let mut row = 0;
        for (index, goal) in goals.iter().enumerate() {
            let (top, reach) = skeleton.reach(index);
            let base = self.frames[top].translation;
            let distance = goal.position.distance(base);
            let reachable = distance <= reach;
            let aim = if reachable {
                goal.position
            } else {
                base + (goal.position - base) * (reach / distance)
            };
            self.tasks.push(Task {
                row,
                aim,
                reachable,
                max_error: self
                    .settings
                    .max_error_step
                    .min(2.0 * reach.max(f32::MIN_POSITIVE)),
            });
            row += goal.rows();
        }
        let m = row;
        if self.jt.shape() != (n, m) {
            self.jt = DMatrix::zeros(n, m);
            self.effective = DMatrix::zeros(n, m);
            self.jjt = DMatrix::zeros(m, m);
            self.error = DVector::zeros(m);
            self.remaining = DVector::zeros(m);
            self.task = DVector::zeros(m);
            self.delta = DVector::zeros(n);
        }
    }

    /// Forward kinematics and the weighted error vector toward the aims. Returns the weighted
    /// error toward the aims, the weighted error toward the goals themselves, and whether every
    /// goal is met within tolerance.
    fn evaluate(&mut self, skeleton: &Skeleton, goals: &[Goal]) -> (f64, f32, bool) {
        skeleton.joint_frames(&mut self.frames);
        let tolerance = self.settings.tolerance;
        let mut target_error = 0.0f64;
        let mut met = true;
        for (index, (goal, task)) in goals.iter().zip(&self.tasks).enumerate() {
            let tip = skeleton.effector_frame(&self.frames, index);
            self.tips[index] = tip;
            let w = f64::from(goal.weight).sqrt();
            let to_aim = (task.aim - tip.translation).as_dvec3();
            let to_goal = goal.position.distance(tip.translation);
            set_block(&mut self.error, task.row, to_aim * w);
            let mut rotation = 0.0;
            if let Some(q) = goal.rotation {
                let turn = rotation_error(q, tip.rotation);
                rotation = turn.length() as f32;
                let r = w * f64::from(goal.rotation_weight);
                set_block(&mut self.error, task.row + 3, turn * r);
                target_error += (r * turn.length()).powi(2);
                met &= goal.weight == 0.0 || goal.rotation_weight * rotation <= tolerance;
            }
            target_error += (w * f64::from(to_goal)).powi(2);
            met &= goal.weight == 0.0 || to_aim.length() <= f64::from(tolerance);
            self.errors[index] = EffectorError {
                position: to_goal,
                rotation,
                reachable: task.reachable,
            };
        }
        (self.error.norm(), target_error.sqrt() as f32, met)
    }

    /// The weighted task Jacobian (transposed) at the pose [`evaluate`](Self::evaluate) left.
    fn jacobian(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        let n = skeleton.joints.len();
        self.jt.fill(0.0);
        for (j, (joint, frame)) in skeleton.joints.iter().zip(&self.frames).enumerate() {
            let axis = (frame.rotation * joint.axis).as_dvec3();
            let pivot = frame.translation.as_dvec3();
            for (e, ((goal, task), tip)) in
                goals.iter().zip(&self.tasks).zip(&self.tips).enumerate()
            {
                if !self.moves[e * n + j] {
                    continue;
                }
                let w = f64::from(goal.weight).sqrt();
                let column = axis.cross(tip.translation.as_dvec3() - pivot) * w;
                set_row_block(&mut self.jt, j, task.row, column);
                if goal.rotation.is_some() {
                    let r = w * f64::from(goal.rotation_weight);
                    set_row_block(&mut self.jt, j, task.row + 3, axis * r);
                }
            }
        }
        // The clamp on the position error per iteration (Buss's D_max).
        self.remaining.copy_from(&self.error);
        for (goal, task) in goals.iter().zip(&self.tasks) {
            let w = f64::from(goal.weight).sqrt();
            if w == 0.0 {
                continue;
            }
            let block = self.remaining.fixed_rows::<3>(task.row);
            let e = DVec3::new(block[0], block[1], block[2]) / w;
            let length = e.length() as f32;
            let clamped = clamp_length(e.as_vec3(), length, task.max_error).as_dvec3() * w;
            set_block(&mut self.remaining, task.row, clamped);
        }
    }

    /// One update of the angles, holding joints at their limits inside the step.
    fn step(&mut self, skeleton: &mut Skeleton, lambda: f32, line_search: f32, free_chain: bool) {
        let n = skeleton.joints.len();
        let settings = self.settings;
        for (s, joint) in self.scales.iter_mut().zip(&skeleton.joints) {
            *s = f64::from(joint.weight).sqrt();
        }
        self.held.fill(false);
        for _ in 0..=n {
            if free_chain {
                self.effective.copy_from(&self.jt);
            } else {
                for j in 0..n {
                    let s = if self.held[j] { 0.0 } else { self.scales[j] };
                    let mut row = self.effective.row_mut(j);
                    row.copy_from(&self.jt.row(j));
                    row *= s;
                }
            }
            dense_step(
                &settings,
                lambda,
                &self.effective,
                &self.remaining,
                &mut self.jjt,
                &mut self.task,
                &mut self.delta,
            );
            for (d, s) in self.delta.iter_mut().zip(&self.scales) {
                *d *= s;
            }
            let largest = self.delta.amax() as f32;
            let scale = if largest > settings.max_angle_step {
                line_search * settings.max_angle_step / largest
            } else {
                line_search
            };
            let mut crossed = false;
            for j in 0..n {
                let joint = &mut skeleton.joints[j];
                let Some(limits) = joint.limits else { continue };
                if self.held[j] {
                    continue;
                }
                let wanted = joint.angle + self.delta[j] as f32 * scale;
                if !limits.contains(wanted) {
                    let at_limit = limits.clamp(wanted);
                    let moved = f64::from(at_limit - joint.angle);
                    for (r, c) in self.remaining.iter_mut().zip(self.jt.row(j).iter()) {
                        *r -= c * moved;
                    }
                    joint.angle = at_limit;
                    self.held[j] = true;
                    crossed = true;
                }
            }
            if !crossed {
                for (j, joint) in skeleton.joints.iter_mut().enumerate() {
                    if !self.held[j] {
                        joint.angle =
                            joint.admissible_angle(joint.angle + self.delta[j] as f32 * scale);
                    }
                }
                return;
            }
        }
    }
}

/// The method's `Δθ` for the (weighted, transposed) task Jacobian `jt` and error `e`, into
/// `delta`; `jjt` and `y` are scratch (`m × m` and `m`).
fn dense_step(
    settings: &SolverSettings,
    lambda: f32,
    jt: &DMatrix<f64>,
    e: &DVector<f64>,
    jjt: &mut DMatrix<f64>,
    y: &mut DVector<f64>,
    delta: &mut DVector<f64>,
) {
    let m = e.len();
    match settings.method {
        Method::JacobianTranspose => {
            // Δθ = α Jᵀe, α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩.
            delta.gemv(1.0, jt, e, 0.0);
            y.gemv_tr(1.0, jt, delta, 0.0);
            let denominator = y.norm_squared();
            let alpha = if denominator > f64::MIN_POSITIVE && denominator.is_finite() {
                e.dot(y) / denominator
            } else {
                0.0
            };
            *delta *= alpha;
        }
        Method::DampedLeastSquares => {
            // Δθ = Jᵀ (JJᵀ + λ²I)⁻¹ e, λ² floored as in `damped_least_squares_step`.
            jjt.gemm_tr(1.0, jt, jt, 0.0);
            let trace = jjt.trace();
            let lambda2 = f64::from(lambda)
                .powi(2)
                .max(f64::from(DAMPING_FLOOR) * trace / m as f64);
            for i in 0..m {
                jjt[(i, i)] += lambda2;
            }
            y.copy_from(e);
            let matrix = core::mem::replace(jjt, DMatrix::zeros(0, 0));
            let solved = trace > f64::MIN_POSITIVE && trace.is_finite();
            match Cholesky::new(matrix).filter(|_| solved) {
                Some(cholesky) => {
                    cholesky.solve_mut(y);
                    *jjt = cholesky.unpack_dirty();
                    delta.gemv(1.0, jt, y, 0.0);
                }
                None => {
                    *jjt = DMatrix::zeros(m, m);
                    delta.fill(0.0);
                }
            }
        }
        Method::PseudoInverse
        | Method::AdaptiveDampedLeastSquares
        | Method::SelectivelyDampedLeastSquares => {
            jjt.gemm_tr(1.0, jt, jt, 0.0);
            let eigen = SymmetricEigen::new(jjt.clone());
            let sigma: Vec<f64> = eigen
                .eigenvalues
                .iter()
                .map(|v| v.max(0.0).sqrt())
                .collect();
            let largest = sigma.iter().copied().fold(0.0, f64::max);
            let counts = |s: f64| {
                s > f64::from(SINGULAR_CUTOFF) * largest && s > f64::from(f32::MIN_POSITIVE)
            };
            if settings.method == Method::SelectivelyDampedLeastSquares {
                selectively_damped(jt, e, &eigen.eigenvectors, &sigma, counts, delta);
                return;
            }
            let lambda2 = if settings.method == Method::AdaptiveDampedLeastSquares {
                // Chiaverini's rule on the smallest singular value of the task (zero when there
                // are more task rows than joints).
                let smallest = if jt.nrows() < m {
                    0.0
                } else {
                    sigma.iter().copied().fold(f64::INFINITY, f64::min)
                };
                let threshold = f64::from(settings.singular_threshold);
                if smallest < threshold {
                    f64::from(lambda).powi(2) * (1.0 - (smallest / threshold).powi(2))
                } else {
                    0.0
                }
            } else {
                0.0
            };
            y.fill(0.0);
            for (i, &s) in sigma.iter().enumerate() {
                if counts(s) {
                    let u = eigen.eigenvectors.column(i);
                    y.axpy(u.dot(e) / (s * s + lambda2), &u, 1.0);
                }
            }
            delta.gemv(1.0, jt, y, 0.0);
        }
    }
    if delta.iter().any(|d| !d.is_finite()) {
        delta.fill(0.0);
    }
}

/// Buss & Kim's selectively damped least squares on a task of 3-row blocks (one per effector
/// position or orientation): `Nᵢ = Σ_blocks ‖uᵢ‖`, `Mᵢ = σᵢ⁻¹ Σⱼ |vᵢⱼ| Σ_blocks ‖cⱼ‖`,
/// `γᵢ = min(1, Nᵢ/Mᵢ) γ_max`; each direction's step is clamped to `γᵢ`, the sum to `γ_max`.
fn selectively_damped(
    jt: &DMatrix<f64>,
    e: &DVector<f64>,
    u: &DMatrix<f64>,
    sigma: &[f64],
    counts: impl Fn(f64) -> bool,
    delta: &mut DVector<f64>,
) {
    let (n, m) = jt.shape();
    let blocks = m / 3;
    let gamma_max = f64::from(SDLS_MAX_ANGLE);
    delta.fill(0.0);
    // ρⱼ: how far joint j moves all the task blocks together.
    let rho: Vec<f64> = (0..n)
        .map(|j| {
            (0..blocks)
                .map(|b| jt.fixed_view::<1, 3>(j, 3 * b).norm())
                .sum()
        })
        .collect();
    // Column i of `jt · u` is σᵢ vᵢ: every joint's share of singular direction i.
    let jtu = jt * u;
    for (i, &s) in sigma.iter().enumerate() {
        if !counts(s) {
            continue;
        }
        let ui = u.column(i);
        let alpha = ui.dot(e);
        let big_n: f64 = (0..blocks).map(|b| ui.fixed_rows::<3>(3 * b).norm()).sum();
        let v = jtu.column(i) / s;
        let big_m = v.iter().zip(&rho).map(|(v, r)| v.abs() * r).sum::<f64>() / s;
        let largest = v.amax() * (alpha / s).abs();
        let scale = sdls_scale(big_m, big_n, largest);
        if !scale.is_finite() {
            continue;
        }
        delta.axpy(scale * alpha / s, &v, 1.0);
    }
    let largest = delta.amax();
    if largest > gamma_max {
        *delta *= gamma_max / largest;
    }
}

/// The rotation that takes `current` to `goal`, as a rotation vector (axis × angle, the short
/// way round), in `f64`.
fn rotation_error(goal: Quat, current: Quat) -> DVec3 {
    let mut q = (goal * current.inverse()).as_dquat();
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

fn set_block(vector: &mut DVector<f64>, row: usize, value: DVec3) {
    vector[row] = value.x;
    vector[row + 1] = value.y;
    vector[row + 2] = value.z;
}

fn set_row_block(matrix: &mut DMatrix<f64>, row: usize, column: usize, value: DVec3) {
    matrix[(row, column)] = value.x;
    matrix[(row, column + 1)] = value.y;
    matrix[(row, column + 2)] = value.z;
}

fn angles_into(skeleton: &Skeleton, out: &mut Vec<f32>) {
    out.clear();
    out.extend(skeleton.joints.iter().map(|j| j.angle));
}

fn set_angles(skeleton: &mut Skeleton, angles: &[f32]) {
    for (joint, &a) in skeleton.joints.iter_mut().zip(angles) {
        joint.angle = a;
    }
}

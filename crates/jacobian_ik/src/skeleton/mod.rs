//! Trees of joints with several effectors, each reaching for a position and optionally an
//! orientation: the task Jacobian stacked over effectors and solved together, so joints that
//! several effectors share find a compromise.
//!
//! The task has 3 rows per position goal and 3 more per orientation goal. Row blocks are scaled
//! by `√weight` (and orientation rows also by the goal's rotation weight), which makes every
//! method minimize `Σₖ wₖ (|Δpₖ|² + rₖ² |Δφₖ|²)`. The linear algebra is dense, in `f64`, on
//! nalgebra: `JJᵀ` is `m × m` with `m` the task rows (12 for four position goals), whatever the
//! number of joints.

mod dense;
mod shapes;
mod solver;

use glam::{Quat, Vec3};

use crate::joint::{Joints, in_range, unit};
use crate::{Chain, Frame, IkError, Joint, MAX_COORDINATE};

pub use solver::SkeletonSolver;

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
    /// (`1`: a radian weighs like one unit of distance) in the compromise between goals.
    pub rotation_weight: f32,
    /// The orientation is met when the effector's frame is within this angle (radians) of
    /// [`rotation`](Self::rotation), whatever the weighting. `None`: when `rotation_weight ×
    /// angle` is within [`SolverSettings::tolerance`](crate::SolverSettings::tolerance).
    pub angle_tolerance: Option<f32>,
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
            angle_tolerance: None,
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

    /// This goal with its own [`angle_tolerance`](Self::angle_tolerance) (radians).
    #[must_use]
    pub fn with_angle_tolerance(mut self, angle: f32) -> Self {
        self.angle_tolerance = Some(angle);
        self
    }

    /// Whether an orientation `angle` (radians) from the goal rotation meets it, given the
    /// solve's (position) `tolerance`.
    #[inline]
    #[must_use]
    pub fn rotation_met(&self, angle: f32, tolerance: f32) -> bool {
        match self.angle_tolerance {
            Some(limit) => angle <= limit,
            None => self.rotation_weight * angle <= tolerance,
        }
    }

    /// Task rows this goal adds: 3 for a position, 6 with an orientation.
    #[inline]
    fn rows(&self) -> usize {
        if self.rotation.is_some() { 6 } else { 3 }
    }

    pub(crate) fn validate(&self, index: usize) -> Result<(), IkError> {
        if !self.position.is_finite() || self.position.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        let weight_ok = |w: f32| w.is_finite() && w >= 0.0;
        if !weight_ok(self.weight)
            || !weight_ok(self.rotation_weight)
            || self.rotation.is_some_and(|q| !q.is_finite() || !unit(q))
            || self.angle_tolerance.is_some_and(|a| a.is_nan() || a < 0.0)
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

/// A tree of joints (hinges and balls) with any number of effectors.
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

    /// The chain as a one-effector skeleton (its effector in the chain's tool frame).
    #[must_use]
    pub fn from_chain(chain: &Chain) -> Self {
        let mut skeleton = Self::default();
        skeleton.set_chain(chain);
        skeleton
    }

    /// Makes this skeleton the chain's, as [`from_chain`](Self::from_chain) does, reusing its
    /// storage (no allocation once it has held a chain as long).
    pub fn set_chain(&mut self, chain: &Chain) {
        let n = chain.len();
        self.root = chain.root;
        self.joints.clone_from(&chain.joints);
        self.parents.clear();
        self.parents.extend((0..n).map(|i| i.checked_sub(1)));
        self.effectors.clear();
        self.effectors.push(Effector {
            joint: n.saturating_sub(1),
            position: chain.effector,
            rotation: chain.effector_rotation,
        });
    }

    /// Copies the joint angles into `out` (as [`Chain::angles_into`]).
    pub fn angles_into(&self, out: &mut [f32]) {
        self.joints.angles_into(out);
    }

    /// Sets the joint angles from `angles` (as [`Chain::set_angles`]).
    pub fn set_angles(&mut self, angles: &[f32]) {
        self.joints.set_angles(angles);
    }

    /// Checks that the skeleton can be solved: what [`Chain::validate`] checks for every joint,
    /// parents before children, at least one effector, each on an existing joint.
    ///
    /// # Errors
    /// The first problem found, naming the joint or effector.
    pub fn validate(&self) -> Result<(), IkError> {
        self.joints.validate_under(&self.root)?;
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
    /// are the task Jacobian's columns. For a [ball](crate::JointKind::Ball) joint it is the
    /// motion per radian about its twist axis (the bone); its other two columns turn about the
    /// other two axes of its turned frame.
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

//! The iterative solve: settings, the reusable workspace, and the report.

use glam::Vec3;

use crate::yaw_pitch::YawPitch;
use crate::{Chain, Frame, IkError, damped_least_squares_step, jacobian_transpose_step};

/// How each iteration turns the error into joint updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// `Δθ = α Jᵀe` with the assignment's `α`: cheap per iteration, converges linearly (slowly
    /// when the Jacobian is badly conditioned).
    JacobianTranspose,
    /// `Δθ = Jᵀ(JJᵀ + λ²I)⁻¹e` with `λ` = [`SolverSettings::damping`]: converges in few
    /// iterations and stays smooth near singular poses.
    #[default]
    DampedLeastSquares,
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
    /// Scale each update so that no joint turns more than this (radians) in one iteration.
    pub max_angle_step: f32,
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

    fn validate(&self) -> Result<(), IkError> {
        let non_negative = |v: f32| v >= 0.0; // false for NaN
        if non_negative(self.damping)
            && self.damping.is_finite()
            && non_negative(self.tolerance)
            && self.max_error_step > 0.0
            && self.max_angle_step > 0.0
        {
            Ok(())
        } else {
            Err(IkError::InvalidSettings)
        }
    }
}

/// Why a solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// The effector is within the tolerance of the target.
    Converged,
    /// The iteration budget ran out while the error was still falling. Calling again (next
    /// frame, warm-started) continues.
    IterationBudget,
    /// The error stopped falling short of the target, and nudging the pose out of the stuck
    /// configuration did not help (a joint limit in the way, axes that cannot reach it).
    Stalled,
    /// The target is farther from the chain's base than its reach: the chain ends stretched
    /// toward it, as close as it can be.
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
const STALL_ITERATIONS: u32 = 2;
/// An iteration "makes progress" when it removes at least this fraction of the error.
const PROGRESS: f32 = 0.3;
/// Iterations without any improvement of the best error after which, with every other remedy
/// tried, the pose is nudged even if the gradient is not quite zero (a near-saddle).
const STAGNANT_ITERATIONS: u32 = 6;
/// The least damping a stalled solve lowers `λ` to, relative to the chain's reach.
const MIN_DAMPING: f32 = 1e-4;
/// How often one solve may nudge a pose out of a stuck configuration.
const MAX_NUDGES: u32 = 8;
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
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    delta: Vec<f32>,
    start: Vec<f32>,
    best: Vec<f32>,
    scales: Vec<f32>,
}

/// Where the solve loop stands: the error it must beat and how it adapts.
struct Progress {
    best_error: f32,
    previous_error: f32,
    lambda: f32,
    step_scale: f32,
    /// Solve in column-normalized joint coordinates (see `normalize_columns`).
    scaled: bool,
    slow: u32,
    /// Iterations since the best error last improved at all.
    stagnant: u32,
    /// The last iteration was undone; this one starts again from the best pose.
    retrying: bool,
    nudges: u32,
    seed: u32,
}

impl Solver {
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
    /// [`SolverSettings::max_angle_step`], then the angles are moved and clamped into their limits
    /// (unlimited angles are wrapped into `[-π, π]`). The goal is the target itself, or, for a
    /// target beyond [`Chain::reach`], the point at full reach on the line from
    /// [`Chain::base`] to it: the radial part of the error could never be removed there and
    /// would only shake the stretched pose.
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
    /// Chains shaped like the assignment's arm (a yaw about +Y, then pitch joints about +Z on
    /// bones along +X, no rest rotations) take a closed-form path for forward kinematics and the
    /// Jacobian; other chains take the general one. Both give the same steps up to rounding.
    ///
    /// # Errors
    /// [`IkError`] if the target, the chain or the settings are unusable (non-finite values,
    /// no joints, bad axes or limits); the chain is then not touched.
    pub fn solve(&mut self, chain: &mut Chain, target: Vec3) -> Result<SolveReport, IkError> {
        if !target.is_finite() || target.abs().max_element() > MAX_COORDINATE {
            return Err(IkError::NonFiniteTarget);
        }
        chain.validate()?;
        self.settings.validate()?;
        let settings = self.settings;
        let n = chain.len();
        self.reserve(n);
        chain.angles_into(&mut self.start[..n]);
        self.best[..n].copy_from_slice(&self.start[..n]);

        let reach = chain.reach();
        let base = chain.base();
        let distance = target.distance(base);
        let reachable = distance <= reach;
        let goal = if reachable {
            target
        } else {
            base + (target - base) * (reach / distance)
        };
        // The yaw-pitch fast path works in the chain's own frame; errors and steps are the same
        // there, since both methods are invariant under a rotation of the task space.
        let fast = YawPitch::detect(chain);
        let (goal_eval, target_eval) = match &fast {
            Some(f) => (f.into_local(goal), f.into_local(target)),
            None => (goal, target),
        };
        let mut initial_error = f32::NAN;
        let mut best_target_error = f32::INFINITY;
        let max_error = settings
            .max_error_step
            .min(2.0 * reach.max(f32::MIN_POSITIVE));
        let min_lambda = settings.damping.min(MIN_DAMPING * reach);
        // Changes of the error smaller than this are rounding, not a worse pose.
        let noise = 1e-7 * reach;

        let mut progress = Progress {
            best_error: f32::INFINITY,
            previous_error: f32::INFINITY,
            lambda: settings.damping,
            step_scale: 1.0,
            scaled: false,
            slow: 0,
            stagnant: 0,
            retrying: false,
            nudges: 0,
            seed: 0x9E37_79B9,
        };
        let mut iterations = 0;
        let stop = loop {
            let effector = match &fast {
                Some(f) => f.evaluate(chain, &mut self.columns[..n]),
                None => chain.joint_frames(&mut self.frames[..n]),
            };
            let e = goal_eval - effector;
            let error = e.length();
            let target_error = if reachable {
                error
            } else {
                target_eval.distance(effector)
            };
            if initial_error.is_nan() {
                initial_error = target_error;
            }
            let improved = error < progress.best_error * (1.0 - PROGRESS);
            if error < progress.best_error * (1.0 - 1e-4) - noise {
                progress.stagnant = 0;
            } else {
                progress.stagnant += 1;
            }
            if error < progress.best_error {
                progress.best_error = error;
                best_target_error = target_error;
                chain.angles_into(&mut self.best[..n]);
            }
            if error <= settings.tolerance {
                break if reachable {
                    StopReason::Converged
                } else {
                    StopReason::Unreachable
                };
            }
            if iterations >= settings.max_iterations {
                break StopReason::IterationBudget;
            }
            iterations += 1;
            if error > progress.previous_error * (1.0 + 1e-4) + noise {
                // The linearisation overshot: undo, and retry a shorter step from the best pose
                // (a backtracking line search).
                progress.step_scale *= 0.5;
                chain.set_angles(&self.best[..n]);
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

            if fast.is_none() {
                chain.jacobian(&self.frames[..n], effector, &mut self.columns[..n]);
            }
            let e = clamp_length(e, error, max_error);
            if progress.slow >= STALL_ITERATIONS {
                progress.slow = 0;
                if settings.method == Method::DampedLeastSquares && progress.lambda > min_lambda {
                    progress.lambda = (progress.lambda * 0.1).max(min_lambda);
                } else if !progress.scaled {
                    progress.scaled = true;
                } else if is_stuck(&self.columns[..n], e)
                    || progress.stagnant >= STAGNANT_ITERATIONS
                {
                    if progress.nudges == MAX_NUDGES {
                        break StopReason::Stalled;
                    }
                    progress.nudges += 1;
                    nudge(chain, &mut progress.seed);
                    progress.lambda = settings.damping;
                    progress.scaled = false;
                    progress.step_scale = 1.0;
                    progress.previous_error = f32::INFINITY;
                    continue;
                }
            }
            self.step(chain, e, &progress);
        };
        chain.set_angles(&self.best[..n]);
        let mut error = best_target_error;
        if error > initial_error {
            // Only possible out of reach, where the best pose for the goal can be a hair farther
            // from the target itself than the start was.
            chain.set_angles(&self.start[..n]);
            error = initial_error;
        }
        Ok(SolveReport {
            iterations,
            initial_error,
            error,
            stop,
        })
    }

    /// One update of the angles from the Jacobian in `self.columns` and the error `e`.
    fn step(&mut self, chain: &mut Chain, e: Vec3, progress: &Progress) {
        let n = chain.len();
        let columns = &mut self.columns[..n];
        let scales = &mut self.scales[..n];
        let delta = &mut self.delta[..n];
        if progress.scaled {
            normalize_columns(columns, scales);
        }
        match self.settings.method {
            Method::JacobianTranspose => {
                jacobian_transpose_step(columns, e, delta);
            }
            Method::DampedLeastSquares => {
                damped_least_squares_step(columns, e, progress.lambda, delta);
            }
        }
        if progress.scaled {
            delta
                .iter_mut()
                .zip(scales.iter())
                .for_each(|(d, s)| *d *= s);
        }
        let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
        let mut scale = progress.step_scale;
        if largest > self.settings.max_angle_step {
            scale *= self.settings.max_angle_step / largest;
        }
        for (joint, d) in chain.joints.iter_mut().zip(delta.iter()) {
            joint.angle = joint.admissible_angle(joint.angle + d * scale);
        }
    }

    fn reserve(&mut self, n: usize) {
        if self.frames.len() < n {
            self.frames.resize(n, Frame::IDENTITY);
            self.columns.resize(n, Vec3::ZERO);
            self.delta.resize(n, 0.0);
            self.start.resize(n, 0.0);
            self.best.resize(n, 0.0);
            self.scales.resize(n, 0.0);
        }
    }
}

/// `e` shortened to at most `max`, given its length (which may be large but is finite).
#[inline]
fn clamp_length(e: Vec3, length: f32, max: f32) -> Vec3 {
    if length > max { e * (max / length) } else { e }
}

/// Whether no joint can move the effector along `e` to first order: `|Jᵀe|` is tiny next to
/// `|J| |e|` (a saddle of the error, as at a stretched or folded singular pose).
fn is_stuck(columns: &[Vec3], e: Vec3) -> bool {
    let (gradient, norm) = columns.iter().fold((0.0f32, 0.0f32), |(g, n), c| {
        let d = c.dot(e);
        (g + d * d, n + c.length_squared())
    });
    gradient <= 1e-4 * norm * e.length_squared()
}

/// Rescales each column to unit length (zero columns stay zero) and stores the factor `1/|cᵢ|`
/// in `scales`: a step computed on these columns, multiplied by `scales`, is the step in joint
/// angles. It lets a joint with a short lever act as strongly as the others.
fn normalize_columns(columns: &mut [Vec3], scales: &mut [f32]) {
    for (c, s) in columns.iter_mut().zip(scales.iter_mut()) {
        let length = c.length();
        *s = if length > f32::MIN_POSITIVE {
            1.0 / length
        } else {
            0.0
        };
        *c *= *s;
    }
}

/// Turns every joint by a deterministic pseudo-random angle in `[-NUDGE, NUDGE]`.
fn nudge(chain: &mut Chain, seed: &mut u32) {
    for joint in &mut chain.joints {
        // xorshift32: reproducible, no dependency, plenty for a nudge.
        *seed ^= *seed << 13;
        *seed ^= *seed >> 17;
        *seed ^= *seed << 5;
        let unit = (*seed as f32 / u32::MAX as f32) * 2.0 - 1.0;
        joint.angle = joint.admissible_angle(joint.angle + unit * NUDGE);
    }
}

//! Many solves at once: [`Solver::solve_many`] runs the damped least-squares solve of free
//! yaw-pitch arms four at a time, one arm per SIMD lane (glam's `Vec4`), and everything else one
//! by one with [`Solver::solve`].
//!
//! A single solve is a chain of dependent steps (angles → sines → effector → error → step →
//! angles) and spends about half of each iteration on the loop's control flow (stop, line-search
//! and stall tests, the best pose); four lanes share that control flow and fill the vector width
//! the single solve leaves idle. A lane whose arm is done takes the next arm at once, so lanes
//! do not wait for the slowest of four.
//!
//! Each lane runs the loop of [`Solver::solve`] for its arm: the best pose, the line search and
//! the damping schedule are the same [`Control`] the single solve's loop moves, here one per
//! lane (`Control<Vec4>`), called in the same order with the same tests (the tolerance and the
//! iteration budget, the step clamp, and the closed-form yaw turn when the goal is far round the
//! base axis). The rarer remedies (column scaling, nudges) are not vectorised: a lane that would
//! need them hands its arm to [`Solver::solve`] from the start, which then solves it exactly as
//! alone.

use glam::{BVec4A, Mat3, Vec3, Vec4};

use super::rules::{Checkpoints, Control};
use super::settings::Method;
use super::solve_loop::ReachLimits;
use super::yaw_pitch::{AXIS_CLEARANCE, YawPitch};
use crate::joint::{doubled, half_angle_polynomials};
use crate::{Chain, DAMPING_FLOOR, IkError, SolveReport, Solver, StopReason};

/// One arm's solve as a lane takes it: the goal and the bones in the arm's own frame, how to
/// map the result back, the limits its reach sets. Only what the lanes read, not the whole
/// [`YawPitch`]: the job is moved twice per arm, and copying the whole shape measured 3–5 %
/// slower batches.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneJob {
    /// The target in the arm's frame (reachable: the goal is the target).
    goal: Vec3,
    /// The target as given, for a solve that leaves the lanes.
    target: Vec3,
    /// Bone length after each pitch joint.
    lengths: [f32; 4],
    pitches: usize,
    /// [`YawPitch`]'s map from the arm's frame to the world.
    to_world: Mat3,
    pivot: Vec3,
    limits: ReachLimits,
}

impl LaneJob {
    pub(crate) fn new(shape: &YawPitch, target: Vec3, limits: ReachLimits) -> Self {
        let mut lengths = [0.0; 4];
        lengths[..shape.pitches].copy_from_slice(&shape.lengths[..shape.pitches]);
        Self {
            goal: shape.local_point(target),
            target,
            lengths,
            pitches: shape.pitches,
            to_world: shape.to_world,
            pivot: shape.pivot,
            limits,
        }
    }

    /// A point in the arm's frame in the world, as [`YawPitch::world_point`] maps it.
    fn world_point(&self, local: Vec3) -> Vec3 {
        self.to_world * local + self.pivot
    }
}

impl Chain {
    /// Whether [`Solver::solve_many`] solves this chain in its SIMD lanes (given damped least
    /// squares, a step clamp of at most π, angles within `[-π, π]` and a reachable target, which
    /// it checks per solve): a valid free yaw-pitch arm of 2 to 5 joints, a base yaw then
    /// pitches, no limits, unit weights, no ball joints. Everything else it solves one by one.
    ///
    /// ```
    /// use jacobian_ik::{AngleLimits, Chain};
    ///
    /// let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    /// assert!(arm.fits_lanes());
    /// arm.joints[1].limits = Some(AngleLimits::new(-1.0, 1.0));
    /// assert!(!arm.fits_lanes());
    /// ```
    #[must_use]
    pub fn fits_lanes(&self) -> bool {
        (2..=5).contains(&self.len())
            && self.validate().is_ok()
            && self.is_free()
            && YawPitch::detect(self).is_some()
    }
}

impl Solver {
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

    /// Solves every `(chain, target)` pair, as [`solve`](Self::solve) would one after the other,
    /// and hands each result to `done` with the pair's index (each index once, not in order).
    ///
    /// Free yaw-pitch arms (a base yaw then pitches, no limits, unit weights) solved by damped
    /// least squares to reachable targets run four at a time in SIMD lanes, and each ends as it
    /// would alone: the same iterations, the same report, the same pose to the bit (the lanes
    /// do the same operations in the same order; a lane that would need column scaling or a
    /// nudge is solved alone from its start instead). Every other pair, and every error, is
    /// [`solve`](Self::solve)'s own. On the arm from random starts it solves about twice as many
    /// per second as single solves (see BENCHMARKS.md); once warm it allocates nothing.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Solver, SolverSettings, glam::Vec3};
    ///
    /// let mut arms = vec![Chain::arm([1.0, 0.8, 0.6]); 6];
    /// let targets: Vec<Vec3> = (0..6).map(|i| Vec3::new(1.0, 0.2 * i as f32, 0.5)).collect();
    /// let mut solver = Solver::new(SolverSettings::damped_least_squares(0.1));
    /// let mut converged = 0;
    /// solver.solve_many(arms.iter_mut().zip(targets.iter().copied()), |_, report| {
    ///     converged += usize::from(report.expect("finite input").converged());
    /// });
    /// assert_eq!(converged, 6);
    /// for (arm, target) in arms.iter().zip(&targets) {
    ///     assert!(arm.effector_position().distance(*target) <= 1e-4);
    /// }
    /// ```
    pub fn solve_many<'c, I, F>(&mut self, jobs: I, mut done: F)
    where
        I: IntoIterator<Item = (&'c mut Chain, Vec3)>,
        F: FnMut(usize, Result<SolveReport, IkError>),
    {
        let mut lanes2 = Lanes::<'c, 2>::new(self);
        let mut lanes3 = Lanes::<'c, 3>::new(self);
        let mut lanes4 = Lanes::<'c, 4>::new(self);
        let mut lanes5 = Lanes::<'c, 5>::new(self);
        // The settings are the same for every pair: checked once (and reported after each
        // pair's own problems, in the order `check` reports them).
        let settings = self.settings.validate();
        for (index, (chain, target)) in jobs.into_iter().enumerate() {
            if let Err(error) = self.check_chain(chain, target).and(settings) {
                done(index, Err(error));
                continue;
            }
            let Some(job) = self.lane_job(chain, target) else {
                done(index, self.solve(chain, target));
                continue;
            };
            match job.pitches + 1 {
                2 => lanes2.add(self, index, chain, job, &mut done),
                3 => lanes3.add(self, index, chain, job, &mut done),
                4 => lanes4.add(self, index, chain, job, &mut done),
                _ => lanes5.add(self, index, chain, job, &mut done),
            }
        }
        lanes2.drain(self, &mut done);
        lanes3.drain(self, &mut done);
        lanes4.drain(self, &mut done);
        lanes5.drain(self, &mut done);
    }
}

/// The arm a lane is solving.
struct Slot<'c> {
    index: usize,
    chain: &'c mut Chain,
    job: LaneJob,
}

/// Four lanes of arms with `N` joints (a yaw, then `N − 1` pitches): the state of
/// [`Solver::solve`]'s loop, one arm per lane.
struct Lanes<'c, const N: usize> {
    slots: [Option<Slot<'c>>; 4],
    /// Bone lengths after each pitch joint (the first `N − 1` are used).
    lengths: [Vec4; N],
    angles: [Vec4; N],
    best_angles: [Vec4; N],
    goal: [Vec4; 3],
    best_effector: [Vec4; 3],
    /// The loop's control, one solve per lane.
    control: Control<Vec4>,
    initial_error: Vec4,
    iterations: Vec4,
    /// Each lane's checkpoints of its best error, as one solve keeps them: whether an arm out
    /// of budget was still falling.
    checkpoints: Checkpoints<Vec4>,
    // Per arm: the limits its reach sets.
    max_error: Vec4,
    min_lambda: Vec4,
    noise: Vec4,
    /// Lanes solving an arm.
    active: BVec4A,
    /// Lanes not yet evaluated once.
    fresh: BVec4A,
    // The solver's settings.
    tolerance: f32,
    max_iterations: f32,
    damping: f32,
    max_step: f32,
}

/// How the lanes that stopped in an iteration ended.
struct Ended {
    converged: BVec4A,
    budget: BVec4A,
    /// Lanes that need a remedy the lanes do not have: solved alone instead.
    alone: BVec4A,
}

impl<'c, const N: usize> Lanes<'c, N> {
    fn new(solver: &Solver) -> Self {
        let settings = &solver.settings;
        Self {
            slots: [None, None, None, None],
            lengths: [Vec4::ZERO; N],
            angles: [Vec4::ZERO; N],
            best_angles: [Vec4::ZERO; N],
            goal: [Vec4::ZERO; 3],
            best_effector: [Vec4::ZERO; 3],
            control: Control::new(Vec4::ZERO),
            initial_error: Vec4::ZERO,
            iterations: Vec4::ZERO,
            checkpoints: Checkpoints::new(settings.max_iterations),
            max_error: Vec4::ZERO,
            min_lambda: Vec4::ZERO,
            noise: Vec4::ZERO,
            active: BVec4A::FALSE,
            fresh: BVec4A::FALSE,
            tolerance: settings.tolerance,
            max_iterations: settings.max_iterations as f32,
            damping: settings.damping,
            max_step: settings.max_angle_step,
        }
    }

    /// Puts an arm in a free lane, first running the lanes until one is free.
    fn add(
        &mut self,
        solver: &mut Solver,
        index: usize,
        chain: &'c mut Chain,
        job: LaneJob,
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        let lane = loop {
            if let Some(lane) = self.slots.iter().position(Option::is_none) {
                break lane;
            }
            self.run_once(solver, done);
        };
        for (j, angle) in self.angles.iter_mut().enumerate() {
            angle[lane] = chain.joints[j].angle;
        }
        for (length, bone) in self.lengths.iter_mut().zip(&job.lengths[..N - 1]) {
            length[lane] = *bone;
        }
        for (axis, goal) in self.goal.iter_mut().zip(job.goal.to_array()) {
            axis[lane] = goal;
        }
        self.control.start(lane, self.damping);
        self.iterations[lane] = 0.0;
        let mut starting = BVec4A::FALSE;
        starting.set(lane, true);
        self.checkpoints.begin(starting, Vec4::ZERO);
        self.max_error[lane] = job.limits.max_error;
        self.min_lambda[lane] = job.limits.min_lambda;
        self.noise[lane] = job.limits.noise;
        self.active.set(lane, true);
        self.fresh.set(lane, true);
        self.slots[lane] = Some(Slot { index, chain, job });
    }

    /// Runs the lanes until every arm is done.
    fn drain(
        &mut self,
        solver: &mut Solver,
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        while self.active.any() {
            self.run_once(solver, done);
        }
    }

    /// One iteration of every lane, then the results of the lanes that ended.
    fn run_once(
        &mut self,
        solver: &mut Solver,
        done: &mut impl FnMut(usize, Result<SolveReport, IkError>),
    ) {
        let ended = self.iterate();
        let finished = ended.converged | ended.budget | ended.alone;
        let bits = finished.bitmask();
        if bits == 0 {
            return;
        }
        for lane in 0..4 {
            if bits & (1 << lane) == 0 {
                continue;
            }
            let Some(Slot { index, chain, job }) = self.slots[lane].take() else {
                continue;
            };
            if ended.alone.test(lane) {
                // The chain still holds its start: this is the solve it would have had alone.
                done(index, solver.solve(chain, job.target));
                continue;
            }
            let mut angles = [0.0f32; N];
            for (out, best) in angles.iter_mut().zip(&self.best_angles) {
                *out = best[lane];
            }
            chain.set_angles(&angles);
            let effector = Vec3::new(
                self.best_effector[0][lane],
                self.best_effector[1][lane],
                self.best_effector[2][lane],
            );
            let report = SolveReport {
                iterations: self.iterations[lane] as u32,
                initial_error: self.initial_error[lane],
                error: self.control.best_error[lane],
                stop: if ended.converged.test(lane) {
                    StopReason::Converged
                } else {
                    let best = self.control.best_error[lane];
                    self.checkpoints.lane(lane).budget_stop(
                        self.iterations[lane] as u32,
                        self.initial_error[lane],
                        best,
                        best,
                        self.noise[lane],
                        self.max_iterations as u32,
                    )
                },
                effector: job.world_point(effector),
                rotation_error: 0.0,
            };
            done(index, Ok(report));
        }
    }

    /// One pass of the solve loop over the lanes (as `run` in `solve_loop`, through the same
    /// [`Control`]): evaluate, test, and step the lanes still going. Returns the lanes that
    /// ended.
    #[inline]
    fn iterate(&mut self) -> Ended {
        let active = self.active;
        let plane = self.evaluate();
        let e = [
            self.goal[0] - plane.effector[0],
            self.goal[1] - plane.effector[1],
            self.goal[2] - plane.effector[2],
        ];
        let error = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        self.initial_error = Vec4::select(self.fresh, error, self.initial_error);
        self.fresh = BVec4A::FALSE;

        let converged = active & error.cmple(Vec4::splat(self.tolerance));
        let record = self.control.record(error, converged, active);
        for (best, angle) in self.best_angles.iter_mut().zip(&self.angles) {
            *best = Vec4::select(record.kept, *angle, *best);
        }
        for (best, effector) in self.best_effector.iter_mut().zip(&plane.effector) {
            *best = Vec4::select(record.kept, *effector, *best);
        }
        // The checkpoints of the best error, as one solve marks them.
        (self.checkpoints).mark(active, self.iterations, self.control.best_error);
        let budget = active & !converged & self.iterations.cmpge(Vec4::splat(self.max_iterations));
        let mut going = active & !(converged | budget);
        self.iterations += Vec4::select(going, Vec4::ONE, Vec4::ZERO);

        // The linearisation overshot: back to the best pose, half the step.
        let overshoot = self.control.search(error, &record, going, self.noise);
        for (angle, best) in self.angles.iter_mut().zip(&self.best_angles) {
            *angle = Vec4::select(overshoot, *best, *angle);
        }
        let accepted = going & !overshoot;

        // Two slow iterations: lower the damping; past its floor the solve needs column
        // scaling or a nudge, which it gets alone.
        let alone = self.control.stall(accepted, BVec4A::TRUE, self.min_lambda);
        going &= !alone;
        self.active = going;
        let stepping = accepted & !alone;
        if stepping.any() {
            self.step(stepping, &plane, e, error);
        }
        Ended {
            converged,
            budget,
            alone,
        }
    }

    /// Forward kinematics and the in-plane Jacobian of every lane (see `planar` in `yaw_pitch`).
    #[inline(always)]
    fn evaluate(&self) -> LanePlanes<N> {
        let (sin, cos) = lane_sin_cos(self.angles[0]);
        let (mut dr, mut ds) = ([Vec4::ZERO; N], [Vec4::ZERO; N]);
        let mut phi = Vec4::ZERO;
        for k in 0..N - 1 {
            phi = wrap(phi + self.angles[k + 1]);
            let (s, c) = lane_sin_cos(phi);
            dr[k] = self.lengths[k] * s;
            ds[k] = self.lengths[k] * c;
        }
        let (mut r, mut s) = (Vec4::ZERO, Vec4::ZERO);
        for k in (0..N - 1).rev() {
            s += dr[k];
            r += ds[k];
            dr[k] = -s;
            ds[k] = r;
        }
        LanePlanes {
            sin,
            cos,
            r,
            dr,
            ds,
            effector: [cos * r, s, -sin * r],
        }
    }

    /// The damped least-squares step of the lanes in `stepping`, or the yaw turn where the goal
    /// is far round the axis (see `Planar::turn_yaw`): `e` is the unclamped error.
    #[inline(always)]
    fn step(&mut self, stepping: BVec4A, plane: &LanePlanes<N>, e: [Vec4; 3], error: Vec4) {
        let (sin, cos, r) = (plane.sin, plane.cos, plane.r);
        // The error clamped, both in the plane basis (radial, vertical, tangential).
        let split = |e: [Vec4; 3]| (cos * e[0] - sin * e[2], e[1], -sin * e[0] - cos * e[2]);
        let clamp = Vec4::select(
            error.cmpgt(self.max_error),
            self.max_error / error,
            Vec4::ONE,
        );
        let (er_full, ey_full, et_full) = split(e);
        let (mut er, mut ey, mut et) = split(e.map(|c| c * clamp));

        let max = self.max_step;
        let side = Vec4::select(r.cmplt(Vec4::ZERO), Vec4::NEG_ONE, Vec4::ONE);
        let along = side * (r + er_full);
        let across = side * et_full;
        // `tan² gap ≤ max²`: no turn (most steps, settled without the arctangent).
        let near_side =
            along.cmpgt(Vec4::ZERO) & (across * across).cmple(max * max * along * along);
        let far = stepping & !near_side;
        let mut turn = BVec4A::FALSE;
        let mut gap = Vec4::ZERO;
        if far.any() {
            for lane in 0..4 {
                if !far.test(lane) {
                    continue;
                }
                let (along, across, r) = (along[lane], across[lane], r[lane]);
                let distance = (along * along + across * across).sqrt();
                let near = AXIS_CLEARANCE * self.control.lambda[lane];
                if distance <= near || r.abs() <= near {
                    continue;
                }
                let angle = across.atan2(along);
                if !(angle.abs() > max && angle.is_finite()) {
                    continue;
                }
                // The error left once the goal lies in the plane, clamped like any step's.
                let (mut x, mut y) = (side[lane] * distance - r, ey_full[lane]);
                let length = (x * x + y * y).sqrt();
                if length > self.max_error[lane] {
                    let k = self.max_error[lane] / length;
                    (x, y) = (x * k, y * k);
                }
                er[lane] = x;
                ey[lane] = y;
                et[lane] = 0.0;
                gap[lane] = angle;
                turn.set(lane, true);
            }
        }

        // The 2×2 + 1 damped least-squares solve (see `dls_step` in `yaw_pitch`).
        let (dr, ds) = (&plane.dr, &plane.ds);
        let (mut a, mut b, mut d) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
        for k in 0..N - 1 {
            a += dr[k] * dr[k];
            b += dr[k] * ds[k];
            d += ds[k] * ds[k];
        }
        let tt = r * r;
        let trace = a + d + tt;
        let lambda2 = (self.control.lambda * self.control.lambda).max(DAMPING_FLOOR * trace / 3.0);
        let mut minors = Vec4::ZERO;
        for i in 0..N - 1 {
            for j in i + 1..N - 1 {
                let m = dr[i] * ds[j] - dr[j] * ds[i];
                minors += m * m;
            }
        }
        let det2 = minors + lambda2 * (a + d) + lambda2 * lambda2;
        let (a, d, tt) = (a + lambda2, d + lambda2, tt + lambda2);
        let det = det2 * tt;
        let ur = (d * er - b * ey) / det2;
        let uy = (a * ey - b * er) / det2;
        let ut = et / tt;
        let tiny = Vec4::splat(f32::MIN_POSITIVE);
        // Where the solve breaks down the step is zero, as alone.
        let sound = trace.cmpgt(tiny)
            & det.cmpgt(tiny)
            & (trace + det).is_finite_mask()
            & ur.is_finite_mask()
            & uy.is_finite_mask()
            & ut.is_finite_mask();
        let mut delta = [Vec4::ZERO; N];
        delta[0] = r * ut;
        for k in 0..N - 1 {
            delta[k + 1] = dr[k] * ur + ds[k] * uy;
        }
        let largest = delta.iter().fold(Vec4::ZERO, |m, d| m.max(d.abs()));
        let scale = Vec4::select(
            largest.cmpgt(Vec4::splat(max)),
            self.control.step_scale * max / largest,
            self.control.step_scale,
        );
        let moving = stepping & sound;
        for (angle, d) in self.angles.iter_mut().zip(delta) {
            *angle = Vec4::select(moving, wrap(*angle + d * scale), *angle);
        }
        // The turn happens even where the pitches' solve broke down, as alone.
        self.angles[0] = Vec4::select(turn, wrap(self.angles[0] + gap), self.angles[0]);
    }
}

/// The lanes' poses: the yaw's sine and cosine, the effectors' radial distance `R` from the yaw
/// axis, the pitch joints' in-plane columns, the effectors in the arms' frames.
struct LanePlanes<const N: usize> {
    sin: Vec4,
    cos: Vec4,
    r: Vec4,
    dr: [Vec4; N],
    ds: [Vec4; N],
    effector: [Vec4; 3],
}

/// `sin` and `cos` of angles in `[-π, π]` from the half-angle polynomials of
/// [`half_angle_sin_cos`](crate::half_angle_sin_cos), lane by lane (as the yaw-pitch kernel's).
#[inline(always)]
fn lane_sin_cos(angle: Vec4) -> (Vec4, Vec4) {
    doubled(half_angle_polynomials(0.5 * angle))
}

/// [`wrap_angle`](crate::wrap_angle) for angles within `[-3π, 3π]` (a sum of two wrapped angles), lane by lane.
#[inline(always)]
fn wrap(angle: Vec4) -> Vec4 {
    const PI: f32 = core::f32::consts::PI;
    let turn = Vec4::splat(2.0 * PI);
    Vec4::select(
        angle.cmpgt(Vec4::splat(PI)),
        angle - turn,
        Vec4::select(angle.cmplt(Vec4::splat(-PI)), angle + turn, angle),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Method, SolverSettings};

    /// Which solves go into lanes (everything else is `Solver::solve` itself, so the
    /// comparisons in the `solver` tests would hold for it trivially).
    #[test]
    fn lanes_take_free_arms_to_reachable_targets_by_damped_least_squares() {
        let takes = |settings: SolverSettings, chain: &Chain, target: Vec3| {
            let mut solver = Solver::new(settings);
            solver.check(chain, target).expect("valid");
            solver.lane_job(chain, target).is_some()
        };
        let dls = SolverSettings::damped_least_squares(0.1);
        let arm = Chain::arm([1.0, 0.8, 0.6]);
        let target = Vec3::new(1.0, 0.5, 0.3);
        assert!(takes(dls, &arm, target));
        let mut two = Chain::arm([1.0, 0.8, 0.6]);
        two.joints.truncate(2);
        // One bone: the reachable targets are the sphere of its length.
        assert!(takes(dls, &two, Vec3::new(0.6, 0.0, 0.0)));
        assert!(!takes(dls, &two, Vec3::new(0.3, 0.0, 0.0)));
        // Not in lanes: out of reach, another method, limits, weights, a wide step clamp, an
        // angle outside [-π, π], another shape.
        assert!(!takes(dls, &arm, Vec3::new(3.0, 0.0, 0.0)));
        let jt = SolverSettings {
            method: Method::JacobianTranspose,
            ..dls
        };
        assert!(!takes(jt, &arm, target));
        let mut limited = arm.clone();
        limited.joints[2] = limited.joints[2].with_limits(-1.0, 1.0);
        assert!(!takes(dls, &limited, target));
        let mut weighted = arm.clone();
        weighted.joints[1] = weighted.joints[1].with_weight(0.5);
        assert!(!takes(dls, &weighted, target));
        let wide = SolverSettings {
            max_angle_step: 4.0,
            ..dls
        };
        assert!(!takes(wide, &arm, target));
        let mut turned = arm.clone();
        turned.joints[0].angle = 4.0;
        assert!(!takes(dls, &turned, target));
        let mut general = arm.clone();
        general.joints[0].axis = Vec3::X;
        assert!(!takes(dls, &general, target));
    }
}

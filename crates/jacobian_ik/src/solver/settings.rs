//! What a solve does: the update rule and its settings.

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;

use crate::IkError;

/// How each iteration turns the error into joint updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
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

    /// A short human name ("damped least squares", …), for menus and logs.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::JacobianTranspose => "Jacobian transpose",
            Method::DampedLeastSquares => "damped least squares",
            Method::AdaptiveDampedLeastSquares => "adaptive damped least squares",
            Method::SelectivelyDampedLeastSquares => "selectively damped least squares",
            Method::PseudoInverse => "pseudo-inverse",
        }
    }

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
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub struct SolverSettings {
    /// The update rule.
    pub method: Method,
    /// `λ` for [`Method::DampedLeastSquares`], in the chain's length units. Larger is smoother
    /// and slower. `0` is allowed (the least-squares step, floored at singular poses). When a
    /// solve stops making progress it lowers `λ` for the rest of that solve (see
    /// [`Solver::solve`](crate::Solver::solve)).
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
    /// more than this far round the axis in one step (see [`Solver::solve`](crate::Solver::solve)), since that turn is
    /// exact, not a linearisation.
    pub max_angle_step: f32,
    /// `ε` of [`Method::AdaptiveDampedLeastSquares`]: below this smallest singular value of the
    /// Jacobian (chain length units), damping sets in.
    pub singular_threshold: f32,
    /// How many times a solve of a chain with limits may start again when an attempt ends short
    /// of the target (it stalled, or used its `max_iterations`: a limit in the way, or a slow
    /// basin): each restart begins at a deterministic seed pose inside the limits (the first at the
    /// middle of every joint's range, then a Halton sequence over them) with a budget of
    /// `max_iterations` of its own. A restart's pose is kept only if it reaches the target;
    /// otherwise the solve ends in the first attempt's best, so that tracking never trades a
    /// pose for a distant one a little nearer the target. A chain without limits never
    /// restarts, nor does one whose target is out of reach (the stretch toward it is the
    /// answer); one that does may take up to `(1 + restarts) · max_iterations` iterations, and
    /// when it reaches, may end far from where it started.
    pub restarts: u32,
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
            restarts: 3,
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

    /// These settings with another number of [`restarts`](Self::restarts) (0: none).
    #[must_use]
    pub fn with_restarts(mut self, restarts: u32) -> Self {
        self.restarts = restarts;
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

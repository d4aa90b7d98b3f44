//! [`IkExecution`]: how the solve uses threads and SIMD lanes.

use bevy::ecs::query::{IterQueryData, QueryFilter, QueryItem};
use bevy::prelude::*;

/// How the plugin runs its per-chain solves: a resource the plugin adds with these defaults;
/// change it at any time.
///
/// The chains that need a solve in a step are split into chunks solved in parallel on Bevy's
/// compute pool, a few chunks per thread and at least [`min_chunk`](Self::min_chunk) chains
/// each (fewer chains than that run on the calling thread, so a game with a handful pays
/// nothing for the pool). With [`batching`](Self::batching), the chains of a chunk that are
/// free yaw-pitch arms ([`Chain::fits_lanes`](jacobian_ik::Chain::fits_lanes)) with the same
/// settings are solved four at a time in SIMD lanes
/// ([`Solver::solve_many`](jacobian_ik::Solver::solve_many)), and so are its two-bone limbs
/// solved in closed form, a ball and a hinge or a hinge pair
/// ([`Solver::solve_many_preferring`](jacobian_ik::Solver::solve_many_preferring)), and a
/// plain chain kept from the last step (enabled, sharing no joint, reaching for one target's
/// position, without a pole or a rest pull) is prepared from its per-step record alone: the
/// target read and mapped into the chain's space, and, when it is still within tolerance of
/// where the last solve left the effector, the step ended there. Neither changes a result: batched or not, in one chunk or
/// many, every chain ends with the angles, report and `Transform`s its own solve gives, to the
/// bit. The passes over the joints (the look for edits, the write-back) use
/// the pool from sixteen times `min_chunk` joints (4,096 by default), and run on the calling
/// thread below that: a joint costs a few nanoseconds there, and waking the pool costs as much
/// as a few thousand of them.
#[derive(Resource, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Resource, Default, Debug, PartialEq)]
pub struct IkExecution {
    /// Solve the arms and two-bone limbs that fit in the solver's SIMD lanes there, and prepare
    /// the plain kept chains from their per-step records (on by default).
    pub batching: bool,
    /// The fewest chains a parallel task takes (256 by default, about 25 µs of solving on a
    /// 2020s desktop core); below twice this a pass does not use the pool. `usize::MAX` turns
    /// the parallel solve off.
    pub min_chunk: usize,
}

impl IkExecution {
    /// Runs `work` on every item of a pass over the joints: on the compute pool from sixteen
    /// times `min_chunk` of them (counted as the query's archetypes hold them, an upper bound
    /// under a change filter), else on the calling thread.
    pub(crate) fn for_each_joint<'s, D: IterQueryData, F: QueryFilter>(
        &self,
        joints: &mut Query<'_, 's, D, F>,
        work: impl for<'a> Fn(QueryItem<'a, 's, D>) + Send + Sync + Clone,
    ) {
        let count = joints.iter().size_hint().1.unwrap_or(usize::MAX);
        if count >= self.min_chunk.saturating_mul(16) {
            joints.par_iter_mut().for_each(work);
        } else {
            joints.iter_mut().for_each(work);
        }
    }

    /// The resource's value, or the defaults where the app has none.
    pub(crate) fn or_default(execution: Option<Res<Self>>) -> Self {
        execution.map_or_else(Self::default, |e| *e)
    }
}

impl Default for IkExecution {
    fn default() -> Self {
        Self {
            batching: true,
            min_chunk: 256,
        }
    }
}

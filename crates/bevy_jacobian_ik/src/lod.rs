//! The IK's level of detail: at most so many layered chains solved a frame, the nearest and
//! most important first, the others drawn with their last turn over the new animation.

use bevy::prelude::*;

use crate::chain_state::ChainState;
use crate::solve::solving::world_error;
use crate::{IkChain, IkLayer, IkReport, IkStatus};

/// A budget for the chains layered over an animation ([`IkLayer`]): at most
/// [`max_chains`](Self::max_chains) of them are solved each frame; a resource (the plugin runs
/// without one, solving every chain).
///
/// Each frame the chains with a target are ranked by
/// `priority × (frames since solved + 1) / distance`, where `priority` is the effector's
/// [`IkPriority`] (1 without one) and `distance` the target's from [`focus`](Self::focus)
/// (the camera, say; at least [`near`](Self::near), and 1 for every chain without a focus),
/// and the first `max_chains` are solved. The others are **skipped**: their joints keep the
/// IK's last turn on top of this frame's animated pose (a hand that reached for a cup stays
/// reaching while the walk moves under it), their [`IkReport`] says
/// [`IkStatus::Skipped`] with the error of that pose as drawn, and they wait. A waiting chain
/// rises in the ranking frame by frame, so every chain is solved again, the far ones less
/// often (one twice as far as another, about half as often). A chain that resumes is solved
/// from its kept turn, and its joints turn from there toward the solve by no more than 0.2 rad
/// a solve until they have caught up (reported as [`IkStatus::SpeedLimited`] on the way): what its
/// target and the animation did meanwhile is made up over a few frames, not in a pop.
///
/// Chains solved together with others as one skeleton (those that share joints, or reach for
/// a rotation) are always solved and do not count against the budget; neither do chains in
/// the fixed pass.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// #[derive(Component)]
/// struct PlayerCamera;
///
/// fn setup(mut commands: Commands, camera: Single<Entity, With<PlayerCamera>>) {
///     // At most 2,000 layered chains a frame, the ones nearest the camera first.
///     commands.insert_resource(IkLevelOfDetail::new(2_000).with_focus(*camera));
/// }
/// # App::new().add_systems(Startup, setup);
/// ```
#[derive(Resource, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Resource, Default, Debug, PartialEq)]
pub struct IkLevelOfDetail {
    /// The most layered chains solved in a frame (`None`: every one).
    pub max_chains: Option<u32>,
    /// The entity whose distance to each target ranks the chains (a camera); `None`: the
    /// priority and the wait alone rank them. Its `GlobalTransform` is read as the last
    /// propagation left it.
    pub focus: Option<Entity>,
    /// Distances below this count as this much (world units; 1 by default), so that the chains
    /// right at the focus do not take the whole budget.
    pub near: f32,
}

impl Default for IkLevelOfDetail {
    fn default() -> Self {
        Self {
            max_chains: None,
            focus: None,
            near: 1.0,
        }
    }
}

impl IkLevelOfDetail {
    /// At most `max_chains` layered chains solved a frame, no focus.
    #[must_use]
    pub fn new(max_chains: u32) -> Self {
        Self {
            max_chains: Some(max_chains),
            ..Self::default()
        }
    }

    /// The chains ranked by their targets' distance to `focus` (nearer first).
    #[must_use]
    pub fn with_focus(mut self, focus: Entity) -> Self {
        self.focus = Some(focus);
        self
    }
}

/// How much a layered chain matters to [`IkLevelOfDetail`]'s budget, on its
/// [`IkEffector`](crate::IkEffector): the ranking is proportional to it (1 without one; the
/// player's character 10, say). At 0 (or below, or NaN) the chain is solved only when the
/// budget has room for every chain.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkPriority(pub f32);

impl Default for IkPriority {
    fn default() -> Self {
        Self(1.0)
    }
}

/// The layered chains [`ration_chains`] reads: the ones the preparation left for the solve.
type Rationed<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static IkChain,
        &'static mut ChainState,
        &'static mut IkReport,
        Option<&'static IkPriority>,
    ),
    With<IkLayer>,
>;

/// Within [`IkLevelOfDetail`]'s budget, leaves the layered chains ranked last out of this
/// frame's solve (after the animated pose is taken and the chains that share joints grouped):
/// each is drawn with its last turn, and its report measures that pose ([`IkStatus::Skipped`]).
pub(crate) fn ration_chains(
    detail: Option<Res<IkLevelOfDetail>>,
    mut chains: Rationed,
    focus: Query<&GlobalTransform>,
    mut ranking: Local<Vec<(f32, Entity)>>,
) {
    let Some(detail) = detail else {
        return;
    };
    // The chains the budget is about: left for the solve, on their own.
    let rationed = |chain: &IkChain, state: &ChainState| state.deferred && !chain.grouped;
    let Some(budget) = detail.max_chains.map(|m| m as usize) else {
        for (_, _, mut state, ..) in &mut chains {
            state.bypass_change_detection().waited = 0;
        }
        return;
    };
    let focus = detail
        .focus
        .and_then(|f| focus.get(f).ok())
        .map(GlobalTransform::translation);
    let near = if detail.near > 0.0 { detail.near } else { 1.0 };
    ranking.clear();
    for (entity, chain, mut state, _, priority) in &mut chains {
        let state = state.bypass_change_detection();
        if !rationed(chain, state) {
            continue;
        }
        let distance = match (focus, chain.target) {
            (Some(focus), Some(target)) => focus.distance(target).max(near),
            _ => 1.0,
        };
        let priority = priority.map_or(1.0, |p| p.0);
        let priority = if priority > 0.0 { priority } else { 0.0 };
        let score = priority * (state.waited as f32 + 1.0) / distance;
        // (NaN, from a broken focus, ranks last.)
        state.rank = if score.is_nan() { 0.0 } else { score };
        ranking.push((state.rank, entity));
    }
    // Highest score first; of equal scores the lower entity. The last chain within the budget
    // (`None`: every one is).
    let order = |a: &(f32, Entity), b: &(f32, Entity)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
    let last = match budget {
        _ if ranking.len() <= budget => None,
        0 => Some((f32::INFINITY, Entity::PLACEHOLDER)),
        _ => Some(*ranking.select_nth_unstable_by(budget - 1, order).1),
    };
    // The skipped chains' reports, each from its own chain: in parallel.
    chains
        .par_iter_mut()
        .for_each(|(entity, chain, mut state, mut report, _)| {
            let state = state.bypass_change_detection();
            if !rationed(chain, state) {
                return;
            }
            let chosen = last.is_none_or(|last| order(&(state.rank, entity), &last).is_le());
            if chosen {
                state.easing |= state.waited > 0;
                state.waited = 0;
            } else {
                state.waited = state.waited.saturating_add(1);
                skip(chain, state, &mut report);
            }
        });
}

/// Leaves a chain out of this frame's solve: its joints keep their turn (the layered write-back
/// draws it over the new animated pose), its report measures that pose.
fn skip(chain: &IkChain, state: &mut ChainState, report: &mut IkReport) {
    state.deferred = false;
    state.solved = false;
    report.status = IkStatus::Skipped;
    report.solved = None;
    report.iterations = 0;
    report.rotation_error = f32::NAN;
    // The kept angles over this frame's rests (the animated pose), as the solve would measure
    // them; a blend below weight 1 is measured on the drawing later (`draw_layers`).
    report.error = state.target_local.map_or(f32::NAN, |target| {
        world_error(
            chain,
            state.uniform_scale,
            chain.chain.effector_position().distance(target),
        )
    });
}

//! The solver systems: gather the chains and targets, solve, write the joints back. They run in
//! two passes over disjoint chains: [`Fixed`], in the plugin's schedule, and [`Layered`], each
//! frame after the animation, for chains with an [`IkLayer`].

use bevy::ecs::entity::EntityHashMap;
use bevy::ecs::query::QueryFilter;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;
use jacobian_ik::StopReason;

use crate::chain::{ChainProblem, ChainState, Claim, Hierarchy, placed_in_world};
use crate::structure::IkStructure;
use crate::{
    IkChain, IkEffector, IkLayer, IkReport, IkSettings, IkStatus, IkTarget, Joint, JointLayer,
    JointPose,
};

/// Which chains a run of the systems solves.
pub(crate) trait Pass: Send + Sync + 'static {
    /// The effectors of this pass.
    type Effectors: QueryFilter + 'static;
    /// The chains layered over an animation (their joints' [`JointLayer`] is active).
    const LAYERED: bool;
}

/// The chains the plugin alone drives, solved in its schedule (each fixed update by default).
pub(crate) struct Fixed;

/// The chains with an [`IkLayer`], solved each frame after the animation.
pub(crate) struct Layered;

impl Pass for Fixed {
    type Effectors = Without<IkLayer>;
    const LAYERED: bool = false;
}

impl Pass for Layered {
    type Effectors = With<IkLayer>;
    const LAYERED: bool = true;
}

/// Which target each effector reaches, and how many name it: worked out again only when a target
/// or an effector came, went or changed (see `structure`), and handed to each chain then.
#[derive(Default)]
pub(crate) struct TargetClaims {
    /// Per effector: the target used (the lowest entity), its rotation weight, how many name it.
    claims: EntityHashMap<Claim>,
    /// Targets already warned about for naming an entity that is not an effector.
    warned_dangling: EntityHashMap<Entity>,
    /// The generations the claims were worked out for.
    seen: Option<Generations>,
}

/// The generations of [`IkStructure`]'s hierarchy and targets at one time.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Generations {
    structure: u64,
    targets: u64,
}

/// What `prepare_chains` reads and writes on each effector.
type Effectors = (
    Entity,
    Ref<'static, IkEffector>,
    &'static Transform,
    &'static IkSettings,
    &'static mut IkChain,
    &'static mut ChainState,
    &'static mut IkReport,
);

/// Gathers each chain (rebuilt from the hierarchy's `Transform`s when something it is built from
/// changed, else kept from the last step; see `structure`) and its target's position, the world
/// above the chain and the target composed fresh from `Transform`s.
pub(crate) fn prepare_chains<P: Pass>(
    mut effectors: Query<Effectors, P::Effectors>,
    all_effectors: Query<(), With<IkEffector>>,
    targets: Query<(Entity, &IkTarget)>,
    changed_targets: Query<(), Changed<IkTarget>>,
    hierarchy: Hierarchy,
    structure: Res<IkStructure>,
    mut claims: Local<TargetClaims>,
) {
    let generation = structure.generation;
    let TargetClaims {
        claims,
        warned_dangling,
        seen,
    } = &mut *claims;
    let now = Generations {
        structure: generation,
        targets: structure.targets,
    };
    let stale = *seen != Some(now) || !changed_targets.is_empty();
    if stale {
        *seen = Some(now);
        claims.clear();
        for (target, named) in &targets {
            let effector = &named.effector;
            if !effectors.contains(*effector) {
                // Either the other pass's, or no effector at all (one pass warns).
                if !P::LAYERED
                    && !all_effectors.contains(*effector)
                    && warned_dangling.insert(target, *effector) != Some(*effector)
                {
                    warn!(
                        "IkTarget on {target} names {effector}, which is not an IkEffector (or was despawned); \
                         to fix this, point it at an entity with IkEffector"
                    );
                }
                continue;
            }
            warned_dangling.remove(&target);
            let claim = Claim {
                target,
                rotation_weight: named.rotation_weight,
                angle_tolerance: named.angle_tolerance,
                pole: named.pole,
                rest_pull: named.rest_pull,
                count: 1,
            };
            claims
                .entry(*effector)
                .and_modify(|taken| {
                    if target < taken.target {
                        *taken = Claim {
                            count: taken.count,
                            ..claim
                        };
                    }
                    taken.count += 1;
                })
                .or_insert(claim);
        }
        // Forget targets that are gone, so churn leaves nothing behind.
        if !warned_dangling.is_empty() {
            warned_dangling.retain(|target, _| targets.contains(*target));
        }
    }

    let claims = &*claims;
    effectors.par_iter_mut().for_each(
        |(effector, settings, tip, config, mut chain, mut state, mut report)| {
            let (chain, state) = (&mut *chain, &mut *state);
            state.target_local = None;
            chain.target = None;
            state.target_rotation = None;
            chain.grouped = false;
            state.solved = false;
            report.steps += 1;
            // `Ok(Some(used))`: several targets name this effector, `used` is the one taken.
            // Unchanged since the last build (see `structure`): the chain as it was, its angles
            // those last solved and written; only the world above it is read again.
            let kept = state.built == Some(generation)
                && state.direct
                && !settings.is_changed()
                && state.tip_seen == *tip;
            let built = if kept {
                chain.refresh_parent(state, &hierarchy)
            } else {
                state.built = None;
                chain
                    .rebuild(state, &hierarchy, effector, settings.max_joints)
                    .map(|()| {
                        state.built = Some(generation);
                        state.tip_seen = *tip;
                    })
            };
            let result = built.and_then(|()| {
                report.joints = chain.joints.len() as u32;
                if stale {
                    state.claim = claims.get(&effector).copied();
                }
                let Some(Claim {
                    target,
                    rotation_weight,
                    angle_tolerance,
                    pole,
                    rest_pull,
                    count,
                }) = state.claim
                else {
                    return Ok(None);
                };
                // The target's world transform, composed fresh (it moves every step).
                let Ok((transform, parent, ..)) = hierarchy.get(target) else {
                    return Ok(None);
                };
                let world = placed_in_world(&hierarchy, transform, parent)?;
                let target_world = Vec3::from(world.translation);
                state.rotation_weight = rotation_weight;
                state.angle_tolerance = angle_tolerance;
                if state.rotation_weight != 0.0 {
                    let (_, rotation, _) = world.to_scale_rotation_translation();
                    state.target_rotation = Some(rotation);
                }
                let inverse = state.world_to_parent;
                if !inverse.is_finite() {
                    return Err(ChainProblem::SingularParent(effector));
                }
                chain.target = Some(target_world);
                state.target_local = Some(inverse.transform_point3(target_world));
                // A pole that is gone (or broken) is no pole this step.
                let pole = pole
                    .and_then(|pole| hierarchy.get(pole).ok())
                    .and_then(|(transform, parent, ..)| {
                        placed_in_world(&hierarchy, transform, parent).ok()
                    })
                    .map(|world| inverse.transform_point3(Vec3::from(world.translation)))
                    .filter(|p| p.is_finite());
                state.preference = jacobian_ik::Preference {
                    pole,
                    pole_joint: None,
                    rest_pull: rest_pull.clamp(0.0, 1.0),
                };
                Ok((count > 1).then_some(target))
            });
            match result {
                Err(problem) => {
                    warn_once(chain, problem);
                    state.target_local = None;
                    report.status = IkStatus::Invalid;
                    return;
                }
                Ok(shared) => {
                    // Sharing a target is worth one warning but does not stop the solve.
                    match shared {
                        Some(used) if state.warned_shared != Some(used) => {
                            warn!("{}", ChainProblem::SharedTarget { effector, used });
                            state.warned_shared = Some(used);
                        }
                        Some(_) => {}
                        None => state.warned_shared = None,
                    }
                    // The hierarchy is fine now. A solver problem stands until a solve
                    // succeeds (the solve below checks it again), or there is nothing to solve.
                    let solver_problem = matches!(chain.problem, Some(ChainProblem::Solver { .. }));
                    if !solver_problem || state.target_local.is_none() || !config.enabled {
                        chain.problem = None;
                    }
                }
            }
            if !config.enabled {
                // Not solved, but measured: the pose as it is drawn (the joints' own angles),
                // from the target.
                report.status = IkStatus::Disabled;
                report.iterations = 0;
                report.rotation_error = f32::NAN;
                report.error = chain
                    .target
                    .map_or(f32::NAN, |t| chain.effector_world().distance(t));
                state.target_local = None;
            } else if state.target_local.is_none() {
                report.status = IkStatus::NoTarget;
            }
        },
    );
}

pub(crate) fn warn_once(chain: &mut IkChain, problem: ChainProblem) {
    if chain.problem != Some(problem) {
        warn!("{problem}; the chain keeps its last good pose");
        chain.problem = Some(problem);
    }
}

/// Solves every chain that has a target, in parallel; the chains are independent.
pub(crate) fn solve_chains<P: Pass>(
    mut effectors: Query<
        (
            Entity,
            &IkSettings,
            &mut IkChain,
            &mut ChainState,
            &mut IkReport,
        ),
        P::Effectors,
    >,
) {
    effectors
        .par_iter_mut()
        .for_each(|(effector, settings, mut chain, mut state, mut report)| {
            let (chain, state) = (&mut *chain, &mut *state);
            let Some(target) = state.target_local else {
                return;
            };
            if chain.grouped {
                // Solved with the chains it shares joints with (`solve_groups`).
                return;
            }
            let prefers = !state.preference.is_empty();
            if let Some(effector) = state.effector_local.filter(|_| !prefers) {
                // Kept since a solve that left the effector here: if the target is still within
                // tolerance of it, a solve would end at once, Converged, having changed nothing.
                let distance = effector.distance(target);
                if distance <= settings.tolerance {
                    state.solved = false;
                    report.status = StopReason::Converged.into();
                    report.iterations = 0;
                    report.rotation_error = f32::NAN;
                    report.error = world_error(chain, state.uniform_scale, distance);
                    chain.problem = None;
                    return;
                }
            }
            state.solver.settings = settings.solver;
            state.effector_local = None;
            let solved = if prefers {
                state
                    .solver
                    .solve_preferring(&mut chain.chain, target, &state.preference)
            } else {
                state.solver.solve(&mut chain.chain, target)
            };
            match solved {
                Ok(solve) => {
                    state.effector_local = Some(solve.effector);
                    // A solve that took no iteration left the angles as they were read: there
                    // is nothing to write back (most steps of a tracking arm at a loose
                    // tolerance).
                    state.solved = solve.iterations > 0;
                    report.status = solve.stop.into();
                    report.iterations = solve.iterations;
                    report.rotation_error = f32::NAN;
                    report.error = world_error(chain, state.uniform_scale, solve.error);
                    chain.problem = None;
                }
                Err(error) => {
                    report.status = IkStatus::Invalid;
                    report.iterations = 0;
                    warn_once(chain, ChainProblem::Solver { effector, error });
                }
            }
        });
}

/// A solve's error (chain parent space) in world units: the chain's parent may be scaled
/// (`uniform_scale` when it is uniformly). A uniform scale just scales the distance; anything
/// else needs the effector in the world.
pub(crate) fn world_error(chain: &IkChain, uniform_scale: Option<f32>, error: f32) -> f32 {
    match uniform_scale {
        Some(scale) => scale * error,
        None => chain
            .target
            .map_or(f32::NAN, |t| chain.effector_world().distance(t)),
    }
}

/// Copies solved angles into the chains' [`Joint`]s.
pub(crate) fn write_joint_angles<P: Pass>(
    effectors: Query<(&IkChain, &ChainState), P::Effectors>,
    mut joints: Query<&mut Joint>,
    ticks: SystemChangeTick,
    mut structure: ResMut<IkStructure>,
) {
    structure.note_angles_written(P::LAYERED, &ticks);
    for (chain, state) in &effectors {
        if !state.solved {
            continue;
        }
        for (&entity, solved) in chain.joints.iter().zip(&chain.chain.joints) {
            if let Ok(mut joint) = joints.get_mut(entity) {
                // Unchanged angles stay unchanged for change detection, so their rotations are
                // not recomputed below.
                if joint.angle != solved.angle {
                    joint.angle = solved.angle;
                }
                if joint.kind != solved.kind {
                    joint.kind = solved.kind;
                }
            }
        }
    }
}

/// Turns every joint's angle into its `Transform` rotation, and shifts the interpolation pair.
/// The layered pass writes the rotation of every joint of a layered chain, every frame (the
/// animation wrote the bone since); the fixed pass leaves those joints alone.
pub(crate) fn apply_joint_rotations<P: Pass>(
    mut joints: Query<(Ref<Joint>, &JointLayer, &mut Transform, &mut JointPose)>,
) {
    joints
        .par_iter_mut()
        .for_each(|(joint, layer, mut transform, mut pose)| {
            if layer.active != P::LAYERED {
                return;
            }
            if P::LAYERED {
                let rotation = layer.rotation(&joint);
                let length_squared = rotation.length_squared();
                if !length_squared.is_finite() || length_squared < 1e-12 {
                    return;
                }
                // Unit already, to rounding (the base is a unit rotation, the turn too); the
                // base itself at weight 0, to the bit.
                pose.previous = rotation;
                pose.current = rotation;
                if transform.rotation != rotation {
                    transform.rotation = rotation;
                }
                return;
            }
            if pose.previous != pose.current {
                pose.previous = pose.current;
            }
            if !joint.is_changed() {
                // Same angle as last step: the rotation is the one already there.
                return;
            }
            let rotation = joint.rotation();
            let length_squared = rotation.length_squared();
            if !length_squared.is_finite() || length_squared < 1e-12 {
                // A NaN angle or a zero axis set by hand: keep the last good rotation.
                return;
            }
            let rotation = rotation / length_squared.sqrt();
            pose.current = rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        });
}

//! The solver systems: gather the chains and targets, solve, write the joints back.

use bevy::ecs::entity::EntityHashMap;
use bevy::math::Affine3A;
use bevy::prelude::*;

use crate::chain::{ChainProblem, Hierarchy, world_affine};
use crate::{IkChain, IkEffector, IkReport, IkSettings, IkStatus, IkTarget, Joint, JointPose};

/// Which target each effector reaches for this step, and how many name it.
#[derive(Default)]
pub(crate) struct TargetClaims {
    /// Per effector: the target used (the lowest entity), how many name it.
    claims: EntityHashMap<(Claim, u32)>,
    /// Targets already warned about for naming an entity that is not an effector.
    warned_dangling: EntityHashMap<Entity>,
}

/// A target as read in the pass over all targets (in storage order, so its `Transform` is read
/// there rather than looked up again per chain).
#[derive(Clone, Copy)]
struct Claim {
    target: Entity,
    rotation_weight: f32,
    local: Affine3A,
    parent: Option<Entity>,
}

/// Gathers each chain from the hierarchy and its target's position, all from fresh `Transform`s.
pub(crate) fn prepare_chains(
    mut effectors: Query<(
        Entity,
        &IkEffector,
        &IkSettings,
        &mut IkChain,
        &mut IkReport,
    )>,
    targets: Query<(Entity, &IkTarget, &Transform, Option<&ChildOf>)>,
    hierarchy: Hierarchy,
    mut claims: Local<TargetClaims>,
) {
    let TargetClaims {
        claims,
        warned_dangling,
    } = &mut *claims;
    claims.clear();
    for (target, named, transform, parent) in &targets {
        let effector = &named.effector;
        if !effectors.contains(*effector) {
            if warned_dangling.insert(target, *effector) != Some(*effector) {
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
            local: transform.compute_affine(),
            parent: parent.map(ChildOf::parent),
        };
        claims
            .entry(*effector)
            .and_modify(|(used, count)| {
                if target < used.target {
                    *used = claim;
                }
                *count += 1;
            })
            .or_insert((claim, 1));
    }
    // Forget targets that are gone, so churn leaves nothing behind.
    if !warned_dangling.is_empty() {
        warned_dangling.retain(|target, _| targets.contains(*target));
    }

    let claims = &*claims;
    effectors
        .par_iter_mut()
        .for_each(|(effector, settings, config, mut chain, mut report)| {
            let chain = &mut *chain;
            chain.target_local = None;
            chain.target_world = None;
            chain.target_rotation = None;
            chain.grouped = false;
            chain.solved = false;
            report.steps += 1;
            // `Ok(Some(used))`: several targets name this effector, `used` is the one taken.
            let result = chain
                .rebuild(&hierarchy, effector, settings.max_joints)
                .and_then(|()| {
                    report.joints = chain.joints.len() as u32;
                    let Some(&(claim, count)) = claims.get(&effector) else {
                        return Ok(None);
                    };
                    let world = match claim.parent {
                        Some(parent) => world_affine(&hierarchy, parent)? * claim.local,
                        None => claim.local,
                    };
                    let target = claim.target;
                    let target_world = Vec3::from(world.translation);
                    chain.rotation_weight = claim.rotation_weight;
                    if chain.rotation_weight != 0.0 {
                        let (_, rotation, _) = world.to_scale_rotation_translation();
                        chain.target_rotation = Some(rotation);
                    }
                    let inverse = chain.world_to_parent;
                    if !inverse.is_finite() {
                        return Err(ChainProblem::SingularParent(effector));
                    }
                    chain.target_world = Some(target_world);
                    chain.target_local = Some(inverse.transform_point3(target_world));
                    Ok((count > 1).then_some(target))
                });
            match result {
                Err(problem) => {
                    warn_once(chain, problem);
                    chain.target_local = None;
                    report.status = IkStatus::Invalid;
                    return;
                }
                Ok(shared) => {
                    // Sharing a target is worth one warning but does not stop the solve.
                    match shared {
                        Some(used) if chain.warned_shared != Some(used) => {
                            warn!("{}", ChainProblem::SharedTarget { effector, used });
                            chain.warned_shared = Some(used);
                        }
                        Some(_) => {}
                        None => chain.warned_shared = None,
                    }
                    // The hierarchy is fine now. A solver problem stands until a solve
                    // succeeds (the solve below checks it again), or there is nothing to solve.
                    let solver_problem = matches!(chain.warned, Some(ChainProblem::Solver { .. }));
                    if !solver_problem || chain.target_local.is_none() || !config.enabled {
                        chain.warned = None;
                    }
                }
            }
            if !config.enabled {
                report.status = IkStatus::Disabled;
                chain.target_local = None;
            } else if chain.target_local.is_none() {
                report.status = IkStatus::NoTarget;
            }
        });
}

pub(crate) fn warn_once(chain: &mut IkChain, problem: ChainProblem) {
    if chain.warned != Some(problem) {
        warn!("{problem}; the chain keeps its last good pose");
        chain.warned = Some(problem);
    }
}

/// Solves every chain that has a target, in parallel; the chains are independent.
pub(crate) fn solve_chains(
    mut effectors: Query<(Entity, &IkSettings, &mut IkChain, &mut IkReport)>,
) {
    effectors
        .par_iter_mut()
        .for_each(|(effector, settings, mut chain, mut report)| {
            let chain = &mut *chain;
            let Some(target) = chain.target_local else {
                return;
            };
            if chain.grouped {
                // Solved with the chains it shares joints with (`solve_groups`).
                return;
            }
            chain.solver.settings = settings.to_solver();
            match chain.solver.solve(&mut chain.chain, target) {
                Ok(solve) => {
                    // A solve that took no iteration left the angles as they were read: there
                    // is nothing to write back (most steps of a tracking arm at a loose
                    // tolerance).
                    chain.solved = solve.iterations > 0;
                    report.status = solve.stop.into();
                    report.iterations = solve.iterations;
                    report.rotation_error = f32::NAN;
                    // In world units: the chain's parent may be scaled. A uniform scale just
                    // scales the distance; anything else needs the effector in the world.
                    report.error = match chain.uniform_scale {
                        Some(scale) => scale * solve.error,
                        None => chain
                            .target_world
                            .map_or(f32::NAN, |t| chain.effector_world().distance(t)),
                    };
                    chain.warned = None;
                }
                Err(error) => {
                    report.status = IkStatus::Invalid;
                    report.iterations = 0;
                    warn_once(chain, ChainProblem::Solver { effector, error });
                }
            }
        });
}

/// Copies solved angles into the chains' [`Joint`]s.
pub(crate) fn write_joint_angles(effectors: Query<&IkChain>, mut joints: Query<&mut Joint>) {
    for chain in &effectors {
        if !chain.solved {
            continue;
        }
        for (&entity, solved) in chain.joints.iter().zip(&chain.chain.joints) {
            if let Ok(mut joint) = joints.get_mut(entity) {
                // Unchanged angles stay unchanged for change detection, so their rotations are
                // not recomputed below.
                if joint.angle != solved.angle {
                    joint.angle = solved.angle;
                }
            }
        }
    }
}

/// Turns every joint's angle into its `Transform` rotation, and shifts the interpolation pair.
pub(crate) fn apply_joint_rotations(
    mut joints: Query<(Ref<Joint>, &mut Transform, &mut JointPose)>,
) {
    joints
        .par_iter_mut()
        .for_each(|(joint, mut transform, mut pose)| {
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

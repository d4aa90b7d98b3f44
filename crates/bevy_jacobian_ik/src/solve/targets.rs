//! Which target each effector reaches: the claims worked out again only when a target or an
//! effector came, went or changed.

use bevy::ecs::entity::EntityHashMap;
use bevy::prelude::*;

use crate::IkTarget;
use crate::chain_state::Claim;
use crate::structure::IkStructure;

/// Which target each effector reaches, and how many name it: worked out again only when a target
/// or an effector came, went or changed (see `structure`), and handed to each chain then.
#[derive(Default)]
pub(crate) struct TargetClaims {
    /// Per effector: the target used (the lowest entity), its rotation weight, how many name it.
    pub(crate) claims: EntityHashMap<Claim>,
    /// Targets already warned about for naming an entity that is not an effector.
    pub(crate) warned_dangling: EntityHashMap<Entity>,
    /// The generations the claims were worked out for.
    pub(crate) seen: Option<Generations>,
}

/// The generations of [`IkStructure`]'s hierarchy and targets at one time.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) struct Generations {
    pub(crate) structure: u64,
    pub(crate) targets: u64,
}

impl TargetClaims {
    /// Works the claims out again when the hierarchy or the targets changed since they last
    /// were (`targets_changed`: an [`IkTarget`] changed this step); returns whether it did, in
    /// which case every chain takes its claim again. `in_pass` tells the effectors of the pass
    /// that runs this, `is_effector` any effector; a target naming no effector at all is
    /// warned about once when `warns` (by one of the passes).
    pub(crate) fn refresh(
        &mut self,
        structure: &IkStructure,
        targets_changed: bool,
        targets: &Query<(Entity, &IkTarget)>,
        in_pass: impl Fn(Entity) -> bool,
        is_effector: impl Fn(Entity) -> bool,
        warns: bool,
    ) -> bool {
        let TargetClaims {
            claims,
            warned_dangling,
            seen,
        } = self;
        let now = Generations {
            structure: structure.generation,
            targets: structure.targets,
        };
        let stale = *seen != Some(now) || targets_changed;
        if stale {
            *seen = Some(now);
            claims.clear();
            for (target, named) in targets.iter() {
                let effector = &named.effector;
                if !in_pass(*effector) {
                    // Either the other pass's, or no effector at all (one pass warns).
                    if warns
                        && !is_effector(*effector)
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
                    keep_bend: named.keep_bend,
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
        stale
    }
}

//! [`IkBody`]: several limbs of one model, each bound like an [`IkRig`] and pointed at its own
//! target, with one status that says how each limb is doing.

use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;

use super::bind::{ModelView, RigSpawned};
use super::{IkRig, IkRigStatus};
use crate::{IkReport, IkTarget};

/// One limb of an [`IkBody`]: a chain ([`IkRig`]: its bones, effector, settings and blend
/// weight over the animation), the entity it reaches for and the entity its elbow or knee
/// points at.
#[derive(Reflect, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct RigLimb {
    /// What the limb is called in reports and messages ("left hand").
    pub name: String,
    /// The chain.
    pub rig: IkRig,
    /// The entity the limb reaches for: once the limb is bound it gets an [`IkTarget`] aimed at
    /// the limb's effector (one it already has keeps its settings and is re-aimed). `None`: the
    /// game points a target at [`IkBodyStatus::effector`] itself, or the limb draws the
    /// animation.
    pub target: Option<Entity>,
    /// The entity the limb's middle joint bends toward ([`IkTarget::pole`]).
    pub pole: Option<Entity>,
}

impl RigLimb {
    /// A limb called `name` made of `rig`, without a target yet.
    #[must_use]
    pub fn new(name: impl Into<String>, rig: IkRig) -> Self {
        Self {
            name: name.into(),
            rig,
            target: None,
            pole: None,
        }
    }

    /// This limb reaching for `target`.
    #[must_use]
    pub fn with_target(mut self, target: Entity) -> Self {
        self.target = Some(target);
        self
    }

    /// This limb's middle joint bending toward `pole`.
    #[must_use]
    pub fn with_pole(mut self, pole: Entity) -> Self {
        self.pole = Some(pole);
        self
    }
}

/// Several limbs on one model: put it next to the [`WorldAssetRoot`] that spawns the model, as
/// an [`IkRig`] is (it binds each limb the way an `IkRig` binds its chain). How each limb is
/// doing is in [`IkBodyStatus`]; the humanoid preset ([`IkHumanoid`](crate::IkHumanoid)) fills
/// one in from the bones' names.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy::world_serialization::WorldAssetRoot;
/// use bevy_jacobian_ik::prelude::*;
///
/// fn spawn(mut commands: Commands, assets: Res<AssetServer>, orb: Single<Entity, With<Name>>) {
///     let arm = |side: &str| {
///         IkRig::new(
///             [
///                 RigJoint::ball(format!("upper_arm.{side}")),
///                 RigJoint::in_model_space(format!("lower_arm.{side}"), Vec3::Y),
///             ],
///             format!("hand.{side}"),
///         )
///         .over_animation(1.0)
///     };
///     commands.spawn((
///         WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("character.glb"))),
///         IkBody::new([
///             RigLimb::new("left hand", arm("L")).with_target(*orb),
///             RigLimb::new("right hand", arm("R")),
///         ]),
///     ));
/// }
/// ```
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(IkBodyStatus)]
pub struct IkBody {
    /// The limbs, each bound on its own.
    pub limbs: Vec<RigLimb>,
}

impl IkBody {
    /// A body of these limbs.
    #[must_use]
    pub fn new(limbs: impl IntoIterator<Item = RigLimb>) -> Self {
        Self {
            limbs: limbs.into_iter().collect(),
        }
    }
}

/// How each limb of an [`IkBody`] is doing, in the body's order.
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkBodyStatus {
    /// One entry per limb.
    pub limbs: Vec<LimbStatus>,
}

/// One limb's binding and its chain's last report.
#[derive(Reflect, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct LimbStatus {
    /// The limb's [`name`](RigLimb::name).
    pub name: String,
    /// Whether its bones are joints yet, or why they cannot be.
    pub binding: IkRigStatus,
    /// Its chain's [`IkReport`] as of this frame's solve (`None` until bound).
    pub report: Option<IkReport>,
}

impl IkBodyStatus {
    /// The limb called `name`.
    #[must_use]
    pub fn limb(&self, name: &str) -> Option<&LimbStatus> {
        self.limbs.iter().find(|l| l.name == name)
    }

    /// The effector of the limb called `name`, once bound.
    #[must_use]
    pub fn effector(&self, name: &str) -> Option<Entity> {
        self.limb(name).and_then(|l| l.binding.effector())
    }

    /// Whether every limb is bound.
    #[must_use]
    pub fn bound(&self) -> bool {
        !self.limbs.is_empty()
            && (self.limbs.iter()).all(|l| matches!(l.binding, IkRigStatus::Bound { .. }))
    }
}

type Bodies<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Ref<'static, IkBody>,
        &'static mut IkBodyStatus,
        Option<&'static WorldAssetRoot>,
        Has<RigSpawned>,
    ),
>;

/// Binds each waiting limb of every body whose bones exist, and aims the limb's target.
pub(super) fn bind_bodies(
    mut commands: Commands,
    mut bodies: Bodies,
    mut targets: Query<&mut IkTarget>,
    model: ModelView,
) {
    for (body_entity, body, mut status, root, spawned) in &mut bodies {
        let names_match = status.limbs.len() == body.limbs.len()
            && (status.limbs.iter().zip(&body.limbs)).all(|(s, l)| s.name == l.name);
        if body.is_changed() && !names_match {
            status.limbs = (body.limbs.iter())
                .map(|limb| LimbStatus {
                    name: limb.name.clone(),
                    binding: IkRigStatus::Waiting,
                    report: None,
                })
                .collect();
        }
        for (limb, limb_status) in body.limbs.iter().zip(&mut status.limbs) {
            if !matches!(limb_status.binding, IkRigStatus::Waiting) {
                continue;
            }
            let bound = model.bind(&mut commands, body_entity, &limb.rig, root, spawned);
            match &bound {
                IkRigStatus::Failed(error) => warn!(
                    "IkBody on {body_entity}, limb {:?}: {error}; the app goes on without this limb",
                    limb.name
                ),
                IkRigStatus::Bound { effector, .. } => {
                    if let Some(target) = limb.target {
                        aim(&mut commands, &mut targets, target, *effector, limb.pole);
                    }
                }
                IkRigStatus::Waiting => {}
            }
            limb_status.binding = bound;
        }
    }
}

/// Aims `target` at `effector`: a new [`IkTarget`], or the one it has re-aimed (its settings
/// kept).
fn aim(
    commands: &mut Commands,
    targets: &mut Query<&mut IkTarget>,
    target: Entity,
    effector: Entity,
    pole: Option<Entity>,
) {
    if let Ok(mut existing) = targets.get_mut(target) {
        existing.effector = effector;
        if pole.is_some() {
            existing.pole = pole;
        }
    } else if let Ok(mut entity) = commands.get_entity(target) {
        let goal = IkTarget::new(effector);
        entity.try_insert(IkTarget { pole, ..goal });
    }
}

/// Copies each bound limb's report into its body's status, after the frame's solves (marking
/// the status changed only when a report did).
pub(super) fn report_bodies(mut bodies: Query<&mut IkBodyStatus>, reports: Query<&IkReport>) {
    for mut status in &mut bodies {
        let mut changed = false;
        for limb in &mut status.bypass_change_detection().limbs {
            let report = limb
                .binding
                .effector()
                .and_then(|e| reports.get(e).ok())
                .copied();
            if limb.report != report {
                limb.report = report;
                changed = true;
            }
        }
        if changed {
            status.set_changed();
        }
    }
}

/// A model spawned again has new bones: its bound limbs bind again.
pub(super) fn rebind_limbs(status: &mut IkBodyStatus) {
    for limb in &mut status.limbs {
        if matches!(limb.binding, IkRigStatus::Bound { .. }) {
            limb.binding = IkRigStatus::Waiting;
            limb.report = None;
        }
    }
}

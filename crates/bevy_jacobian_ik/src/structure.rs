//! Knowing when a chain's structure may have changed, so that unchanged chains are not rebuilt
//! from the hierarchy every step.
//!
//! A chain is built from its joints (their [`Joint`] components and `Transform` translations),
//! its effector (its `Transform`, its [`IkEffector`]) and the `ChildOf` links between them. The
//! plugin itself writes joint angles and joint rotations every step; anything else that touches
//! those, it must notice:
//! - hierarchy edits: observers on `ChildOf` links made or removed where a joint or an effector
//!   is involved, on [`Joint`]s removed and on [`IkEffector`]s inserted or removed (despawns
//!   included);
//! - a [`Joint`] changed, or inserted again, by anyone but the plugin: its change tick against
//!   the tick at which the plugin last wrote angles (a new joint is seen below: it has not been
//!   looked at yet);
//! - a joint's translation (its bone) changed: compared by value with the one seen last step
//!   (ticks cannot tell, since the plugin writes the rotation of the same `Transform`);
//! - the effector's own `Transform` and `IkEffector`: checked per chain, where they are read
//!   anyway.
//!
//! Any of the first three bumps [`IkStructure::generation`], and every chain is rebuilt that step
//! (a cheap, conservative rule: such edits are rare next to the steps in between). The world
//! transform above a chain is not part of its structure: it is composed fresh every step.

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use crate::execution::IkExecution;
use crate::slots::{JointSeen, JointSlots, on_joint_added, on_joint_removed};
use crate::solve::pass::Pass;
use crate::{IkEffector, IkTarget, Joint, JointLayer};

/// Counts the edits after which every chain is rebuilt (see the module docs). Reflected for
/// inspectors to read; an edit from outside the plugin is undone at the next look at the joints
/// (what the plugin last wrote is restored, and every chain rebuilt), so it cannot break a step.
#[derive(Resource, Reflect, Default, Clone, Copy, PartialEq)]
#[reflect(Resource, Default, Debug)]
pub(crate) struct IkStructure {
    /// Bumped by every edit after which every chain is rebuilt.
    pub(crate) generation: u64,
    /// Bumped when an [`IkTarget`] is removed (a new or changed one is seen by its tick).
    pub(crate) targets: u64,
    /// The tick of the plugin's last write of joint angles, in each pass (fixed, layered).
    angles_written: [Tick; 2],
    /// The three above as the plugin last wrote them.
    #[reflect(ignore)]
    kept: (u64, u64, [Tick; 2]),
}

impl core::fmt::Debug for IkStructure {
    /// What reflection shows (not the copy kept to undo edits).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("IkStructure")
            .field("generation", &self.generation)
            .field("targets", &self.targets)
            .field("angles_written", &self.angles_written)
            .finish()
    }
}

impl IkStructure {
    /// Notes the tick of this step's angle write-back in one pass (the writing system's own
    /// tick, which is what the joints it changed carry; see [`watch_joints`]).
    pub(crate) fn note_angles_written(&mut self, layered: bool, ticks: &SystemChangeTick) {
        self.angles_written[usize::from(layered)] = ticks.this_run();
        self.keep();
    }

    /// An edit after which every chain is rebuilt.
    pub(crate) fn bump(&mut self) {
        self.generation += 1;
        self.keep();
    }

    /// A target went.
    pub(crate) fn bump_targets(&mut self) {
        self.targets += 1;
        self.keep();
    }

    fn keep(&mut self) {
        self.kept = (self.generation, self.targets, self.angles_written);
    }

    /// Undoes an edit from outside the plugin (see the type's docs).
    fn repair(&mut self) {
        if (self.generation, self.targets, self.angles_written) != self.kept {
            warn!(
                "the plugin's IkStructure was edited from outside; it is restored and every chain \
                 rebuilt (it is the plugin's bookkeeping, shown for reading)"
            );
            (self.generation, self.targets, self.angles_written) = self.kept;
            self.bump();
        }
    }
}

/// Bumps the generation when a joint of this pass was changed by someone else or its bone
/// changed length. (Each pass looks at its own joints, which only its own write-back changes.)
/// Undoes edits from outside the plugin to its own bookkeeping first: [`IkStructure`] and
/// [`JointSlots`]. (An edit of a joint's [`JointSeen`] can only change the translation seen,
/// which makes the chain rebuilt.)
pub(crate) fn watch_joints<P: Pass>(
    // A translation can only change with the `Transform`'s tick: joints whose `Joint` and
    // `Transform` are both untouched are skipped on their ticks alone.
    mut joints: ParamSet<(TouchedJoints, Query<(Entity, &mut JointSeen)>)>,
    execution: Option<Res<IkExecution>>,
    mut structure: ResMut<IkStructure>,
    mut slots: ResMut<JointSlots>,
) {
    structure.repair();
    if slots.edited() || (slots.is_changed() && !slots.is_added()) {
        let before = slots.clone();
        slots
            .bypass_change_detection()
            .rebuild(joints.p1().iter_mut());
        if slots.handed_out() != before.handed_out() {
            warn!(
                "the plugin's JointSlots was edited from outside; the slots are handed out again \
                 and every chain rebuilt (it is the plugin's bookkeeping, shown for reading)"
            );
            structure.bump();
        }
    }
    let written = structure.angles_written;
    let changed = AtomicBool::new(false);
    let look = |(joint, layer, transform, mut seen): (
        Ref<Joint>,
        &JointLayer,
        &Transform,
        Mut<JointSeen>,
    )| {
        let foreign = joint.is_changed() && !written.contains(&joint.last_changed());
        // (A NaN never equals itself: a broken translation counts as a change whenever it
        // is looked at; the solver then reports it.)
        let moved = seen.offset != transform.translation;
        // The layer is read only for a joint with news (most were written by a pass and have
        // none): whether it is this pass's to look at.
        if !(foreign || moved) || layer.active != P::LAYERED {
            return;
        }
        if moved {
            seen.bypass_change_detection().offset = transform.translation;
        }
        changed.store(true, Ordering::Relaxed);
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints.p0(), look);
    if changed.into_inner() {
        structure.bump();
    }
}

/// Joints whose `Joint` or `Transform` changed since the last look.
type TouchedJoints<'w, 's> = Query<
    'w,
    's,
    (
        Ref<'static, Joint>,
        &'static JointLayer,
        &'static Transform,
        &'static mut JointSeen,
    ),
    Or<(Changed<Joint>, Changed<Transform>)>,
>;

/// Whether `entity` is a joint or an effector.
type Marked<'w, 's> = Query<'w, 's, (), Or<(With<Joint>, With<IkEffector>)>>;

/// A `ChildOf` link was made ([`Insert`]) or is about to go ([`Remove`], the component still
/// there to read): it matters when it involves a joint or an effector, as child or parent.
pub(crate) fn on_link<E: EntityEvent>(
    event: On<E, ChildOf>,
    links: Query<&ChildOf>,
    marked: Marked,
    mut structure: ResMut<IkStructure>,
) {
    let entity = event.event_target();
    let parent = links.get(entity).ok().map(ChildOf::parent);
    if marked.contains(entity) || parent.is_some_and(|p| marked.contains(p)) {
        structure.bump();
    }
}

/// A joint is about to be removed, or an effector inserted or removed (`E` is [`Insert`] or
/// [`Remove`], `C` is [`Joint`] or [`IkEffector`]).
pub(crate) fn on_marker<E: EntityEvent, C: Component>(
    _event: On<E, C>,
    mut structure: ResMut<IkStructure>,
) {
    structure.bump();
}

/// A target is about to go. (A new or changed one is seen by its tick; a despawned one would
/// also be seen by its entity being gone, but an `IkTarget` removed from a live entity only
/// here.)
pub(crate) fn on_target_removed(_event: On<Remove, IkTarget>, mut structure: ResMut<IkStructure>) {
    structure.bump_targets();
}

/// Registers the resource and the observers (the layer's are in `layer`).
pub(crate) fn build(app: &mut App) {
    app.init_resource::<IkStructure>()
        .init_resource::<JointSlots>()
        .add_observer(on_joint_added)
        .add_observer(on_joint_removed)
        .add_observer(on_link::<Insert>)
        .add_observer(on_link::<Remove>)
        .add_observer(on_marker::<Remove, Joint>)
        .add_observer(on_marker::<Insert, IkEffector>)
        .add_observer(on_marker::<Remove, IkEffector>)
        .add_observer(on_target_removed);
}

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

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use jacobian_ik::JointKind;

use crate::execution::IkExecution;
use crate::solve::pass::Pass;
use crate::{IkEffector, IkTarget, Joint, JointLayer};

/// Counts the edits after which every chain is rebuilt (see the module docs).
#[derive(Resource, Default, Debug)]
pub(crate) struct IkStructure {
    pub(crate) generation: u64,
    /// Bumped when an [`IkTarget`] is removed (a new or changed one is seen by its tick).
    pub(crate) targets: u64,
    /// The tick of the plugin's last write of joint angles, in each pass (fixed, layered).
    angles_written: [Tick; 2],
}

impl IkStructure {
    /// Notes the tick of this step's angle write-back in one pass (the writing system's own
    /// tick, which is what the joints it changed carry; see [`watch_joints`]).
    pub(crate) fn note_angles_written(&mut self, layered: bool, ticks: &SystemChangeTick) {
        self.angles_written[usize::from(layered)] = ticks.this_run();
    }
}

/// A joint's translation as the plugin last saw it, and its slot in [`JointValues`] (on every
/// [`Joint`]).
#[derive(Component, Debug, Clone, Copy)]
pub(crate) struct JointSeen {
    offset: Vec3,
    /// Its index in each pass's [`JointValues`], while it is a [`Joint`] ([`NO_SLOT`] before).
    pub(crate) slot: u32,
}

/// A joint's slot before it has one.
pub(crate) const NO_SLOT: u32 = u32::MAX;

impl Default for JointSeen {
    fn default() -> Self {
        // Never equal to a translation: the first look counts as a change.
        Self {
            offset: Vec3::NAN,
            slot: NO_SLOT,
        }
    }
}

/// Hands out the joints' slots: dense indices, reused after a joint goes, so that the values
/// below stay as long as the most joints there have been at once.
#[derive(Resource, Default, Debug)]
pub(crate) struct JointSlots {
    next: u32,
    free: Vec<u32>,
}

/// A joint was added: it gets a slot.
fn on_joint_added(
    event: On<Add, Joint>,
    mut seen: Query<&mut JointSeen>,
    mut slots: ResMut<JointSlots>,
) {
    if let Ok(mut seen) = seen.get_mut(event.entity)
        && seen.slot == NO_SLOT
    {
        seen.slot = slots.free.pop().unwrap_or_else(|| {
            slots.next += 1;
            slots.next - 1
        });
    }
}

/// A joint goes (removed, or its entity despawned): its slot is free again.
fn on_joint_removed(
    event: On<Remove, Joint>,
    mut seen: Query<&mut JointSeen>,
    mut slots: ResMut<JointSlots>,
) {
    if let Ok(mut seen) = seen.get_mut(event.entity)
        && seen.slot != NO_SLOT
    {
        slots.free.push(seen.slot);
        seen.slot = NO_SLOT;
    }
}

/// The angles one pass solved this step, by joint slot: written by the solves (contiguous
/// stores, no entity lookups, from the parallel tasks that solve), read by the one pass over the
/// joints that writes their [`Joint`]s, `Transform`s and [`JointPose`](crate::JointPose)s.
///
/// With each angle goes the joint's rotation, worked out by the task that solved it from the
/// solver's copy of the joint (the same rest, axis and turn as the [`Joint`], so the same bits
/// [`Joint::rotation`] gives), while that copy is in cache: the write pass then reads nothing
/// of the joint but its angle. (The layered pass draws its own blend, and stages no rotation.)
///
/// A slot belongs to one joint, and a joint to at most one chain solved on its own (chains that
/// could share a joint are solved as one group), so no two tasks write a slot in one step; the
/// slots are atomics so that the tasks can write them through a shared borrow, with relaxed
/// stores (plain stores on the usual targets): the pool's join orders them before the read.
#[derive(Resource, Debug)]
pub(crate) struct JointValues<P: Pass> {
    /// Per slot: the step it was last written in (high 32 bits), and the angle's bits.
    angles: Vec<AtomicU64>,
    /// Per slot: the bits of the joint's unit rotation staged with the angle (NaN where the
    /// joint has none: a zero axis, a NaN angle).
    rotations: Vec<[AtomicU32; 4]>,
    /// Per slot: the step a ball's rotation was last written in, and the ball (hinges have
    /// nothing here: their kind never changes in a solve).
    kinds: Vec<(u32, JointKind)>,
    /// This step's number (never 0, which no slot was written in).
    step: u32,
    pass: core::marker::PhantomData<P>,
}

/// What a solve staged for one joint this step (see [`JointValues`]).
pub(crate) struct Staged<'a> {
    pub(crate) angle: f32,
    /// A ball's new turn.
    pub(crate) kind: Option<&'a JointKind>,
    /// The joint's unit rotation at that angle, if it has one (never for the layered pass).
    pub(crate) rotation: Option<Quat>,
}

impl<P: Pass> Default for JointValues<P> {
    fn default() -> Self {
        Self {
            angles: Vec::new(),
            rotations: Vec::new(),
            kinds: Vec::new(),
            step: 1,
            pass: core::marker::PhantomData,
        }
    }
}

impl<P: Pass> JointValues<P> {
    /// A new step, with room for the slots handed out so far: nothing is staged.
    pub(crate) fn begin_step(&mut self, slots: &JointSlots) {
        self.step = self.step.wrapping_add(1).max(1);
        let len = slots.next as usize;
        if self.angles.len() < len {
            self.angles.resize_with(len, || AtomicU64::new(0));
            if !P::LAYERED {
                self.rotations.resize_with(len, Default::default);
            }
        }
    }

    /// Stages a solved chain's angles (and, for the fixed pass, its joints' rotations) for its
    /// joints, in `slots` (the chain's joints' slots, in order), through a shared borrow (see the
    /// type's note); a slot past the ones [`begin_step`](Self::begin_step) made room for is not
    /// one a joint holds. Balls' turns go through [`stage_ball`](Self::stage_ball) as well.
    pub(crate) fn stage_shared(&self, slots: &[u32], chain: &jacobian_ik::Chain) {
        let step = u64::from(self.step) << 32;
        for (&slot, joint) in slots.iter().zip(&chain.joints) {
            if let Some(cell) = self.angles.get(slot as usize) {
                cell.store(step | u64::from(joint.angle.to_bits()), Ordering::Relaxed);
            }
        }
        if P::LAYERED {
            return;
        }
        // Four joints' rotations at a time, each the one `unit_rotation` gives the joint.
        chain.for_each_local_rotation(|index, rotation| {
            let Some(cells) = slots
                .get(index)
                .and_then(|&slot| self.rotations.get(slot as usize))
            else {
                return;
            };
            let rotation = crate::components::unit(rotation).unwrap_or(Quat::NAN);
            for (cell, value) in cells.iter().zip(rotation.to_array()) {
                cell.store(value.to_bits(), Ordering::Relaxed);
            }
        });
    }

    /// Stages a solved chain: its angles and rotations, and its balls' turns.
    pub(crate) fn stage(&mut self, slots: &[u32], chain: &jacobian_ik::Chain) {
        self.stage_shared(slots, chain);
        for (&slot, joint) in slots.iter().zip(&chain.joints) {
            if joint.is_ball() {
                self.stage_ball(slot, joint.kind);
            }
        }
    }

    /// Stages a ball's rotation (its `kind`) for the joint in `slot`.
    pub(crate) fn stage_ball(&mut self, slot: u32, kind: JointKind) {
        let slot = slot as usize;
        if slot >= self.angles.len() {
            return;
        }
        if self.kinds.len() <= slot {
            self.kinds.resize(slot + 1, (0, JointKind::Hinge));
        }
        self.kinds[slot] = (self.step, kind);
    }

    /// What was staged for the joint in `slot` this step.
    pub(crate) fn staged(&self, slot: u32) -> Option<Staged<'_>> {
        let slot = slot as usize;
        let packed = self.angles.get(slot)?.load(Ordering::Relaxed);
        if (packed >> 32) as u32 != self.step {
            return None;
        }
        let kind = match self.kinds.get(slot) {
            Some((step, kind)) if *step == self.step => Some(kind),
            _ => None,
        };
        let rotation = self
            .rotations
            .get(slot)
            .map(|cells| {
                Quat::from_array(
                    cells
                        .each_ref()
                        .map(|c| f32::from_bits(c.load(Ordering::Relaxed))),
                )
            })
            .filter(|rotation| rotation.is_finite());
        Some(Staged {
            angle: f32::from_bits(packed as u32),
            kind,
            rotation,
        })
    }
}

/// Bumps the generation when a joint of this pass was changed by someone else or its bone
/// changed length. (Each pass looks at its own joints, which only its own write-back changes.)
pub(crate) fn watch_joints<P: Pass>(
    // A translation can only change with the `Transform`'s tick: joints whose `Joint` and
    // `Transform` are both untouched are skipped on their ticks alone.
    mut joints: Query<(Ref<Joint>, &JointLayer, &Transform, &mut JointSeen), Touched>,
    execution: Option<Res<IkExecution>>,
    mut structure: ResMut<IkStructure>,
) {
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
            seen.offset = transform.translation;
        }
        if foreign || moved {
            changed.store(true, Ordering::Relaxed);
        }
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints, look);
    if changed.into_inner() {
        structure.generation += 1;
    }
}

/// Joints whose `Joint` or `Transform` changed since the last look.
type Touched = Or<(Changed<Joint>, Changed<Transform>)>;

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
        structure.generation += 1;
    }
}

/// A joint is about to be removed, or an effector inserted or removed (`E` is [`Insert`] or
/// [`Remove`], `C` is [`Joint`] or [`IkEffector`]).
pub(crate) fn on_marker<E: EntityEvent, C: Component>(
    _event: On<E, C>,
    mut structure: ResMut<IkStructure>,
) {
    structure.generation += 1;
}

/// A target is about to go. (A new or changed one is seen by its tick; a despawned one would
/// also be seen by its entity being gone, but an `IkTarget` removed from a live entity only
/// here.)
pub(crate) fn on_target_removed(_event: On<Remove, IkTarget>, mut structure: ResMut<IkStructure>) {
    structure.targets += 1;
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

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

/// A joint's translation as the plugin last saw it, and its slot in [`JointValues`] (on every
/// [`Joint`]). Reflected for inspectors to read; the plugin writes it without marking it
/// changed, so an edit from outside is seen by its tick and undone at the next look at the
/// joints (the slot restored from [`JointSlots`], the chains rebuilt).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug)]
pub(crate) struct JointSeen {
    /// The joint's translation (its bone) when the plugin last looked.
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
/// below stay as long as the most joints there have been at once. Reflected for inspectors to
/// read; an edit from outside the plugin is undone at the next look at the joints (the slots
/// handed out again from the joints' own).
#[derive(Resource, Reflect, Default, Clone)]
#[reflect(Resource, Default, Debug)]
pub(crate) struct JointSlots {
    /// The next slot never handed out.
    next: u32,
    /// Slots handed back, to hand out first.
    free: Vec<u32>,
    /// Each slot's joint (`Entity::PLACEHOLDER` while free).
    owners: Vec<Entity>,
    /// The three above as the plugin last wrote them.
    #[reflect(ignore)]
    kept: (u32, usize, usize),
}

impl core::fmt::Debug for JointSlots {
    /// What reflection shows (not the lengths kept to notice edits).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("JointSlots")
            .field("next", &self.next)
            .field("free", &self.free)
            .field("owners", &self.owners)
            .finish()
    }
}

impl JointSlots {
    /// A slot for `joint`.
    fn take(&mut self, joint: Entity) -> u32 {
        let slot = self.free.pop().unwrap_or_else(|| {
            self.next += 1;
            self.next - 1
        });
        let index = slot as usize;
        if self.owners.len() <= index {
            self.owners.resize(index + 1, Entity::PLACEHOLDER);
        }
        self.owners[index] = joint;
        self.keep();
        slot
    }

    /// `slot` is free again.
    fn give_back(&mut self, slot: u32) {
        if let Some(owner) = self.owners.get_mut(slot as usize) {
            *owner = Entity::PLACEHOLDER;
        }
        self.free.push(slot);
        self.keep();
    }

    /// The slot `joint` holds.
    fn slot_of(&self, joint: Entity) -> u32 {
        (self.owners.iter().position(|&owner| owner == joint)).map_or(NO_SLOT, |slot| slot as u32)
    }

    /// What it has handed out: the next new slot, the free ones, each one's joint.
    fn handed_out(&self) -> (u32, &[u32], &[Entity]) {
        (self.next, &self.free, &self.owners)
    }

    /// How many slots there are: no joint's slot is this or more.
    pub(crate) fn len(&self) -> u32 {
        self.next
    }

    fn keep(&mut self) {
        self.kept = (self.next, self.free.len(), self.owners.len());
    }

    /// Whether what it holds is not what the plugin last wrote (a cheap look: the lengths).
    fn edited(&self) -> bool {
        (self.next, self.free.len(), self.owners.len()) != self.kept
            || self.owners.len() > self.next as usize
    }

    /// Hands the slots out again from the joints' own, after an edit from outside: each joint
    /// keeps its slot where that is a valid one no other joint holds, and takes a new one
    /// otherwise.
    fn rebuild<'a>(&mut self, joints: impl Iterator<Item = (Entity, Mut<'a, JointSeen>)>) {
        let mut joints: Vec<_> = joints.collect();
        let held = joints
            .iter()
            .map(|(_, seen)| seen.slot)
            .filter(|&s| s != NO_SLOT);
        let next = held.clone().map(|s| s + 1).max().unwrap_or(0);
        *self = Self {
            next,
            free: Vec::new(),
            owners: vec![Entity::PLACEHOLDER; next as usize],
            kept: (0, 0, 0),
        };
        let mut homeless = Vec::new();
        for (joint, seen) in &mut joints {
            let slot = seen.slot as usize;
            if seen.slot != NO_SLOT && self.owners[slot] == Entity::PLACEHOLDER {
                self.owners[slot] = *joint;
            } else {
                homeless.push(*joint);
            }
        }
        self.free = (0..next)
            .filter(|&s| self.owners[s as usize] == Entity::PLACEHOLDER)
            .rev()
            .collect();
        self.keep();
        for (joint, seen) in &mut joints {
            if homeless.contains(joint) {
                seen.bypass_change_detection().slot = self.take(*joint);
            }
        }
    }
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
        // (Neither marked changed: a change tick on them is an edit from outside.)
        seen.bypass_change_detection().slot = slots.bypass_change_detection().take(event.entity);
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
        slots.bypass_change_detection().give_back(seen.slot);
        seen.bypass_change_detection().slot = NO_SLOT;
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
        let len = slots.len() as usize;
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
/// Undoes edits from outside the plugin to its own bookkeeping first: [`IkStructure`],
/// [`JointSlots`] and the joints' [`JointSeen`].
pub(crate) fn watch_joints<P: Pass>(
    // A translation can only change with the `Transform`'s tick: joints whose `Joint`,
    // `Transform` and `JointSeen` are all untouched are skipped on their ticks alone.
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
    let slots = &*slots;
    let look = |(entity, joint, layer, transform, mut seen): (
        Entity,
        Ref<Joint>,
        &JointLayer,
        &Transform,
        Mut<JointSeen>,
    )| {
        if seen.is_changed() && !seen.is_added() {
            // Edited from outside: the slot back, and the bone looked at again.
            let seen = seen.bypass_change_detection();
            (seen.slot, seen.offset) = (slots.slot_of(entity), Vec3::NAN);
        }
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

/// Joints whose `Joint`, `Transform` or `JointSeen` changed since the last look.
type TouchedJoints<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Ref<'static, Joint>,
        &'static JointLayer,
        &'static Transform,
        &'static mut JointSeen,
    ),
    Or<(Changed<Joint>, Changed<Transform>, Changed<JointSeen>)>,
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

//! Each joint's slot: a dense index into the values each step's solves stage for the joints,
//! handed out by [`JointSlots`] and kept in the joint's [`JointSeen`].

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use bevy::prelude::*;
use jacobian_ik::JointKind;

use crate::Joint;
use crate::solve::pass::Pass;

/// A joint's translation as the plugin last saw it, and its slot in [`JointValues`] (on every
/// [`Joint`]). Reflected for inspectors to read: the translation (an edit only makes the chain
/// rebuilt); the slot is not reflected (written from outside it would send angles to another
/// joint) and shows in [`JointSlots::owners`] instead.
#[derive(Component, Reflect, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug)]
pub(crate) struct JointSeen {
    /// The joint's translation (its bone) when the plugin last looked.
    pub(crate) offset: Vec3,
    /// Its index in each pass's [`JointValues`], while it is a [`Joint`] ([`NO_SLOT`] before).
    // (Taken in through reflection, from a scene say, a joint has none yet: the type's
    // reflected `Default` gives `NO_SLOT`.)
    #[reflect(ignore)]
    pub(crate) slot: u32,
}

impl core::fmt::Debug for JointSeen {
    /// What reflection shows (the slot shows in [`JointSlots`]).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("JointSeen")
            .field("offset", &self.offset)
            .finish()
    }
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
    pub(crate) owners: Vec<Entity>,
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
    pub(crate) fn take(&mut self, joint: Entity) -> u32 {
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
    pub(crate) fn give_back(&mut self, slot: u32) {
        if let Some(owner) = self.owners.get_mut(slot as usize) {
            *owner = Entity::PLACEHOLDER;
        }
        self.free.push(slot);
        self.keep();
    }

    /// What it has handed out: the next new slot, the free ones, each one's joint.
    pub(crate) fn handed_out(&self) -> (u32, &[u32], &[Entity]) {
        (self.next, &self.free, &self.owners)
    }

    /// How many slots there are: no joint's slot is this or more.
    pub(crate) fn len(&self) -> u32 {
        self.next
    }

    pub(crate) fn keep(&mut self) {
        self.kept = (self.next, self.free.len(), self.owners.len());
    }

    /// Whether what it holds is not what the plugin last wrote (a cheap look: the lengths).
    pub(crate) fn edited(&self) -> bool {
        (self.next, self.free.len(), self.owners.len()) != self.kept
            || self.owners.len() > self.next as usize
    }

    /// Hands the slots out again from the joints' own, after an edit from outside: each joint
    /// keeps its slot where that is a valid one no other joint holds, and takes a new one
    /// otherwise.
    pub(crate) fn rebuild<'a>(
        &mut self,
        joints: impl Iterator<Item = (Entity, Mut<'a, JointSeen>)>,
    ) {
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
pub(crate) fn on_joint_added(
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
pub(crate) fn on_joint_removed(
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
///
/// Unlike the rest of the plugin's bookkeeping it is not reflected: it holds nothing from one
/// step to the next (every value is tagged with the step that staged it, and a later step reads
/// only its own), so an inspector would show only the last step's scratch.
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

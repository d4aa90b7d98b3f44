//! A skinned humanoid of our own, written as glTF 2.0 binary (`.glb`): 21 named bones, smooth
//! predefined vertex weights, and an idle and a walk clip authored in code.
//!
//! The figure stands 1.8 m tall at the origin, facing +Z, its left on +X, Y up, in a T-pose at
//! rest. Its bone frames are what real files have, not axis-aligned: each bone's +Y points
//! along the bone toward its tail (as Blender exports them), turned about it by a roll of its
//! own ([`Bone::roll`]). The clips are authored as rotations in the model's axes at rest
//! ([`Clip::articulation`]) and written as each bone's local rotation, so whoever reads the
//! file sees only the arbitrary frames.
//!
//! `cargo run -p character_model --bin generate_character` rewrites `assets/character.glb`; a
//! test checks that the committed file is exactly what [`character_glb`] produces.

mod document;
mod geometry;
mod variant;

use core::f32::consts::TAU;

/// The glTF JSON types the document is made of, and the GLB packing.
pub use glb_writer::{json, to_glb};
use jacobian_ik::glam::{Mat4, Quat, Vec3};

pub use geometry::{BLEND, CharacterMesh};
pub use variant::{Naming, Variant};

/// One bone of the skeleton.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bone {
    /// Its glTF node's name.
    pub name: &'static str,
    /// Its parent's index in [`BONES`], `None` for the root.
    pub parent: Option<usize>,
    /// Its pivot at rest, in model space.
    pub head: Vec3,
    /// Where it points at rest, in model space (its child's head, or the end of a hand, a toe,
    /// the head).
    pub tail: Vec3,
    /// The turn of its frame about its own length (radians): real files have arbitrary rolls.
    pub roll: f32,
}

const fn bone(
    name: &'static str,
    parent: Option<usize>,
    head: [f32; 3],
    tail: [f32; 3],
    roll: f32,
) -> Bone {
    Bone {
        name,
        parent,
        head: Vec3::from_array(head),
        tail: Vec3::from_array(tail),
        roll,
    }
}

/// Indices into [`BONES`] of the bones the clips and the examples name.
pub mod index {
    #![allow(missing_docs)]
    pub const HIPS: usize = 0;
    pub const SPINE: usize = 1;
    pub const CHEST: usize = 2;
    pub const NECK: usize = 3;
    pub const HEAD: usize = 4;
    pub const SHOULDER_L: usize = 5;
    pub const UPPER_ARM_L: usize = 6;
    pub const LOWER_ARM_L: usize = 7;
    pub const HAND_L: usize = 8;
    pub const SHOULDER_R: usize = 9;
    pub const UPPER_ARM_R: usize = 10;
    pub const LOWER_ARM_R: usize = 11;
    pub const HAND_R: usize = 12;
    pub const UPPER_LEG_L: usize = 13;
    pub const LOWER_LEG_L: usize = 14;
    pub const FOOT_L: usize = 15;
    pub const TOES_L: usize = 16;
    pub const UPPER_LEG_R: usize = 17;
    pub const LOWER_LEG_R: usize = 18;
    pub const FOOT_R: usize = 19;
    pub const TOES_R: usize = 20;
}

/// The skeleton, parents before children; also the skin's joints, in this order.
pub const BONES: [Bone; 21] = [
    bone("hips", None, [0.0, 0.95, 0.0], [0.0, 1.05, 0.0], 0.0),
    bone("spine", Some(0), [0.0, 1.05, 0.0], [0.0, 1.25, 0.0], 0.2),
    bone("chest", Some(1), [0.0, 1.25, 0.0], [0.0, 1.47, 0.0], -0.1),
    bone("neck", Some(2), [0.0, 1.47, 0.0], [0.0, 1.57, 0.0], 0.05),
    bone("head", Some(3), [0.0, 1.57, 0.0], [0.0, 1.8, 0.0], 0.3),
    bone(
        "shoulder.L",
        Some(2),
        [0.03, 1.42, 0.0],
        [0.17, 1.42, 0.0],
        0.4,
    ),
    bone(
        "upper_arm.L",
        Some(5),
        [0.17, 1.42, 0.0],
        [0.45, 1.42, 0.0],
        -0.7,
    ),
    bone(
        "lower_arm.L",
        Some(6),
        [0.45, 1.42, 0.0],
        [0.71, 1.42, 0.0],
        1.1,
    ),
    bone("hand.L", Some(7), [0.71, 1.42, 0.0], [0.88, 1.42, 0.0], 0.5),
    bone(
        "shoulder.R",
        Some(2),
        [-0.03, 1.42, 0.0],
        [-0.17, 1.42, 0.0],
        -0.3,
    ),
    bone(
        "upper_arm.R",
        Some(9),
        [-0.17, 1.42, 0.0],
        [-0.45, 1.42, 0.0],
        0.9,
    ),
    bone(
        "lower_arm.R",
        Some(10),
        [-0.45, 1.42, 0.0],
        [-0.71, 1.42, 0.0],
        -1.2,
    ),
    bone(
        "hand.R",
        Some(11),
        [-0.71, 1.42, 0.0],
        [-0.88, 1.42, 0.0],
        0.2,
    ),
    bone(
        "upper_leg.L",
        Some(0),
        [0.1, 0.92, 0.0],
        [0.1, 0.51, 0.01],
        0.25,
    ),
    bone(
        "lower_leg.L",
        Some(13),
        [0.1, 0.51, 0.01],
        [0.1, 0.09, -0.02],
        -0.4,
    ),
    bone(
        "foot.L",
        Some(14),
        [0.1, 0.09, -0.02],
        [0.1, 0.03, 0.12],
        0.9,
    ),
    bone("toes.L", Some(15), [0.1, 0.03, 0.12], [0.1, 0.03, 0.2], 0.0),
    bone(
        "upper_leg.R",
        Some(0),
        [-0.1, 0.92, 0.0],
        [-0.1, 0.51, 0.01],
        -0.6,
    ),
    bone(
        "lower_leg.R",
        Some(17),
        [-0.1, 0.51, 0.01],
        [-0.1, 0.09, -0.02],
        0.7,
    ),
    bone(
        "foot.R",
        Some(18),
        [-0.1, 0.09, -0.02],
        [-0.1, 0.03, 0.12],
        -0.2,
    ),
    bone(
        "toes.R",
        Some(19),
        [-0.1, 0.03, 0.12],
        [-0.1, 0.03, 0.2],
        1.3,
    ),
];

/// The node that holds the skinned mesh.
pub const MESH_NAME: &str = "character_mesh";

/// Each bone's rotation in model space at rest: +Y along the bone, turned by its roll.
#[must_use]
pub fn rest_rotations() -> [Quat; 21] {
    Variant::NONE.rest_rotations()
}

/// Each bone's transform relative to its parent at rest (what its glTF node holds):
/// translation and rotation.
#[must_use]
pub fn rest_locals() -> [(Vec3, Quat); 21] {
    Variant::NONE.rest_locals()
}

/// Each bone's model-space matrix at rest, in skin order: the `Aⱼ` of skinning.
#[must_use]
pub fn bind_matrices() -> [Mat4; 21] {
    Variant::NONE.bind_matrices()
}

/// The clips in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clip {
    /// Standing, breathing, looking about; arms down. 2 s, looped.
    Idle,
    /// Walking in place (no root motion); arms swinging against the legs. 1 s a stride pair.
    Walk,
}

impl Clip {
    /// Both clips, in the file's order.
    pub const ALL: [Clip; 2] = [Clip::Idle, Clip::Walk];

    /// Its animation's name in the file.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Clip::Idle => "idle",
            Clip::Walk => "walk",
        }
    }

    /// Its length in seconds (the last key equals the first: it loops).
    #[must_use]
    pub fn duration(self) -> f32 {
        match self {
            Clip::Idle => 2.0,
            Clip::Walk => 1.0,
        }
    }

    /// Its key times: every tenth of a second (idle) or 24 per second (walk), both ends in.
    #[must_use]
    pub fn key_times(self) -> Vec<f32> {
        let keys = match self {
            Clip::Idle => 20,
            Clip::Walk => 24,
        };
        (0..=keys)
            .map(|k| self.duration() * k as f32 / keys as f32)
            .collect()
    }

    /// How `bone` turns at time `t` relative to its parent, as a rotation in the model's axes
    /// at rest (the identity is the T-pose). A bone's model-space rotation in the animated pose
    /// is its parent's articulations, then its own, then its rest rotation.
    #[must_use]
    pub fn articulation(self, bone: usize, t: f32) -> Quat {
        use index::*;
        let phase = TAU * t / self.duration();
        let (s, c) = phase.sin_cos();
        // Arms down from the T-pose, each about +Z its own way.
        let lowered = |side: f32| Quat::from_rotation_z(-side * 1.25);
        let side = |b: usize| if BONES[b].head.x >= 0.0 { 1.0 } else { -1.0 };
        match self {
            Clip::Idle => match bone {
                SPINE => Quat::from_rotation_z(0.015 * s),
                CHEST => Quat::from_rotation_x(0.02 * s),
                HEAD => Quat::from_rotation_y(0.08 * s),
                UPPER_ARM_L | UPPER_ARM_R => Quat::from_rotation_x(0.03 * s) * lowered(side(bone)),
                LOWER_ARM_L | LOWER_ARM_R => Quat::from_rotation_y(-side(bone) * 0.2),
                _ => Quat::IDENTITY,
            },
            Clip::Walk => {
                // The left leg swings forward while sin > 0; the right one half a stride later.
                let leg = |b: usize| if side(b) > 0.0 { (s, c) } else { (-s, -c) };
                match bone {
                    HIPS => Quat::from_rotation_y(0.08 * s),
                    SPINE => Quat::from_rotation_x(0.05),
                    CHEST => Quat::from_rotation_y(-0.14 * s),
                    HEAD => Quat::from_rotation_y(0.06 * s),
                    UPPER_LEG_L | UPPER_LEG_R => Quat::from_rotation_x(-0.42 * leg(bone).0),
                    // The knee bends most while the leg swings forward.
                    LOWER_LEG_L | LOWER_LEG_R => {
                        let forward = leg(bone).1.max(0.0);
                        Quat::from_rotation_x(0.1 + 0.6 * forward * forward)
                    }
                    FOOT_L | FOOT_R => Quat::from_rotation_x(-0.15 * leg(bone).0),
                    // Each arm swings against its own side's leg.
                    UPPER_ARM_L | UPPER_ARM_R => {
                        Quat::from_rotation_x(0.3 * leg(bone).0) * lowered(side(bone))
                    }
                    LOWER_ARM_L | LOWER_ARM_R => {
                        Quat::from_rotation_y(-side(bone) * (0.3 + 0.1 * leg(bone).0))
                    }
                    _ => Quat::IDENTITY,
                }
            }
        }
    }

    /// The hips' offset from their rest position at time `t` (the walk bobs, the idle breathes).
    #[must_use]
    pub fn hips_offset(self, t: f32) -> Vec3 {
        let phase = TAU * t / self.duration();
        match self {
            Clip::Idle => Vec3::new(0.0, -0.004 * (1.0 - phase.cos()), 0.0),
            Clip::Walk => Vec3::new(0.0, -0.025 * (0.5 - 0.5 * (2.0 * phase).cos()), 0.0),
        }
    }

    /// Every bone's local transform (what its node holds) at time `t`: the hips' translation
    /// moved by [`hips_offset`](Self::hips_offset), each bone's rotation its rest rotation
    /// relative to its parent, then its [`articulation`](Self::articulation) taken into its
    /// own frame.
    #[must_use]
    pub fn local_pose(self, t: f32) -> [(Vec3, Quat); 21] {
        Variant::NONE.local_pose(self, t)
    }
}

/// The character as a `.glb` file. Deterministic: the same bytes on every run and machine.
#[must_use]
pub fn character_glb() -> Vec<u8> {
    Variant::NONE.glb()
}

/// The glTF document and its binary chunk, before they are packed.
#[must_use]
pub fn character_document() -> (json::Root, Vec<u8>) {
    Variant::NONE.document()
}

//! The humanoid as other files would have it: the same figure and motion, with the bone frames
//! rolled by arbitrary angles and the skeleton under a uniformly scaled armature node (as a
//! model exported in centimetres under a `0.01` root is), for tests that must not depend on the
//! frames and units of our own file.

use jacobian_ik::glam::{Mat4, Quat, Vec3};

use crate::{BONES, Clip, index, to_glb};

/// How a copy of the humanoid differs from the committed file: [`NONE`](Self::NONE) is the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// Added to each bone's [`roll`](crate::Bone::roll) (radians), in [`BONES`] order.
    pub rolls: [f32; 21],
    /// The uniform scale of an armature node above the hips (`1`: no such node). The bones'
    /// translations are divided by it, so the figure stands as tall as ever.
    pub scale: f32,
}

impl Variant {
    /// The committed file: no extra roll, no armature node.
    pub const NONE: Self = Self {
        rolls: [0.0; 21],
        scale: 1.0,
    };

    /// Every bone rolled by an angle in `[-π, π)` drawn from `seed` (deterministic), under an
    /// armature node of `scale`.
    #[must_use]
    pub fn random(seed: u64, scale: f32) -> Self {
        let mut state = seed ^ 0x9E37_79B9_7F4A_7C15;
        let rolls = core::array::from_fn(|_| {
            // SplitMix64.
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            let unit = (z >> 40) as f32 / (1u64 << 24) as f32;
            core::f32::consts::TAU * unit - core::f32::consts::PI
        });
        Self { rolls, scale }
    }

    /// Each bone's rotation in model space at rest: +Y along the bone, turned by its roll.
    #[must_use]
    pub fn rest_rotations(&self) -> [Quat; 21] {
        core::array::from_fn(|i| {
            let b = &BONES[i];
            let along = (b.tail - b.head).normalize();
            Quat::from_rotation_arc(Vec3::Y, along) * Quat::from_rotation_y(b.roll + self.rolls[i])
        })
    }

    /// Each bone's transform relative to its parent at rest (what its glTF node holds):
    /// translation (in the armature's units) and rotation.
    #[must_use]
    pub fn rest_locals(&self) -> [(Vec3, Quat); 21] {
        let world = self.rest_rotations();
        core::array::from_fn(|i| {
            let b = &BONES[i];
            match b.parent {
                None => (b.head / self.scale, world[i]),
                Some(p) => {
                    let inverse = world[p].inverse();
                    (
                        inverse * (b.head - BONES[p].head) / self.scale,
                        inverse * world[i],
                    )
                }
            }
        })
    }

    /// Each bone's model-space matrix at rest, in skin order (the armature's scale included):
    /// the `Aⱼ` of skinning.
    #[must_use]
    pub fn bind_matrices(&self) -> [Mat4; 21] {
        let world = self.rest_rotations();
        core::array::from_fn(|i| {
            let rest = Mat4::from_rotation_translation(world[i], BONES[i].head);
            if self.scale == 1.0 {
                rest
            } else {
                rest * Mat4::from_scale(Vec3::splat(self.scale))
            }
        })
    }

    /// Every bone's local transform at time `t` of `clip` (see [`Clip::local_pose`]).
    #[must_use]
    pub fn local_pose(&self, clip: Clip, t: f32) -> [(Vec3, Quat); 21] {
        let rest = self.rest_locals();
        let world = self.rest_rotations();
        core::array::from_fn(|i| {
            let (translation, rotation) = rest[i];
            let turn = world[i].inverse() * clip.articulation(i, t) * world[i];
            let translation = if i == index::HIPS {
                translation + clip.hips_offset(t) / self.scale
            } else {
                translation
            };
            (translation, (rotation * turn).normalize())
        })
    }

    /// This copy as a `.glb` file. Deterministic: the same bytes on every run and machine.
    #[must_use]
    pub fn glb(&self) -> Vec<u8> {
        let (root, bin) = self.document();
        to_glb(&root, bin)
    }
}

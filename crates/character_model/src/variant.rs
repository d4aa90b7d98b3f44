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
    /// What the bones are called.
    pub naming: Naming,
}

/// The bones' names as files from different tools have them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Naming {
    /// The committed file's ([`Bone::name`](crate::Bone::name)): `lower_arm.L`.
    Ours,
    /// Mixamo's, with its namespace: `mixamorig:LeftForeArm`.
    Mixamo,
    /// Rigify's deform bones: `DEF-forearm.L`, the spine `DEF-spine.00N`.
    Rigify,
    /// VRM 1.0's humanoid bone names: `leftLowerArm`.
    Vrm,
    /// The Unreal mannequin's: `lowerarm_l`.
    Unreal,
}

impl Naming {
    /// Every naming.
    pub const ALL: [Naming; 5] = [
        Naming::Ours,
        Naming::Mixamo,
        Naming::Rigify,
        Naming::Vrm,
        Naming::Unreal,
    ];

    /// The name of bone `index` (of [`BONES`]).
    #[must_use]
    pub fn name(self, index: usize) -> String {
        const MIXAMO: [&str; 21] = [
            "Hips",
            "Spine",
            "Spine1",
            "Neck",
            "Head",
            "LeftShoulder",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
            "RightShoulder",
            "RightArm",
            "RightForeArm",
            "RightHand",
            "LeftUpLeg",
            "LeftLeg",
            "LeftFoot",
            "LeftToeBase",
            "RightUpLeg",
            "RightLeg",
            "RightFoot",
            "RightToeBase",
        ];
        const RIGIFY: [&str; 21] = [
            "spine",
            "spine.001",
            "spine.003",
            "spine.004",
            "spine.006",
            "shoulder.L",
            "upper_arm.L",
            "forearm.L",
            "hand.L",
            "shoulder.R",
            "upper_arm.R",
            "forearm.R",
            "hand.R",
            "thigh.L",
            "shin.L",
            "foot.L",
            "toe.L",
            "thigh.R",
            "shin.R",
            "foot.R",
            "toe.R",
        ];
        const VRM: [&str; 21] = [
            "hips",
            "spine",
            "chest",
            "neck",
            "head",
            "leftShoulder",
            "leftUpperArm",
            "leftLowerArm",
            "leftHand",
            "rightShoulder",
            "rightUpperArm",
            "rightLowerArm",
            "rightHand",
            "leftUpperLeg",
            "leftLowerLeg",
            "leftFoot",
            "leftToes",
            "rightUpperLeg",
            "rightLowerLeg",
            "rightFoot",
            "rightToes",
        ];
        const UNREAL: [&str; 21] = [
            "pelvis",
            "spine_01",
            "spine_02",
            "neck_01",
            "head",
            "clavicle_l",
            "upperarm_l",
            "lowerarm_l",
            "hand_l",
            "clavicle_r",
            "upperarm_r",
            "lowerarm_r",
            "hand_r",
            "thigh_l",
            "calf_l",
            "foot_l",
            "ball_l",
            "thigh_r",
            "calf_r",
            "foot_r",
            "ball_r",
        ];
        match self {
            Naming::Ours => BONES[index].name.to_owned(),
            Naming::Mixamo => format!("mixamorig:{}", MIXAMO[index]),
            Naming::Rigify => format!("DEF-{}", RIGIFY[index]),
            Naming::Vrm => VRM[index].to_owned(),
            Naming::Unreal => UNREAL[index].to_owned(),
        }
    }
}

impl Variant {
    /// The committed file: no extra roll, no armature node.
    pub const NONE: Self = Self {
        rolls: [0.0; 21],
        scale: 1.0,
        naming: Naming::Ours,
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
        Self {
            rolls,
            scale,
            naming: Naming::Ours,
        }
    }

    /// This copy with its bones named as `naming` has them.
    #[must_use]
    pub fn named(self, naming: Naming) -> Self {
        Self { naming, ..self }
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

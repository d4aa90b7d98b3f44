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

mod geometry;

use core::f32::consts::TAU;

use glb_writer::{Data, Writer};
/// The glTF JSON types the document is made of, and the GLB packing.
pub use glb_writer::{json, to_glb};
use jacobian_ik::glam::{Mat4, Quat, Vec3};
use json::validation::Checked::Valid;

pub use geometry::{BLEND, CharacterMesh};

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
    BONES.map(|b| {
        let along = (b.tail - b.head).normalize();
        Quat::from_rotation_arc(Vec3::Y, along) * Quat::from_rotation_y(b.roll)
    })
}

/// Each bone's transform relative to its parent at rest (what its glTF node holds):
/// translation and rotation.
#[must_use]
pub fn rest_locals() -> [(Vec3, Quat); 21] {
    let world = rest_rotations();
    core::array::from_fn(|i| {
        let b = &BONES[i];
        match b.parent {
            None => (b.head, world[i]),
            Some(p) => {
                let inverse = world[p].inverse();
                (inverse * (b.head - BONES[p].head), inverse * world[i])
            }
        }
    })
}

/// Each bone's model-space matrix at rest, in skin order: the `Aⱼ` of skinning.
#[must_use]
pub fn bind_matrices() -> [Mat4; 21] {
    let world = rest_rotations();
    core::array::from_fn(|i| Mat4::from_rotation_translation(world[i], BONES[i].head))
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
        let rest = rest_locals();
        let world = rest_rotations();
        core::array::from_fn(|i| {
            let (translation, rotation) = rest[i];
            let turn = world[i].inverse() * self.articulation(i, t) * world[i];
            let translation = if i == index::HIPS {
                translation + self.hips_offset(t)
            } else {
                translation
            };
            (translation, (rotation * turn).normalize())
        })
    }
}

/// The character as a `.glb` file. Deterministic: the same bytes on every run and machine.
#[must_use]
pub fn character_glb() -> Vec<u8> {
    let (root, bin) = character_document();
    to_glb(&root, bin)
}

/// The glTF document and its binary chunk, before they are packed.
#[must_use]
pub fn character_document() -> (json::Root, Vec<u8>) {
    let mesh = CharacterMesh::build();
    let mut writer = Writer::new("bevy_jacobian_ik character_model");
    let vertices = writer.skinned_vertices(mesh.0.vertices());
    let inverse_binds = writer.inverse_binds(&bind_matrices());

    // The clips: one time accessor each, a rotation channel per bone and the hips' translation.
    let mut clips = Vec::new();
    for clip in Clip::ALL {
        let times = clip.key_times();
        let input = writer.accessor(Data::Scalars(&times));
        let poses: Vec<[(Vec3, Quat); 21]> = times.iter().map(|&t| clip.local_pose(t)).collect();
        let mut outputs = Vec::new();
        for bone in 0..BONES.len() {
            let rotations: Vec<[f32; 4]> = poses.iter().map(|p| p[bone].1.to_array()).collect();
            outputs.push((bone, json::animation::Property::Rotation, {
                writer.accessor(Data::Rotations(&rotations))
            }));
        }
        let translations: Vec<[f32; 3]> =
            poses.iter().map(|p| p[index::HIPS].0.to_array()).collect();
        outputs.push((
            index::HIPS,
            json::animation::Property::Translation,
            writer.accessor(Data::Translations(&translations)),
        ));
        clips.push((clip, input, outputs));
    }
    let (mut root, bin) = writer.finish();

    let gltf_mesh = vertices.push_mesh(&mut root, "character", 0.0, 0.7);

    // The bones, in skin order, each under its parent.
    let mut nodes = Vec::new();
    for (bone, (translation, rotation)) in BONES.iter().zip(rest_locals()) {
        nodes.push(root.push(json::Node {
            name: Some(bone.name.into()),
            translation: Some(translation.to_array()),
            rotation: Some(json::scene::UnitQuaternion(rotation.normalize().to_array())),
            ..Default::default()
        }));
    }
    for (i, bone) in BONES.iter().enumerate() {
        if let Some(parent) = bone.parent {
            root.nodes[nodes[parent].value()]
                .children
                .get_or_insert_with(Vec::new)
                .push(nodes[i]);
        }
    }
    let skin = root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(inverse_binds),
        joints: nodes.clone(),
        name: Some("character_skin".into()),
        skeleton: Some(nodes[index::HIPS]),
    });
    let mesh_node = root.push(json::Node {
        name: Some(MESH_NAME.into()),
        mesh: Some(gltf_mesh),
        skin: Some(skin),
        ..Default::default()
    });

    for (clip, input, outputs) in clips {
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for (bone, property, output) in outputs {
            channels.push(json::animation::Channel {
                sampler: json::Index::new(samplers.len() as u32),
                target: json::animation::Target {
                    node: nodes[bone],
                    path: Valid(property),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            });
            samplers.push(json::animation::Sampler {
                input,
                interpolation: Valid(json::animation::Interpolation::Linear),
                output,
                extensions: None,
                extras: Default::default(),
            });
        }
        root.push(json::Animation {
            name: Some(clip.name().into()),
            channels,
            samplers,
            extensions: None,
            extras: Default::default(),
        });
    }

    // The skinned mesh is a root node, as the spec recommends; the skeleton is the other root.
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("character".into()),
        nodes: vec![mesh_node, nodes[index::HIPS]],
    });
    root.scene = Some(scene);
    (root, bin)
}

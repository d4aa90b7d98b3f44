//! The humanoid's glTF document: the mesh and its skin, the bones, the clips.

use glb_writer::{Data, Writer};
use jacobian_ik::glam::{Quat, Vec3};
use json::validation::Checked::Valid;

use crate::{BONES, CharacterMesh, Clip, MESH_NAME, Variant, index, json};

impl Variant {
    /// This copy's glTF document and its binary chunk, before they are packed.
    #[must_use]
    pub fn document(&self) -> (json::Root, Vec<u8>) {
        let mesh = CharacterMesh::build();
        let mut writer = Writer::new("bevy_jacobian_ik character_model");
        let vertices = writer.skinned_vertices(mesh.0.vertices());
        let inverse_binds = writer.inverse_binds(&self.bind_matrices());

        // The clips: one time accessor each, a rotation channel per bone and the hips' translation.
        let mut clips = Vec::new();
        for clip in Clip::ALL {
            let times = clip.key_times();
            let input = writer.accessor(Data::Scalars(&times));
            let poses: Vec<[(Vec3, Quat); 21]> =
                times.iter().map(|&t| self.local_pose(clip, t)).collect();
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
        for (i, (translation, rotation)) in self.rest_locals().into_iter().enumerate() {
            nodes.push(root.push(json::Node {
                name: Some(self.naming.name(i)),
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
        // The skeleton's root: the hips, or an armature node above them that scales them.
        let skeleton = if self.scale == 1.0 {
            nodes[index::HIPS]
        } else {
            root.push(json::Node {
                name: Some("armature".into()),
                scale: Some([self.scale; 3]),
                children: Some(vec![nodes[index::HIPS]]),
                ..Default::default()
            })
        };
        let skin = root.push(json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(inverse_binds),
            joints: nodes.clone(),
            name: Some("character_skin".into()),
            skeleton: Some(skeleton),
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
            nodes: vec![mesh_node, skeleton],
        });
        root.scene = Some(scene);
        (root, bin)
    }
}

//! The skinned model of the assignment's 4-DOF arm, written as glTF 2.0 binary (`.glb`).
//!
//! The skeleton: `base` (yaw about +Y) at the top of a pedestal, `shoulder` (pitch about +Z) on
//! the same pivot, `elbow` and `wrist` (pitch about +Z) along +X at the bone lengths
//! [`LENGTHS`], a `tip` node at the end of the last bone (the IK effector; not a skin joint), and
//! a helper bone at each of the three pitch pivots that carries its ball ([`KNUCKLE_NAMES`]).
//! Every vertex carries predefined weights (`JOINTS_0` / `WEIGHTS_0`) that hand over smoothly
//! from one bone to the next across each joint.
//!
//! `cargo run -p arm_model --bin generate_arm` rewrites `assets/arm.glb`; a test checks that the
//! committed file is exactly what [`arm_glb`] produces.

mod geometry;

use glb_writer::Writer;
/// The glTF JSON types the document is made of, and the GLB packing.
pub use glb_writer::{json, to_glb};
use jacobian_ik::glam::{Mat4, Vec3};

pub use geometry::{ArmMesh, BLEND};

/// Bone lengths `l0, l1, l2`: shoulder→elbow, elbow→wrist, wrist→tip.
pub const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];
/// Height of the base and shoulder pivots above the model's origin (the top of the pedestal).
pub const BASE_HEIGHT: f32 = 0.35;
/// The arm's joints, the first four of the skin's; the names of their glTF nodes.
pub const JOINT_NAMES: [&str; 4] = ["base", "shoulder", "elbow", "wrist"];
/// Helper bones, the skin's last three joints: one child of the shoulder, the elbow and the
/// wrist each, at the joint's pivot, carrying that joint's ball. They turn with their joint but
/// are not the bone, so a tool that stretches a bone's skin along its length (as the demo's
/// length sliders do) leaves the balls round.
pub const KNUCKLE_NAMES: [&str; 3] = ["shoulder_knuckle", "elbow_knuckle", "wrist_knuckle"];
/// Every skin joint's node name, in skin order: [`JOINT_NAMES`], [`KNUCKLE_NAMES`], and the
/// tip (which carries the grey tip ball, so that it stays round too).
pub const SKIN_JOINT_NAMES: [&str; 8] = [
    "base",
    "shoulder",
    "elbow",
    "wrist",
    "shoulder_knuckle",
    "elbow_knuckle",
    "wrist_knuckle",
    TIP_NAME,
];
/// For each skin joint, the frame it has: an index into the arm's joints ([`JOINT_NAMES`]),
/// the parent's for a knuckle (which sits at its parent's pivot), or 4 for the tip (the last
/// joint's rotation at the end of the last bone).
pub const SKIN_JOINT_FRAMES: [usize; 8] = [0, 1, 2, 3, 1, 2, 3, 4];
/// Each joint's rotation axis, in its node's frame.
pub const JOINT_AXES: [Vec3; 4] = [Vec3::Y, Vec3::Z, Vec3::Z, Vec3::Z];
/// The node at the tip of the last bone.
pub const TIP_NAME: &str = "tip";
/// The node that holds the skinned mesh.
pub const MESH_NAME: &str = "arm_mesh";

/// Each joint node's translation relative to its parent node, in skin order.
#[must_use]
pub fn joint_translations() -> [Vec3; 4] {
    let [l0, l1, _] = LENGTHS;
    [
        Vec3::new(0.0, BASE_HEIGHT, 0.0),
        Vec3::ZERO,
        Vec3::new(l0, 0.0, 0.0),
        Vec3::new(l1, 0.0, 0.0),
    ]
}

/// Each skin joint's world matrix at the bind (rest) pose, in skin order
/// ([`SKIN_JOINT_NAMES`]): the `Aⱼ` of `Pᵢ' = Σⱼ wᵢⱼ Aⱼ' Aⱼ⁻¹ Pᵢ`.
#[must_use]
pub fn bind_matrices() -> [Mat4; 8] {
    let mut world = Mat4::IDENTITY;
    let [base, shoulder, elbow, wrist] = joint_translations();
    let tip = Vec3::new(LENGTHS[2], 0.0, 0.0);
    let frames = [base, shoulder, elbow, wrist, tip].map(|t| {
        world *= Mat4::from_translation(t);
        world
    });
    SKIN_JOINT_FRAMES.map(|k| frames[k])
}

/// The arm as a `.glb` file. Deterministic: the same bytes on every run and machine.
#[must_use]
pub fn arm_glb() -> Vec<u8> {
    let (root, bin) = arm_document();
    to_glb(&root, bin)
}

/// The glTF document and its binary chunk, before they are packed: tests edit it to make broken
/// variants (no skin, other names).
#[must_use]
pub fn arm_document() -> (json::Root, Vec<u8>) {
    let mesh = ArmMesh::build();
    let mut writer = Writer::new("bevy_jacobian_ik arm_model");
    let vertices = writer.skinned_vertices(mesh.0.vertices());
    let inverse_bind_accessor = writer.inverse_binds(&bind_matrices());
    let (mut root, bin) = writer.finish();

    let gltf_mesh = vertices.push_mesh(&mut root, "arm", 0.2, 0.55);

    // Nodes: the skeleton chain, then the mesh.
    let node = |name: &str, translation: Vec3| json::Node {
        name: Some(name.into()),
        translation: (translation != Vec3::ZERO).then(|| translation.to_array()),
        ..Default::default()
    };
    let mut chain: Vec<json::Index<json::Node>> = Vec::new();
    for (name, translation) in JOINT_NAMES.iter().zip(joint_translations()) {
        chain.push(root.push(node(name, translation)));
    }
    let tip = root.push(node(TIP_NAME, Vec3::new(LENGTHS[2], 0.0, 0.0)));
    chain.push(tip);
    for pair in chain.windows(2) {
        root.nodes[pair[0].value()].children = Some(vec![pair[1]]);
    }
    let mut skin_joints = chain[..4].to_vec();
    for (name, &frame) in KNUCKLE_NAMES.iter().zip(&SKIN_JOINT_FRAMES[4..7]) {
        let knuckle = root.push(node(name, Vec3::ZERO));
        root.nodes[chain[frame].value()]
            .children
            .get_or_insert_with(Vec::new)
            .push(knuckle);
        skin_joints.push(knuckle);
    }
    skin_joints.push(tip);
    let skin = root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(inverse_bind_accessor),
        joints: skin_joints,
        name: Some("arm_skin".into()),
        skeleton: Some(chain[0]),
    });
    let mesh_node = root.push(json::Node {
        name: Some(MESH_NAME.into()),
        mesh: Some(gltf_mesh),
        skin: Some(skin),
        ..Default::default()
    });
    // The skinned mesh is a root node, as the spec recommends (parent transforms do not apply
    // to skinned meshes); the skeleton is the other root.
    let scene = root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("arm".into()),
        nodes: vec![mesh_node, chain[0]],
    });
    root.scene = Some(scene);
    (root, bin)
}

//! The arm model: the committed asset is its generator's output, its weights are sound, Bevy's
//! skinning of it equals the CPU formula, and bad model files are reported, not fatal.

use bevy::mesh::skinning::SkinnedMeshInverseBindposes;
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::skinning::{WeightError, skin_vertices, skinning_matrices};
use bevy_jacobian_ik::jacobian_ik::{Chain, Frame};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::skinned_mesh_from_weights;

use crate::common::random_angles;
use crate::model::{arm_rig, assets_dir, loaded_skin, model_app, read_file_mesh, spawn_model};

fn committed_asset() -> Vec<u8> {
    std::fs::read(assets_dir().join("arm.glb")).expect("assets/arm.glb is committed")
}

#[test]
fn the_committed_asset_is_what_the_generator_writes() {
    assert!(
        arm_model::arm_glb() == committed_asset(),
        "assets/arm.glb is stale: run `cargo run -p arm_model --bin generate_arm`"
    );
}

/// The arm's skeleton as the solver core builds it, at the model's base.
fn core_arm() -> Chain {
    Chain::arm(arm_model::LENGTHS).with_root(Frame::from_translation(Vec3::new(
        0.0,
        arm_model::BASE_HEIGHT,
        0.0,
    )))
}

/// Each skin joint's world matrix from the core's forward kinematics: a knuckle has the frame
/// of the joint it sits on, the tip the last joint's rotation at the effector.
fn skin_matrices(chain: &Chain) -> Vec<Mat4> {
    let mut frames = vec![Frame::IDENTITY; chain.len()];
    let tip = chain.joint_frames(&mut frames);
    frames.push(Frame {
        rotation: frames[chain.len() - 1].rotation,
        translation: tip,
    });
    arm_model::SKIN_JOINT_FRAMES
        .iter()
        .map(|&k| Mat4::from_rotation_translation(frames[k].rotation, frames[k].translation))
        .collect()
}

#[test]
fn the_asset_has_a_sound_skin() {
    let file = read_file_mesh(&committed_asset());
    assert_eq!(file.joint_names, arm_model::SKIN_JOINT_NAMES);
    assert!(file.positions.len() > 1_000, "a real mesh, not a box");
    // Inverse bind matrices are the inverse rest frames of the chain.
    assert_eq!(file.inverse_binds.len(), file.joint_names.len());
    for (k, (stored, rest)) in file
        .inverse_binds
        .iter()
        .zip(skin_matrices(&core_arm()))
        .enumerate()
    {
        assert!(
            stored.abs_diff_eq(rest.inverse(), 1e-6),
            "joint {k}: inverse bind matrix {stored} is not the inverse rest pose"
        );
    }
    let mut blended = [0usize; 7];
    for (v, influence) in file.influences.iter().enumerate() {
        let sum: f32 = influence.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "vertex {v}: weights sum to {sum}");
        assert!(
            influence.weights.iter().any(|&w| w > 0.0),
            "vertex {v} has no influence"
        );
        assert!(influence.weights.iter().all(|&w| (0.0..=1.0).contains(&w)));
        assert!(
            influence
                .joints
                .iter()
                .all(|&j| usize::from(j) < arm_model::SKIN_JOINT_NAMES.len()),
            "vertex {v}: joint out of range"
        );
        // A vertex that really blends two bones counts for the bone it leans toward.
        if influence.weights[0] < 0.9 && influence.weights[1] > 0.1 {
            blended[usize::from(influence.joints[0])] += 1;
        }
    }
    assert!(
        blended[1] + blended[2] > 50 && blended[2] + blended[3] > 50,
        "weights must hand over smoothly across the elbow and the wrist: {blended:?}"
    );
}

#[test]
fn bevy_skinning_of_the_model_equals_the_cpu_formula() {
    let mut app = model_app(&assets_dir(), None);
    let (root, status) = spawn_model(&mut app, "arm.glb", arm_rig());
    let IkRigStatus::Bound { joints, effector } = status else {
        panic!("the arm did not bind: {status:?}");
    };
    assert_eq!(joints.len(), 4);
    assert!(app.world().get::<IkEffector>(effector).is_some());

    // Bevy's view of the model: the skinned mesh, its inverse bind poses, its weights.
    let world = app.world_mut();
    let (skin, mesh) = loaded_skin(world);
    assert_eq!(
        skin.joints[..4],
        joints,
        "the skin's first joints are the rig's joints"
    );
    // The knuckles' helper bones: named children of the joints they sit on; then the tip.
    assert_eq!(skin.joints.len(), arm_model::SKIN_JOINT_NAMES.len());
    assert_eq!(skin.joints[7], effector);
    for (k, &knuckle) in skin.joints[4..7].iter().enumerate() {
        assert_eq!(
            world.get::<Name>(knuckle).map(Name::as_str),
            Some(arm_model::KNUCKLE_NAMES[k])
        );
        assert_eq!(
            world.get::<ChildOf>(knuckle).map(ChildOf::parent),
            Some(joints[arm_model::SKIN_JOINT_FRAMES[4 + k]])
        );
    }
    let inverse_bindposes: Vec<Mat4> = world
        .resource::<Assets<SkinnedMeshInverseBindposes>>()
        .get(&skin.inverse_bindposes)
        .expect("loaded")
        .to_vec();
    let Some(VertexAttributeValues::Float32x3(rest)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions")
    };
    let Some(VertexAttributeValues::Uint16x4(indices)) =
        mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX)
    else {
        panic!("joint indices")
    };
    let Some(VertexAttributeValues::Float32x4(weights)) =
        mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT)
    else {
        panic!("joint weights")
    };

    // The CPU side: the file read with the `gltf` crate and the core's forward kinematics.
    let file = read_file_mesh(&committed_asset());
    let rest_frames = skin_matrices(&core_arm());
    let rest_inverse: Vec<Mat4> = rest_frames.iter().map(Mat4::inverse).collect();

    let mut seed = 40u64;
    let mut worst = 0.0f32;
    for pose in 0..25 {
        let angles = random_angles(&mut seed);
        for (&joint, &angle) in joints.iter().zip(&angles) {
            app.world_mut().get_mut::<Joint>(joint).unwrap().angle = angle;
        }
        app.update();
        let world = app.world();
        // Bevy's joint matrices, exactly as its skinning shader builds them.
        let bevy_matrices: Vec<Mat4> = skin
            .joints
            .iter()
            .zip(&inverse_bindposes)
            .map(|(&j, ib)| world.get::<GlobalTransform>(j).unwrap().to_matrix() * *ib)
            .collect();
        let mut chain = core_arm();
        chain.set_angles(&angles);
        let mut cpu_matrices = vec![Mat4::ZERO; rest_inverse.len()];
        skinning_matrices(&skin_matrices(&chain), &rest_inverse, &mut cpu_matrices);
        let mut cpu = vec![Vec3::ZERO; file.positions.len()];
        skin_vertices(&file.positions, &file.influences, &cpu_matrices, &mut cpu);
        for v in 0..rest.len() {
            let p = Vec3::from_array(rest[v]);
            let mut bevy = Vec3::ZERO;
            for k in 0..4 {
                bevy +=
                    weights[v][k] * bevy_matrices[usize::from(indices[v][k])].transform_point3(p);
            }
            let error = bevy.distance(cpu[v]);
            worst = worst.max(error);
            assert!(
                error < 1e-5,
                "pose {pose} {angles:?}, vertex {v}: Bevy {bevy} vs CPU {} ({error:e})",
                cpu[v]
            );
        }
    }
    println!("Bevy skinning vs CPU formula over 25 poses: worst vertex error {worst:e}");
    assert!(app.world().get_entity(root).is_ok());
}

#[test]
fn stretched_bones_leave_the_knuckles_round() {
    // The demo lengthens a bone by stretching its skin joint along the bone (+X); the balls
    // hang on helper bones (and the tip) that are not stretched, so every ball vertex keeps its
    // distance from its centre while the bones around it are 1.5 times as long.
    let file = read_file_mesh(&committed_asset());
    let mut chain = core_arm();
    chain.set_angles(&[0.4, 0.9, -1.1, 0.7]);
    let posed = skin_matrices(&chain);
    let stretched: Vec<Mat4> = posed
        .iter()
        .enumerate()
        .map(|(j, &m)| {
            if (1..4).contains(&j) {
                m * Mat4::from_scale(Vec3::new(1.5, 1.0, 1.0))
            } else {
                m
            }
        })
        .collect();
    let rest = skin_matrices(&core_arm());
    let rest_inverse: Vec<Mat4> = rest.iter().map(Mat4::inverse).collect();
    let mut matrices = vec![Mat4::ZERO; rest.len()];
    skinning_matrices(&stretched, &rest_inverse, &mut matrices);
    let mut skinned = vec![Vec3::ZERO; file.positions.len()];
    skin_vertices(&file.positions, &file.influences, &matrices, &mut skinned);
    let mut on_ball = [0usize; 4];
    for (v, influence) in file.influences.iter().enumerate() {
        let j = usize::from(influence.joints[0]);
        if j < 4 || influence.weights[0] < 1.0 {
            continue;
        }
        on_ball[j - 4] += 1;
        let pivot = |m: &Mat4| m.w_axis.truncate();
        let before = file.positions[v].distance(pivot(&rest[j]));
        let after = skinned[v].distance(pivot(&posed[j]));
        assert!(
            (before - after).abs() < 1e-5,
            "vertex {v} on {}: {before} from the pivot at rest, {after} stretched",
            arm_model::SKIN_JOINT_NAMES[j]
        );
    }
    assert!(
        on_ball.iter().all(|&n| n > 100),
        "every knuckle and the tip is a ball on its own bone: {on_ball:?}"
    );
}

#[test]
fn ik_moves_the_bound_model() {
    let mut app = model_app(&assets_dir(), None);
    let (_, status) = spawn_model(&mut app, "arm.glb", arm_rig());
    let effector = status.effector().expect("bound");
    let target = Vec3::new(0.8, 1.6, 0.6);
    app.world_mut()
        .spawn((Transform::from_translation(target), IkTarget::new(effector)));
    for _ in 0..10 {
        app.update();
    }
    let world = app.world();
    let report = world.get::<IkReport>(effector).unwrap();
    assert!(report.converged(), "{report:?}");
    let tip = world
        .get::<GlobalTransform>(effector)
        .unwrap()
        .translation();
    assert!(
        tip.distance(target) < 2e-3,
        "the model's tip is at {tip}, not {target}"
    );
}

/// A scratch asset folder holding the arm and a few broken files.
fn scratch_assets() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("bevy_jacobian_ik_models_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm.glb"), committed_asset()).unwrap();
    std::fs::write(dir.join("garbage.glb"), b"this is not a glTF file at all").unwrap();
    // The arm without its skin: same nodes, nothing to deform.
    let (mut root, bin) = arm_model::arm_document();
    root.skins.clear();
    for node in &mut root.nodes {
        node.skin = None;
    }
    std::fs::write(dir.join("unskinned.glb"), arm_model::to_glb(&root, bin)).unwrap();
    dir
}

#[test]
fn bad_model_files_are_reported_and_the_app_keeps_running() {
    let dir = scratch_assets();
    let mut app = model_app(&dir, None);
    type Case = (&'static str, IkRig, fn(&RigError) -> bool);
    let cases: [Case; 6] = [
        ("missing.glb", arm_rig(), |e| {
            matches!(e, RigError::LoadFailed(_))
        }),
        ("garbage.glb", arm_rig(), |e| {
            matches!(e, RigError::LoadFailed(_))
        }),
        ("unskinned.glb", arm_rig(), |e| *e == RigError::NoSkin),
        (
            "arm.glb",
            {
                let mut rig = arm_rig();
                rig.joints[2].name = "forearm".into();
                rig
            },
            |e| {
                // The nearest names the model has come with it, and all of them are its bones.
                matches!(e, RigError::MissingBone { name, closest }
                    if name == "forearm" && !closest.is_empty() && closest.len() <= 3
                        && closest.iter().all(|c| arm_model::JOINT_NAMES.contains(&c.as_str())
                            || c == arm_model::TIP_NAME || c.starts_with("arm"))
                        && closest.iter().all(|c| e.to_string().contains(&format!("{c:?}"))))
            },
        ),
        (
            "arm.glb",
            {
                let mut rig = arm_rig();
                rig.joints[1].axis = Vec3::NAN;
                rig.joints[3] = rig.joints[3].clone().with_limits(1.0, -1.0);
                rig
            },
            |e| matches!(e, RigError::InvalidJoint { name, .. } if name == "shoulder"),
        ),
        ("arm.glb", IkRig::new([], "tip"), |e| {
            *e == RigError::NoJoints
        }),
    ];
    for (file, rig, expected) in cases {
        let (_, status) = spawn_model(&mut app, file, rig);
        let IkRigStatus::Failed(error) = &status else {
            panic!("{file}: expected a failure, got {status:?}");
        };
        assert!(expected(error), "{file}: unexpected error {error}");
        // One readable message: no backtrace, whatever RUST_BACKTRACE says.
        let message = error.to_string();
        assert!(!message.is_empty());
        assert!(!message.to_lowercase().contains("backtrace"), "{message}");
    }
    // A bone listed twice is said so (not that it is "not below" itself).
    let mut rig = arm_rig();
    rig.joints[2] = rig.joints[1].clone();
    let (_, status) = spawn_model(&mut app, "arm.glb", rig);
    assert_eq!(
        status,
        IkRigStatus::Failed(RigError::RepeatedBone("shoulder".into()))
    );
    // Out of order bones are caught too.
    let mut rig = arm_rig();
    rig.joints.swap(1, 2);
    let (_, status) = spawn_model(&mut app, "arm.glb", rig);
    assert!(
        matches!(status, IkRigStatus::Failed(RigError::NotAChain { .. })),
        "{status:?}"
    );
    // And a good model still binds in the same app afterwards.
    let (_, status) = spawn_model(&mut app, "arm.glb", arm_rig());
    assert!(matches!(status, IkRigStatus::Bound { .. }), "{status:?}");
    for _ in 0..5 {
        app.update();
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn weight_lists_become_gpu_skinning_attributes() {
    let mesh = Mesh::from(Cuboid::default());
    let n = mesh.count_vertices();
    // Vertex i leans on joint i % 3, with weights that do not sum to one for some.
    let weights: Vec<Vec<(u16, f32)>> = (0..n)
        .map(|i| {
            let j = (i % 3) as u16;
            if i % 2 == 0 {
                vec![(j, 0.75), ((j + 1) % 3, 0.25)]
            } else {
                vec![(j, 2.0), ((j + 1) % 3, 1.0), ((j + 2) % 3, 1.0)]
            }
        })
        .collect();
    let (mesh, summary) = skinned_mesh_from_weights(mesh, &weights, 3).expect("valid weights");
    assert_eq!(summary.renormalized, n / 2, "the odd vertices summed to 4");
    let Some(VertexAttributeValues::Float32x4(values)) =
        mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT)
    else {
        panic!("weights attribute")
    };
    let Some(VertexAttributeValues::Uint16x4(joints)) = mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX)
    else {
        panic!("joint attribute")
    };
    for (i, (w, j)) in values.iter().zip(joints).enumerate() {
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6, "vertex {i}");
        assert_eq!(
            j[0],
            (i % 3) as u16,
            "vertex {i}: the largest influence comes first"
        );
    }

    let bad = |weights: Vec<Vec<(u16, f32)>>, joints| {
        skinned_mesh_from_weights(Mesh::from(Cuboid::default()), &weights, joints).err()
    };
    let ok: Vec<(u16, f32)> = vec![(0, 1.0)];
    assert_eq!(
        bad(vec![ok.clone(); n - 1], 1),
        Some(WeightError::CountMismatch {
            lists: n - 1,
            vertices: n
        })
    );
    let mut lists = vec![ok.clone(); n];
    lists[3] = vec![(0, f32::NAN)];
    assert!(matches!(
        bad(lists, 1),
        Some(WeightError::InvalidWeight { vertex: 3, .. })
    ));
    let mut lists = vec![ok.clone(); n];
    lists[5] = vec![(0, 0.0)];
    assert_eq!(bad(lists, 1), Some(WeightError::NoInfluence { vertex: 5 }));
    let mut lists = vec![ok.clone(); n];
    lists[1] = vec![(7, 1.0)];
    assert!(matches!(
        bad(lists, 2),
        Some(WeightError::JointOutOfRange { joint: 7, .. })
    ));
    assert_eq!(bad(vec![ok; n], 300), Some(WeightError::TooManyJoints(300)));
}

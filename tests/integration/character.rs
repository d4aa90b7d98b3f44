//! The humanoid model: the committed asset is its generator's output; the file keeps the glTF
//! rules the Khronos validator checks for what it uses (read back with the `gltf` crate, not with
//! the generator's types); its weights are smooth and sound; and Bevy's glTF loader and animation
//! player pose its bones as the file's keys say.

use std::collections::HashSet;

use bevy::animation::{AnimationClip, AnimationPlayer, graph::AnimationGraph};
use bevy::gltf::Gltf;
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use bevy_jacobian_ik::jacobian_ik::skinning::{skin_vertices, skinning_matrices};
use bevy_jacobian_ik::prelude::*;
use character_model::{BONES, Clip, bind_matrices, character_glb, rest_locals};

use crate::common::bits;
use crate::model::{assets_dir, model_app, read_file_mesh};

fn committed_asset() -> Vec<u8> {
    std::fs::read(assets_dir().join("character.glb")).expect("assets/character.glb is committed")
}

#[test]
fn the_committed_character_is_what_the_generator_writes() {
    assert!(
        character_glb() == committed_asset(),
        "assets/character.glb is stale: run `cargo run -p character_model --bin generate_character`"
    );
}

/// Every bone's model-space matrix from the file's local transforms.
fn world_matrices(locals: &[(Vec3, Quat)]) -> Vec<Mat4> {
    let mut world: Vec<Mat4> = Vec::with_capacity(locals.len());
    for (i, (t, r)) in locals.iter().enumerate() {
        let local = Mat4::from_rotation_translation(*r, *t);
        world.push(match BONES[i].parent {
            Some(p) => world[p] * local,
            None => local,
        });
    }
    world
}

#[test]
fn the_character_file_keeps_the_gltf_rules_it_relies_on() {
    let bytes = committed_asset();
    let gltf = gltf::Gltf::from_slice(&bytes).expect("valid glTF 2.0");
    let blob = gltf.blob.as_deref().expect("a binary chunk");
    let names: Vec<&str> = gltf.nodes().filter_map(|n| n.name()).collect();
    let unique: HashSet<&str> = names.iter().copied().collect();
    assert_eq!(unique.len(), names.len(), "node names are unique");
    for required in [
        "hips",
        "spine",
        "chest",
        "neck",
        "head",
        "shoulder.L",
        "upper_arm.L",
        "lower_arm.L",
        "hand.L",
        "shoulder.R",
        "upper_arm.R",
        "lower_arm.R",
        "hand.R",
        "upper_leg.L",
        "lower_leg.L",
        "foot.L",
        "upper_leg.R",
        "lower_leg.R",
        "foot.R",
    ] {
        assert!(unique.contains(required), "no bone named {required}");
    }

    // The skin: one inverse bind per joint, each the inverse of the joint's rest matrix as the
    // node hierarchy gives it.
    let mesh = read_file_mesh(&bytes);
    let skin = gltf.skins().next().expect("a skin");
    let joints: Vec<gltf::Node> = skin.joints().collect();
    assert_eq!(mesh.inverse_binds.len(), joints.len());
    let locals: Vec<(Vec3, Quat)> = joints
        .iter()
        .map(|n| {
            let (t, r, s) = n.transform().decomposed();
            assert_eq!(s, [1.0; 3], "{:?} is not scaled", n.name());
            assert!((Quat::from_array(r).length() - 1.0).abs() < 1e-6);
            (Vec3::from_array(t), Quat::from_array(r))
        })
        .collect();
    for (i, (bind, inverse)) in world_matrices(&locals)
        .iter()
        .zip(&mesh.inverse_binds)
        .enumerate()
    {
        let product = *bind * *inverse;
        assert!(
            product.abs_diff_eq(Mat4::IDENTITY, 1e-5),
            "joint {i}: bind × inverse bind = {product}"
        );
    }
    // The skinned mesh's node is a root without a transform (the spec's recommendation).
    let mesh_node = gltf
        .nodes()
        .find(|n| n.skin().is_some())
        .expect("a skinned node");
    assert!(
        gltf.scenes()
            .next()
            .unwrap()
            .nodes()
            .any(|n| n.index() == mesh_node.index())
    );
    assert_eq!(
        mesh_node.transform().decomposed(),
        ([0.0; 3], [0.0, 0.0, 0.0, 1.0], [1.0; 3])
    );

    // Vertices: weights non-negative and summing to one, joints within the skin, normals unit,
    // triangles facing out (their normal along the vertices').
    let primitive = gltf.meshes().next().unwrap().primitives().next().unwrap();
    let reader = primitive.reader(|_| Some(blob));
    let normals: Vec<Vec3> = reader
        .read_normals()
        .unwrap()
        .map(Vec3::from_array)
        .collect();
    for (v, i) in mesh.influences.iter().enumerate() {
        let sum: f32 = i.weights.iter().sum();
        assert!(
            (sum - 1.0).abs() < 1e-6 && i.weights.iter().all(|&w| w >= 0.0),
            "vertex {v}"
        );
        for (j, w) in i.joints.iter().zip(i.weights) {
            assert!(w == 0.0 || usize::from(*j) < joints.len(), "vertex {v}");
        }
        assert!((normals[v].length() - 1.0).abs() < 1e-5, "vertex {v}");
    }
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    let (mut inward, mut degenerate) = (0, 0);
    for tri in indices.chunks(3) {
        let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[tri[k] as usize]);
        let face = (b - a).cross(c - a);
        let along: Vec3 = tri.iter().map(|&k| normals[k as usize]).sum();
        if face.length() < 1e-9 {
            degenerate += 1;
        } else if face.dot(along) < 0.0 {
            inward += 1;
        }
    }
    assert_eq!(inward, 0, "{inward} triangles face inward");
    assert_eq!(degenerate, 0, "{degenerate} triangles have no area");

    // The clips: key times increasing (with min and max, as the validator demands), every
    // rotation key a unit quaternion, one output per input key.
    let clips: Vec<&str> = gltf.animations().filter_map(|a| a.name()).collect();
    assert_eq!(clips, ["idle", "walk"]);
    for animation in gltf.animations() {
        for channel in animation.channels() {
            let sampler = channel.sampler();
            let input = sampler.input();
            assert!(input.min().is_some() && input.max().is_some());
            let reader = channel.reader(|_| Some(blob));
            let times: Vec<f32> = reader.read_inputs().unwrap().collect();
            assert!(times.windows(2).all(|w| w[0] < w[1]), "key times increase");
            match reader.read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Rotations(r) => {
                    let keys: Vec<[f32; 4]> = r.into_f32().collect();
                    assert_eq!(keys.len(), times.len());
                    for q in keys {
                        assert!((Quat::from_array(q).length() - 1.0).abs() < 1e-6);
                    }
                }
                gltf::animation::util::ReadOutputs::Translations(t) => {
                    assert_eq!(t.count(), times.len());
                }
                _ => panic!("only rotations and translations are animated"),
            }
        }
    }
}

#[test]
fn the_skin_is_smooth_and_at_rest_it_is_the_identity() {
    let mesh = read_file_mesh(&committed_asset());
    let skin = |pose: &[Mat4]| -> Vec<Vec3> {
        let mut matrices = vec![Mat4::IDENTITY; pose.len()];
        skinning_matrices(pose, &mesh.inverse_binds, &mut matrices);
        let mut out = vec![Vec3::ZERO; mesh.positions.len()];
        skin_vertices(&mesh.positions, &mesh.influences, &matrices, &mut out);
        out
    };
    let skinned = skin(&world_matrices(&rest_locals()));
    for (v, (a, b)) in skinned.iter().zip(&mesh.positions).enumerate() {
        assert!(a.distance(*b) < 1e-5, "vertex {v} moves at rest");
    }
    // At a walking pose, nearby vertices stay near: no vertex tears off its neighbours (a
    // missing or wrong weight would throw it across the figure).
    let skinned = skin(&world_matrices(&Clip::Walk.local_pose(0.3)));
    let indices = {
        let bytes = committed_asset();
        let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
        let blob = gltf.blob.clone().unwrap();
        let primitive = gltf.meshes().next().unwrap().primitives().next().unwrap();
        let reader = primitive.reader(|_| Some(&blob));
        reader
            .read_indices()
            .unwrap()
            .into_u32()
            .collect::<Vec<u32>>()
    };
    let mut worst = 0.0f32;
    for tri in indices.chunks(3) {
        for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
            let (a, b) = (a as usize, b as usize);
            let rest = mesh.positions[a].distance(mesh.positions[b]);
            let posed = skinned[a].distance(skinned[b]);
            worst = worst.max(posed / rest.max(1e-4));
        }
    }
    assert!(worst < 3.0, "an edge stretched {worst}× at a walking pose");
    // And the bind matrices in the file are the generator's.
    for (file, ours) in mesh.inverse_binds.iter().zip(bind_matrices()) {
        assert!((*file * ours).abs_diff_eq(Mat4::IDENTITY, 1e-5));
    }
}

/// The file's keys for `clip`, interpolated at `t` as glTF's linear sampler does (spherical
/// for rotations): the oracle for what Bevy's player should draw.
fn sampled(clip: Clip, t: f32) -> Vec<(Vec3, Quat)> {
    let times = clip.key_times();
    let t = t.rem_euclid(clip.duration());
    let k = times
        .windows(2)
        .position(|w| t < w[1])
        .unwrap_or(times.len() - 2);
    let u = (t - times[k]) / (times[k + 1] - times[k]);
    let (a, b) = (clip.local_pose(times[k]), clip.local_pose(times[k + 1]));
    a.iter()
        .zip(&b)
        .map(|(a, b)| (a.0.lerp(b.0, u), a.1.slerp(b.1, u)))
        .collect()
}

/// Spawns the character's scene (with `rig`, if any) and updates until the file is loaded and
/// the scene has its animation player (and the rig is bound): the file's handle.
pub(crate) fn spawn_character(app: &mut App, rig: Option<IkRig>) -> Handle<Gltf> {
    let bound = |world: &World, root: Entity| {
        (world.get::<IkRigStatus>(root)).is_none_or(|s| !matches!(s, IkRigStatus::Waiting))
    };
    match rig {
        Some(rig) => spawn_scene(app, rig, bound).0,
        None => spawn_scene(app, (), bound).0,
    }
}

/// Spawns the character's scene with `extra` on its root and updates until the file is loaded,
/// the scene has its animation player and `ready` says so of the root: the file's handle and
/// the root.
pub(crate) fn spawn_scene(
    app: &mut App,
    extra: impl Bundle,
    ready: impl Fn(&World, Entity) -> bool,
) -> (Handle<Gltf>, Entity) {
    // The scene is taken from the loaded file rather than requested by its label: two requests
    // for parts of one glTF can deliver the scene twice, and a second delivery more than a few
    // frames after the first respawns it, with a new AnimationPlayer (Bevy's scene debounce,
    // bevyengine/bevy#12756; seen under load as a player with nothing playing).
    let handle: Handle<Gltf> = app.world().resource::<AssetServer>().load("character.glb");
    let mut extra = Some(extra);
    let mut root = None;
    for _ in 0..3_000 {
        app.update();
        let world = app.world_mut();
        let Some(scene) =
            (world.resource::<Assets<Gltf>>().get(&handle)).map(|g| g.scenes[0].clone())
        else {
            std::thread::sleep(std::time::Duration::from_millis(2));
            continue;
        };
        let root = *root.get_or_insert_with(|| {
            let extra = extra.take().expect("spawned once");
            world.spawn((WorldAssetRoot(scene), extra)).id()
        });
        let players = world.query::<&AnimationPlayer>().iter(world).count();
        if players == 1 && ready(world, root) {
            return (handle, root);
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    panic!("the character neither loaded nor spawned a player");
}

/// The effector of the one rig in `app`, which must be bound.
fn bound_effector(app: &mut App) -> Entity {
    let world = app.world_mut();
    world
        .query::<&IkRigStatus>()
        .single(world)
        .unwrap()
        .effector()
        .expect("bound")
}

/// Plays `clip` on a loop on the character's player, from its start.
pub(crate) fn play(app: &mut App, handle: &Handle<Gltf>, clip: Clip) {
    let world = app.world_mut();
    let gltf = world.resource::<Assets<Gltf>>().get(handle).unwrap();
    let animation: Handle<AnimationClip> = gltf.named_animations[clip.name()].clone();
    let (graph, node) = AnimationGraph::from_clip(animation);
    let graph = world.resource_mut::<Assets<AnimationGraph>>().add(graph);
    let (entity, mut player) = world
        .query::<(Entity, &mut AnimationPlayer)>()
        .single_mut(world)
        .unwrap();
    player.stop_all();
    player.play(node).repeat();
    world.entity_mut(entity).insert(AnimationGraphHandle(graph));
}

#[test]
fn bevy_plays_the_clips_as_the_file_says() {
    let mut app = model_app(&assets_dir(), None);
    let handle = spawn_character(&mut app, None);
    for clip in Clip::ALL {
        play(&mut app, &handle, clip);
        // Half a second of frames (1/64 s each), then compare every bone with the keys.
        for _ in 0..32 {
            app.update();
        }
        let world = app.world_mut();
        let seconds = {
            let mut players = world.query::<(Entity, &AnimationPlayer)>();
            let (e, player) = players.single(world).unwrap();
            match player.playing_animations().next() {
                Some(p) => p.1.seek_time(),
                None => panic!("DIAG player {e} has nothing playing; clip {clip:?}"),
            }
        };
        let expected = sampled(clip, seconds);
        let mut bones = world.query::<(&Name, &Transform)>();
        let mut checked = 0;
        for (name, transform) in bones.iter(world) {
            let Some(i) = BONES.iter().position(|b| b.name == name.as_str()) else {
                continue;
            };
            let (t, r) = expected[i];
            assert!(
                transform.translation.distance(t) < 1e-4,
                "{clip:?} at {seconds} s: {} at {} rather than {t}",
                name,
                transform.translation
            );
            assert!(
                transform.rotation.angle_between(r) < 2e-3,
                "{clip:?} at {seconds} s: {} turned {} from the keys",
                name,
                transform.rotation.angle_between(r)
            );
            checked += 1;
        }
        assert_eq!(checked, BONES.len());
    }
}

/// The character's bone entities by name.
fn bone_entities(app: &mut App) -> Vec<Entity> {
    let world = app.world_mut();
    let mut named = world.query::<(Entity, &Name)>();
    BONES
        .iter()
        .map(|b| {
            named
                .iter(world)
                .find(|(_, n)| n.as_str() == b.name)
                .map(|(e, _)| e)
                .expect("every bone spawned")
        })
        .collect()
}

#[test]
fn the_walking_characters_hand_meets_a_moving_target_every_frame() {
    // The left arm rigged as four model-space hinges (shoulder, upper arm, elbow, wrist), its
    // hand a point 0.17 m out along the hand bone, reaching a target circling in front of the
    // chest.
    let chain = ["shoulder.L", "upper_arm.L", "lower_arm.L", "hand.L"];
    let joints = [
        RigJoint::in_model_space(chain[0], Vec3::Y),
        RigJoint::in_model_space(chain[1], Vec3::Z),
        RigJoint::in_model_space(chain[2], Vec3::Y),
        RigJoint::in_model_space(chain[3], Vec3::Z),
    ];
    walk_and_reach(&chain, joints.to_vec(), Vec3::new(0.0, 0.17, 0.0), |a| {
        Vec3::new(0.42 + 0.08 * a.cos(), 1.22 + 0.08 * a.sin(), 0.42)
    });
}

#[test]
fn a_ball_shoulder_and_an_elbow_hinge_reach_over_the_walk() {
    // The upper arm as a ball joint (a cone of 2 rad round its rest direction, twist ±1.2) and
    // the elbow as a hinge about the model's vertical that bends the forearm forward: the
    // wrist reaches a target circling below and in front of the shoulder.
    let chain = ["upper_arm.L", "lower_arm.L"];
    let joints = [
        RigJoint::ball(chain[0])
            .with_swing(2.0)
            .with_limits(-1.2, 1.2),
        RigJoint::in_model_space(chain[1], Vec3::Y).with_limits(-2.6, 0.0),
    ];
    walk_and_reach(&chain, joints.to_vec(), Vec3::ZERO, |a| {
        Vec3::new(0.3 + 0.06 * a.cos(), 1.15 + 0.06 * a.sin(), 0.3)
    });
}

/// The walk clip on two copies of the character; on one, the left arm's `chain` rigged with
/// `joints` and layered over the animation, the effector `offset` out from the hand bone's
/// origin, reaching a target moving along `path` (of an angle). Every frame: the drawn hand
/// (after propagation) is within tolerance of the target from the fifth frame on, the report
/// says so, and every bone outside the chain is the animation's to the bit.
fn walk_and_reach(chain: &[&str], joints: Vec<RigJoint>, offset: Vec3, path: fn(f32) -> Vec3) {
    const TOLERANCE: f32 = 1e-3;
    let mut rig = IkRig::new(joints, "hand.L")
        .with_effector_offset(offset)
        .over_animation(1.0);
    rig.settings = rig
        .settings
        .with_tolerance(TOLERANCE)
        .with_max_iterations(100);
    let mut reference = model_app(&assets_dir(), None);
    let mut app = model_app(&assets_dir(), None);
    let plain = spawn_character(&mut reference, None);
    let ours = spawn_character(&mut app, Some(rig));
    let effector = bound_effector(&mut app);
    let path = |frame: u32| path(frame as f32 / 64.0 * 1.5);
    let target = app
        .world_mut()
        .spawn((
            Transform::from_translation(path(0)),
            IkTarget::new(effector),
        ))
        .id();
    play(&mut reference, &plain, Clip::Walk);
    play(&mut app, &ours, Clip::Walk);
    let (theirs, mine) = (bone_entities(&mut reference), bone_entities(&mut app));
    let in_chain: Vec<bool> = BONES.iter().map(|b| chain.contains(&b.name)).collect();
    let mut worst = 0.0f32;
    let mut unsolved = 0.0f32;
    for frame in 0..600 {
        app.world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .translation = path(frame);
        reference.update();
        app.update();
        for (i, (a, b)) in mine.iter().zip(&theirs).enumerate() {
            if in_chain[i] {
                continue;
            }
            assert_eq!(
                bits(app.world().get::<Transform>(*a).unwrap()),
                bits(reference.world().get::<Transform>(*b).unwrap()),
                "frame {frame}: {} differs from the animation",
                BONES[i].name
            );
        }
        let hand = app
            .world()
            .get::<GlobalTransform>(effector)
            .unwrap()
            .translation();
        let drawn = hand.distance(path(frame));
        let report = *app.world().get::<IkReport>(effector).unwrap();
        assert!(
            (report.error - drawn).abs() <= 1e-5,
            "frame {frame}: report {} vs drawn {drawn}",
            report.error
        );
        if frame >= 5 {
            assert!(report.converged(), "frame {frame}: {report:?}");
            worst = worst.max(drawn);
        }
        // Where the animation alone puts the same hand point.
        let plain_hand = reference
            .world()
            .get::<GlobalTransform>(theirs[character_model::index::HAND_L])
            .unwrap()
            .transform_point(offset);
        unsolved = unsolved.max(plain_hand.distance(path(frame)));
    }
    assert!(worst <= TOLERANCE + 1e-5, "worst drawn error {worst}");
    assert!(
        unsolved > 0.3,
        "the walking hand alone is only {unsolved} from the target"
    );
}

#[test]
fn a_rig_binds_again_when_its_model_is_spawned_again() {
    // Bevy spawns a scene again when its asset is modified (as a glTF whose parts were
    // requested separately can be); the rig must follow the new bones, not keep the despawned.
    let mut app = model_app(&assets_dir(), None);
    let rig = IkRig::new(
        [
            RigJoint::ball("upper_arm.L"),
            RigJoint::in_model_space("lower_arm.L", Vec3::Y),
        ],
        "hand.L",
    );
    let handle = spawn_character(&mut app, Some(rig));
    let bound = |app: &mut App| {
        let world = app.world_mut();
        let mut statuses = world.query::<&IkRigStatus>();
        match statuses.single(world).unwrap() {
            IkRigStatus::Bound { joints, effector } => Some((joints.clone(), *effector)),
            _ => None,
        }
    };
    let (old_joints, old_effector) = bound(&mut app).expect("bound");
    let scene = app
        .world()
        .resource::<Assets<Gltf>>()
        .get(&handle)
        .unwrap()
        .scenes[0]
        .clone();
    // The model spawned again: here by setting its root's scene anew, which Bevy answers as it
    // answers a modified scene asset, with a fresh instance.
    let root = {
        let world = app.world_mut();
        world
            .query_filtered::<Entity, With<IkRig>>()
            .single(world)
            .unwrap()
    };
    app.world_mut()
        .entity_mut(root)
        .insert(WorldAssetRoot(scene.clone()));
    let mut rebound = None;
    for _ in 0..60 {
        app.update();
        if let Some((joints, effector)) = bound(&mut app)
            && effector != old_effector
        {
            rebound = Some((joints, effector));
            break;
        }
    }
    let (joints, effector) = rebound.expect("the rig bound again to the new model");
    assert!(
        old_joints
            .iter()
            .all(|j| app.world().get_entity(*j).is_err())
    );
    for joint in &joints {
        assert!(
            app.world().get::<Joint>(*joint).is_some(),
            "{joint} has no Joint"
        );
    }
    assert!(app.world().get::<IkEffector>(effector).is_some());
    assert!(app.world().get::<Joint>(joints[0]).unwrap().is_ball());
}

#[test]
fn the_elbow_follows_its_pole_from_side_to_side_while_the_hand_holds() {
    // The walking character's left arm as a ball shoulder and an elbow, its wrist on a fixed
    // target in front of the chest; a pole above the arm for 200 frames, then below it. The
    // elbow's bend (its offset from the line from the shoulder to the wrist) turns to the
    // pole's side each time, and the wrist stays within tolerance on every frame.
    const TOLERANCE: f32 = 1e-3;
    let mut rig = IkRig::new(
        [
            RigJoint::ball("upper_arm.L").with_swing(2.2),
            RigJoint::in_model_space("lower_arm.L", Vec3::Y).with_limits(-2.6, 0.0),
        ],
        "hand.L",
    )
    .over_animation(1.0);
    rig.settings = rig
        .settings
        .with_tolerance(TOLERANCE)
        .with_max_iterations(100);
    let mut app = model_app(&assets_dir(), None);
    let handle = spawn_character(&mut app, Some(rig));
    let effector = bound_effector(&mut app);
    let goal = Vec3::new(0.32, 1.2, 0.3);
    let (above, below) = (Vec3::new(0.3, 1.8, 0.2), Vec3::new(0.3, 0.6, 0.2));
    let pole = app
        .world_mut()
        .spawn(Transform::from_translation(above))
        .id();
    app.world_mut().spawn((
        Transform::from_translation(goal),
        IkTarget::new(effector).with_pole(pole),
    ));
    play(&mut app, &handle, Clip::Walk);
    let bones = bone_entities(&mut app);
    let at = |app: &App, i: usize| {
        app.world()
            .get::<GlobalTransform>(bones[i])
            .unwrap()
            .translation()
    };
    for frame in 0..400 {
        let side = if frame < 200 { above } else { below };
        app.world_mut()
            .get_mut::<Transform>(pole)
            .unwrap()
            .translation = side;
        app.update();
        let wrist = app
            .world()
            .get::<GlobalTransform>(effector)
            .unwrap()
            .translation();
        let report = *app.world().get::<IkReport>(effector).unwrap();
        assert!(
            (report.error - wrist.distance(goal)).abs() <= 1e-5,
            "frame {frame}: {report:?}"
        );
        if frame >= 5 {
            assert!(report.converged(), "frame {frame}: {report:?}");
            assert!(wrist.distance(goal) <= TOLERANCE + 1e-5);
        }
        if frame % 200 >= 190 {
            let shoulder = at(&app, character_model::index::UPPER_ARM_L);
            let elbow = at(&app, character_model::index::LOWER_ARM_L);
            let line = (wrist - shoulder).normalize();
            let off = |p: Vec3| ((p - shoulder) - line * (p - shoulder).dot(line)).normalize();
            let agreement = off(elbow).dot(off(side));
            assert!(
                agreement > 25f32.to_radians().cos(),
                "frame {frame}: the bend is {}° from the pole's side",
                agreement.acos().to_degrees()
            );
        }
    }
}

#[test]
fn a_ball_neck_turns_the_head_to_an_orientation_goal_every_frame() {
    // The character at rest, its neck a ball joint; the effector a frame on the head at the
    // neck's pivot (the turn does not move it), its target that frame turned by a yaw and a
    // pitch that sweep over 200 frames. The chain solves on the skeleton path (a rotation goal)
    // and its drawn rotation meets the target's every frame from the fifth.
    const ANGLE: f32 = 0.01;
    let mut app = model_app(&assets_dir(), None);
    spawn_character(&mut app, None);
    let bones = bone_entities(&mut app);
    let (neck, head) = (
        bones[character_model::index::NECK],
        bones[character_model::index::HEAD],
    );
    let head_local = *app.world().get::<Transform>(head).unwrap();
    app.world_mut()
        .entity_mut(neck)
        .insert(Joint::ball(head_local.translation).with_swing(1.0));
    let look = app
        .world_mut()
        .spawn((
            Transform::from_translation(head_local.rotation.inverse() * -head_local.translation),
            ChildOf(head),
            IkEffector::default().with_max_joints(1),
            IkLayer::new(1.0),
            IkSettings::default().with_tolerance(1e-3),
        ))
        .id();
    app.update();
    let start = *app.world().get::<GlobalTransform>(look).unwrap();
    let aim = |frame: u32| {
        let a = frame as f32 / 200.0 * std::f32::consts::TAU;
        Quat::from_rotation_y(0.6 * a.sin())
            * Quat::from_rotation_x(0.3 * (2.0 * a).sin())
            * start.rotation()
    };
    let target = app
        .world_mut()
        .spawn((
            Transform::from_translation(start.translation()).with_rotation(aim(0)),
            IkTarget::new(look)
                .with_rotation(1.0)
                .with_angle_tolerance(ANGLE),
        ))
        .id();
    let mut widest = 0.0f32;
    for frame in 0..200 {
        app.world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .rotation = aim(frame);
        app.update();
        let drawn = *app.world().get::<GlobalTransform>(look).unwrap();
        let report = *app.world().get::<IkReport>(look).unwrap();
        if frame >= 5 {
            assert!(report.converged(), "frame {frame}: {report:?}");
            let turn = drawn.rotation().conjugate() * aim(frame);
            let angle = 2.0 * Vec3::new(turn.x, turn.y, turn.z).length().asin();
            assert!(
                angle <= ANGLE + 1e-4,
                "frame {frame}: the head is {angle} rad off"
            );
            assert!(drawn.translation().distance(start.translation()) <= 1e-3 + 1e-5);
        }
        let bevy_jacobian_ik::jacobian_ik::JointKind::Ball { rotation, .. } =
            app.world().get::<Joint>(neck).unwrap().kind
        else {
            panic!("the neck is a ball");
        };
        widest = widest.max(rotation.angle_between(Quat::IDENTITY));
    }
    assert!(widest > 0.5, "the neck turned at most {widest} rad");
}

/// The walk, started the moment the model spawns (from `WorldInstanceReady`, as Bevy's own
/// examples start clips), so that the rig binds at an animated pose.
#[derive(Resource, Clone)]
struct PlayAtReady(
    Handle<AnimationGraph>,
    bevy::animation::graph::AnimationNodeIndex,
);

fn play_at_ready(
    _ready: On<bevy::world_serialization::WorldInstanceReady>,
    walk: Res<PlayAtReady>,
    mut commands: Commands,
    mut players: Query<(Entity, &mut AnimationPlayer)>,
) {
    for (entity, mut player) in &mut players {
        commands
            .entity(entity)
            .insert(bevy::animation::graph::AnimationGraphHandle(walk.0.clone()));
        player.play(walk.1).repeat();
    }
}

/// A rig bound while its clip plays gets the axes the model file's rest pose gives: the same
/// joints, to rounding, as the rig bound on the model standing still.
#[test]
fn a_rig_bound_while_its_clip_plays_takes_its_axes_from_the_files_rest_pose() {
    let chain = ["upper_arm.L", "lower_arm.L", "hand.L"];
    let rig = IkRig::new(
        vec![
            RigJoint::ball(chain[0]).with_swing(2.0),
            RigJoint::in_model_space(chain[1], Vec3::Y).with_limits(-2.6, 0.0),
            RigJoint::in_model_space(chain[2], Vec3::Z),
        ],
        "hand.L",
    )
    .over_animation(1.0);
    let joints = |app: &mut App| {
        let world = app.world_mut();
        let status = world.query::<&IkRigStatus>().single(world).unwrap().clone();
        let IkRigStatus::Bound { joints, .. } = status else {
            panic!("not bound: {status:?}");
        };
        joints
            .iter()
            .map(|&e| world.get::<Joint>(e).expect("a joint").axis)
            .collect::<Vec<Vec3>>()
    };
    let mut still = model_app(&assets_dir(), None);
    spawn_character(&mut still, Some(rig.clone()));
    let at_rest = joints(&mut still);

    let mut playing = model_app(&assets_dir(), None);
    let handle: Handle<Gltf> = playing
        .world()
        .resource::<AssetServer>()
        .load("character.glb");
    while playing
        .world()
        .resource::<Assets<Gltf>>()
        .get(&handle)
        .is_none()
    {
        playing.update();
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let world = playing.world_mut();
    let walk = world
        .resource::<Assets<Gltf>>()
        .get(&handle)
        .unwrap()
        .named_animations[Clip::Walk.name()]
    .clone();
    let (graph, node) = AnimationGraph::from_clip(walk);
    let graph = world.resource_mut::<Assets<AnimationGraph>>().add(graph);
    world.insert_resource(PlayAtReady(graph, node));
    playing.add_observer(play_at_ready);
    spawn_character(&mut playing, Some(rig));
    // The clip did play before the rig bound: the elbow's animated rotation is not its rest
    // rotation; the joint's rest (what its limits are measured from) is the file's all the same.
    let elbow = bone_entities(&mut playing)[BONES.iter().position(|b| b.name == chain[1]).unwrap()];
    let rest = rest_locals()[BONES.iter().position(|b| b.name == chain[1]).unwrap()];
    let animated = playing.world().get::<JointLayer>(elbow).unwrap().base;
    assert!(
        animated.angle_between(rest.1) > 0.01,
        "the walk had not moved the elbow"
    );
    let joint_rest = playing.world().get::<Joint>(elbow).unwrap().rest;
    assert!(
        (joint_rest - rest.1).length() < 1e-6 || (joint_rest + rest.1).length() < 1e-6,
        "the joint's rest {joint_rest} is not the file's {}",
        rest.1
    );
    let bound = joints(&mut playing);
    for (k, (a, b)) in at_rest.iter().zip(&bound).enumerate() {
        assert!(
            a.distance(*b) < 1e-5,
            "joint {k} ({}): bound at rest {a}, while playing {b}",
            chain[k]
        );
    }
}

//! The humanoid preset on the in-repo humanoid renamed in each naming convention (Mixamo,
//! Rigify, VRM 1.0, Unreal, ours), its bone frames rolled at random and its skeleton under a
//! scaled armature: `IkHumanoid` alone binds both hands and both feet, which reach their targets
//! on every frame of the walk with the knees bending the right way; a missing bone names the
//! conventions tried and the nearest names; the look-at never turns the head past its clamp or
//! faster than its speed bound, and with no easing points the head at its target.

use std::path::PathBuf;

use bevy::app::AnimationSystems;
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{HumanBone, HumanoidBones, HumanoidError, IkLookAt};
use character_model::{BONES, Clip, Naming, Variant, index};

use crate::character::{play, spawn_scene};
use crate::common::rotation_angle;
use crate::model::model_app;
use crate::motion::POP_TURN;

const FRAME: f32 = 1.0 / 64.0;
const TOLERANCE: f32 = 1e-3;

/// A folder holding `variant` as `character.glb`.
fn model_dir(variant: Variant, tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "bevy_jacobian_ik-humanoid-{tag}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("character.glb"), variant.glb()).unwrap();
    dir
}

/// Spawns the model with `humanoid` and updates until it has spawned and the humanoid is no
/// longer waiting: the file's handle and the model's root.
fn spawn_humanoid(app: &mut App, humanoid: IkHumanoid) -> (Handle<Gltf>, Entity) {
    spawn_scene(app, humanoid, |world, root| {
        match world.get::<IkHumanoidStatus>(root) {
            Some(IkHumanoidStatus::Bound(_)) => {
                (world.get::<IkBodyStatus>(root)).is_some_and(settled)
            }
            Some(IkHumanoidStatus::Failed(_)) => true,
            _ => false,
        }
    })
}

/// The bones the humanoid at `root` found (it must be bound).
fn bones_of(app: &App, root: Entity) -> HumanoidBones {
    match app.world().get::<IkHumanoidStatus>(root) {
        Some(IkHumanoidStatus::Bound(bones)) => bones.clone(),
        other => panic!("the humanoid is not bound: {other:?}"),
    }
}

/// Whether every limb of a body is bound or failed.
fn settled(body: &IkBodyStatus) -> bool {
    !body.limbs.is_empty()
        && (body.limbs.iter()).all(|l| !matches!(l.binding, IkRigStatus::Waiting))
}

/// Where `limb`'s target is at `frame`: in front of the shoulder or below the hip (the figure
/// stands at the origin facing +Z), on a 6 cm circle once every two seconds.
fn target_at(limb: HumanLimb, frame: u32) -> Vec3 {
    let (upper, lower, end, home) = match limb {
        HumanLimb::LeftHand => (
            index::UPPER_ARM_L,
            index::LOWER_ARM_L,
            index::HAND_L,
            Vec3::new(0.2, -0.6, 0.6),
        ),
        HumanLimb::RightHand => (
            index::UPPER_ARM_R,
            index::LOWER_ARM_R,
            index::HAND_R,
            Vec3::new(-0.2, -0.6, 0.6),
        ),
        HumanLimb::LeftFoot => (
            index::UPPER_LEG_L,
            index::LOWER_LEG_L,
            index::FOOT_L,
            Vec3::new(0.0, -1.0, 0.25),
        ),
        HumanLimb::RightFoot => (
            index::UPPER_LEG_R,
            index::LOWER_LEG_R,
            index::FOOT_R,
            Vec3::new(0.0, -1.0, 0.25),
        ),
    };
    let base = BONES[upper].head;
    let reach = base.distance(BONES[lower].head) + BONES[lower].head.distance(BONES[end].head);
    let phase = core::f32::consts::TAU * frame as f32 * FRAME / 2.0;
    let (u, v) = home.normalize().any_orthonormal_pair();
    base + 0.75 * reach * home.normalize() + 0.06 * (u * phase.cos() + v * phase.sin())
}

#[test]
fn the_preset_binds_every_naming_and_every_limb_reaches() {
    for (k, naming) in Naming::ALL.into_iter().enumerate() {
        // Rolled frames for all; every other one under a centimetre armature.
        let scale = if k % 2 == 0 { 0.01 } else { 1.0 };
        let variant = Variant::random(20 + k as u64, scale).named(naming);
        let mut app = model_app(&model_dir(variant, &format!("{naming:?}")), None);
        let targets: Vec<Entity> = HumanLimb::ALL
            .map(|limb| {
                app.world_mut()
                    .spawn(Transform::from_translation(target_at(limb, 0)))
                    .id()
            })
            .into();
        // As the README's recipe has it: the head looks at the left hand's target.
        let mut humanoid = IkHumanoid::default().looking_at(targets[0]);
        for (limb, &target) in HumanLimb::ALL.iter().zip(&targets) {
            humanoid = humanoid.with_target(*limb, target);
        }
        let (handle, root) = spawn_humanoid(&mut app, humanoid);
        let bones = bones_of(&app, root);
        let world = app.world();
        // The axes found from the bind pose: the figure faces +Z with its left at +X.
        assert!(
            bones.forward.distance(Vec3::Z) < 1e-3,
            "{naming:?}: forward {}",
            bones.forward
        );
        assert!(
            bones.left.distance(Vec3::X) < 1e-2,
            "{naming:?}: left {}",
            bones.left
        );
        let body = world.get::<IkBodyStatus>(root).unwrap().clone();
        assert!(body.bound(), "{naming:?}: {body:?}");
        let effectors: Vec<Entity> = HumanLimb::ALL
            .map(|l| body.effector(l.name()).expect("bound"))
            .into();
        play(&mut app, &handle, Clip::Walk);
        let mut last: Vec<Option<[Quat; 2]>> = vec![None; 4];
        let (mut worst, mut misreported, mut pops, mut wrong_knees) = (0.0f32, 0, 0, 0);
        for frame in 0..256 {
            for (limb, &target) in HumanLimb::ALL.iter().zip(&targets) {
                app.world_mut()
                    .get_mut::<Transform>(target)
                    .unwrap()
                    .translation = target_at(*limb, frame);
            }
            app.update();
            let world = app.world();
            let at = |e: Entity| world.get::<GlobalTransform>(e).unwrap().translation();
            for (k, limb) in HumanLimb::ALL.into_iter().enumerate() {
                let [upper, lower, _] = bones.limbs[k];
                let off = at(effectors[k]).distance(at(targets[k]));
                let status = world.get::<IkBodyStatus>(root).unwrap();
                let report = status.limb(limb.name()).unwrap().report.expect("reported");
                let locals = [upper, lower].map(|b| world.get::<Transform>(b).unwrap().rotation);
                if let Some(was) = last[k] {
                    let turn =
                        rotation_angle(was[0], locals[0]).max(rotation_angle(was[1], locals[1]));
                    if frame > 2 && turn > POP_TURN {
                        pops += 1;
                        eprintln!("{naming:?} {limb:?}: a pop of {turn} rad at frame {frame}");
                    }
                }
                last[k] = Some(locals);
                if frame < 4 {
                    continue;
                }
                worst = worst.max(off);
                if report.converged() != (off <= TOLERANCE * 1.001) {
                    misreported += 1;
                }
                // A knee bends the shin back: the knee lies ahead of the line from hip to ankle.
                if matches!(limb, HumanLimb::LeftFoot | HumanLimb::RightFoot) {
                    let (hip, knee, ankle) = (at(upper), at(lower), at(effectors[k]));
                    let ahead = (knee - hip).reject_from(ankle - hip).dot(Vec3::Z);
                    if ahead <= 0.0 {
                        wrong_knees += 1;
                    }
                }
            }
        }
        let world = app.world();
        let head = world.get::<GlobalTransform>(bones.head).unwrap();
        let look = world
            .get::<GlobalTransform>(targets[0])
            .unwrap()
            .translation();
        let looking =
            (head.rotation() * bones.head_forward).angle_between(look - head.translation());
        println!("{naming:?}: the head looks {looking:.3} rad from the hand's target");
        assert!(
            looking < 0.1,
            "{naming:?}: the head looks {looking} rad away"
        );
        println!(
            "{naming:?} (armature scale {scale}): worst {:.3} mm over 252 frames × 4 limbs, {pops} pops, {misreported} misreported, {wrong_knees} knees the wrong way",
            worst * 1e3
        );
        assert!(
            worst <= TOLERANCE * 1.001,
            "{naming:?}: a limb {worst} m off its target"
        );
        assert_eq!((pops, misreported, wrong_knees), (0, 0, 0), "{naming:?}");
    }
}

#[test]
fn a_missing_bone_names_the_conventions_and_the_nearest_names() {
    // Our file's names with the left forearm renamed out of every convention.
    let variant = Variant::NONE.named(Naming::Vrm);
    let mut bytes = variant.glb();
    let from = b"leftLowerArm";
    let to = b"leftLowerArX";
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .expect("the name is in the file");
    bytes[at..at + from.len()].copy_from_slice(to);
    let dir = model_dir(variant, "missing");
    std::fs::write(dir.join("character.glb"), bytes).unwrap();
    let mut app = model_app(&dir, None);
    let (_, root) = spawn_humanoid(&mut app, IkHumanoid::default());
    match app.world().get::<IkHumanoidStatus>(root).unwrap() {
        IkHumanoidStatus::Failed(error @ HumanoidError::MissingBone { bone, closest, .. }) => {
            assert_eq!(*bone, HumanBone::LeftLowerArm);
            assert_eq!(
                closest.first().map(String::as_str),
                Some("leftLowerArX"),
                "{error}"
            );
            let message = error.to_string();
            for part in [
                "mixamorig:LeftForeArm",
                "forearm.L",
                "leftLowerArm",
                "lowerarm_l",
                "leftLowerArX",
            ] {
                assert!(message.contains(part), "{message}");
            }
        }
        other => panic!("{other:?}"),
    }
}

/// The head's world rotation as the animation left it this frame, before the look.
#[derive(Resource, Default)]
struct Animated(Option<Quat>);

fn record_animated_head(
    mut animated: ResMut<Animated>,
    humanoids: Query<&IkHumanoidStatus>,
    transforms: Query<&Transform>,
    parents: Query<&ChildOf>,
) {
    let Some(bones) = humanoids.iter().find_map(IkHumanoidStatus::bones) else {
        return;
    };
    let mut rotation = Quat::IDENTITY;
    let mut at = Some(bones.head);
    while let Some(e) = at {
        rotation = transforms.get(e).map_or(Quat::IDENTITY, |t| t.rotation) * rotation;
        at = parents.get(e).ok().map(ChildOf::parent);
    }
    animated.0 = Some(rotation);
}

/// Runs the idle with the head looking at a target that jumps between `spots` every second; returns, per frame, the look's turn (drawn head rotation against the animated one)
/// and the angle from the drawn head's forward to the target.
fn run_look(look: IkLookAt, spots: &[Vec3], frames: u32) -> Vec<(Quat, f32)> {
    let mut app = model_app(&model_dir(Variant::random(5, 0.01), "look"), None);
    app.init_resource::<Animated>().add_systems(
        PostUpdate,
        record_animated_head
            .after(AnimationSystems)
            .before(IkSystems::Body),
    );
    let target = app
        .world_mut()
        .spawn(Transform::from_translation(spots[0]))
        .id();
    let humanoid = IkHumanoid {
        look_at: Some(IkLookAt { target, ..look }),
        ..default()
    };
    let (handle, root) = spawn_humanoid(&mut app, humanoid);
    play(&mut app, &handle, Clip::Idle);
    let bones = bones_of(&app, root);
    let mut out = Vec::new();
    for frame in 0..frames {
        let spot = spots[(frame as usize / 64) % spots.len()];
        app.world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .translation = spot;
        app.update();
        let world = app.world();
        let head = world
            .get::<GlobalTransform>(bones.head)
            .unwrap()
            .compute_transform();
        let animated = world.resource::<Animated>().0.expect("recorded");
        let turn = head.rotation * animated.inverse();
        let forward = head.rotation * bones.head_forward;
        out.push((turn, forward.angle_between(spot - head.translation)));
    }
    out
}

#[test]
fn the_look_stays_in_its_clamp_and_under_its_speed() {
    let max_angle = 0.8;
    let max_speed = 3.0;
    // Ahead, behind (beyond the clamp), far to the left, up, and ahead again.
    let spots = [
        Vec3::new(0.3, 1.6, 1.5),
        Vec3::new(-0.5, 1.6, -2.0),
        Vec3::new(2.0, 1.7, 0.3),
        Vec3::new(0.0, 3.5, 0.8),
        Vec3::new(-0.4, 1.4, 1.2),
    ];
    let look = IkLookAt::new(Entity::PLACEHOLDER)
        .with_max_angle(max_angle)
        .with_easing(0.15, max_speed);
    let frames = run_look(look, &spots, 5 * 64);
    let (mut widest, mut fastest, mut behind) = (0.0f32, 0.0f32, 0.0f32);
    for (frame, pair) in frames.windows(2).enumerate() {
        let (was, now) = (pair[0].0, pair[1].0);
        widest = widest.max(rotation_angle(Quat::IDENTITY, now));
        fastest = fastest.max(rotation_angle(was, now));
        // The spot behind, settled: the head turned as far as the clamp lets it.
        if frame + 1 == 2 * 64 - 1 {
            behind = behind.max(rotation_angle(Quat::IDENTITY, now));
        }
    }
    // The first spot, still and within the clamp, settled: looked at steadily while the idle
    // moves the head (what is left is the parallax of the neck's and spine's shares).
    let steady = frames[40..64].iter().map(|f| f.1).fold(0.0, f32::max);
    println!("look: a still target ahead, settled, at most {steady:.4} rad off");
    assert!(steady < 0.02, "a still target looked at {steady} rad off");
    println!(
        "look: widest turn {widest:.4} rad (clamp {max_angle}), fastest {:.3} rad/s (bound {max_speed}), behind {behind:.3} rad",
        fastest / FRAME
    );
    assert!(
        widest <= max_angle + 2e-3,
        "the head turned {widest} rad past its clamp {max_angle}"
    );
    assert!(
        fastest <= max_speed * FRAME + 2e-3,
        "{fastest} rad in a frame"
    );
    assert!(
        behind >= max_angle - 0.02,
        "a target behind turns the head to its clamp: {behind}"
    );
}

#[test]
fn without_easing_the_head_looks_at_its_target() {
    let spots = [
        Vec3::new(0.4, 1.5, 1.2),
        Vec3::new(-0.6, 1.9, 1.0),
        Vec3::new(0.6, 1.3, 0.9),
    ];
    let look = IkLookAt {
        neck_share: 0.0,
        spine_share: 0.0,
        ..IkLookAt::new(Entity::PLACEHOLDER).with_easing(0.0, 1e3)
    };
    let frames = run_look(look, &spots, 3 * 64);
    let worst = frames[1..].iter().map(|(_, off)| *off).fold(0.0, f32::max);
    println!("look without easing: the head's forward at most {worst:.2e} rad off the target");
    assert!(worst < 2e-3, "{worst} rad off");
}

#[test]
fn a_body_binds_the_limbs_it_can_and_reports_the_others() {
    let mut app = model_app(&crate::model::assets_dir(), None);
    let orb = app
        .world_mut()
        .spawn(Transform::from_xyz(0.3, 1.2, 0.4))
        .id();
    let arm = |upper: &str, lower: &str, hand: &str| {
        IkRig::new(
            [
                RigJoint::ball(upper).with_swing(2.2),
                RigJoint::in_model_space(lower, Vec3::Y).with_limits(-2.6, 0.0),
            ],
            hand,
        )
        .over_animation(1.0)
    };
    let body = IkBody::new([
        RigLimb::new("left hand", arm("upper_arm.L", "lower_arm.L", "hand.L")).with_target(orb),
        RigLimb::new("right hand", arm("upper_arm.R", "forearm.R", "hand.R")),
    ]);
    let (_, root) = spawn_scene(&mut app, body, |world, root| {
        (world.get::<IkBodyStatus>(root)).is_some_and(settled)
    });
    for _ in 0..8 {
        app.update();
    }
    let status = app.world().get::<IkBodyStatus>(root).unwrap().clone();
    let left = status.limb("left hand").unwrap();
    let report = left.report.expect("the bound limb reports");
    assert!(report.converged(), "{report:?}");
    let hand = left.binding.effector().unwrap();
    assert_eq!(
        app.world().get::<IkTarget>(orb).map(|t| t.effector),
        Some(hand)
    );
    let drawn = app
        .world()
        .get::<GlobalTransform>(hand)
        .unwrap()
        .translation();
    assert!(drawn.distance(Vec3::new(0.3, 1.2, 0.4)) < 1e-3, "{drawn}");
    match &status.limb("right hand").unwrap().binding {
        IkRigStatus::Failed(RigError::MissingBone { name, closest }) => {
            assert_eq!(name, "forearm.R");
            assert!(closest.iter().any(|n| n == "lower_arm.R"), "{closest:?}");
        }
        other => panic!("{other:?}"),
    }
    assert!(!status.bound());
}

#[test]
fn changing_a_limbs_weight_reaches_its_layer() {
    let mut app = model_app(&crate::model::assets_dir(), None);
    let (_, root) = spawn_humanoid(&mut app, IkHumanoid::default());
    let foot = app
        .world()
        .get::<IkBodyStatus>(root)
        .unwrap()
        .effector("left foot")
        .unwrap();
    assert_eq!(app.world().get::<IkLayer>(foot).unwrap().weight, 1.0);
    app.world_mut().get_mut::<IkHumanoid>(root).unwrap().limbs[HumanLimb::LeftFoot as usize]
        .weight = 0.25;
    app.update();
    assert_eq!(app.world().get::<IkLayer>(foot).unwrap().weight, 0.25);
}

/// Moves the humanoid's root along +Z at `speed` every frame.
#[derive(Resource)]
struct Walking {
    root: Entity,
    speed: f32,
}

fn walk_forward(walking: Res<Walking>, time: Res<Time>, mut transforms: Query<&mut Transform>) {
    if let Ok(mut t) = transforms.get_mut(walking.root) {
        t.translation.z += walking.speed * time.delta_secs();
    }
}

#[test]
fn planted_feet_hold_through_the_stance_and_release_without_a_pop() {
    // The walk in place, its root carried forward at about the stance foot's mean speed: the
    // animation still slides each planted foot back and forth by centimetres.
    let speed = 1.35;
    let variant = Variant::random(9, 0.01).named(Naming::Mixamo);
    let mut app = model_app(&model_dir(variant, "feet"), None);
    let humanoid = IkHumanoid::default().with_foot_planting(FootPlanting::default());
    let (handle, root) = spawn_humanoid(&mut app, humanoid);
    app.insert_resource(Walking { root, speed })
        .add_systems(Update, walk_forward);
    play(&mut app, &handle, Clip::Walk);
    let bones = bones_of(&app, root);
    let feet = *app.world().get::<IkFeet>(root).expect("planting feet");
    assert_eq!(feet.placed, [true, true]);
    let mut stance: [Option<(Vec3, u32, f32)>; 2] = [None; 2];
    let (mut stances, mut worst, mut slide, mut pops, mut jumps) = (0, 0.0f32, 0.0f32, 0, 0.0f32);
    let mut last_turns: Option<Vec<Quat>> = None;
    let mut last_drop = 0.0f32;
    for frame in 0..(4.0 / FRAME) as u32 {
        app.update();
        let world = app.world();
        let state = world.get::<IkFeet>(root).unwrap();
        let root_at = world.get::<GlobalTransform>(root).unwrap().translation();
        let animated = variant_model_positions(variant, Clip::Walk, (frame + 1) as f32 * FRAME);
        for k in 0..2 {
            let ankle = world
                .get::<GlobalTransform>(bones.limbs[2 + k][2])
                .unwrap()
                .translation();
            match (state.locks[k], stance[k]) {
                (Some(lock), Some((held, frames, slid))) if lock == held => {
                    worst = worst.max(ankle.distance(lock));
                    let foot = [index::FOOT_L, index::FOOT_R][k];
                    let animated_at = root_at + animated[foot];
                    stance[k] = Some((held, frames + 1, slid.max(animated_at.distance(lock))));
                }
                (Some(lock), _) => stance[k] = Some((lock, 0, 0.0)),
                (None, Some((_, frames, slid))) => {
                    if frames >= 8 {
                        stances += 1;
                        slide = slide.max(slid);
                    }
                    stance[k] = None;
                }
                (None, None) => {}
            }
        }
        let turns: Vec<Quat> = (bones.limbs[2..].iter())
            .flat_map(|l| [l[0], l[1]])
            .map(|b| world.get::<Transform>(b).unwrap().rotation)
            .collect();
        if let Some(was) = &last_turns
            && frame > 2
        {
            let turn = was
                .iter()
                .zip(&turns)
                .map(|(a, b)| rotation_angle(*a, *b))
                .fold(0.0, f32::max);
            if turn > POP_TURN {
                pops += 1;
                eprintln!("a pop of {turn} rad at frame {frame}");
            }
        }
        last_turns = Some(turns);
        if frame > 2 {
            jumps = jumps.max((state.pelvis_drop - last_drop).abs());
        }
        last_drop = state.pelvis_drop;
    }
    println!(
        "feet: {stances} stances of 8 frames or more, drawn ankle at most {:.3} mm from its lock while the animation slid it up to {:.1} cm; {pops} pops; the pelvis drop changed at most {:.1} mm a frame",
        worst * 1e3,
        slide * 1e2,
        jumps * 1e3
    );
    assert!(stances >= 6, "{stances} stances in 4 s of walking");
    assert!(
        slide > 0.03,
        "the animation slid a planted foot only {slide} m"
    );
    assert!(
        worst <= TOLERANCE * 1.001,
        "a planted ankle {worst} m from its lock"
    );
    assert_eq!(pops, 0);
    assert!(jumps < 0.01, "the pelvis jumped {jumps} m in a frame");
}

/// Every bone's position in the model's frame (world units, the figure unscaled) at time `t`
/// of the clip as the file holds it and Bevy plays it: its keys, interpolated linearly.
fn variant_model_positions(variant: Variant, clip: Clip, t: f32) -> [Vec3; 21] {
    let times = clip.key_times();
    let t = t.rem_euclid(clip.duration());
    let k = (times.windows(2).position(|w| t < w[1])).unwrap_or(times.len() - 2);
    let u = (t - times[k]) / (times[k + 1] - times[k]);
    let (a, b) = (
        variant.local_pose(clip, times[k]),
        variant.local_pose(clip, times[k + 1]),
    );
    let pose: [(Vec3, Quat); 21] =
        core::array::from_fn(|i| (a[i].0.lerp(b[i].0, u), a[i].1.slerp(b[i].1, u)));
    let mut frames = [(Vec3::ZERO, Quat::IDENTITY); 21];
    for (i, bone) in BONES.iter().enumerate() {
        let (translation, rotation) = pose[i];
        frames[i] = match bone.parent {
            None => (translation, rotation),
            Some(p) => (
                frames[p].0 + frames[p].1 * translation,
                frames[p].1 * rotation,
            ),
        };
    }
    frames.map(|(t, _)| t * variant.scale)
}

#[test]
fn grounded_feet_follow_the_ground_and_the_hips_drop_for_them() {
    // The ground 4 cm below the character's floor: the walk's nearly straight stance leg can
    // only reach it with the hips lowered.
    let variant = Variant::random(13, 1.0).named(Naming::Unreal);
    let mut app = model_app(&model_dir(variant, "ground"), None);
    let humanoid = IkHumanoid::default().with_foot_planting(FootPlanting::grounding_only());
    let (handle, root) = spawn_humanoid(&mut app, humanoid);
    app.world_mut()
        .entity_mut(root)
        .insert(IkGround::flat(-0.04));
    play(&mut app, &handle, Clip::Walk);
    let bones = bones_of(&app, root);
    let (mut off_ground, mut off_target, mut deepest) = (0.0f32, 0.0f32, 0.0f32);
    for frame in 0..128u32 {
        app.update();
        if frame < 2 {
            continue;
        }
        let world = app.world();
        let feet = world.get::<IkFeet>(root).unwrap();
        deepest = deepest.max(feet.pelvis_drop);
        let animated = variant_model_positions(variant, Clip::Walk, (frame + 1) as f32 * FRAME);
        for k in 0..2 {
            let ankle = world
                .get::<GlobalTransform>(bones.limbs[2 + k][2])
                .unwrap()
                .translation();
            let target = world
                .get::<GlobalTransform>(feet.targets[k])
                .unwrap()
                .translation();
            off_target = off_target.max(ankle.distance(target));
            let expected = animated[[index::FOOT_L, index::FOOT_R][k]] - 0.04 * Vec3::Y;
            off_ground = off_ground.max(target.distance(expected));
            assert!(feet.locks[k].is_none(), "grounding only never locks");
        }
    }
    println!(
        "grounded: targets within {:.2} mm of the animated feet 4 cm down, the drawn ankles within {:.3} mm of them, the hips lowered up to {:.1} cm",
        off_ground * 1e3,
        off_target * 1e3,
        deepest * 1e2
    );
    assert!(
        off_target <= TOLERANCE * 1.001,
        "an ankle {off_target} m off its target"
    );
    assert!(
        off_ground < 3e-3,
        "a foot's target {off_ground} m from the ground under it"
    );
    assert!(deepest > 0.02, "the hips dropped only {deepest} m");
    // With the feet's IK weighted out, the hips are the animation's again.
    let mut humanoid = app.world_mut().get_mut::<IkHumanoid>(root).unwrap();
    for limb in [HumanLimb::LeftFoot, HumanLimb::RightFoot] {
        humanoid.limbs[limb as usize].weight = 0.0;
    }
    for _ in 0..4 {
        app.update();
    }
    let drop = app.world().get::<IkFeet>(root).unwrap().pelvis_drop;
    assert_eq!(drop, 0.0, "the hips still dropped {drop} m at weight 0");
}

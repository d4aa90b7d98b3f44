//! The demo's state and what it shows: settings pushed into the arms, bone lengths, the weight
//! view, the compare arm, the error history and the manipulability ellipsoid.

use std::collections::VecDeque;

use bevy::mesh::VertexAttributeValues;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::{Frame, Manipulability};
use bevy_jacobian_ik::prelude::*;

use crate::cli::Options;
use crate::scene::{CompareArm, MainArm, TargetMarker};

/// The model's bone lengths, which the mesh was bound at.
pub const MODEL_LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];
/// The limits the "joint limits" toggle puts on base, shoulder, elbow and wrist (radians): a
/// base that cannot turn all the way round, a shoulder that cannot dip far below horizontal, an
/// elbow and a wrist that bend one way further than the other.
pub const JOINT_LIMITS: [(f32, f32); 4] = [(-2.0, 2.0), (-0.3, 1.7), (-2.3, 0.4), (-1.6, 1.2)];
/// The pose the arms start in without `--pose`.
pub const START_ANGLES: [f32; 4] = [0.0, 0.6, -0.9, -0.5];
/// Seconds of error history in the plot.
pub const HISTORY_SECONDS: f64 = 6.0;

/// One bound arm.
pub struct ArmHandles {
    pub joints: Vec<Entity>,
    pub effector: Entity,
    /// Per joint, the entity the skin follows: a child of the joint that can be stretched along
    /// the bone when its length changes, so the mesh lengthens with the skeleton.
    pub skin_proxies: Vec<Entity>,
    pub mesh: Option<Handle<Mesh>>,
}

#[derive(Resource)]
pub struct Demo {
    pub method: Method,
    pub damping: f32,
    pub singular_threshold: f32,
    pub iterations: u32,
    pub tolerance: f32,
    pub ik: bool,
    pub follow: bool,
    pub gizmos: bool,
    pub interpolation: bool,
    pub weights: bool,
    pub manipulability: bool,
    pub compare: bool,
    pub lengths: [f32; 3],
    pub angles: [f32; 4],
    /// Per-joint mobility weights (0 frozen).
    pub joint_weights: [f32; 4],
    /// Whether the joints carry [`JOINT_LIMITS`].
    pub limits: bool,
    pub start_target: Vec3,
    /// The pose the arms start in (`--pose`, or [`START_ANGLES`]).
    pub start_angles: [f32; 4],
    pub reset: bool,
    pub main: Option<ArmHandles>,
    pub other: Option<ArmHandles>,
    pub target: Option<Entity>,
    pub compare_target: Option<Entity>,
    pub drone: Option<Entity>,
    /// `[time, main error, compare error]`, oldest first.
    pub history: VecDeque<[f64; 3]>,
    /// The model's own vertex colours, kept while the weight view replaces them.
    pub colors: Option<Vec<[f32; 4]>>,
}

impl Demo {
    pub fn from_options(options: &Options) -> Self {
        Self {
            method: options.method,
            damping: options.damping,
            singular_threshold: IkSettings::default().singular_threshold,
            iterations: 10,
            tolerance: 1e-3,
            ik: options.ik,
            follow: options.follow,
            gizmos: options.gizmos,
            interpolation: true,
            weights: options.weights,
            manipulability: options.ellipsoid,
            compare: options.compare,
            lengths: options.lengths.unwrap_or(MODEL_LENGTHS),
            angles: options.pose.unwrap_or(START_ANGLES),
            start_angles: options.pose.unwrap_or(START_ANGLES),
            joint_weights: [1.0; 4],
            limits: options.limits,
            start_target: options.target,
            reset: false,
            main: None,
            other: None,
            target: None,
            compare_target: None,
            drone: None,
            history: VecDeque::new(),
            colors: None,
        }
    }

    /// The method of the compare arm: Jacobian transpose next to damped least squares, damped
    /// least squares next to anything else.
    pub fn other_method(&self) -> Method {
        match self.method {
            Method::DampedLeastSquares => Method::JacobianTranspose,
            _ => Method::DampedLeastSquares,
        }
    }
}

/// Whether the compare twin was shown last frame, and whether it has ever been.
#[derive(Default)]
pub struct CompareState {
    shown: bool,
    raced: bool,
}

type BoundRig = (Entity, &'static IkRigStatus, Has<MainArm>, Has<CompareArm>);

/// When a rig binds: remember its entities, give its skin stretchable proxies, make the twin
/// translucent, and connect the targets.
#[allow(clippy::too_many_arguments)]
pub fn on_rig_bound(
    mut commands: Commands,
    mut demo: ResMut<Demo>,
    rigs: Query<BoundRig, Changed<IkRigStatus>>,
    children: Query<&Children>,
    mut skins: Query<(
        &mut SkinnedMesh,
        &mut Mesh3d,
        &mut MeshMaterial3d<StandardMaterial>,
    )>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut joints: Query<&mut Joint>,
) {
    for (root, status, is_main, is_compare) in &rigs {
        let IkRigStatus::Bound {
            joints: bound,
            effector,
        } = status
        else {
            if let IkRigStatus::Failed(error) = status {
                error!("the arm model could not be used: {error}");
            }
            continue;
        };
        let proxies: Vec<Entity> = bound
            .iter()
            .map(|&joint| commands.spawn((Transform::default(), ChildOf(joint))).id())
            .collect();
        let mut mesh = None;
        for entity in children.iter_descendants(root) {
            let Ok((mut skin, mut mesh3d, mut material)) = skins.get_mut(entity) else {
                continue;
            };
            // The main arm's own copy of the mesh: the weight view recolours it alone, not the
            // twin loaded from the same file.
            if is_main && let Some(own) = meshes.get(&mesh3d.0).cloned() {
                mesh3d.0 = meshes.add(own);
            }
            for joint in &mut skin.joints {
                if let Some(k) = bound.iter().position(|b| b == joint) {
                    *joint = proxies[k];
                }
            }
            mesh = Some(mesh3d.0.clone());
            if is_compare && let Some(original) = materials.get(&material.0).cloned() {
                material.0 = materials.add(StandardMaterial {
                    base_color: Color::srgba(0.3, 0.85, 1.0, 0.45),
                    alpha_mode: AlphaMode::Blend,
                    // Behind the main arm where the two coincide (the pedestal, a shared bone):
                    // the twin shows only where its pose differs, without z-fighting stripes.
                    depth_bias: -2e4,
                    ..original
                });
            }
        }
        for (&joint, &angle) in bound.iter().zip(&demo.angles) {
            if let Ok(mut joint) = joints.get_mut(joint) {
                joint.angle = angle;
            }
        }
        let handles = ArmHandles {
            joints: bound.clone(),
            effector: *effector,
            skin_proxies: proxies,
            mesh,
        };
        if is_main {
            if let Some(target) = demo.target {
                commands.entity(target).insert(IkTarget::new(*effector));
            }
            demo.main = Some(handles);
        } else if is_compare {
            if let Some(target) = demo.compare_target {
                commands.entity(target).insert(IkTarget::new(*effector));
            }
            demo.other = Some(handles);
        }
    }
}

/// Pushes the panel's settings into the arms every frame.
#[allow(clippy::too_many_arguments)]
pub fn apply_demo_settings(
    mut demo: ResMut<Demo>,
    mut settings: Query<&mut IkSettings>,
    mut joints: Query<&mut Joint>,
    mut transforms: Query<&mut Transform, Without<TargetMarker>>,
    mut targets: Query<&mut Transform, With<TargetMarker>>,
    mut compare: Query<&mut Visibility, With<CompareArm>>,
    effectors: Query<(Entity, Has<IkInterpolation>), With<IkEffector>>,
    mut commands: Commands,
    mut gizmos: ResMut<IkGizmos>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut compared: Local<CompareState>,
) {
    // Interpolation is per chain: on both arms or on neither.
    for (effector, interpolated) in &effectors {
        if interpolated != demo.interpolation {
            if demo.interpolation {
                commands.entity(effector).insert(IkInterpolation);
            } else {
                commands.entity(effector).remove::<IkInterpolation>();
            }
        }
    }
    // Switched on, the twin starts from the main arm's pose, so the two methods race from the
    // same start; hidden, it is not solved at all. The first time (at start with `--compare`)
    // both arms go back to the start pose: the main arm may have solved while the twin's model
    // was still loading, and a twin that starts converged shows nothing.
    if demo.compare
        && !compared.shown
        && let (Some(main), Some(other)) = (&demo.main, &demo.other)
    {
        for (k, (&from, &to)) in main.joints.iter().zip(&other.joints).enumerate() {
            let angle = if compared.raced {
                joints.get(from).map(|j| j.angle).ok()
            } else {
                Some(demo.start_angles[k])
            };
            let restart = (!compared.raced).then_some(from);
            for entity in [Some(to), restart].into_iter().flatten() {
                if let (Some(angle), Ok(mut joint)) = (angle, joints.get_mut(entity)) {
                    joint.angle = angle;
                }
            }
        }
        compared.raced = true;
        demo.history.clear();
    }
    compared.shown = demo.compare && demo.other.is_some();
    gizmos.enabled = demo.gizmos;
    for mut visibility in &mut compare {
        *visibility = if demo.compare {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
    }
    if demo.reset {
        demo.reset = false;
        demo.angles = [0.0; 4];
        demo.lengths = MODEL_LENGTHS;
        demo.joint_weights = [1.0; 4];
        demo.history.clear();
        if let Ok(mut target) = targets.single_mut() {
            target.translation = demo.start_target;
        }
        for arm in [&demo.main, &demo.other].into_iter().flatten() {
            for &joint in &arm.joints {
                if let Ok(mut joint) = joints.get_mut(joint) {
                    joint.angle = 0.0;
                }
            }
        }
    }
    let demo = demo.into_inner();
    let methods = [demo.method, demo.other_method()];
    let demo_settings = SolverPanel {
        damping: demo.damping,
        singular_threshold: demo.singular_threshold,
        iterations: demo.iterations,
        tolerance: demo.tolerance,
        ik: demo.ik,
    };
    let joint_weights = demo.joint_weights;
    let limits = demo.limits;
    let compare_shown = demo.compare;
    let Demo {
        main,
        other,
        angles,
        lengths,
        ..
    } = &mut *demo;
    for (k, (arm, method)) in [&*main, &*other].into_iter().zip(methods).enumerate() {
        let Some(arm) = arm else { continue };
        if let Ok(mut s) = settings.get_mut(arm.effector) {
            let wanted = IkSettings {
                solver: SolverSettings {
                    method,
                    damping: demo_settings.damping,
                    singular_threshold: demo_settings.singular_threshold,
                    max_iterations: demo_settings.iterations,
                    tolerance: demo_settings.tolerance,
                    ..s.solver
                },
                // The twin solves only while it is shown.
                enabled: demo_settings.ik && (k == 0 || compare_shown),
                ..*s
            };
            if *s != wanted {
                *s = wanted;
            }
        }
        // Weights and limits on every joint (written only when they change).
        for (k, &entity) in arm.joints.iter().enumerate() {
            if let Ok(mut joint) = joints.get_mut(entity) {
                let wanted = limits.then(|| AngleLimits {
                    min: JOINT_LIMITS[k].0,
                    max: JOINT_LIMITS[k].1,
                });
                if joint.limits != wanted || joint.weight != joint_weights[k] {
                    joint.limits = wanted;
                    joint.weight = joint_weights[k];
                }
            }
        }
        // Bone lengths: the joints' translations, and the skin proxies stretched to match.
        let bone_ends = [arm.joints[2], arm.joints[3], arm.effector];
        for (bone, &end) in bone_ends.iter().enumerate() {
            if let Ok(mut t) = transforms.get_mut(end)
                && t.translation.x != lengths[bone]
            {
                t.translation.x = lengths[bone];
            }
            if let Ok(mut t) = transforms.get_mut(arm.skin_proxies[bone + 1]) {
                let stretch = lengths[bone] / MODEL_LENGTHS[bone];
                if t.scale.x != stretch {
                    t.scale.x = stretch;
                }
            }
        }
        if demo_settings.ik {
            // The sliders show the live angles of the main arm.
            if k == 0 {
                for (angle, &joint) in angles.iter_mut().zip(&arm.joints) {
                    if let Ok(joint) = joints.get(joint) {
                        *angle = joint.angle;
                    }
                }
            }
        } else {
            for (&angle, &joint) in angles.iter().zip(&arm.joints) {
                if let Ok(mut joint) = joints.get_mut(joint)
                    && joint.angle != angle
                {
                    joint.angle = angle;
                }
            }
        }
    }
    apply_weight_view(demo, &mut meshes);
}

/// The solver part of the panel, copied out so the arms can be borrowed at the same time.
struct SolverPanel {
    damping: f32,
    singular_threshold: f32,
    iterations: u32,
    tolerance: f32,
    ik: bool,
}

/// Colours each vertex by its bone weights (base grey, shoulder red, elbow green, wrist blue),
/// or puts the model's colours back.
fn apply_weight_view(demo: &mut Demo, meshes: &mut Assets<Mesh>) {
    let Some(handle) = demo.main.as_ref().and_then(|arm| arm.mesh.clone()) else {
        return;
    };
    if demo.weights == demo.colors.is_some() {
        return;
    }
    let Some(mut mesh) = meshes.get_mut(&handle) else {
        return;
    };
    if demo.weights {
        let (
            Some(VertexAttributeValues::Uint16x4(joints)),
            Some(VertexAttributeValues::Float32x4(weights)),
        ) = (
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX),
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT),
        )
        else {
            return;
        };
        const BONE_COLORS: [[f32; 3]; 4] = [
            [0.5, 0.5, 0.55],
            [0.9, 0.15, 0.1],
            [0.1, 0.8, 0.2],
            [0.15, 0.3, 0.95],
        ];
        let colors: Vec<[f32; 4]> = joints
            .iter()
            .zip(weights)
            .map(|(j, w)| {
                let mut c = [0.0, 0.0, 0.0, 1.0];
                for k in 0..4 {
                    // A knuckle or the tip is coloured as the joint whose frame it has.
                    let frame = arm_model::SKIN_JOINT_FRAMES
                        .get(usize::from(j[k]))
                        .map_or(3, |&f| f.min(3));
                    let bone = BONE_COLORS[frame];
                    for (channel, value) in c.iter_mut().zip(bone) {
                        *channel += w[k] * value;
                    }
                }
                c
            })
            .collect();
        if let Some(VertexAttributeValues::Float32x4(original)) =
            mesh.attribute(Mesh::ATTRIBUTE_COLOR)
        {
            demo.colors = Some(original.clone());
        } else {
            demo.colors = Some(vec![[1.0; 4]; colors.len()]);
        }
        mesh.insert_attribute(Mesh::ATTRIBUTE_COLOR, colors);
    } else if let Some(original) = demo.colors.take() {
        mesh.insert_attribute(Mesh::ATTRIBUTE_COLOR, original);
    }
}

pub fn record_error(time: Res<Time>, mut demo: ResMut<Demo>, reports: Query<&IkReport>) {
    let error = |arm: &Option<ArmHandles>| {
        arm.as_ref()
            .and_then(|a| reports.get(a.effector).ok())
            .map_or(f64::NAN, |r| f64::from(r.error))
    };
    let now = time.elapsed_secs_f64();
    let sample = [now, error(&demo.main), error(&demo.other)];
    demo.history.push_back(sample);
    while demo
        .history
        .front()
        .is_some_and(|s| s[0] < now - HISTORY_SECONDS)
    {
        demo.history.pop_front();
    }
}

/// One arm's readout line: its method, error, iterations and status.
pub fn readout(method: &str, report: &IkReport) -> String {
    let iterations = match report.iterations {
        1 => "1 iteration".to_owned(),
        n => format!("{n} iterations"),
    };
    format!(
        "{method}: error {:.2e} m, {iterations}, {}",
        report.error, report.status
    )
}

/// When the demo exits (a `--frames` or `--screenshot` run), both arms' readouts on stdout, so
/// that a smoke run can check what the panel would say: `main` and `twin`, the twin marked
/// hidden unless compare mode is on.
pub fn print_readouts_on_exit(
    mut exits: MessageReader<AppExit>,
    demo: Res<Demo>,
    reports: Query<&IkReport>,
) {
    if exits.read().next().is_none() {
        return;
    }
    let arms = [
        ("main", &demo.main, demo.method),
        ("twin", &demo.other, demo.other_method()),
    ];
    for (role, arm, method) in arms {
        let Some(report) = arm.as_ref().and_then(|a| reports.get(a.effector).ok()) else {
            println!("{role}: not bound");
            continue;
        };
        let hidden = if role == "twin" && !demo.compare {
            " (hidden)"
        } else {
            ""
        };
        println!("{role}{hidden} {}", readout(method.name(), report));
    }
}

/// The ellipsoid of `JJᵀ` at the effector: three principal ellipses, radii the singular values.
pub fn draw_manipulability(
    demo: Res<Demo>,
    chains: Query<&IkChain>,
    mut gizmos: Gizmos<bevy_jacobian_ik::IkGizmoGroup>,
) {
    if !demo.manipulability {
        return;
    }
    let Some(chain) = demo.main.as_ref().and_then(|a| chains.get(a.effector).ok()) else {
        return;
    };
    let solver_chain = chain.chain();
    let n = solver_chain.len();
    if n == 0 {
        return;
    }
    let mut frames = vec![Frame::IDENTITY; n];
    let mut columns = vec![Vec3::ZERO; n];
    let effector = solver_chain.joint_frames(&mut frames);
    solver_chain.jacobian(&frames, effector, &mut columns);
    let m = Manipulability::from_columns(&columns);
    let to_world = chain.parent_to_world();
    let centre = to_world.transform_point3(effector);
    let axes = m
        .axes
        .map(|a| to_world.transform_vector3(a).normalize_or_zero());
    let scale = 0.2;
    let radii = m.radii.map(|r| (r * scale).max(0.002));
    let color = Color::srgb(1.0, 0.85, 0.2);
    for (a, b, ra, rb) in [
        (axes[0], axes[1], radii[0], radii[1]),
        (axes[1], axes[2], radii[1], radii[2]),
        (axes[0], axes[2], radii[0], radii[2]),
    ] {
        let normal = a.cross(b).normalize_or_zero();
        if normal == Vec3::ZERO {
            continue;
        }
        let rotation = Quat::from_mat3(&Mat3::from_cols(a, b, normal));
        gizmos.ellipse(Isometry3d::new(centre, rotation), Vec2::new(ra, rb), color);
    }
    for (axis, radius) in axes.iter().zip(radii) {
        gizmos.line(centre - *axis * radius, centre + *axis * radius, color);
    }
}

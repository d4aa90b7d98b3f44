//! `IkRig` binding on arbitrary named hierarchies, then solving what was bound.

use arbitrary::Unstructured;
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::{float, quat, vec3};

/// Names the fuzzer picks from: the arm's, near misses, and an empty one.
const NAMES: [&str; 8] = [
    "base", "shoulder", "elbow", "wrist", "tip", "Tip", "", "elbow ",
];

/// One node of the fuzzed hierarchy.
struct Node {
    name: Option<&'static str>,
    parent: Option<usize>,
    transform: Transform,
}

fn name(u: &mut Unstructured) -> &'static str {
    NAMES[usize::from(u.int_in_range(0u8..=7).unwrap_or(0))]
}

/// Whether `descendant` is strictly below `ancestor` in the fuzzed hierarchy.
fn below(nodes: &[Node], ancestor: usize, descendant: usize) -> bool {
    let mut node = nodes[descendant].parent;
    while let Some(i) = node {
        if i == ancestor {
            return true;
        }
        node = nodes[i].parent;
    }
    false
}

/// Fuzzes [`IkRig`] binding on a hand-spawned hierarchy (up to 24 nodes, names from a small
/// pool with duplicates, any transforms) and a rig of up to six bones with any axes and limits,
/// then solves towards a fuzzed target.
///
/// # Panics
/// When a bound rig does not match its description, a bad bone was accepted, a failure is not
/// justified by the input, or solving turned a good rotation into a non-finite or non-unit one.
pub fn rig(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let count = usize::from(u.int_in_range(1u8..=24).unwrap_or(1));
    let nodes: Vec<Node> = (0..count)
        .map(|i| Node {
            name: u.ratio(7u8, 8).unwrap_or(true).then(|| name(&mut u)),
            parent: (i > 0 && u.ratio(7u8, 8).unwrap_or(true))
                .then(|| usize::from(u.int_in_range(0..=(i - 1) as u8).unwrap_or(0))),
            transform: Transform {
                translation: vec3(&mut u, 1.5),
                rotation: quat(&mut u),
                scale: if u.ratio(1u8, 6).unwrap_or(false) {
                    vec3(&mut u, 2.0)
                } else {
                    Vec3::ONE
                },
            },
        })
        .collect();
    let rig_node = usize::from(u.int_in_range(0..=(count - 1) as u8).unwrap_or(0));
    let bones = usize::from(u.int_in_range(0u8..=6).unwrap_or(0));
    let joints: Vec<RigJoint> = (0..bones)
        .map(|_| {
            let axis = match u.int_in_range(0u8..=5).unwrap_or(0) {
                0 => vec3(&mut u, 1.0),
                1 => Vec3::Y,
                _ => Vec3::Z,
            };
            let joint = RigJoint::new(name(&mut u), axis);
            if u.ratio(1u8, 3).unwrap_or(false) {
                joint.with_limits(float(&mut u, 3.0), float(&mut u, 3.0))
            } else {
                joint
            }
        })
        .collect();
    let mut rig = IkRig::new(joints, name(&mut u));
    rig.settings.method = if u.arbitrary().unwrap_or(false) {
        Method::JacobianTranspose
    } else {
        Method::DampedLeastSquares
    };
    rig.settings.damping = float(&mut u, 1.0);
    rig.settings.tolerance = float(&mut u, 0.01);
    let target = vec3(&mut u, 3.0);

    let mut app = crate::headless_app();
    let world = app.world_mut();
    let entities: Vec<Entity> = nodes
        .iter()
        .map(|node| {
            let mut entity = world.spawn(node.transform);
            if let Some(name) = node.name {
                entity.insert(Name::new(name));
            }
            entity.id()
        })
        .collect();
    for (node, &entity) in nodes.iter().zip(&entities) {
        if let Some(parent) = node.parent {
            world.entity_mut(entity).insert(ChildOf(entities[parent]));
        }
    }
    world.entity_mut(entities[rig_node]).insert(rig.clone());
    app.update();
    app.update();

    let status = app
        .world()
        .get::<IkRigStatus>(entities[rig_node])
        .expect("IkRig requires its status")
        .clone();
    let index_of = |e: Entity| {
        entities
            .iter()
            .position(|&x| x == e)
            .expect("a fuzzed node")
    };
    let valid_bone = |j: &RigJoint| {
        let length = j.axis.as_dvec3().length();
        j.axis.is_finite()
            && length > 0.0
            && j.limits
                .is_none_or(|l| l.min.is_finite() && l.max.is_finite() && l.min <= l.max)
    };
    let names_below =
        |name: &str| (0..count).any(|i| below(&nodes, rig_node, i) && nodes[i].name == Some(name));
    match &status {
        IkRigStatus::Waiting => {
            // Only while a name is not (yet) there: a hand-spawned hierarchy may still grow.
            assert!(
                rig.joints.iter().all(valid_bone) && !rig.joints.is_empty(),
                "a bad rig must fail, not wait"
            );
            let all_there =
                rig.joints.iter().all(|j| names_below(&j.name)) && names_below(&rig.effector);
            assert!(!all_there, "every name is below the rig, yet it waits");
        }
        IkRigStatus::Failed(error) => {
            assert!(!error.to_string().is_empty());
            match error {
                RigError::NoJoints => assert!(rig.joints.is_empty()),
                RigError::InvalidJoint { name, .. } => assert!(
                    rig.joints.iter().any(|j| &j.name == name && !valid_bone(j)),
                    "{error}"
                ),
                RigError::NotAChain { .. } => {}
                RigError::RepeatedBone(name) => assert!(
                    rig.joints.iter().filter(|j| &j.name == name).count() >= 2,
                    "{error}"
                ),
                other => panic!("a hand-spawned hierarchy cannot fail with {other}"),
            }
        }
        IkRigStatus::Bound { joints, effector } => {
            assert!(rig.joints.iter().all(valid_bone) && !rig.joints.is_empty());
            assert_eq!(joints.len(), rig.joints.len());
            let mut chain: Vec<usize> = joints.iter().map(|&e| index_of(e)).collect();
            match entities.iter().position(|&x| x == *effector) {
                Some(i) => chain.push(i),
                None => {
                    // The effector names the last joint's own node: the effector point is a
                    // child entity made below it.
                    let parent = app
                        .world()
                        .get::<ChildOf>(*effector)
                        .expect("the effector point hangs below a bone")
                        .parent();
                    assert_eq!(Some(&parent), joints.last());
                    assert_eq!(nodes[index_of(parent)].name, Some(rig.effector.as_str()));
                }
            }
            for (k, &i) in chain.iter().enumerate() {
                assert!(below(&nodes, rig_node, i), "bone {k} is not below the rig");
                let want = rig.joints.get(k).map_or(rig.effector.as_str(), |j| &j.name);
                assert_eq!(nodes[i].name, Some(want), "bone {k} has the wrong name");
            }
            for pair in chain.windows(2) {
                assert!(below(&nodes, pair[0], pair[1]), "bones out of order");
            }
            for (&entity, bone) in joints.iter().zip(&rig.joints) {
                let joint = app
                    .world()
                    .get::<Joint>(entity)
                    .expect("bound bones are joints");
                let unit = (bone.axis.as_dvec3() / bone.axis.as_dvec3().length()).as_vec3();
                assert!(
                    joint.axis.abs_diff_eq(unit, 1e-5),
                    "axis {} for {}",
                    joint.axis,
                    bone.axis
                );
                assert_eq!(joint.limits, bone.limits);
            }
            assert!(app.world().get::<IkEffector>(*effector).is_some());

            app.world_mut().spawn((
                Transform::from_translation(target),
                IkTarget::new(*effector),
            ));
            for _ in 0..4 {
                app.update();
            }
            for &entity in joints {
                let start = nodes[index_of(entity)].transform.rotation;
                let rotation = app
                    .world()
                    .get::<Transform>(entity)
                    .expect("a node")
                    .rotation;
                if start.is_finite() && (start.length() - 1.0).abs() < 1e-4 {
                    assert!(
                        rotation.is_finite() && (rotation.length() - 1.0).abs() < 1e-4,
                        "a good rotation {start} became {rotation}"
                    );
                }
            }
            let report = app.world().get::<IkReport>(*effector).expect("a report");
            assert!(
                report.status == IkStatus::Invalid || !report.error.is_nan(),
                "{report:?}"
            );
        }
    }
}

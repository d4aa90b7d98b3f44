//! Every public component and resource shows all its fields in Bevy's reflection, so an inspector
//! shows what the plugin holds. The oracle is each type's `Debug` output, which the compiler
//! derives from every field: the fields reflection lists must be exactly those.

use bevy::prelude::*;
use bevy::reflect::enums::VariantInfo;
use bevy::reflect::{TypeInfo, TypeRegistry};
use bevy_jacobian_ik::prelude::*;

/// The top-level fields of a derived `Debug` rendering: names for `Name { a: .., b: .. }`,
/// positions (`"0"`, `"1"`, …) for `Name(.., ..)`, none for a unit or an enum variant without
/// fields.
fn debug_fields(rendered: &str) -> Vec<String> {
    let Some(open) = rendered.find(['{', '(']) else {
        return Vec::new();
    };
    let named = rendered.as_bytes()[open] == b'{';
    let mut fields = Vec::new();
    let mut depth = 0usize;
    let mut start = open + 1;
    let mut in_string = false;
    let mut escaped = false;
    let body = rendered;
    for (i, c) in body.char_indices().skip(open) {
        if in_string {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '{' | '(' | '[' => depth += 1,
            '}' | ')' | ']' => {
                depth -= 1;
                if depth == 0 {
                    fields.push(&body[start..i]);
                    break;
                }
            }
            ',' if depth == 1 => {
                fields.push(&body[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    fields
        .into_iter()
        .map(str::trim)
        .filter(|f| !f.is_empty())
        .enumerate()
        .map(|(k, f)| {
            if named {
                f.split(':').next().unwrap_or_default().trim().to_owned()
            } else {
                k.to_string()
            }
        })
        .collect()
}

/// The fields reflection lists for a struct or tuple struct, and their types' ids.
fn reflected_fields(info: &TypeInfo) -> Option<Vec<(String, core::any::TypeId, &'static str)>> {
    match info {
        TypeInfo::Struct(s) => Some(
            s.iter()
                .map(|f| (f.name().to_owned(), f.type_id(), f.type_path()))
                .collect(),
        ),
        TypeInfo::TupleStruct(s) => Some(
            s.iter()
                .map(|f| (f.index().to_string(), f.type_id(), f.type_path()))
                .collect(),
        ),
        _ => None,
    }
}

/// `crate::Type`, without the modules in between.
fn short_name(registration: &bevy::reflect::TypeRegistration) -> Option<String> {
    let table = registration.type_info().type_path_table();
    Some(format!("{}::{}", table.crate_name()?, table.ident()?))
}

fn ours(path: &str) -> bool {
    path.starts_with("bevy_jacobian_ik::") || path.starts_with("jacobian_ik::")
}

/// Checks one registered type: a default value's `Debug` fields are the reflected ones, and every
/// field's type (of a struct, or of each variant of an enum) is registered too, so an inspector
/// can show it.
fn check(registry: &TypeRegistry, registration: &bevy::reflect::TypeRegistration) {
    let info = registration.type_info();
    let path = info.type_path();
    if let TypeInfo::Enum(e) = info {
        for variant in e.iter() {
            let ids: Vec<(core::any::TypeId, &str)> = match variant {
                VariantInfo::Struct(v) => v.iter().map(|f| (f.type_id(), f.type_path())).collect(),
                VariantInfo::Tuple(v) => v.iter().map(|f| (f.type_id(), f.type_path())).collect(),
                VariantInfo::Unit(_) => Vec::new(),
            };
            for (id, field_path) in ids {
                assert!(
                    registry.get(id).is_some(),
                    "{path}::{}: its field type {field_path} is not registered",
                    variant.name()
                );
            }
        }
    }
    if let Some(fields) = reflected_fields(info) {
        for (name, id, field_path) in &fields {
            assert!(
                registry.get(*id).is_some(),
                "{path}.{name}: its type {field_path} is not registered"
            );
        }
        if let Some(default) = registration.data::<ReflectDefault>() {
            let value = default.default();
            let rendered = format!("{:?}", value.as_partial_reflect());
            let names: Vec<String> = fields.iter().map(|(n, ..)| n.clone()).collect();
            assert_eq!(
                debug_fields(&rendered),
                names,
                "{path}: reflection lists other fields than Debug shows ({rendered})"
            );
        }
    }
}

fn registry_of_the_plugin() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()));
    app
}

#[test]
fn every_public_component_and_resource_shows_all_its_fields_in_reflection() {
    let app = registry_of_the_plugin();
    let registry = app.world().resource::<AppTypeRegistry>().read();
    let mut components = Vec::new();
    let mut checked = 0;
    for registration in registry.iter() {
        let path = registration.type_info().type_path();
        if !ours(path) {
            continue;
        }
        let stored = registration.data::<ReflectComponent>().is_some()
            || registration.data::<ReflectResource>().is_some();
        if stored && path.starts_with("bevy_jacobian_ik::") {
            assert!(
                registration.data::<ReflectDefault>().is_some(),
                "{path} has no reflected Default, so an inspector cannot add it"
            );
            components.extend(short_name(registration));
        }
        check(&registry, registration);
        checked += 1;
    }
    components.sort();
    // The walk must have found what a game puts on its entities (a registry that lost them
    // would pass the loop above vacuously).
    for expected in [
        "bevy_jacobian_ik::Joint",
        "bevy_jacobian_ik::JointPose",
        "bevy_jacobian_ik::IkEffector",
        "bevy_jacobian_ik::IkSettings",
        "bevy_jacobian_ik::IkTarget",
        "bevy_jacobian_ik::IkReport",
        "bevy_jacobian_ik::IkChain",
        "bevy_jacobian_ik::IkInterpolation",
        "bevy_jacobian_ik::IkRig",
        "bevy_jacobian_ik::IkRigStatus",
        "bevy_jacobian_ik::IkBody",
        "bevy_jacobian_ik::IkBodyStatus",
        "bevy_jacobian_ik::IkHumanoid",
        "bevy_jacobian_ik::IkHumanoidStatus",
        "bevy_jacobian_ik::IkFeet",
    ] {
        assert!(
            components.iter().any(|c| c == expected),
            "{expected} is not registered as a component or resource; found {components:?}"
        );
    }
    // And the solver core's types they hold.
    for expected in [
        "jacobian_ik::Joint",
        "jacobian_ik::AngleLimits",
        "jacobian_ik::SolverSettings",
        "jacobian_ik::Method",
        "jacobian_ik::StopReason",
        "jacobian_ik::Chain",
    ] {
        assert!(
            registry
                .iter()
                .any(|r| short_name(r).as_deref() == Some(expected)),
            "{expected} is not registered"
        );
    }
    assert!(checked >= 16, "only {checked} types checked");
}

#[test]
fn the_debug_field_reader_reads_what_derive_writes() {
    // The oracle's own check, on types whose fields are known.
    #[derive(Debug, Default)]
    #[allow(dead_code)]
    struct Named {
        a: Vec<(u8, u8)>,
        b: Option<Vec3>,
        c: String,
    }
    #[derive(Debug, Default)]
    #[allow(dead_code)]
    struct Tuple(Named, u32);
    let named = Named {
        c: "x, {y}: (z".into(),
        ..default()
    };
    assert_eq!(debug_fields(&format!("{named:?}")), ["a", "b", "c"]);
    assert_eq!(debug_fields(&format!("{:?}", Tuple::default())), ["0", "1"]);
    assert!(debug_fields("Unit").is_empty());
    // A field that reflection leaves out shows here.
    assert_eq!(
        debug_fields(&format!("{:?}", IkChain::default())),
        [
            "joints",
            "chain",
            "parent_to_world",
            "target",
            "problem",
            "grouped"
        ]
    );
}

/// The plugin's own bookkeeping, by the name reflection gives it.
const BOOKKEEPING: [&str; 5] = [
    "bevy_jacobian_ik::ChainState",
    "bevy_jacobian_ik::ChainCold",
    "bevy_jacobian_ik::JointSeen",
    "bevy_jacobian_ik::IkStructure",
    "bevy_jacobian_ik::JointSlots",
];

/// An app with one arm reaching for a target that moves with every step.
fn tracking_arm() -> (App, crate::common::Arm, Entity) {
    let mut app = crate::common::create_app(std::time::Duration::from_millis(16));
    let arm = crate::common::spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let target = app
        .world_mut()
        .spawn((
            Transform::from_xyz(1.2, 1.0, 0.4),
            IkTarget::new(arm.effector),
        ))
        .id();
    app.update();
    (app, arm, target)
}

/// Moves the target a little along a loop (step `k`).
fn move_target(app: &mut App, target: Entity, k: usize) {
    let t = k as f32 * 0.05;
    let position = Vec3::new(1.2 + 0.3 * t.cos(), 1.0 + 0.3 * t.sin(), 0.4);
    app.world_mut()
        .get_mut::<Transform>(target)
        .unwrap()
        .translation = position;
}

#[test]
fn every_component_the_plugin_keeps_on_a_chain_or_joint_is_reflected() {
    let (mut app, arm, _) = tracking_arm();
    crate::common::fixed_steps(&mut app, 3);
    let world = app.world();
    let registry = world.resource::<AppTypeRegistry>().read();
    let mut seen = Vec::new();
    for entity in arm.joints.into_iter().chain([arm.effector]) {
        for info in world.inspect_entity(entity).unwrap() {
            let Some(id) = info.type_id() else { continue };
            let name = info.name().to_string();
            if !name.starts_with("bevy_jacobian_ik::") {
                continue;
            }
            let registration = registry
                .get(id)
                .unwrap_or_else(|| panic!("{name} on {entity} is not registered"));
            let reflect = registration
                .data::<ReflectComponent>()
                .unwrap_or_else(|| panic!("{name} is not reflected as a component"));
            let value = reflect
                .reflect(world.entity(entity))
                .unwrap_or_else(|| panic!("{name} cannot be read on {entity}"));
            assert!(!format!("{value:?}").is_empty(), "{name} shows nothing");
            seen.extend(short_name(registration));
        }
    }
    for resource in [
        "bevy_jacobian_ik::IkStructure",
        "bevy_jacobian_ik::JointSlots",
    ] {
        let registration = registry
            .iter()
            .find(|r| short_name(r).as_deref() == Some(resource))
            .unwrap_or_else(|| panic!("{resource} is not registered"));
        let reflect = registration.data::<ReflectComponent>().expect("reflected");
        let entity = resource_entity(world, registration.type_id());
        assert!(
            reflect.reflect(world.entity(entity)).is_some(),
            "{resource} cannot be read"
        );
        seen.extend(short_name(registration));
    }
    // A joint's slot is not reflected on the joint (written there it would send angles to
    // another joint); it shows in `JointSlots`' owners.
    let joint_seen = registry
        .iter()
        .find(|r| short_name(r).as_deref() == Some("bevy_jacobian_ik::JointSeen"))
        .expect("registered");
    let TypeInfo::Struct(fields) = joint_seen.type_info() else {
        panic!("JointSeen is a struct");
    };
    assert!(
        fields.field("slot").is_none(),
        "JointSeen's slot is reflected"
    );
    for expected in BOOKKEEPING {
        assert!(
            seen.iter().any(|s| s == expected),
            "{expected} was not found on the arm; found {seen:?}"
        );
    }
}

/// The field `field` of component (on `entity`) or resource `name`, through reflection as an
/// inspector takes it (which marks it changed), handed to `change`.
fn edit(
    app: &mut App,
    name: &str,
    entity: Entity,
    field: &str,
    change: impl FnOnce(&mut dyn PartialReflect),
) {
    let registry = app.world().resource::<AppTypeRegistry>().clone();
    let registry = registry.read();
    let registration = registry
        .iter()
        .find(|r| short_name(r).as_deref() == Some(name))
        .unwrap_or_else(|| panic!("{name} is not registered"));
    let world = app.world_mut();
    // (A resource is a component on an entity of its own.)
    let entity = if registration.data::<ReflectResource>().is_some() {
        resource_entity(world, registration.type_id())
    } else {
        entity
    };
    let component = registration.data::<ReflectComponent>().expect("reflected");
    let mut reflected = component
        .reflect_mut(world.entity_mut(entity))
        .unwrap_or_else(|| panic!("{name} is not on {entity}"));
    let bevy::reflect::ReflectMut::Struct(fields) = reflected.reflect_mut() else {
        panic!("{name} is a struct");
    };
    change(
        fields
            .field_mut(field)
            .unwrap_or_else(|| panic!("{name} has no field {field}")),
    );
}

/// The entity that holds the resource of type `id`.
fn resource_entity(world: &World, id: core::any::TypeId) -> Entity {
    let component = world
        .components()
        .get_id(id)
        .expect("the resource is registered");
    world
        .resource_entities()
        .get(component)
        .expect("the resource is there")
}

/// Sets the field to `value`.
fn set(value: impl PartialReflect) -> impl FnOnce(&mut dyn PartialReflect) {
    move |field| field.apply(&value)
}

/// Sets an `Option` field to `None`, whatever it holds.
fn set_none(field: &mut dyn PartialReflect) {
    let bevy::reflect::ReflectMut::Enum(option) = field.reflect_mut() else {
        panic!("not an Option");
    };
    option.apply(&bevy::reflect::enums::DynamicEnum::new("None", ()));
}

/// One edit of the plugin's bookkeeping, through reflection, on an arm.
type Edit = fn(&mut App, crate::common::Arm);

/// What both runs do right after the edit, where an edit that stood would show.
type Then = fn(&mut App, crate::common::Arm);

/// The generation of the plugin's structure, read through reflection.
fn generation(app: &App) -> u64 {
    let world = app.world();
    let registry = world.resource::<AppTypeRegistry>().read();
    let registration = (registry.iter())
        .find(|r| short_name(r).as_deref() == Some("bevy_jacobian_ik::IkStructure"))
        .expect("registered");
    let entity = resource_entity(world, registration.type_id());
    let reflect = registration.data::<ReflectComponent>().expect("reflected");
    let value = reflect.reflect(world.entity(entity)).expect("there");
    let bevy::reflect::ReflectRef::Struct(fields) = value.reflect_ref() else {
        panic!("a struct");
    };
    *fields
        .field("generation")
        .and_then(|f| f.try_downcast_ref::<u64>())
        .expect("a u64 generation")
}

#[test]
fn edits_to_the_plugins_bookkeeping_are_undone_before_they_break_a_step() {
    // For each piece of the plugin's bookkeeping, two runs of the same tracking arm, one edited
    // through reflection at step 5, then both doing what would show the edit if it stood. The
    // edited run must draw what the other draws, step for step.
    let nothing: Then = |_, _| {};
    let edits: [(&str, Edit, Then); 6] = [
        (
            "a chain's joint slots (angles sent to other joints)",
            |app, arm| {
                let slots = set(vec![3u32, 2, 1, 0]);
                edit(
                    app,
                    "bevy_jacobian_ik::ChainState",
                    arm.effector,
                    "slots",
                    slots,
                );
            },
            nothing,
        ),
        (
            "where the last solve left the effector (a stale settle)",
            |app, arm| {
                let stale = set(Some(Vec3::new(1.2, 1.0, 0.4)));
                edit(
                    app,
                    "bevy_jacobian_ik::ChainState",
                    arm.effector,
                    "effector_local",
                    stale,
                );
            },
            nothing,
        ),
        (
            "the chain's target claim (the target dropped)",
            |app, arm| {
                edit(
                    app,
                    "bevy_jacobian_ik::ChainCold",
                    arm.effector,
                    "claim",
                    set_none,
                )
            },
            nothing,
        ),
        (
            "a joint's translation as last seen (the chain rebuilt, nothing else)",
            |app, arm| {
                let wrong = set(Vec3::new(0.0, 5.0, 0.0));
                edit(
                    app,
                    "bevy_jacobian_ik::JointSeen",
                    arm.joints[2],
                    "offset",
                    wrong,
                );
            },
            nothing,
        ),
        (
            "the slots handed out (a new arm's joints in the first arm's slots)",
            |app, _| {
                let next = set(1u32);
                edit(
                    app,
                    "bevy_jacobian_ik::JointSlots",
                    Entity::PLACEHOLDER,
                    "next",
                    next,
                );
            },
            |app, _| {
                let second = crate::common::spawn_arm(
                    app.world_mut(),
                    Vec3::new(3.0, 0.0, 0.0),
                    IkSettings::default(),
                );
                let target = Transform::from_xyz(3.5, 1.5, -0.5);
                app.world_mut()
                    .spawn((target, IkTarget::new(second.effector)));
            },
        ),
        (
            "the structure's generation (a bone's change not rebuilt)",
            |app, _| {
                let back = set(generation(app) - 1);
                edit(
                    app,
                    "bevy_jacobian_ik::IkStructure",
                    Entity::PLACEHOLDER,
                    "generation",
                    back,
                );
            },
            |app, arm| {
                let elbow = arm.joints[2];
                app.world_mut()
                    .get_mut::<Transform>(elbow)
                    .unwrap()
                    .translation
                    .x = 1.3;
            },
        ),
    ];
    for (what, change, then) in edits {
        let (mut control, arm, control_target) = tracking_arm();
        let (mut edited, edited_arm, edited_target) = tracking_arm();
        for k in 0..30 {
            move_target(&mut control, control_target, k);
            move_target(&mut edited, edited_target, k);
            if k == 5 {
                change(&mut edited, edited_arm);
                then(&mut control, arm);
                then(&mut edited, edited_arm);
            }
            crate::common::fixed_steps(&mut control, 1);
            crate::common::fixed_steps(&mut edited, 1);
            for (a, b) in arm.joints.iter().zip(&edited_arm.joints) {
                let (a, b) = (
                    control.world().get::<Transform>(*a).unwrap(),
                    edited.world().get::<Transform>(*b).unwrap(),
                );
                assert!(
                    a.rotation.abs_diff_eq(b.rotation, 1e-5),
                    "{what}, step {k}: a joint is drawn otherwise: {} against {}",
                    b.rotation,
                    a.rotation
                );
            }
            let (a, b) = (
                crate::common::report(control.world(), arm.effector),
                crate::common::report(edited.world(), edited_arm.effector),
            );
            assert_eq!(a.status, b.status, "{what}, step {k}: {a:?} against {b:?}");
            assert!(
                (a.error - b.error).abs() < 1e-5,
                "{what}, step {k}: {a:?} against {b:?}"
            );
        }
    }
}

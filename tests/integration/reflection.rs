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

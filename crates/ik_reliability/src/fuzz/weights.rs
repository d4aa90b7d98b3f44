//! The weight-list skinned-mesh builder against an independent oracle in `f64`.

use arbitrary::Unstructured;
use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Mesh, PrimitiveTopology, VertexAttributeValues};
use bevy_jacobian_ik::skinned_mesh_from_weights;

/// What the oracle expects of one vertex: every joint with its summed weight, and the four
/// largest summed weights normalized, largest first. `None` if the list is bad.
struct Expected {
    summed: Vec<(u16, f64)>,
    kept: f64,
    top: Vec<f64>,
}

fn expected(list: &[(u16, f32)], joints: usize) -> Option<Expected> {
    if joints > 256 {
        return None;
    }
    let mut summed: Vec<(u16, f64)> = Vec::new();
    for &(joint, weight) in list {
        if !weight.is_finite() || weight < 0.0 || usize::from(joint) >= joints {
            return None;
        }
        if weight == 0.0 {
            continue;
        }
        match summed.iter_mut().find(|(j, _)| *j == joint) {
            Some((_, w)) => *w += f64::from(weight),
            None => summed.push((joint, f64::from(weight))),
        }
    }
    let mut top: Vec<f64> = summed.iter().map(|(_, w)| *w).collect();
    top.sort_by(|a, b| b.total_cmp(a));
    top.truncate(4);
    let kept: f64 = top.iter().sum();
    if top.is_empty() || kept <= 0.0 {
        return None;
    }
    top.iter_mut().for_each(|w| *w /= kept);
    Some(Expected { summed, kept, top })
}

/// Fuzzes [`skinned_mesh_from_weights`].
///
/// # Panics
/// When the builder's result disagrees with the oracle.
pub fn weights(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let vertices = usize::from(u.int_in_range(0u8..=40).unwrap_or(0));
    let joints = usize::from(u.int_in_range(0u16..=300).unwrap_or(0));
    let lists_count = match u.int_in_range(0u8..=15).unwrap_or(0) {
        0 => vertices + 1,
        1 => vertices.saturating_sub(1),
        _ => vertices,
    };
    let mut lists: Vec<Vec<(u16, f32)>> = Vec::with_capacity(lists_count);
    for _ in 0..lists_count {
        let pairs = usize::from(u.int_in_range(0u8..=9).unwrap_or(0));
        let list = (0..pairs)
            .map(|_| {
                let joint = if u.ratio(1u8, 16).unwrap_or(false) {
                    u.arbitrary().unwrap_or(0)
                } else {
                    u.int_in_range(0..=joints.min(20) as u16).unwrap_or(0)
                };
                let weight = match u.int_in_range(0u8..=5).unwrap_or(0) {
                    0 => super::float(&mut u, 1.0),
                    1 => 0.0,
                    _ => f32::from(u.arbitrary::<u8>().unwrap_or(0)) / 64.0,
                };
                (joint, weight)
            })
            .collect();
        lists.push(list);
    }

    let mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32; 3]; vertices]);
    let result = skinned_mesh_from_weights(mesh, &lists, joints);

    let oracle: Option<Vec<_>> = (lists_count == vertices)
        .then(|| lists.iter().map(|l| expected(l, joints)).collect())
        .flatten();
    match (result, oracle) {
        (Err(error), None) => assert!(!error.to_string().is_empty()),
        (Err(error), Some(_)) => panic!("rejected good weights: {error}; {lists:?} for {joints}"),
        (Ok(_), None) => panic!("accepted bad weights {lists:?} for {joints} joints"),
        (Ok((mesh, summary)), Some(expected)) => {
            let Some(VertexAttributeValues::Uint16x4(indices)) =
                mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX)
            else {
                panic!("no joint indices");
            };
            let Some(VertexAttributeValues::Float32x4(values)) =
                mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT)
            else {
                panic!("no joint weights");
            };
            assert!(summary.renormalized <= vertices);
            for (v, want) in expected.iter().enumerate() {
                let total: f32 = values[v].iter().sum();
                assert!((total - 1.0).abs() <= 1e-5, "vertex {v} sums to {total}");
                for k in 0..4 {
                    let (got, joint) = (values[v][k], indices[v][k]);
                    let Some(&weight) = want.top.get(k) else {
                        assert_eq!(got, 0.0, "vertex {v}: unused slot {k} has a weight");
                        continue;
                    };
                    assert!(
                        (f64::from(got) - weight).abs() <= 1e-5,
                        "vertex {v} slot {k}: {got} vs {weight} ({lists:?})"
                    );
                    // The slot's joint really carries that weight (ties may pick either).
                    let summed = want.summed.iter().find(|(j, _)| *j == joint);
                    assert!(
                        summed.is_some_and(|(_, w)| (w / want.kept - weight).abs() <= 1e-5),
                        "vertex {v} slot {k}: joint {joint} does not weigh {weight} ({lists:?})"
                    );
                }
            }
        }
    }
}

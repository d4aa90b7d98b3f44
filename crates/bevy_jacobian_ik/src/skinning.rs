//! Skinned meshes from weights that come from elsewhere: a plain mesh plus a list of
//! `(joint, weight)` pairs per vertex, as a model file stores them.

use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use jacobian_ik::skinning::{VertexInfluences, WeightError};

/// What [`skinned_mesh_from_weights`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkinningSummary {
    /// Vertices whose weights did not sum to 1 (or had more than four influences) and were
    /// renormalized.
    pub renormalized: usize,
}

/// Adds the GPU skinning attributes (`ATTRIBUTE_JOINT_INDEX`, `ATTRIBUTE_JOINT_WEIGHT`) to
/// `mesh` from one list of `(joint, weight)` pairs per vertex, for a skin of `joint_count`
/// joints. Each vertex keeps its four largest influences, renormalized to sum to 1; if any vertex
/// needed that, one warning is logged. Pair the mesh with a
/// [`SkinnedMesh`](bevy::mesh::skinning::SkinnedMesh) naming the joint entities and their
/// inverse bind matrices.
///
/// # Errors
/// [`WeightError`] for a negative, NaN or infinite weight, a vertex with no influence, a joint
/// index out of range, more than 256 joints, or a weight list count that is not the vertex
/// count. The mesh is then returned untouched inside nothing: it is consumed only on success.
pub fn skinned_mesh_from_weights<W: AsRef<[(u16, f32)]>>(
    mut mesh: Mesh,
    weights: &[W],
    joint_count: usize,
) -> Result<(Mesh, SkinningSummary), WeightError> {
    let vertices = mesh.count_vertices();
    if weights.len() != vertices {
        return Err(WeightError::CountMismatch {
            lists: weights.len(),
            vertices,
        });
    }
    let mut joints = Vec::with_capacity(vertices);
    let mut values = Vec::with_capacity(vertices);
    let mut renormalized = 0;
    for (vertex, list) in weights.iter().enumerate() {
        let normalized = VertexInfluences::from_weights(vertex, list.as_ref(), joint_count)?;
        renormalized += usize::from(normalized.adjusted);
        joints.push(normalized.influences.joints);
        values.push(normalized.influences.weights);
    }
    if renormalized > 0 {
        warn!(
            "{renormalized} of {vertices} vertices had weights that did not sum to 1 (or more than \
             four influences); they were renormalized"
        );
    }
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(joints),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, values);
    Ok((mesh, SkinningSummary { renormalized }))
}

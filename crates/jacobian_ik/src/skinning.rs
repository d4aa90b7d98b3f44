//! Linear blend skinning on the CPU, and the validation of per-vertex weights that feeds it.
//!
//! `Pᵢ' = Σⱼ wᵢⱼ Aⱼ' Aⱼ⁻¹ Pᵢ`: each vertex moves with the bones it is weighted to, where `Aⱼ` is
//! bone `j`'s world matrix in the rest (bind) pose and `Aⱼ'` the posed one. GPU skinning (Bevy's
//! included) computes exactly this with at most four influences per vertex; this module is the
//! oracle for tests and the tool for games that need skinned positions on the CPU (picking,
//! collision).

use glam::{Mat4, Vec3};

/// Most influences a vertex can have on the GPU.
pub const MAX_INFLUENCES: usize = 4;
/// Most joints one skin can have on the GPU.
pub const MAX_JOINTS: usize = 256;

/// The (up to) four bones a vertex follows and how much: the `JOINTS_0` / `WEIGHTS_0` pair of a
/// glTF vertex. Unused slots have weight 0.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VertexInfluences {
    /// Joint indices into the skin's joint list.
    pub joints: [u16; MAX_INFLUENCES],
    /// Weights, non-negative, summing to 1.
    pub weights: [f32; MAX_INFLUENCES],
}

/// Why a list of vertex weights cannot be used for skinning.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum WeightError {
    /// A weight is negative, NaN or infinite.
    #[error("vertex {vertex} has an invalid weight {weight} (negative, NaN or infinite)")]
    InvalidWeight {
        /// Index of the vertex.
        vertex: usize,
        /// The weight.
        weight: f32,
    },
    /// Every weight of the vertex is zero (or it has none): it would follow no bone.
    ///
    /// To fix this error, give every vertex at least one bone with a positive weight.
    #[error(
        "vertex {vertex} has no influence at all; give it at least one bone with a positive weight"
    )]
    NoInfluence {
        /// Index of the vertex.
        vertex: usize,
    },
    /// A joint index is not below the number of joints in the skin.
    #[error("vertex {vertex} names joint {joint}, but the skin has {joints} joints")]
    JointOutOfRange {
        /// Index of the vertex.
        vertex: usize,
        /// The joint index.
        joint: usize,
        /// Joints in the skin.
        joints: usize,
    },
    /// The skin has more joints than GPU skinning supports.
    #[error("the skin has {0} joints; GPU skinning supports at most 256")]
    TooManyJoints(usize),
    /// The number of weight lists is not the number of vertices.
    #[error("{lists} weight lists for {vertices} vertices")]
    CountMismatch {
        /// Weight lists given.
        lists: usize,
        /// Vertices in the mesh.
        vertices: usize,
    },
}

/// The result of [`VertexInfluences::from_weights`]: the influences, and whether they had to be
/// renormalized (the weights given did not sum to 1, or more than four were given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalized {
    /// The four (or fewer) influences, summing to 1.
    pub influences: VertexInfluences,
    /// The input was changed beyond rounding: weights renormalized or influences dropped.
    pub adjusted: bool,
}

impl VertexInfluences {
    /// Turns an arbitrary list of `(joint, weight)` pairs for vertex `vertex` into GPU-ready
    /// influences: the four largest weights are kept (ties keep the earlier pair) and scaled to
    /// sum to 1. Several pairs naming the same joint are summed first.
    ///
    /// # Errors
    /// [`WeightError`] for a negative, NaN or infinite weight, a vertex with no positive weight,
    /// a joint index `>= joint_count`, or `joint_count > 256`.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::skinning::VertexInfluences;
    ///
    /// let n = VertexInfluences::from_weights(0, &[(2, 3.0), (0, 1.0)], 3).unwrap();
    /// assert_eq!(n.influences.joints[..2], [2, 0]);
    /// assert_eq!(n.influences.weights, [0.75, 0.25, 0.0, 0.0]);
    /// assert!(n.adjusted); // 3 + 1 is not 1
    /// ```
    pub fn from_weights(
        vertex: usize,
        weights: &[(u16, f32)],
        joint_count: usize,
    ) -> Result<Normalized, WeightError> {
        if joint_count > MAX_JOINTS {
            return Err(WeightError::TooManyJoints(joint_count));
        }
        // Up to four distinct joints with the largest summed weights, without allocating.
        // Sums are in f64: weights near f32::MAX add up without overflowing.
        let mut best: [(u16, f64); MAX_INFLUENCES] = [(0, 0.0); MAX_INFLUENCES];
        let mut used = 0;
        let mut total = 0.0f64;
        let mut adjusted = false;
        for (i, &(joint, weight)) in weights.iter().enumerate() {
            if !weight.is_finite() || weight < 0.0 {
                return Err(WeightError::InvalidWeight { vertex, weight });
            }
            if usize::from(joint) >= joint_count {
                return Err(WeightError::JointOutOfRange {
                    vertex,
                    joint: usize::from(joint),
                    joints: joint_count,
                });
            }
            // Each joint is summed once, at its first pair (whatever that pair's weight).
            if weights[..i].iter().any(|&(j, _)| j == joint) {
                continue;
            }
            let summed: f64 = weights[i..]
                .iter()
                .filter(|&&(j, _)| j == joint)
                .map(|&(_, w)| f64::from(w))
                .sum();
            if summed == 0.0 {
                continue;
            }
            total += summed;
            if used < MAX_INFLUENCES {
                best[used] = (joint, summed);
                used += 1;
            } else {
                adjusted = true;
                let (smallest, _) =
                    best.iter()
                        .enumerate()
                        .fold(
                            (0, f64::INFINITY),
                            |(k, m), (i, &(_, w))| if w < m { (i, w) } else { (k, m) },
                        );
                if summed > best[smallest].1 {
                    best[smallest] = (joint, summed);
                }
            }
        }
        let kept: f64 = best[..used].iter().map(|&(_, w)| w).sum();
        if used == 0 || kept <= 0.0 {
            return Err(WeightError::NoInfluence { vertex });
        }
        // Largest first, stable: the order a glTF exporter would write.
        best[..used].sort_by(|a, b| b.1.total_cmp(&a.1));
        adjusted |= (total - 1.0).abs() > 1e-4;
        let mut influences = VertexInfluences::default();
        for (k, &(joint, weight)) in best[..used].iter().enumerate() {
            influences.joints[k] = joint;
            influences.weights[k] = (weight / kept) as f32;
        }
        Ok(Normalized {
            influences,
            adjusted,
        })
    }
}

/// `Aⱼ' Aⱼ⁻¹` for every joint: the posed world matrix times the inverse bind matrix, which is
/// what Bevy's skinning shader multiplies each vertex by.
///
/// # Panics
/// If the three slices differ in length.
pub fn skinning_matrices(posed: &[Mat4], inverse_bindposes: &[Mat4], out: &mut [Mat4]) {
    assert!(
        posed.len() == inverse_bindposes.len() && posed.len() == out.len(),
        "one posed matrix, one inverse bind matrix and one output per joint"
    );
    for ((o, p), ib) in out.iter_mut().zip(posed).zip(inverse_bindposes) {
        *o = *p * *ib;
    }
}

/// Linear blend skinning of one vertex: `Σⱼ wⱼ Mⱼ P` with `Mⱼ` from [`skinning_matrices`].
///
/// # Panics
/// If an influence names a joint outside `matrices`.
#[inline]
#[must_use]
pub fn skin_vertex(rest: Vec3, influences: &VertexInfluences, matrices: &[Mat4]) -> Vec3 {
    let mut out = Vec3::ZERO;
    for (&joint, &weight) in influences.joints.iter().zip(&influences.weights) {
        if weight != 0.0 {
            out += weight * matrices[usize::from(joint)].transform_point3(rest);
        }
    }
    out
}

/// Linear blend skinning of a whole mesh: writes the posed position of every rest vertex into
/// `out`.
///
/// # Panics
/// If the slices of vertices differ in length, or an influence names a joint outside `matrices`.
pub fn skin_vertices(
    rest: &[Vec3],
    influences: &[VertexInfluences],
    matrices: &[Mat4],
    out: &mut [Vec3],
) {
    assert!(
        rest.len() == influences.len() && rest.len() == out.len(),
        "one influence set and one output per vertex"
    );
    for ((o, p), i) in out.iter_mut().zip(rest).zip(influences) {
        *o = skin_vertex(*p, i, matrices);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn weights_keep_the_four_largest_and_sum_to_one() {
        let n = VertexInfluences::from_weights(
            7,
            &[(0, 0.1), (1, 0.4), (2, 0.05), (3, 0.2), (4, 0.25), (1, 0.1)],
            5,
        )
        .unwrap();
        // Joint 1 appears twice: 0.5 in all. Joint 2 (0.05) is the one dropped.
        assert_eq!(n.influences.joints, [1, 4, 3, 0]);
        let sum: f32 = n.influences.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6, "sum {sum}");
        assert!((n.influences.weights[0] - 0.5 / 1.05).abs() < 1e-6);
        assert!(n.adjusted, "an influence was dropped");

        let exact = VertexInfluences::from_weights(0, &[(0, 0.5), (1, 0.5)], 2).unwrap();
        assert!(!exact.adjusted, "weights summing to 1 are used as they are");
    }

    /// Found by the `weights` fuzz target: a joint whose first pair has weight 0 lost its later
    /// pairs, and huge weights overflowed the f32 sum.
    #[test]
    fn a_zero_first_pair_and_huge_weights_are_summed_correctly() {
        let n = VertexInfluences::from_weights(0, &[(0, 0.0), (1, 1.0), (0, 1.0)], 2).unwrap();
        assert_eq!(n.influences.weights[..2], [0.5, 0.5]);
        let huge = VertexInfluences::from_weights(0, &[(0, 3e38), (1, 3e38)], 2).unwrap();
        assert_eq!(huge.influences.weights[..2], [0.5, 0.5]);
    }

    #[test]
    fn bad_weights_are_errors() {
        use WeightError::*;
        let check = |w: &[(u16, f32)], joints| VertexInfluences::from_weights(3, w, joints);
        assert_eq!(
            check(&[(0, -0.1)], 2),
            Err(InvalidWeight {
                vertex: 3,
                weight: -0.1
            })
        );
        assert!(matches!(
            check(&[(0, f32::NAN)], 2),
            Err(InvalidWeight { .. })
        ));
        assert_eq!(
            check(&[(0, 0.0), (1, 0.0)], 2),
            Err(NoInfluence { vertex: 3 })
        );
        assert_eq!(check(&[], 2), Err(NoInfluence { vertex: 3 }));
        assert_eq!(
            check(&[(2, 1.0)], 2),
            Err(JointOutOfRange {
                vertex: 3,
                joint: 2,
                joints: 2
            })
        );
        assert_eq!(check(&[(0, 1.0)], 257), Err(TooManyJoints(257)));
    }

    #[test]
    fn skinning_at_the_bind_pose_is_the_identity() {
        // Posed = bind pose: every Aⱼ' Aⱼ⁻¹ is the identity, whatever the weights.
        let bind = [
            Mat4::from_translation(Vec3::X),
            Mat4::from_rotation_translation(Quat::from_rotation_z(0.7), Vec3::new(0.0, 2.0, 0.0)),
        ];
        let inverse = bind.map(|m| m.inverse());
        let mut matrices = [Mat4::ZERO; 2];
        skinning_matrices(&bind, &inverse, &mut matrices);
        let influences = VertexInfluences::from_weights(0, &[(0, 0.3), (1, 0.7)], 2)
            .unwrap()
            .influences;
        let p = Vec3::new(0.4, -1.0, 2.0);
        assert!((skin_vertex(p, &influences, &matrices) - p).length() < 1e-5);
    }

    #[test]
    fn a_vertex_bound_to_one_bone_moves_rigidly_with_it() {
        let bind = Mat4::from_translation(Vec3::X);
        let posed =
            Mat4::from_rotation_translation(Quat::from_rotation_y(1.0), Vec3::new(0.0, 1.0, 0.0));
        let mut matrices = [Mat4::ZERO];
        skinning_matrices(&[posed], &[bind.inverse()], &mut matrices);
        let influences = VertexInfluences::from_weights(0, &[(0, 1.0)], 1)
            .unwrap()
            .influences;
        let p = Vec3::new(1.5, 0.0, 0.0); // half a unit along the bone
        let expected = posed.transform_point3(Vec3::new(0.5, 0.0, 0.0));
        assert!((skin_vertex(p, &influences, &matrices) - expected).length() < 1e-6);
        // Half-weighted between the bone and a still one: the midpoint of the two.
        let mut two = [Mat4::ZERO; 2];
        skinning_matrices(&[posed, bind], &[bind.inverse(), bind.inverse()], &mut two);
        let half = VertexInfluences::from_weights(0, &[(0, 0.5), (1, 0.5)], 2)
            .unwrap()
            .influences;
        let mid = skin_vertex(p, &half, &two);
        assert!((mid - (expected + p) * 0.5).length() < 1e-6);
    }
}

//! The humanoid's shape in its rest pose, with the weight of every vertex on every bone.

use core::f32::consts::{PI, TAU};
use glb_writer::MeshBuffers;

use jacobian_ik::glam::Vec3;
use jacobian_ik::skinning::VertexInfluences;

use crate::BONES;
use crate::index::*;

/// Half the length over which a limb's weight passes from one bone to the next, centred on the
/// joint between them (metres).
pub const BLEND: f32 = 0.05;

const SHIRT: [f32; 4] = [0.18, 0.36, 0.62, 1.0];
const SKIN: [f32; 4] = [0.86, 0.64, 0.5, 1.0];
const TROUSERS: [f32; 4] = [0.2, 0.2, 0.24, 1.0];
const SHOES: [f32; 4] = [0.45, 0.25, 0.12, 1.0];

/// The model's mesh: the shared [`MeshBuffers`] (rest-pose vertices with normals, colours and
/// bone influences, and triangle indices), built by [`CharacterMesh::build`].
#[derive(Default, Debug, Clone)]
pub struct CharacterMesh(pub MeshBuffers);

/// Where a vertex's weights come from.
#[derive(Clone, Copy)]
enum Binding {
    /// Entirely on one bone.
    Rigid(usize),
    /// Along a bone: its own weight, handed over from `from` across `±BLEND` around the bone's
    /// head and to `to` around its tail (where given).
    Along {
        bone: usize,
        from: Option<usize>,
        to: Option<usize>,
    },
}

impl CharacterMesh {
    /// The figure: a torso of three tubes, a neck and a head, shoulders, arms and hands, legs,
    /// feet and toes, each a tube along its bone (dense along the length so that bends deform
    /// smoothly) blended into its neighbours across the joints; spheres close the head, the
    /// hands and the toes.
    #[must_use]
    pub fn build() -> Self {
        let mut mesh = CharacterMesh::default();
        let along = |bone, from, to| Binding::Along { bone, from, to };
        mesh.limb(
            HIPS,
            0.08,
            0.0,
            0.13,
            0.14,
            SHIRT,
            along(HIPS, None, Some(SPINE)),
        );
        mesh.limb(
            SPINE,
            0.0,
            0.0,
            0.14,
            0.155,
            SHIRT,
            along(SPINE, Some(HIPS), Some(CHEST)),
        );
        mesh.limb(
            CHEST,
            0.0,
            -0.02,
            0.155,
            0.12,
            SHIRT,
            along(CHEST, Some(SPINE), None),
        );
        mesh.limb(
            NECK,
            0.02,
            0.02,
            0.05,
            0.045,
            SKIN,
            along(NECK, Some(CHEST), Some(HEAD)),
        );
        let head = BONES[HEAD].head + Vec3::new(0.0, 0.11, 0.01);
        mesh.sphere(head, 0.11, SKIN, Binding::Rigid(HEAD));
        for (shoulder, upper, lower, hand) in [
            (SHOULDER_L, UPPER_ARM_L, LOWER_ARM_L, HAND_L),
            (SHOULDER_R, UPPER_ARM_R, LOWER_ARM_R, HAND_R),
        ] {
            mesh.limb(
                shoulder,
                0.0,
                0.0,
                0.06,
                0.055,
                SHIRT,
                along(shoulder, Some(CHEST), Some(upper)),
            );
            mesh.limb(
                upper,
                0.0,
                0.0,
                0.05,
                0.043,
                SHIRT,
                along(upper, Some(shoulder), Some(lower)),
            );
            mesh.limb(
                lower,
                0.0,
                0.0,
                0.04,
                0.032,
                SKIN,
                along(lower, Some(upper), Some(hand)),
            );
            mesh.limb(
                hand,
                0.0,
                -0.03,
                0.033,
                0.028,
                SKIN,
                along(hand, Some(lower), None),
            );
            mesh.sphere(BONES[hand].tail, 0.03, SKIN, Binding::Rigid(hand));
        }
        for (upper, lower, foot, toes) in [
            (UPPER_LEG_L, LOWER_LEG_L, FOOT_L, TOES_L),
            (UPPER_LEG_R, LOWER_LEG_R, FOOT_R, TOES_R),
        ] {
            mesh.limb(
                upper,
                0.03,
                0.0,
                0.075,
                0.055,
                TROUSERS,
                along(upper, Some(HIPS), Some(lower)),
            );
            mesh.limb(
                lower,
                0.0,
                0.0,
                0.055,
                0.042,
                TROUSERS,
                along(lower, Some(upper), Some(foot)),
            );
            mesh.limb(
                foot,
                0.03,
                0.0,
                0.045,
                0.035,
                SHOES,
                along(foot, Some(lower), Some(toes)),
            );
            mesh.limb(
                toes,
                0.0,
                -0.02,
                0.034,
                0.028,
                SHOES,
                along(toes, Some(foot), None),
            );
            mesh.sphere(
                BONES[toes].tail - Vec3::Z * 0.02,
                0.028,
                SHOES,
                Binding::Rigid(toes),
            );
        }
        mesh
    }

    fn vertex(&mut self, p: Vec3, n: Vec3, color: [f32; 4], binding: Binding) {
        let weights: Vec<(u16, f32)> = match binding {
            Binding::Rigid(bone) => vec![(bone as u16, 1.0)],
            Binding::Along { bone, from, to } => along(p, bone, from, to),
        };
        let influences =
            VertexInfluences::from_weights(self.0.positions.len(), &weights, BONES.len())
                .expect("the generator's weights are valid")
                .influences;
        self.0.positions.push(p.to_array());
        self.0.normals.push(n.normalize().to_array());
        self.0.colors.push(color);
        self.0.influences.push(influences);
    }

    /// Quads between consecutive rings of `segments + 1` vertices starting at `first`; with
    /// `poles`, the first and last rings are single points, and the quads that touch them are
    /// the one triangle that is not degenerate.
    fn stitch(&mut self, first: u32, rings: u32, segments: u32, poles: bool) {
        let stride = segments + 1;
        for r in 0..rings - 1 {
            for s in 0..segments {
                let a = first + r * stride + s;
                let b = a + stride;
                if !(poles && r == 0) {
                    self.0.indices.extend_from_slice(&[a, b, a + 1]);
                }
                if !(poles && r == rings - 2) {
                    self.0.indices.extend_from_slice(&[a + 1, b, b + 1]);
                }
            }
        }
    }

    /// A tube along `bone` from its head (less `before`) to its tail (less `short`), radius
    /// `r0` to `r1`.
    #[allow(clippy::too_many_arguments)]
    fn limb(
        &mut self,
        bone: usize,
        before: f32,
        short: f32,
        r0: f32,
        r1: f32,
        color: [f32; 4],
        binding: Binding,
    ) {
        let b = &BONES[bone];
        let axis = (b.tail - b.head).normalize();
        let (start, end) = (b.head - axis * before, b.tail - axis * short);
        // A right-handed frame about the axis; the rings run clockwise seen from the head, so
        // that the quads face out.
        let u = axis.any_orthonormal_vector();
        let v = axis.cross(u);
        let segments = 16;
        let rings = (((end - start).length() / 0.02).ceil() as u32).max(2) + 1;
        let first = self.0.positions.len() as u32;
        for r in 0..rings {
            let t = r as f32 / (rings - 1) as f32;
            let centre = start.lerp(end, t);
            let radius = r0 + (r1 - r0) * t;
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                let n = u * a.cos() - v * a.sin();
                self.vertex(centre + n * radius, n, color, binding);
            }
        }
        self.stitch(first, rings, segments, false);
    }

    /// A UV sphere.
    fn sphere(&mut self, centre: Vec3, radius: f32, color: [f32; 4], binding: Binding) {
        let (rings, segments) = (12u32, 20u32);
        let first = self.0.positions.len() as u32;
        for r in 0..=rings {
            let polar = r as f32 / rings as f32 * PI;
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                let n = Vec3::new(polar.sin() * a.cos(), polar.cos(), -polar.sin() * a.sin());
                self.vertex(centre + n * radius, n, color, binding);
            }
        }
        self.stitch(first, rings + 1, segments, true);
    }
}

/// A vertex's weights along `bone`: by its distance along the bone from the head, a smoothstep
/// hand-over from `from` across `±BLEND` around the head and to `to` around the tail.
fn along(p: Vec3, bone: usize, from: Option<usize>, to: Option<usize>) -> Vec<(u16, f32)> {
    let b = &BONES[bone];
    let length = (b.tail - b.head).length();
    let s = (p - b.head).dot((b.tail - b.head) / length);
    let smooth = |edge: f32| {
        let t = ((s - (edge - BLEND)) / (2.0 * BLEND)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let mut weights = vec![(bone as u16, 1.0)];
    if let Some(parent) = from {
        let own = smooth(0.0);
        weights[0].1 *= own;
        weights.push((parent as u16, 1.0 - own));
    }
    if let Some(child) = to {
        let next = smooth(length);
        let own = weights[0].1;
        weights[0].1 = own * (1.0 - next);
        weights.push((child as u16, own * next));
    }
    weights
}

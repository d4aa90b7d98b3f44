//! The arm's shape in its rest pose, with the weight of every vertex on every bone.

use core::f32::consts::TAU;
use glb_writer::MeshBuffers;

use jacobian_ik::glam::Vec3;
use jacobian_ik::skinning::VertexInfluences;

use crate::{BASE_HEIGHT, LENGTHS};

/// Skin joint indices, in the order of [`SKIN_JOINT_NAMES`](crate::SKIN_JOINT_NAMES).
const BASE: u16 = 0;
const SHOULDER: u16 = 1;
const ELBOW: u16 = 2;
const WRIST: u16 = 3;
const SHOULDER_KNUCKLE: u16 = 4;
const ELBOW_KNUCKLE: u16 = 5;
const WRIST_KNUCKLE: u16 = 6;
const TIP: u16 = 7;

/// Half the length of the region over which a tube's weight passes from one bone to the next.
pub const BLEND: f32 = 0.15;

const PEDESTAL: [f32; 4] = [0.26, 0.28, 0.31, 1.0];
const LINK: [f32; 4] = [0.95, 0.52, 0.12, 1.0];
const KNUCKLE: [f32; 4] = [0.16, 0.16, 0.18, 1.0];
const TIP_COLOR: [f32; 4] = [0.85, 0.86, 0.88, 1.0];

/// The model's mesh: the shared [`MeshBuffers`] (rest-pose vertices with normals, colours and
/// bone influences, and triangle indices), built by [`ArmMesh::build`].
#[derive(Default, Debug, Clone)]
pub struct ArmMesh(pub MeshBuffers);

/// Where a vertex's weights come from.
#[derive(Clone, Copy)]
enum Binding {
    /// Entirely on one bone.
    Rigid(u16),
    /// Along the arm: by the distance along +X, blending across the elbow and the wrist.
    AlongArm,
}

impl ArmMesh {
    /// The arm: a turntable pedestal on the base yaw, three tapered links and a ball at each
    /// joint, a grey tip. Links are dense along their length so that a bend deforms smoothly.
    #[must_use]
    pub fn build() -> Self {
        let [l0, l1, l2] = LENGTHS;
        let y = BASE_HEIGHT;
        let mut mesh = ArmMesh::default();
        // The pedestal turns with the base yaw.
        mesh.cylinder_y(0.0, y - 0.02, 0.3, 0.22, PEDESTAL, Binding::Rigid(BASE));
        // Knuckles sit on the pivots, each on its joint's helper bone: turning about their
        // centre leaves them in place, and stretching a bone does not touch them.
        mesh.sphere(
            Vec3::new(0.0, y, 0.0),
            0.16,
            KNUCKLE,
            Binding::Rigid(SHOULDER_KNUCKLE),
        );
        mesh.sphere(
            Vec3::new(l0, y, 0.0),
            0.13,
            KNUCKLE,
            Binding::Rigid(ELBOW_KNUCKLE),
        );
        mesh.sphere(
            Vec3::new(l0 + l1, y, 0.0),
            0.105,
            KNUCKLE,
            Binding::Rigid(WRIST_KNUCKLE),
        );
        // The links overlap into the knuckles and blend across them.
        mesh.tube_x(0.0, l0 + 0.02, y, 0.11, 0.095, LINK);
        mesh.tube_x(l0 - 0.02, l0 + l1 + 0.02, y, 0.09, 0.075, LINK);
        mesh.tube_x(l0 + l1 - 0.02, l0 + l1 + l2 - 0.05, y, 0.07, 0.05, LINK);
        mesh.sphere(
            Vec3::new(l0 + l1 + l2 - 0.05, y, 0.0),
            0.06,
            TIP_COLOR,
            Binding::Rigid(TIP),
        );
        mesh
    }

    fn vertex(&mut self, p: Vec3, n: Vec3, color: [f32; 4], binding: Binding) {
        let weights: &[(u16, f32)] = &match binding {
            Binding::Rigid(joint) => [(joint, 1.0), (0, 0.0)],
            Binding::AlongArm => along_arm(p.x),
        };
        let joints = crate::SKIN_JOINT_NAMES.len();
        let influences = VertexInfluences::from_weights(self.0.positions.len(), weights, joints)
            .expect("the generator's weights are valid")
            .influences;
        self.0.positions.push(p.to_array());
        self.0.normals.push(n.normalize().to_array());
        self.0.colors.push(color);
        self.0.influences.push(influences);
    }

    /// Quads between consecutive rings of `segments + 1` vertices starting at `first`, facing
    /// along `ring direction × tangent` (outward for every ring this module builds).
    fn stitch(&mut self, first: u32, rings: u32, segments: u32) {
        let stride = segments + 1;
        for r in 0..rings - 1 {
            for s in 0..segments {
                let a = first + r * stride + s;
                let b = a + stride;
                self.0
                    .indices
                    .extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
            }
        }
    }

    /// A tube along +X at height `y`, radius tapering from `r0` to `r1`, weighted along the arm.
    fn tube_x(&mut self, x0: f32, x1: f32, y: f32, r0: f32, r1: f32, color: [f32; 4]) {
        let segments = 24;
        let rings = (((x1 - x0) / 0.04).ceil() as u32).max(2) + 1;
        let first = self.0.positions.len() as u32;
        for r in 0..rings {
            let t = r as f32 / (rings - 1) as f32;
            let x = x0 + (x1 - x0) * t;
            let radius = r0 + (r1 - r0) * t;
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                let n = Vec3::new(0.0, a.cos(), a.sin());
                self.vertex(
                    Vec3::new(x, y, 0.0) + n * radius,
                    n,
                    color,
                    Binding::AlongArm,
                );
            }
        }
        self.stitch(first, rings, segments);
    }

    /// A capped cylinder about +Y from `y0` to `y1`, radius `r0` at the bottom and `r1` at the top.
    #[allow(clippy::too_many_arguments)]
    fn cylinder_y(
        &mut self,
        y0: f32,
        y1: f32,
        r0: f32,
        r1: f32,
        color: [f32; 4],
        binding: Binding,
    ) {
        let segments = 32;
        let first = self.0.positions.len() as u32;
        for (y, r) in [(y0, r0), (y1, r1)] {
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                let n = Vec3::new(a.cos(), (r0 - r1) / (y1 - y0), -a.sin());
                self.vertex(Vec3::new(a.cos() * r, y, -a.sin() * r), n, color, binding);
            }
        }
        self.stitch(first, 2, segments);
        // Caps: a fan around a centre vertex, with flat normals.
        for (y, r, up) in [(y0, r0, -1.0f32), (y1, r1, 1.0)] {
            let centre = self.0.positions.len() as u32;
            self.vertex(Vec3::new(0.0, y, 0.0), Vec3::Y * up, color, binding);
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                self.vertex(
                    Vec3::new(a.cos() * r, y, -a.sin() * r),
                    Vec3::Y * up,
                    color,
                    binding,
                );
            }
            for s in 0..segments {
                let (a, b) = (centre + 1 + s, centre + 2 + s);
                if up > 0.0 {
                    self.0.indices.extend_from_slice(&[centre, a, b]);
                } else {
                    self.0.indices.extend_from_slice(&[centre, b, a]);
                }
            }
        }
    }

    /// A UV sphere.
    fn sphere(&mut self, centre: Vec3, radius: f32, color: [f32; 4], binding: Binding) {
        let (rings, segments) = (12u32, 24u32);
        let first = self.0.positions.len() as u32;
        for r in 0..=rings {
            let polar = r as f32 / rings as f32 * core::f32::consts::PI;
            for s in 0..=segments {
                let a = s as f32 / segments as f32 * TAU;
                let n = Vec3::new(polar.sin() * a.cos(), polar.cos(), polar.sin() * a.sin());
                self.vertex(centre + n * radius, n, color, binding);
            }
        }
        self.stitch(first, rings + 1, segments);
    }
}

/// The predefined weights along the arm: all shoulder up to the elbow's blend region, then a
/// smoothstep hand-over to the elbow across `±BLEND` around it, likewise at the wrist.
fn along_arm(x: f32) -> [(u16, f32); 2] {
    let [l0, l1, _] = LENGTHS;
    let smooth = |edge: f32| {
        let t = ((x - (edge - BLEND)) / (2.0 * BLEND)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    if x < l0 + BLEND {
        let t = smooth(l0);
        [(SHOULDER, 1.0 - t), (ELBOW, t)]
    } else {
        let t = smooth(l0 + l1);
        [(ELBOW, 1.0 - t), (WRIST, t)]
    }
}

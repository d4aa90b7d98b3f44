//! Buss's test shapes: trees of joints to solve in tests and benchmarks.

use glam::Vec3;

use super::{Effector, Skeleton};
use crate::Joint;

impl Skeleton {
    /// Buss's "Y" test shape (from his IK demo and Buss & Kim 2005): a trunk joint, two
    /// branches of three joints each with an effector at each tip; 7 joints, 2 effectors, all
    /// at angle 0 in the plane `z = 0`.
    #[must_use]
    pub fn y_shape() -> Self {
        let unit1 = Vec3::new(14f32.sqrt() / 8.0, 1.0 / 8.0, 7.0 / 8.0);
        let z = Vec3::Z;
        let x = Vec3::X;
        Self::from_points(
            &[
                (None, Vec3::new(0.0, -0.5, 0.0), z),
                (Some(0), Vec3::new(0.0, 0.4, 0.0), z),
                (Some(0), Vec3::new(0.0, 0.4, 0.0), z),
                (Some(1), Vec3::new(0.5, 1.0, 0.0), x),
                (Some(2), Vec3::new(-0.5, 1.0, 0.0), x),
                (Some(3), Vec3::new(0.7, 1.3, 0.0), unit1),
                (Some(4), Vec3::new(-0.8, 1.5, 0.0), unit1),
            ],
            &[
                (5, Vec3::new(0.7, 2.0, 0.0)),
                (6, Vec3::new(-0.8, 1.9, 0.0)),
            ],
        )
    }

    /// Buss's "double Y" test shape: 25 joints branching twice, 4 effectors.
    #[must_use]
    pub fn double_y_shape() -> Self {
        let unit1 = Vec3::new(14f32.sqrt() / 8.0, 1.0 / 8.0, 7.0 / 8.0);
        let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
        let r = core::f32::consts::FRAC_1_SQRT_2 * 0.5;
        let h = 3f32.sqrt() / 2.0;
        let p = |px: f32, py: f32| Vec3::new(px, py, 0.0);
        let (p0, p1, p2) = (p(0.0, -1.5), p(0.0, -1.0), p(0.0, -0.5));
        let p3 = p(r, -0.5 + r);
        let right_low = |t: f32| p(r + t * h, -0.5 + r + t * 0.5);
        let right_high = |t: f32| p(r + t * h, -0.5 + r + t * h);
        let p10 = p(-r, -0.5 + r);
        let left_high = |t: f32| p(-r - t * h, -0.5 + r + t * h);
        let left_low = |t: f32| p(-r - t * h, -0.5 + r + t * 0.5);
        Self::from_points(
            &[
                (None, p0, unit1),              // 0
                (Some(0), p1, x),               // 1
                (Some(1), p1, z),               // 2
                (Some(2), p2, z),               // 3
                (Some(2), p2, z),               // 4
                (Some(3), p3, y),               // 5
                (Some(3), p3, y),               // 6
                (Some(5), p3, x),               // 7
                (Some(7), right_low(0.5), z),   // 8
                (Some(8), right_low(1.0), x),   // 9
                (Some(9), right_low(1.0), y),   // 10
                (Some(6), p3, x),               // 11
                (Some(11), right_high(0.5), z), // 12
                (Some(12), right_high(1.0), x), // 13
                (Some(13), right_high(1.0), y), // 14
                (Some(4), p10, y),              // 15
                (Some(15), p10, x),             // 16
                (Some(4), p10, y),              // 17
                (Some(16), left_high(0.5), z),  // 18
                (Some(18), left_high(1.0), x),  // 19
                (Some(19), left_high(1.0), y),  // 20
                (Some(17), p10, x),             // 21
                (Some(21), left_low(0.5), z),   // 22
                (Some(22), left_low(1.0), x),   // 23
                (Some(23), left_low(1.0), y),   // 24
            ],
            &[
                (10, right_low(1.5)),
                (14, right_high(1.5)),
                (20, left_high(1.5)),
                (24, left_low(1.5)),
            ],
        )
    }

    /// A skeleton at rest from world-space pivots and axes (Buss's way of writing his shapes):
    /// `(parent, pivot, axis)` per joint, `(joint, position)` per effector.
    fn from_points(joints: &[(Option<usize>, Vec3, Vec3)], effectors: &[(usize, Vec3)]) -> Self {
        let mut skeleton = Self::default();
        for &(parent, pivot, axis) in joints {
            let from = parent.map_or(Vec3::ZERO, |p| joints[p].1);
            skeleton.add_joint(parent, Joint::revolute(pivot - from, axis));
        }
        for &(joint, position) in effectors {
            skeleton
                .effectors
                .push(Effector::new(joint, position - joints[joint].1));
        }
        skeleton
    }
}

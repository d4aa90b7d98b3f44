//! Chains from Denavit–Hartenberg tables, the way robot arms are published.

use glam::{Quat, Vec3};

use crate::{Chain, Frame, Joint};

/// One row of a Denavit–Hartenberg table: a revolute joint about its frame's `z` axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    /// Link length `a`: along `x`.
    pub a: f32,
    /// Link offset `d`: along `z`.
    pub d: f32,
    /// Link twist `α` (radians): about `x`.
    pub alpha: f32,
    /// Joint angle at zero (radians): `θ = angle + theta_offset`.
    pub theta_offset: f32,
}

impl DhRow {
    /// A row with no joint-angle offset.
    #[must_use]
    pub const fn new(a: f32, d: f32, alpha: f32) -> Self {
        Self {
            a,
            d,
            alpha,
            theta_offset: 0.0,
        }
    }
}

/// Which of the two Denavit–Hartenberg conventions a table uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DhConvention {
    /// Distal (Denavit and Hartenberg; Universal Robots' tables): joint `i`'s transform is
    /// `Rz(θᵢ) · Tz(dᵢ) · Tx(aᵢ) · Rx(αᵢ)`.
    Standard,
    /// Proximal (Craig; Franka's tables): joint `i`'s transform is
    /// `Rx(αᵢ) · Tx(aᵢ) · Rz(θᵢ) · Tz(dᵢ)`, the row holding `αᵢ₋₁, aᵢ₋₁` as Craig writes it.
    Modified,
}

impl Chain {
    /// The chain of a Denavit–Hartenberg table: one revolute joint per row, about its frame's
    /// `z`, then `tool` (the flange and tool frame, in the frame of the last row) as the
    /// effector's position and [`effector_rotation`](Chain::effector_rotation). Angles 0 are
    /// the table's `θ = theta_offset`; limits and weights are set on the joints afterwards.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, DhConvention, DhRow, Frame};
    ///
    /// // A planar two-link arm: links of 1 and 0.5 along x.
    /// let rows = [DhRow::new(1.0, 0.0, 0.0), DhRow::new(0.5, 0.0, 0.0)];
    /// let chain = Chain::from_dh(DhConvention::Standard, &rows, Frame::IDENTITY);
    /// assert!((chain.effector_position().x - 1.5).abs() < 1e-6);
    /// ```
    #[must_use]
    pub fn from_dh(convention: DhConvention, rows: &[DhRow], tool: Frame) -> Self {
        let turn = |row: &DhRow| Quat::from_rotation_z(row.theta_offset);
        let mut joints = Vec::with_capacity(rows.len());
        let effector = match convention {
            DhConvention::Standard => {
                // Joint i turns after the fixed part of row i - 1: Tz(d) Tx(a) Rx(α).
                let mut previous = Frame::IDENTITY;
                for row in rows {
                    joints.push(
                        Joint::revolute(previous.translation, Vec3::Z)
                            .with_rest(previous.rotation * turn(row)),
                    );
                    previous = Frame::new(
                        Vec3::new(row.a, 0.0, row.d),
                        Quat::from_rotation_x(row.alpha),
                    );
                }
                previous.mul_frame(&tool)
            }
            DhConvention::Modified => {
                // Rx(α) Tx(a) Tz(d) Rz(θ): Tz(d) commutes with the turn about z.
                for row in rows {
                    let twist = Quat::from_rotation_x(row.alpha);
                    joints.push(
                        Joint::revolute(twist * Vec3::new(row.a, 0.0, row.d), Vec3::Z)
                            .with_rest(twist * turn(row)),
                    );
                }
                tool
            }
        };
        Chain::new(joints, effector.translation).with_effector_rotation(effector.rotation)
    }
}

impl Chain {
    /// The Universal Robots UR5: six joints from its published standard Denavit–Hartenberg
    /// table (metres), each limited to ±2π as on the robot; the effector at the tool flange.
    #[must_use]
    pub fn ur5() -> Self {
        use core::f32::consts::{FRAC_PI_2, TAU};
        let rows = [
            DhRow::new(0.0, 0.089_159, FRAC_PI_2),
            DhRow::new(-0.425, 0.0, 0.0),
            DhRow::new(-0.392_25, 0.0, 0.0),
            DhRow::new(0.0, 0.109_15, FRAC_PI_2),
            DhRow::new(0.0, 0.094_65, -FRAC_PI_2),
            DhRow::new(0.0, 0.082_3, 0.0),
        ];
        let mut chain = Self::from_dh(DhConvention::Standard, &rows, Frame::IDENTITY);
        for joint in &mut chain.joints {
            *joint = joint.with_limits(-TAU, TAU);
        }
        chain
    }

    /// The Franka Emika Panda: seven joints from its published modified Denavit–Hartenberg
    /// table and joint limits (metres, radians); the effector at the hand's tool centre point
    /// (the flange 0.107 m past joint 7, the hand turned −π/4 about it, the tool point
    /// 0.1034 m out), on joint 7's axis.
    #[must_use]
    pub fn panda() -> Self {
        use core::f32::consts::{FRAC_PI_2, FRAC_PI_4};
        let rows = [
            DhRow::new(0.0, 0.333, 0.0),
            DhRow::new(0.0, 0.0, -FRAC_PI_2),
            DhRow::new(0.0, 0.316, FRAC_PI_2),
            DhRow::new(0.0825, 0.0, FRAC_PI_2),
            DhRow::new(-0.0825, 0.384, -FRAC_PI_2),
            DhRow::new(0.0, 0.0, FRAC_PI_2),
            DhRow::new(0.088, 0.0, FRAC_PI_2),
        ];
        let limits = [
            (-2.8973, 2.8973),
            (-1.7628, 1.7628),
            (-2.8973, 2.8973),
            (-3.0718, -0.0698),
            (-2.8973, 2.8973),
            (-0.0175, 3.7525),
            (-2.8973, 2.8973),
        ];
        let tool = Frame::new(
            Vec3::new(0.0, 0.0, 0.107 + 0.1034),
            Quat::from_rotation_z(-FRAC_PI_4),
        );
        let mut chain = Self::from_dh(DhConvention::Modified, &rows, tool);
        for (joint, (min, max)) in chain.joints.iter_mut().zip(limits) {
            *joint = joint.with_limits(min, max);
        }
        chain
    }
}

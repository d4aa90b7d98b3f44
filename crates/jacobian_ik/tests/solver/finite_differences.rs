//! The analytic Jacobian of random general chains against central finite differences of an
//! independent forward kinematics in `f64`.

use jacobian_ik::glam::{DQuat, DVec3, Quat, Vec3};
use jacobian_ik::{Chain, Frame, Joint};

use crate::rng::Rng;

/// A chain of `n` joints with random axes, offsets (some zero), rest rotations and root.
pub fn random_chain(rng: &mut Rng, n: usize) -> Chain {
    let joints = (0..n)
        .map(|_| {
            let offset = if rng.range(0.0, 1.0) < 0.15 {
                Vec3::ZERO
            } else {
                rng.direction() * rng.range(0.05, 1.0)
            };
            Joint::revolute(offset, rng.direction())
                .with_rest(Quat::from_axis_angle(rng.direction(), rng.angle()))
                .with_angle(rng.angle())
        })
        .collect();
    Chain::new(joints, rng.direction() * rng.range(0.05, 1.0)).with_root(Frame::new(
        rng.direction() * rng.range(0.0, 3.0),
        Quat::from_axis_angle(rng.direction(), rng.angle()),
    ))
}

/// Forward kinematics in `f64`, written from the definition of the joint frames.
fn effector_f64(chain: &Chain, angles: &[f64]) -> DVec3 {
    let mut rotation = chain.root.rotation.as_dquat();
    let mut position = chain.root.translation.as_dvec3();
    for (joint, &angle) in chain.joints.iter().zip(angles) {
        position += rotation * joint.offset.as_dvec3();
        rotation = rotation
            * joint.rest.as_dquat()
            * DQuat::from_axis_angle(joint.axis.as_dvec3().normalize(), angle);
    }
    position + rotation * chain.effector.as_dvec3()
}

#[test]
fn analytic_jacobian_matches_central_differences() {
    let mut rng = Rng::new(20);
    let h = 1e-6;
    for case in 0..400 {
        let n = 2 + (rng.next_u64() % 31) as usize; // 2..=32 joints
        let chain = random_chain(&mut rng, n);
        let mut frames = vec![Frame::IDENTITY; n];
        let mut columns = vec![Vec3::ZERO; n];
        let effector = chain.joint_frames(&mut frames);
        chain.jacobian(&frames, effector, &mut columns);

        let angles: Vec<f64> = chain.joints.iter().map(|j| f64::from(j.angle)).collect();
        let fk_error = (effector.as_dvec3() - effector_f64(&chain, &angles)).length();
        assert!(
            fk_error < 1e-4,
            "case {case} ({n} joints): FK off by {fk_error:e}"
        );
        // Scale of the chain: a column is at most (distance to effector) long.
        let scale = 1.0 + f64::from(chain.reach());
        for i in 0..n {
            let mut plus = angles.clone();
            let mut minus = angles.clone();
            plus[i] += h;
            minus[i] -= h;
            let numeric = (effector_f64(&chain, &plus) - effector_f64(&chain, &minus)) / (2.0 * h);
            let error = (columns[i].as_dvec3() - numeric).length();
            assert!(
                error < 2e-5 * scale,
                "case {case} ({n} joints), column {i}: analytic {} vs numeric {numeric} (|Δ| = {error:e})",
                columns[i]
            );
        }
    }
}

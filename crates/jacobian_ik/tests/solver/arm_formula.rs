//! The arm's forward kinematics and Jacobian against the assignment's explicit formula and its
//! derivative, computed independently here in `f64`.

use jacobian_ik::glam::{DVec3, Vec3};
use jacobian_ik::{Chain, Frame};

use crate::rng::Rng;

/// `f(θ, l) = P + (cos θ0·R, S, −sin θ0·R)`, straight from the assignment.
fn formula(p: DVec3, t: [f64; 4], l: [f64; 3]) -> DVec3 {
    let (t1, t12, t123) = (t[1], t[1] + t[2], t[1] + t[2] + t[3]);
    let r = l[0] * t1.cos() + l[1] * t12.cos() + l[2] * t123.cos();
    let s = l[0] * t1.sin() + l[1] * t12.sin() + l[2] * t123.sin();
    p + DVec3::new(t[0].cos() * r, s, -t[0].sin() * r)
}

/// `∂f/∂θ`, differentiated by hand from the formula above.
fn formula_jacobian(t: [f64; 4], l: [f64; 3]) -> [DVec3; 4] {
    let (t1, t12, t123) = (t[1], t[1] + t[2], t[1] + t[2] + t[3]);
    let r = l[0] * t1.cos() + l[1] * t12.cos() + l[2] * t123.cos();
    // (∂R/∂θk, ∂S/∂θk) for k = 1, 2, 3.
    let d = [
        (
            -(l[0] * t1.sin() + l[1] * t12.sin() + l[2] * t123.sin()),
            l[0] * t1.cos() + l[1] * t12.cos() + l[2] * t123.cos(),
        ),
        (
            -(l[1] * t12.sin() + l[2] * t123.sin()),
            l[1] * t12.cos() + l[2] * t123.cos(),
        ),
        (-l[2] * t123.sin(), l[2] * t123.cos()),
    ];
    let (s0, c0) = t[0].sin_cos();
    let pitch = |(dr, ds): (f64, f64)| DVec3::new(c0 * dr, ds, -s0 * dr);
    [
        DVec3::new(-s0 * r, 0.0, -c0 * r),
        pitch(d[0]),
        pitch(d[1]),
        pitch(d[2]),
    ]
}

#[test]
fn arm_matches_the_assignment_formula() {
    let mut rng = Rng::new(10);
    let mut frames = [Frame::IDENTITY; 4];
    let mut columns = [Vec3::ZERO; 4];
    let mut worst_fk = 0.0f64;
    let mut worst_jacobian = 0.0f64;
    for case in 0..2_000 {
        let lengths = [
            rng.range(0.1, 2.0),
            rng.range(0.1, 2.0),
            rng.range(0.1, 2.0),
        ];
        let angles = rng.angles::<4>();
        let root = Vec3::new(
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
        );
        let mut arm = Chain::arm(lengths).with_root(Frame::from_translation(root));
        arm.set_angles(&angles);

        let effector = arm.joint_frames(&mut frames);
        arm.jacobian(&frames, effector, &mut columns);

        let t = angles.map(f64::from);
        let l = lengths.map(f64::from);
        let expected = formula(root.as_dvec3(), t, l);
        let fk_error = (effector.as_dvec3() - expected).length();
        assert!(
            fk_error < 1e-5,
            "case {case}: FK {effector} vs formula {expected} (|Δ| = {fk_error:e}) for θ {angles:?}, l {lengths:?}"
        );
        assert!(
            (arm.effector_position().as_dvec3() - expected).length() < 1e-5,
            "case {case}: effector_position disagrees with joint_frames"
        );
        for (k, (column, expected)) in columns.iter().zip(formula_jacobian(t, l)).enumerate() {
            let error = (column.as_dvec3() - expected).length();
            worst_jacobian = worst_jacobian.max(error);
            assert!(
                error < 1e-5,
                "case {case}: ∂f/∂θ{k} = {column} vs the formula's {expected} (|Δ| = {error:e})"
            );
        }
        worst_fk = worst_fk.max(fk_error);
    }
    println!(
        "arm vs formula: worst FK error {worst_fk:e}, worst Jacobian error {worst_jacobian:e}"
    );
}

#[test]
fn arm_rest_pose_lies_along_x() {
    let arm = Chain::arm([1.0, 0.8, 0.6]);
    let mut frames = [Frame::IDENTITY; 4];
    let effector = arm.joint_frames(&mut frames);
    let pivots: Vec<Vec3> = frames.iter().map(|f| f.translation).collect();
    assert_eq!(
        pivots,
        [Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::new(1.8, 0.0, 0.0)]
    );
    assert!(
        (effector - Vec3::new(2.4, 0.0, 0.0)).length() < 1e-6,
        "{effector}"
    );
}

//! Fuzz-target bodies: each takes the fuzzer's bytes, builds an input from them, runs the code
//! under test and checks its contract, panicking on a violation. Bytes that run out just end the
//! input early (`arbitrary` fills with zeros), so every byte string is a valid case.
//!
//! | target | code under test | contract |
//! | --- | --- | --- |
//! | [`weights`] | `skinned_mesh_from_weights` | an error exactly when an independent check finds bad input; otherwise the top four summed weights of each vertex, renormalized |
//! | [`solver`] | `Solver::solve` on any chain, target and settings (raw float bits) | unusable input is an error that leaves the chain untouched; otherwise finite angles within limits and a final error no worse than the initial one |
//! | [`rig`] | `IkRig` binding on arbitrary named hierarchies, then solving | no panic; bound rigs point at the named bones, parent before child; bad axes or limits are a `RigError`; solved rotations stay finite and unit |
//! | [`gltf`] | a model file through Bevy's glTF loader and `IkRig` | no panic outside Bevy's loader (whose panics Bevy catches); a broken file is a `RigError` such as `LoadFailed`, never a hang |

mod gltf;
mod rig;
mod solver;
mod weights;

pub use gltf::{gltf, load_and_bind};
pub use rig::rig;
pub use solver::solver;
pub use weights::weights;

use arbitrary::Unstructured;
use bevy::math::{Quat, Vec3};

/// A fuzz target's body: takes the fuzzer's bytes, panics on a broken contract.
pub type Target = fn(&[u8]);

/// Every fuzz target, by the name `cargo fuzz` and the corpus folders use.
pub const TARGETS: [(&str, Target); 4] = [
    ("weights", weights),
    ("solver", solver),
    ("rig", rig),
    ("gltf", gltf),
];

/// A float that is often ordinary and sometimes hostile: the fuzzer picks raw bits (NaN,
/// infinities, subnormals, 1e38) or a value from a small, readable range.
pub(crate) fn float(u: &mut Unstructured, range: f32) -> f32 {
    match u.int_in_range(0u8..=7).unwrap_or(0) {
        0 => f32::from_bits(u.arbitrary().unwrap_or(0)),
        1 => [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f32::NAN,
            f32::INFINITY,
            f32::MIN_POSITIVE,
            1e15,
            1e30,
        ][usize::from(u.int_in_range(0u8..=8).unwrap_or(0))],
        _ => {
            let unit = f32::from(u.arbitrary::<u16>().unwrap_or(0)) / f32::from(u16::MAX);
            (unit * 2.0 - 1.0) * range
        }
    }
}

pub(crate) fn vec3(u: &mut Unstructured, range: f32) -> Vec3 {
    Vec3::new(float(u, range), float(u, range), float(u, range))
}

/// A rotation, mostly a unit quaternion, sometimes raw (unnormalized, NaN).
pub(crate) fn quat(u: &mut Unstructured) -> Quat {
    if u.ratio(1u8, 8).unwrap_or(false) {
        Quat::from_xyzw(float(u, 2.0), float(u, 2.0), float(u, 2.0), float(u, 2.0))
    } else {
        let axis = vec3(u, 1.0).try_normalize().unwrap_or(Vec3::Y);
        Quat::from_axis_angle(axis, float(u, 4.0))
    }
}

//! temporary
use jacobian_ik::{Chain, Solver, SolverSettings, glam::Vec3};
fn main() {
    let args: Vec<f32> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    arm.set_angles(&args[..4]);
    let target = Vec3::new(args[4], args[5], args[6]);
    let r = Solver::new(SolverSettings::default().with_tolerance(2.4e-4)).solve(&mut arm, target).unwrap();
    println!("{r:?}");
}

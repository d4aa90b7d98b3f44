//! A short soak: the same run as `--bin soak`, for 6,400 steps instead of 230,400.

use ik_reliability::soak::{self, SoakConfig};

#[test]
fn a_short_soak_keeps_every_invariant() {
    let _turn = crate::serial();
    let config = SoakConfig {
        arms: 100,
        steps: 6_400,
        check_every: 64,
    };
    let report = soak::run(config, |_| {});
    println!("{}", soak::summary(&report));
    assert_eq!(report.steps, 6_400);
    assert!(
        report.respawns > 1_000 && report.length_changes > 100,
        "{report:?}"
    );
    // Most solves converge; the out-of-reach tenth stretches toward its targets.
    assert!(
        report.converged * 10 > report.solves * 8,
        "{}",
        soak::summary(&report)
    );
    assert!(
        report.out_of_reach * 20 > report.solves,
        "{}",
        soak::summary(&report)
    );
    if let Err(problems) = soak::judge(&report) {
        panic!("{problems:?}\n{}", soak::summary(&report));
    }
    // Problems the soak creates on purpose (targets despawned) are not warnings.
    assert_eq!(crate::take_warnings(), Vec::<String>::new());
}

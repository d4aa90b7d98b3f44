//! The examples' command lines, run as a user runs them: `--help` on stdout with exit 0 and the
//! mouse controls, values outside the panel's ranges rejected with the range, and one clear
//! line (no backtrace) where there is no display; the committed screenshots show the panel the
//! code draws.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::Once;

/// The built example `name` (building the examples once, when this binary was built alone).
fn example(name: &str) -> PathBuf {
    static BUILD: Once = Once::new();
    let dir = std::env::current_exe()
        .expect("the test binary's path")
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps")
        .join("examples");
    let path = dir.join(name);
    if !path.exists() {
        BUILD.call_once(|| {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .args(["build", "--examples"])
                .status()
                .expect("cargo runs");
            assert!(status.success(), "the examples build");
        });
    }
    assert!(path.exists(), "{} was not built", path.display());
    path
}

/// Runs the example with `args` and no display.
fn run(name: &str, args: &[&str]) -> Output {
    Command::new(example(name))
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("the example starts")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn help_goes_to_stdout_with_the_mouse_controls_and_exit_0() {
    for name in ["arm", "two_arms", "character"] {
        let out = run(name, &["--help"]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", text(&out.stderr));
        let help = text(&out.stdout);
        for word in [
            "--method",
            "jt",
            "sdls",
            "--screenshot",
            "--frames",
            "xvfb-run",
        ] {
            assert!(help.contains(word), "{name} --help lacks {word}:\n{help}");
        }
    }
    let help = text(&run("arm", &["--help"]).stdout);
    for word in ["Mouse", "drag", "--damping", "--lengths", "0.4 to 1.5"] {
        assert!(help.contains(word), "arm --help lacks {word}:\n{help}");
    }
}

#[test]
fn values_outside_the_panels_ranges_are_rejected_with_the_range() {
    let cases: [(&[&str], &str); 7] = [
        (&["--damping", "-1"], "outside 0 to 1"),
        (&["--target", "5,0,0"], "outside -3 to 3"),
        (&["--lengths", "2,0.5,0.5"], "outside 0.4 to 1.5"),
        (&["--pose", "1,2"], "takes 4 comma-separated numbers"),
        (
            &["--method", "foo"],
            "possible values: jt, dls, adaptive, sdls, pinv",
        ),
        (&["--frames", "0"], "--frames"),
        (&["--bogus"], "unexpected argument '--bogus'"),
    ];
    for (args, expected) in cases {
        let out = run("arm", args);
        let error = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {error}");
        assert!(error.contains(expected), "{args:?}: {error}");
        assert!(!error.contains("Some("), "{args:?}: {error}");
    }
    let out = run("two_arms", &["--method", "foo"]);
    assert_eq!(out.status.code(), Some(2));
    // Values inside the ranges pass the parser (and then stop at the missing display).
    let out = run(
        "arm",
        &[
            "--damping",
            "0",
            "--target",
            "-3,0,3",
            "--lengths",
            "0.4,1.5,1",
            "--pose",
            "-3.1,0,0,3.1",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
}

#[test]
fn without_a_display_the_examples_say_so_in_one_line() {
    for name in ["arm", "two_arms", "character"] {
        let out = run(name, &[]);
        let error = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {error}");
        assert_eq!(error.trim().lines().count(), 1, "{name}: {error}");
        assert!(
            error.contains("needs a display") && error.contains("xvfb-run"),
            "{error}"
        );
        assert!(!error.contains("panicked"), "{error}");
    }
}

#[test]
fn list_controls_prints_the_panel_without_a_window() {
    let out = run("arm", &["--list-controls"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let listed = text(&out.stdout);
    for control in [
        "ComboBox: method",
        "Slider: damping λ",
        "CheckBox: IK on",
        "Button: Reset pose",
        "Slider: θ2 elbow",
        "CheckBox: joint limits",
        "CheckBox: follow the drone",
        "CheckBox: compare methods",
        "CheckBox: manipulability ellipsoid",
    ] {
        assert!(
            listed.lines().any(|l| l == control),
            "{control:?} missing from:\n{listed}"
        );
    }
}

#[test]
fn the_committed_screenshots_show_the_panel_the_code_draws() {
    // `--screenshot FILE` writes FILE's controls beside it (`.controls`: the flags, then the
    // panel's controls); the code's panel for the same flags must still be that one.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/screenshots");
    let mut checked = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("assets/screenshots") {
        let path = entry.expect("a directory entry").path();
        if path.extension().is_none_or(|e| e != "controls") {
            continue;
        }
        let png = path.with_extension("png");
        assert!(
            png.exists(),
            "{} has no screenshot beside it",
            path.display()
        );
        let recorded = std::fs::read_to_string(&path).expect("readable");
        let (header, controls) = recorded.split_once('\n').expect("a header line");
        let flags: Vec<&str> = header
            .strip_prefix("# arm")
            .expect("the header names the example and its flags")
            .split_whitespace()
            .collect();
        let out = run("arm", &[flags.as_slice(), &["--list-controls"]].concat());
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        assert_eq!(
            text(&out.stdout),
            controls,
            "the panel changed since {} was made: regenerate it with `xvfb-run -a -s \"-screen 0 1280x720x24\" cargo run --example arm -- {} --screenshot {}`",
            png.display(),
            flags.join(" "),
            png.strip_prefix(env!("CARGO_MANIFEST_DIR"))
                .unwrap_or(&png)
                .display()
        );
        checked.push(png);
    }
    assert!(
        checked.len() >= 2,
        "the README's arm screenshots carry their controls: {checked:?}"
    );
}

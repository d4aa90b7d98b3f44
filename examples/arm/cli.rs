//! Command-line flags: set the method, target and pose, and take a screenshot headless.

use std::path::PathBuf;

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy_jacobian_ik::prelude::*;

pub const USAGE: &str = "\
usage: cargo run --example arm -- [FLAGS]
  --method M             solver: jt (Jacobian transpose), dls (damped least squares, the
                         default), adaptive (adaptive damping), sdls (selectively damped),
                         pinv (pseudo-inverse)
  --damping L            λ for damped least squares (default 0.1)
  --target X,Y,Z         where the target starts (default 1.2,1.1,0.5)
  --pose A,B,C,D         start angles θ0..θ3 in radians (with --no-ik they stay)
  --no-ik                start with IK off: the sliders drive the joints
  --limits               start with joint limits on (drawn as arcs with --gizmos)
  --follow               the arm follows the drone instead of the target
  --compare              show the other method's arm, translucent, for the same target
  --weights              colour the mesh by bone weight
  --lengths L0,L1,L2     bone lengths in metres (default 1,0.8,0.6)
  --gizmos               draw the skeleton gizmos
  --ellipsoid            draw the manipulability ellipsoid
  --screenshot FILE      once the scene is drawn, save a PNG and exit
  --frames N             exit after N frames (a smoke run)";

#[derive(Resource, Debug, Clone)]
pub struct Options {
    pub method: IkMethod,
    pub damping: f32,
    pub target: Vec3,
    pub pose: Option<[f32; 4]>,
    pub ik: bool,
    pub limits: bool,
    pub follow: bool,
    pub compare: bool,
    pub weights: bool,
    pub lengths: Option<[f32; 3]>,
    pub gizmos: bool,
    pub ellipsoid: bool,
    pub screenshot: Option<PathBuf>,
    pub frames: Option<u32>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            method: IkMethod::DampedLeastSquares,
            damping: 0.1,
            target: Vec3::new(1.2, 1.1, 0.5),
            pose: None,
            ik: true,
            limits: false,
            follow: false,
            compare: false,
            weights: false,
            lengths: None,
            gizmos: false,
            ellipsoid: false,
            screenshot: None,
            frames: None,
        }
    }
}

fn floats<const N: usize>(flag: &str, value: Option<String>) -> Result<[f32; N], String> {
    let value = value.ok_or_else(|| format!("{flag} needs a value"))?;
    let parts: Vec<f32> = value
        .split(',')
        .map(|p| p.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{flag} {value}: {e}"))?;
    let parts: [f32; N] = parts
        .try_into()
        .map_err(|_| format!("{flag} takes {N} comma-separated numbers, got {value}"))?;
    if parts.iter().all(|p| p.is_finite()) {
        Ok(parts)
    } else {
        Err(format!("{flag} {value}: numbers must be finite"))
    }
}

impl Options {
    pub fn parse(mut args: impl Iterator<Item = String>) -> Result<Self, String> {
        let mut options = Options::default();
        while let Some(flag) = args.next() {
            match flag.as_str() {
                "--method" => {
                    options.method = match args.next().as_deref() {
                        Some("jt") => IkMethod::JacobianTranspose,
                        Some("dls") => IkMethod::DampedLeastSquares,
                        Some("adaptive") => IkMethod::AdaptiveDampedLeastSquares,
                        Some("sdls") => IkMethod::SelectivelyDampedLeastSquares,
                        Some("pinv") => IkMethod::PseudoInverse,
                        other => {
                            return Err(format!(
                                "--method takes jt, dls, adaptive, sdls or pinv, got {other:?}"
                            ));
                        }
                    }
                }
                "--damping" => options.damping = floats::<1>(&flag, args.next())?[0].max(0.0),
                "--target" => options.target = Vec3::from_array(floats(&flag, args.next())?),
                "--pose" => options.pose = Some(floats(&flag, args.next())?),
                "--no-ik" => options.ik = false,
                "--limits" => options.limits = true,
                "--follow" => options.follow = true,
                "--compare" => options.compare = true,
                "--weights" => options.weights = true,
                "--lengths" => {
                    let lengths: [f32; 3] = floats(&flag, args.next())?;
                    if lengths.iter().any(|l| !(0.05..=5.0).contains(l)) {
                        return Err(format!(
                            "--lengths must be between 0.05 and 5 m, got {lengths:?}"
                        ));
                    }
                    options.lengths = Some(lengths);
                }
                "--gizmos" => options.gizmos = true,
                "--ellipsoid" => options.ellipsoid = true,
                "--screenshot" => {
                    options.screenshot =
                        Some(args.next().ok_or("--screenshot needs a file name")?.into());
                }
                "--frames" => {
                    let value = args.next().ok_or("--frames needs a number")?;
                    options.frames = Some(
                        value
                            .parse()
                            .map_err(|e| format!("--frames {value}: {e}"))?,
                    );
                }
                "--help" | "-h" => return Err("bevy_jacobian_ik arm demo".into()),
                other => return Err(format!("unknown flag {other}")),
            }
        }
        Ok(options)
    }
}

/// Frames to wait, once the arm is bound, before a screenshot: software renderers need about a
/// hundred before every pipeline is compiled and the mesh shows.
const SETTLE_FRAMES: u32 = 150;

#[derive(Default)]
pub struct Countdown {
    frames: u32,
    bound_at: Option<u32>,
    requested: bool,
}

pub fn screenshot_and_exit(
    mut commands: Commands,
    options: Res<Options>,
    demo: Res<crate::views::Demo>,
    mut countdown: Local<Countdown>,
    mut exit: MessageWriter<AppExit>,
) {
    countdown.frames += 1;
    if demo.main.is_some() && countdown.bound_at.is_none() {
        countdown.bound_at = Some(countdown.frames);
    }
    if let Some(limit) = options.frames
        && countdown.frames >= limit
        && options.screenshot.is_none()
    {
        info!("--frames {limit} reached; exiting");
        exit.write(AppExit::Success);
    }
    let Some(path) = options.screenshot.clone() else {
        return;
    };
    let ready = countdown
        .bound_at
        .is_some_and(|at| countdown.frames >= at + SETTLE_FRAMES);
    if ready && !countdown.requested {
        countdown.requested = true;
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path))
            .observe(
                |_: On<ScreenshotCaptured>, mut exit: MessageWriter<AppExit>| {
                    exit.write(AppExit::Success);
                },
            );
    }
    // A model that never binds would otherwise keep a headless run alive for ever.
    if countdown.frames > 3_000 && !countdown.requested {
        error!("the arm never appeared; exiting without a screenshot");
        exit.write(AppExit::from_code(1));
    }
}

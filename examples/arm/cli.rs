//! Command-line flags: set the method, target and pose, and take a screenshot headless.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::support::{self, Headless};

pub const USAGE: &str = "\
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
  --ellipsoid            draw the manipulability ellipsoid";

/// The usage text: this demo's flags and the ones every example takes.
pub fn usage() -> String {
    format!(
        "usage: cargo run --example arm -- [FLAGS]\n{}\n{USAGE}\n{}",
        support::METHOD_USAGE,
        support::HEADLESS_USAGE
    )
}

#[derive(Resource, Debug, Clone)]
pub struct Options {
    pub method: Method,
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
    pub headless: Headless,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            method: Method::DampedLeastSquares,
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
            headless: Headless::default(),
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
                "--method" => options.method = support::parse_method(args.next())?,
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
                "--help" | "-h" => return Err("bevy_jacobian_ik arm demo".into()),
                other => {
                    if !options.headless.parse_flag(other, &mut args)? {
                        return Err(format!("unknown flag {other}"));
                    }
                }
            }
        }
        Ok(options)
    }
}

//! Command-line flags (clap): set the method, target and pose, and take a screenshot headless.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::support::{self, Headless};

/// The arm demo's flags (each value range is the panel's).
#[derive(clap::Parser, Debug)]
#[command(
    name = "arm",
    about = "bevy_jacobian_ik: the 4-DOF arm, skinned from its model file, reaching for a target",
    after_help = "Mouse: drag the red target with the left button; orbit with the right (or \
                  middle) button; zoom with the wheel. Every control in the panel explains \
                  itself on hover.\n\n\
                  Without a display, run it under Xvfb: \
                  xvfb-run -a cargo run --example arm -- --screenshot arm.png"
)]
pub struct Cli {
    #[command(flatten)]
    common: support::CommonArgs,
    /// λ for damped least squares, 0 to 1
    #[arg(long, value_name = "L", default_value_t = 0.1, allow_negative_numbers = true,
          value_parser = |v: &str| floats::<1>(v, 0.0..=1.0).map(|[l]| l))]
    damping: f32,
    /// Where the target starts, each coordinate -3 to 3 m
    #[arg(long, value_name = "X,Y,Z", default_value = "1.2,1.1,0.5", allow_hyphen_values = true,
          value_parser = |v: &str| floats::<3>(v, -3.0..=3.0).map(Vec3::from_array))]
    target: Vec3,
    /// Start angles θ0..θ3, each -π to π rad (with --no-ik they stay)
    #[arg(long, value_name = "A,B,C,D", allow_hyphen_values = true,
          value_parser = |v: &str| floats::<4>(v, -core::f32::consts::PI..=core::f32::consts::PI))]
    pose: Option<[f32; 4]>,
    /// Bone lengths, each 0.4 to 1.5 m (default 1,0.8,0.6)
    #[arg(long, value_name = "L0,L1,L2",
          value_parser = |v: &str| floats::<3>(v, 0.4..=1.5))]
    lengths: Option<[f32; 3]>,
    /// Start with IK off: the sliders drive the joints
    #[arg(long)]
    no_ik: bool,
    /// Start with joint limits on (drawn as arcs with --gizmos)
    #[arg(long)]
    limits: bool,
    /// The arm follows the drone instead of the target
    #[arg(long)]
    follow: bool,
    /// Show the other method's arm, translucent, for the same target
    #[arg(long)]
    compare: bool,
    /// Colour the mesh by bone weight
    #[arg(long)]
    weights: bool,
    /// Draw the skeleton gizmos
    #[arg(long)]
    gizmos: bool,
    /// Draw the manipulability ellipsoid
    #[arg(long)]
    ellipsoid: bool,
    /// Print the panel's controls as these flags set it up, one per line, and exit (no window)
    #[arg(long)]
    list_controls: bool,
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
    pub list_controls: bool,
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
            list_controls: false,
            headless: Headless::default(),
        }
    }
}

impl Options {
    /// The options the command line asks for.
    pub fn from_cli(cli: Cli) -> Self {
        Self {
            method: cli.common.method.into(),
            damping: cli.damping,
            target: cli.target,
            pose: cli.pose,
            ik: !cli.no_ik,
            limits: cli.limits,
            follow: cli.follow,
            compare: cli.compare,
            weights: cli.weights,
            lengths: cli.lengths,
            gizmos: cli.gizmos,
            ellipsoid: cli.ellipsoid,
            list_controls: cli.list_controls,
            headless: cli.common.headless(),
        }
    }
}

/// `N` comma-separated finite numbers, each within `range` (a flag's value parser).
pub fn floats<const N: usize>(
    value: &str,
    range: core::ops::RangeInclusive<f32>,
) -> Result<[f32; N], String> {
    let parts: Vec<f32> = value
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let parts: [f32; N] = parts
        .try_into()
        .map_err(|_| format!("takes {N} comma-separated numbers"))?;
    match parts.iter().find(|p| !range.contains(p)) {
        Some(p) => Err(format!(
            "{p} is outside {} to {} (the panel's range)",
            range.start(),
            range.end()
        )),
        None => Ok(parts),
    }
}

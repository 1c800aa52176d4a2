//! `arm model …`: inspect a robot: its description, kinematics and dynamics at a joint state.
//!
//! ```text
//! arm model show    --robot NAME_OR_FILE [--json]
//! arm model fk      --robot R --q Q [--json]                      tool pose T (4×4, m) and link frames
//! arm model ik      --robot R --xyz X,Y,Z [--rpy R,P,Y | --rpy-deg …] [--seed Q] [--all] [--json]
//! arm model id      --robot R --q Q [--qd QD] [--qdd QDD] [--no-friction] [--json]   τ (N·m)
//! arm model mass    --robot R --q Q [--json]                      M (kg·m²)
//! arm model gravity --robot R --q Q [--json]                      G (N·m)
//! arm model fd      --robot R --q Q [--qd QD] [--tau TAU] [--no-friction] [--json]   q̈ (rad/s²)
//! arm model export-urdf --robot R [--out FILE]                    the robot as URDF
//! ```
//!
//! `--robot` takes a built-in name, a robot TOML file or a URDF file (`--tip LINK` names the end
//! of a URDF's chain; URDF options may also follow a `#`: `arm.urdf#tip=tool0,no-friction`).
//!
//! Joint vectors are comma-separated radians, one value per joint (`--q=-0.1,0.2,0,0,0,0`, or
//! `--q -0.1,…`: values may start with `-`). Omitted `--qd`, `--qdd`, `--tau`, `--seed` are zero.
//! `--json` prints one object: `{"T": [[4×4]], …}`, `{"q": […]}`, `{"tau": […]}`, `{"M": [[…]]}`,
//! `{"qdd": […]}`. Stages: parse (clap), validate (robot file, vectors: nothing is computed on
//! bad input, [`CliError::BadInput`] names the flag and quotes the value), compute, print.

//!
//! Files: this one (arguments, dispatch, parsing and output helpers), `show.rs` (the
//! description), `kinematics.rs` (fk, ik), `dynamics.rs` (id, mass, gravity, fd), `export.rs`
//! (export-urdf).

mod dynamics;
mod export;
mod kinematics;
mod show;
#[cfg(test)]
mod tests;

use crate::CliError;
use arm_model::{JointVector, Robot, Transform};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::io::Write as _;

/// `arm model` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Print the robot description: D-H table, limits, inertial parameters, friction, tool.
    Show(ShowArgs),
    /// Forward kinematics: the tool pose in the base frame, and every link frame.
    Fk(StateArgs),
    /// Inverse kinematics: joint angles that put the tool at a pose (nearest --seed).
    Ik(IkArgs),
    /// Inverse dynamics: τ = M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇), N·m.
    Id(DynamicsArgs),
    /// The joint-space mass matrix M(q), armature included, kg·m².
    Mass(StateArgs),
    /// The gravity torque G(q), N·m.
    Gravity(StateArgs),
    /// Forward dynamics: q̈ = M⁻¹ (τ − C q̇ − G − F), rad/s².
    Fd(DynamicsArgs),
    /// Write the robot as URDF (a built-in, a TOML or a URDF file); importing it gives the same
    /// kinematics and dynamics.
    ExportUrdf(ExportArgs),
}

/// Arguments of `arm model export-urdf`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// Built-in name (puma560, paper6, ur5, planar2, arm3), a robot TOML or a URDF file.
    #[arg(long, value_name = "NAME_OR_FILE")]
    pub robot: String,
    /// The end of a URDF robot's chain (default: the end of the longest chain).
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// Write to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<std::path::PathBuf>,
}

/// The robot and output format, common to every subcommand.
#[derive(Debug, clap::Args)]
pub struct RobotArgs {
    /// Built-in name (puma560, paper6, ur5, planar2, arm3), a robot TOML or a URDF file.
    #[arg(long, value_name = "NAME_OR_FILE")]
    pub robot: String,
    /// The end of a URDF robot's chain (default: the end of the longest chain).
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `arm model show`.
#[derive(Debug, clap::Args)]
pub struct ShowArgs {
    /// Robot and format.
    #[command(flatten)]
    pub robot: RobotArgs,
}

/// A robot and a joint position.
#[derive(Debug, clap::Args)]
pub struct StateArgs {
    /// Robot and format.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Joint positions, rad, comma-separated (one per joint).
    #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,…")]
    pub q: String,
}

/// A robot, a joint state and the dynamics terms.
#[derive(Debug, clap::Args)]
pub struct DynamicsArgs {
    /// Robot, format and joint positions.
    #[command(flatten)]
    pub state: StateArgs,
    /// Joint velocities, rad/s (default 0).
    #[arg(long, allow_hyphen_values = true, value_name = "QD1,…")]
    pub qd: Option<String>,
    /// Joint accelerations, rad/s² (`id` only; default 0).
    #[arg(long, allow_hyphen_values = true, value_name = "QDD1,…")]
    pub qdd: Option<String>,
    /// Joint torques, N·m (`fd` only; default 0).
    #[arg(long, allow_hyphen_values = true, value_name = "TAU1,…")]
    pub tau: Option<String>,
    /// Leave viscous and Coulomb friction out.
    #[arg(long)]
    pub no_friction: bool,
}

/// Arguments of `arm model ik`.
#[derive(Debug, clap::Args)]
pub struct IkArgs {
    /// Robot and format.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Target tool position in the base frame, m.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub xyz: String,
    /// Target tool orientation: roll, pitch, yaw in rad (R = Rz(yaw) Ry(pitch) Rx(roll)); default 0.
    /// Ignored for arms with fewer than 6 joints (position-only IK).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "R,P,Y",
        conflicts_with = "rpy_deg"
    )]
    pub rpy: Option<String>,
    /// The same in degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "R,P,Y")]
    pub rpy_deg: Option<String>,
    /// The joint angles to stay near, rad (default 0).
    #[arg(long, allow_hyphen_values = true, value_name = "Q1,…")]
    pub seed: Option<String>,
    /// Print every closed-form branch (PUMA-type arms only) instead of the nearest solution.
    #[arg(long)]
    pub all: bool,
}

/// Runs an `arm model` subcommand.
pub fn run(cmd: ModelCommand) -> Result<(), CliError> {
    let text = render(&cmd)?;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::Io(format!("cannot write to stdout: {e}"))),
    }
}

/// The text `run` prints (ends with a newline).
/// The text `run` prints (ends with a newline).
pub fn render(cmd: &ModelCommand) -> Result<String, CliError> {
    match cmd {
        ModelCommand::Show(a) => show::show(a),
        ModelCommand::Fk(a) => kinematics::fk(a),
        ModelCommand::Ik(a) => kinematics::ik(a),
        ModelCommand::Id(a) => dynamics::id(a),
        ModelCommand::Mass(a) => dynamics::mass(a),
        ModelCommand::Gravity(a) => dynamics::gravity(a),
        ModelCommand::Fd(a) => dynamics::fd(a),
        ModelCommand::ExportUrdf(a) => export::export(a),
    }
}

pub(super) fn load(a: &RobotArgs) -> Result<Robot, CliError> {
    load_spec(&a.robot, a.tip.as_deref())
}

/// Loads `--robot`, with `--tip` added to a URDF spec's options.
pub(super) fn load_spec(robot: &str, tip: Option<&str>) -> Result<Robot, CliError> {
    let spec = match tip {
        None => robot.to_string(),
        Some(tip) => {
            let (path, mut options) = arm_model::urdf::split_spec(robot)
                .map_err(|e| CliError::BadInput(format!("--robot: {e}")))?;
            options.tip = Some(tip.to_string());
            arm_model::urdf::spec_with_options(path, &options)
        }
    };
    Robot::load(&spec).map_err(|e| CliError::BadInput(format!("--robot: {e}")))
}

pub(super) fn optional_vector(
    flag: &str,
    text: Option<&str>,
    robot: &Robot,
) -> Result<JointVector, CliError> {
    match text {
        Some(t) => parse_joint_vector(flag, t, robot),
        None => Ok(JointVector::zeros()),
    }
}
/// Largest magnitude [`parse_numbers`] accepts (rad, rad/s, rad/s², N·m, m, deg alike): past it
/// a value is a typo, and the dynamics would only print infinities.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// Parses `text` as comma-separated finite numbers of magnitude at most [`MAX_MAGNITUDE`]
/// (spaces allowed around commas).
pub fn parse_numbers(flag: &str, text: &str) -> Result<Vec<f64>, CliError> {
    if text.trim().is_empty() {
        return Err(CliError::BadInput(format!(
            "{flag}: empty value: expected comma-separated numbers"
        )));
    }
    text.split(',')
        .map(|item| {
            let item = item.trim();
            match item.parse::<f64>() {
                Ok(x) if x.is_finite() && x.abs() <= MAX_MAGNITUDE => Ok(x),
                Ok(x) if x.is_finite() => Err(CliError::BadInput(format!(
                    "{flag}: '{item}' in '{text}' is out of range: expected |value| <= {MAX_MAGNITUDE:e}"
                ))),
                _ => Err(CliError::BadInput(format!(
                    "{flag}: '{item}' in '{text}' is not a finite number"
                ))),
            }
        })
        .collect()
}

/// Parses a joint vector: exactly `robot.n()` comma-separated numbers.
pub fn parse_joint_vector(flag: &str, text: &str, robot: &Robot) -> Result<JointVector, CliError> {
    let values = parse_numbers(flag, text)?;
    if values.len() != robot.n() {
        return Err(CliError::BadInput(format!(
            "{flag}: '{text}' has {} value{}, robot '{}' has {} joints",
            values.len(),
            if values.len() == 1 { "" } else { "s" },
            robot.name,
            robot.n()
        )));
    }
    let mut v = JointVector::zeros();
    v.as_mut_slice()[..values.len()].copy_from_slice(&values);
    Ok(v)
}

pub(super) fn parse_triple(flag: &str, text: &str) -> Result<[f64; 3], CliError> {
    let v = parse_numbers(flag, text)?;
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
        CliError::BadInput(format!(
            "{flag}: '{text}' has {} values, expected 3",
            v.len()
        ))
    })
}

pub(super) fn json_line(v: &Value) -> String {
    let mut s = v.to_string();
    s.push('\n');
    s
}

pub(super) fn matrix4(t: &Transform) -> Value {
    let m = t.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| m[(i, j)]).collect())
        .collect();
    json!(rows)
}

pub(super) fn fmt_vec(v: &[f64], n: usize) -> String {
    let items: Vec<String> = v[..n].iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", items.join(", "))
}

pub(super) fn vector_output(
    json: bool,
    key: &str,
    symbol: &str,
    unit: &str,
    v: &JointVector,
    n: usize,
) -> String {
    if json {
        return json_line(&json!({ key: &v.as_slice()[..n] }));
    }
    let mut s = String::new();
    for (i, x) in v.as_slice()[..n].iter().enumerate() {
        let _ = writeln!(s, "{symbol}{} = {x:>12.6} {unit}", i + 1);
    }
    s
}

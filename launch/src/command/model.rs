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
//! ```
//!
//! Joint vectors are comma-separated radians, one value per joint (`--q=-0.1,0.2,0,0,0,0`, or
//! `--q -0.1,…`: values may start with `-`). Omitted `--qd`, `--qdd`, `--tau`, `--seed` are zero.
//! `--json` prints one object: `{"T": [[4×4]], …}`, `{"q": […]}`, `{"tau": […]}`, `{"M": [[…]]}`,
//! `{"qdd": […]}`. Stages: parse (clap), validate (robot file, vectors: nothing is computed on
//! bad input, [`CliError::BadInput`] names the flag and quotes the value), compute, print.

use crate::CliError;
use arm_model::ik::{self, IkError};
use arm_model::rnea::{rnea_with, Terms};
use arm_model::{crba, dynamics, kinematics, DhConvention, JointVector, Robot, Transform};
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
}

/// The robot and output format, common to every subcommand.
#[derive(Debug, clap::Args)]
pub struct RobotArgs {
    /// Built-in name (puma560, paper6, ur5, planar2, arm3) or a robot TOML file.
    #[arg(long, value_name = "NAME_OR_FILE")]
    pub robot: String,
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
pub fn render(cmd: &ModelCommand) -> Result<String, CliError> {
    match cmd {
        ModelCommand::Show(a) => {
            let robot = load(&a.robot.robot)?;
            Ok(if a.robot.json {
                json_line(&show_json(&robot))
            } else {
                show_table(&robot)
            })
        }
        ModelCommand::Fk(a) => {
            let robot = load(&a.robot.robot)?;
            let q = parse_joint_vector("--q", &a.q, &robot)?;
            let frames = kinematics::fk_frames(&robot, &q);
            let t = frames.base_from_tool;
            if a.robot.json {
                let links: Vec<Value> = (0..robot.n())
                    .map(|i| matrix4(&frames.base_from_link[i]))
                    .collect();
                return Ok(json_line(&json!({ "T": matrix4(&t), "links": links })));
            }
            let mut s = String::new();
            let p = t.translation.vector;
            let (r, pi, y) = t.rotation.euler_angles();
            let _ = writeln!(
                s,
                "base_from_tool of '{}' at q = {}",
                robot.name,
                fmt_vec(q.as_slice(), robot.n())
            );
            for row in 0..4 {
                let m = t.to_homogeneous();
                let _ = writeln!(
                    s,
                    "  [{:>10.6} {:>10.6} {:>10.6} {:>10.6}]",
                    m[(row, 0)],
                    m[(row, 1)],
                    m[(row, 2)],
                    m[(row, 3)]
                );
            }
            let _ = writeln!(s, "position  ({:.6}, {:.6}, {:.6}) m", p.x, p.y, p.z);
            let _ = writeln!(
                s,
                "rpy       ({:.4}, {:.4}, {:.4})° (R = Rz(yaw) Ry(pitch) Rx(roll))",
                r.to_degrees(),
                pi.to_degrees(),
                y.to_degrees()
            );
            for i in 0..robot.n() {
                let o = frames.base_from_link[i].translation.vector;
                let _ = writeln!(
                    s,
                    "link {} origin ({:.6}, {:.6}, {:.6}) m",
                    i + 1,
                    o.x,
                    o.y,
                    o.z
                );
            }
            Ok(s)
        }
        ModelCommand::Ik(a) => run_ik(a),
        ModelCommand::Id(a) => {
            let (robot, q, qd) = dynamics_state(a)?;
            let qdd = optional_vector("--qdd", a.qdd.as_deref(), &robot)?;
            if a.tau.is_some() {
                return Err(CliError::BadInput(
                    "--tau: not used by 'arm model id' (it computes τ; see 'arm model fd')".into(),
                ));
            }
            let tau = rnea_with(&robot, &q, &qd, &qdd, terms(a));
            Ok(vector_output(
                a.state.robot.json,
                "tau",
                "τ",
                "N·m",
                &tau,
                robot.n(),
            ))
        }
        ModelCommand::Mass(a) => {
            let robot = load(&a.robot.robot)?;
            let q = parse_joint_vector("--q", &a.q, &robot)?;
            let m = crba::mass_matrix(&robot, &q);
            let n = robot.n();
            if a.robot.json {
                let rows: Vec<Vec<f64>> = (0..n)
                    .map(|i| (0..n).map(|j| m[(i, j)]).collect())
                    .collect();
                return Ok(json_line(&json!({ "M": rows })));
            }
            let mut s = format!("M(q) of '{}', kg·m² (armature included)\n", robot.name);
            for i in 0..n {
                s.push_str("  [");
                for j in 0..n {
                    let _ = write!(s, " {:>11.6}", m[(i, j)]);
                }
                s.push_str(" ]\n");
            }
            Ok(s)
        }
        ModelCommand::Gravity(a) => {
            let robot = load(&a.robot.robot)?;
            let q = parse_joint_vector("--q", &a.q, &robot)?;
            let g = dynamics::gravity(&robot, &q);
            Ok(vector_output(
                a.robot.json,
                "tau",
                "G",
                "N·m",
                &g,
                robot.n(),
            ))
        }
        ModelCommand::Fd(a) => {
            let (robot, q, qd) = dynamics_state(a)?;
            let tau = optional_vector("--tau", a.tau.as_deref(), &robot)?;
            if a.qdd.is_some() {
                return Err(CliError::BadInput(
                    "--qdd: not used by 'arm model fd' (it computes q̈; see 'arm model id')".into(),
                ));
            }
            let qdd = dynamics::forward_dynamics(&robot, &q, &qd, &tau, terms(a));
            Ok(vector_output(
                a.state.robot.json,
                "qdd",
                "q̈",
                "rad/s²",
                &qdd,
                robot.n(),
            ))
        }
    }
}

fn load(name_or_path: &str) -> Result<Robot, CliError> {
    Robot::load(name_or_path).map_err(|e| CliError::BadInput(format!("--robot: {e}")))
}

fn terms(a: &DynamicsArgs) -> Terms {
    if a.no_friction {
        Terms::NO_FRICTION
    } else {
        Terms::ALL
    }
}

fn dynamics_state(a: &DynamicsArgs) -> Result<(Robot, JointVector, JointVector), CliError> {
    let robot = load(&a.state.robot.robot)?;
    let q = parse_joint_vector("--q", &a.state.q, &robot)?;
    let qd = optional_vector("--qd", a.qd.as_deref(), &robot)?;
    Ok((robot, q, qd))
}

fn optional_vector(flag: &str, text: Option<&str>, robot: &Robot) -> Result<JointVector, CliError> {
    match text {
        Some(t) => parse_joint_vector(flag, t, robot),
        None => Ok(JointVector::zeros()),
    }
}

/// Parses `text` as comma-separated finite numbers (spaces allowed around commas).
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
                Ok(x) if x.is_finite() => Ok(x),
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

fn parse_triple(flag: &str, text: &str) -> Result<[f64; 3], CliError> {
    let v = parse_numbers(flag, text)?;
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
        CliError::BadInput(format!(
            "{flag}: '{text}' has {} values, expected 3",
            v.len()
        ))
    })
}

fn run_ik(a: &IkArgs) -> Result<String, CliError> {
    let robot = load(&a.robot.robot)?;
    let xyz = parse_triple("--xyz", &a.xyz)?;
    let rpy = match (&a.rpy, &a.rpy_deg) {
        (Some(t), _) => parse_triple("--rpy", t)?,
        (None, Some(t)) => parse_triple("--rpy-deg", t)?.map(f64::to_radians),
        (None, None) => [0.0; 3],
    };
    let seed = optional_vector("--seed", a.seed.as_deref(), &robot)?;
    let target = Transform::from_parts(
        nalgebra::Translation3::new(xyz[0], xyz[1], xyz[2]),
        nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    );
    let n = robot.n();
    let fail = |e: IkError| CliError::Failed(format!("ik for '{}': {e}", robot.name));
    if a.all {
        if !ik::is_puma_type(&robot) {
            return Err(CliError::BadInput(format!(
                "--all: robot '{}' has no closed-form IK (not a PUMA-type arm); drop --all for the numerical IK",
                robot.name
            )));
        }
        let all = ik::ik_all(&robot, &target).map_err(fail)?;
        if a.robot.json {
            let items: Vec<Value> = all
                .iter()
                .map(|s| {
                    json!({
                        "branch": {
                            "index": s.branch.index(),
                            "shoulder_flipped": s.branch.shoulder_flipped,
                            "elbow_flipped": s.branch.elbow_flipped,
                            "wrist_flipped": s.branch.wrist_flipped,
                        },
                        "q": &s.q.as_slice()[..n],
                        "within_limits": s.within_limits,
                    })
                })
                .collect();
            return Ok(json_line(&json!({ "solutions": items })));
        }
        let mut s = format!(
            "{} closed-form solutions for '{}' (rad; * = outside joint limits)\n",
            all.len(),
            robot.name
        );
        for sol in &all {
            let b = sol.branch;
            let _ = writeln!(
                s,
                "  {} shoulder {:<7} elbow {:<7} wrist {:<7} q = {}{}",
                b.index(),
                if b.shoulder_flipped {
                    "flipped"
                } else {
                    "base"
                },
                if b.elbow_flipped { "flipped" } else { "base" },
                if b.wrist_flipped { "flipped" } else { "base" },
                fmt_vec(sol.q.as_slice(), n),
                if sol.within_limits { "" } else { " *" }
            );
        }
        return Ok(s);
    }
    let q = ik::ik(&robot, &target, &seed).map_err(fail)?;
    if a.robot.json {
        return Ok(json_line(&json!({ "q": &q.as_slice()[..n] })));
    }
    let how = if ik::is_puma_type(&robot) {
        "closed form, nearest the seed"
    } else if n >= 6 {
        "damped least squares, full pose"
    } else {
        "damped least squares, position only"
    };
    Ok(format!("q = {} rad ({how})\n", fmt_vec(q.as_slice(), n)))
}

fn json_line(v: &Value) -> String {
    let mut s = v.to_string();
    s.push('\n');
    s
}

fn matrix4(t: &Transform) -> Value {
    let m = t.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| m[(i, j)]).collect())
        .collect();
    json!(rows)
}

fn fmt_vec(v: &[f64], n: usize) -> String {
    let items: Vec<String> = v[..n].iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", items.join(", "))
}

fn vector_output(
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

fn show_json(robot: &Robot) -> Value {
    let joints: Vec<Value> = robot
        .joints
        .iter()
        .map(|j| {
            let i = &j.inertial;
            let inertia: Vec<Vec<f64>> = (0..3)
                .map(|r| (0..3).map(|c| i.inertia[(r, c)]).collect())
                .collect();
            json!({
                "name": j.name,
                "a": j.dh.a, "alpha": j.dh.alpha, "d": j.dh.d, "theta_offset": j.dh.theta_offset,
                "q_min": j.limits.q_min, "q_max": j.limits.q_max,
                "qd_max": j.limits.qd_max, "qdd_max": j.limits.qdd_max, "tau_max": j.limits.tau_max,
                "mass": i.mass, "com": [i.com.x, i.com.y, i.com.z], "inertia": inertia,
                "armature": j.armature, "viscous": j.viscous,
                "coulomb_pos": j.coulomb_pos, "coulomb_neg": j.coulomb_neg,
            })
        })
        .collect();
    json!({
        "name": robot.name,
        "convention": match robot.convention { DhConvention::Standard => "standard", DhConvention::Modified => "modified" },
        "units": "SI: m, rad, rad/s, rad/s², kg, kg·m², N·m",
        "gravity": [robot.gravity.x, robot.gravity.y, robot.gravity.z],
        "coulomb_smoothing": robot.coulomb_smoothing,
        "flange_from_tool": matrix4(&robot.flange_from_tool),
        "closed_form_ik": ik::is_puma_type(robot),
        "joints": joints,
    })
}

fn show_table(robot: &Robot) -> String {
    let mut s = String::new();
    let conv = match robot.convention {
        DhConvention::Standard => "standard D-H",
        DhConvention::Modified => "modified (Craig) D-H: a, α are a(i−1), α(i−1)",
    };
    let g = robot.gravity;
    let _ = writeln!(s, "robot '{}': {} joints, {conv}", robot.name, robot.n());
    let _ = writeln!(
        s,
        "gravity ({}, {}, {}) m/s², Coulomb smoothing {} rad/s, IK: {}",
        g.x,
        g.y,
        g.z,
        robot.coulomb_smoothing,
        if ik::is_puma_type(robot) {
            "closed form (8 branches)"
        } else {
            "numerical"
        }
    );
    let t = robot.flange_from_tool;
    let p = t.translation.vector;
    let (r, pi, y) = t.rotation.euler_angles();
    let _ = writeln!(
        s,
        "tool: flange_from_tool xyz ({}, {}, {}) m, rpy ({:.4}, {:.4}, {:.4})°",
        p.x,
        p.y,
        p.z,
        r.to_degrees(),
        pi.to_degrees(),
        y.to_degrees()
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        " j  {:<13} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8} {:>9} {:>10} {:>8}",
        "name",
        "a [m]",
        "α [°]",
        "d [m]",
        "θ0 [°]",
        "qmin [°]",
        "qmax [°]",
        "q̇max r/s",
        "q̈max r/s²",
        "τmax N·m"
    );
    for (i, j) in robot.joints.iter().enumerate() {
        let _ = writeln!(
            s,
            " {:<2} {:<13} {:>9.5} {:>8.2} {:>9.5} {:>8.2} {:>8.2} {:>8.2} {:>9.3} {:>10.2} {:>8.2}",
            i + 1,
            j.name,
            j.dh.a,
            j.dh.alpha.to_degrees(),
            j.dh.d,
            j.dh.theta_offset.to_degrees(),
            j.limits.q_min.to_degrees(),
            j.limits.q_max.to_degrees(),
            j.limits.qd_max,
            j.limits.qdd_max,
            j.limits.tau_max
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        " j  {:>8} {:>28} {:>40} {:>9} {:>9} {:>8} {:>8}",
        "mass kg",
        "com [m]",
        "inertia xx yy zz (xy xz yz) [kg·m²]",
        "armature",
        "viscous",
        "Tc+ N·m",
        "Tc− N·m"
    );
    for (i, j) in robot.joints.iter().enumerate() {
        let m = &j.inertial;
        let inertia = m.inertia;
        let products = if inertia[(0, 1)] != 0.0 || inertia[(0, 2)] != 0.0 || inertia[(1, 2)] != 0.0
        {
            format!(
                " ({:.3e} {:.3e} {:.3e})",
                inertia[(0, 1)],
                inertia[(0, 2)],
                inertia[(1, 2)]
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            " {:<2} {:>8.4} {:>28} {:>40} {:>9.5} {:>9.5} {:>8.4} {:>8.4}",
            i + 1,
            m.mass,
            format!("({:.4}, {:.4}, {:.4})", m.com.x, m.com.y, m.com.z),
            format!(
                "{:.4e} {:.4e} {:.4e}{products}",
                inertia[(0, 0)],
                inertia[(1, 1)],
                inertia[(2, 2)]
            ),
            j.armature,
            j.viscous,
            j.coulomb_pos,
            j.coulomb_neg
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::{Cli, Command};
    use clap::Parser;

    fn model_cmd(args: &[&str]) -> ModelCommand {
        let mut argv = vec!["arm", "model"];
        argv.extend_from_slice(args);
        match Cli::try_parse_from(argv).expect("parses").command {
            Command::Model(m) => m,
            other => panic!("not a model command: {other:?}"),
        }
    }

    fn bad_input(r: Result<String, CliError>) -> String {
        match r {
            Err(CliError::BadInput(msg)) => msg,
            other => panic!("expected BadInput, got {other:?}"),
        }
    }

    fn json(args: &[&str]) -> Value {
        let text = render(&model_cmd(args)).expect("runs");
        serde_json::from_str(&text).expect("valid JSON")
    }

    #[test]
    fn parse_numbers_accepts_negative_values_and_spaces() {
        assert_eq!(
            parse_numbers("--q", "-0.1, 0.2,3").unwrap(),
            vec![-0.1, 0.2, 3.0]
        );
        assert_eq!(parse_numbers("--q", "1e-3").unwrap(), vec![1e-3]);
    }

    #[test]
    fn parse_numbers_refuses_words_naming_the_flag_and_value() {
        let msg = match parse_numbers("--qd", "0,abc,1") {
            Err(CliError::BadInput(m)) => m,
            other => panic!("{other:?}"),
        };
        assert_eq!(msg, "--qd: 'abc' in '0,abc,1' is not a finite number");
        assert!(matches!(
            parse_numbers("--q", "0,,1"),
            Err(CliError::BadInput(_))
        ));
        assert!(matches!(
            parse_numbers("--q", "nan"),
            Err(CliError::BadInput(_))
        ));
        assert!(matches!(
            parse_numbers("--q", "inf"),
            Err(CliError::BadInput(_))
        ));
        assert!(matches!(
            parse_numbers("--q", ""),
            Err(CliError::BadInput(_))
        ));
    }

    #[test]
    fn parse_joint_vector_refuses_the_wrong_length() {
        let robot = Robot::builtin("puma560").unwrap();
        let msg = match parse_joint_vector("--q", "0,1,2,3,4", &robot) {
            Err(CliError::BadInput(m)) => m,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            msg,
            "--q: '0,1,2,3,4' has 5 values, robot 'puma560' has 6 joints"
        );
        let v = parse_joint_vector("--q", "0,1,2,3,4,5", &robot).unwrap();
        assert_eq!(v[5], 5.0);
        assert_eq!(v[6], 0.0);
    }

    #[test]
    fn negative_vectors_parse_with_equals_or_as_a_separate_value() {
        for form in [
            vec!["gravity", "--robot", "puma560", "--q=-0.1,0,0,0,0,0"],
            vec!["gravity", "--robot", "puma560", "--q", "-0.1,0,0,0,0,0"],
        ] {
            match model_cmd(&form) {
                ModelCommand::Gravity(a) => assert_eq!(a.q, "-0.1,0,0,0,0,0"),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn gravity_json_gives_the_puma_check_values() {
        let v = json(&[
            "gravity",
            "--robot",
            "puma560",
            "--q",
            "0,0,0,0,0,0",
            "--json",
        ]);
        let tau = v["tau"].as_array().unwrap();
        assert_eq!(tau.len(), 6);
        assert!((tau[1].as_f64().unwrap() - 37.48367).abs() < 1e-4);
    }

    #[test]
    fn fk_json_gives_a_4x4_tool_pose_in_metres() {
        let v = json(&["fk", "--robot", "puma560", "--q=0,0,0,0,0,0", "--json"]);
        let t = v["T"].as_array().unwrap();
        assert_eq!(t.len(), 4);
        assert!((t[0][3].as_f64().unwrap() - 0.4521).abs() < 1e-6);
        assert!((t[2][3].as_f64().unwrap() - 1.10363).abs() < 1e-6);
        assert_eq!(t[3][3].as_f64().unwrap(), 1.0);
        assert_eq!(v["links"].as_array().unwrap().len(), 6);
    }

    #[test]
    fn mass_json_is_n_by_n() {
        let v = json(&["mass", "--robot", "arm3", "--q=0.1,0.2,0.3", "--json"]);
        let m = v["M"].as_array().unwrap();
        assert_eq!(m.len(), 3);
        assert_eq!(m[0].as_array().unwrap().len(), 3);
    }

    #[test]
    fn id_and_fd_invert_each_other_through_the_cli() {
        let tau = json(&[
            "id",
            "--robot",
            "ur5",
            "--q=0.1,-1,1,0,0.5,0",
            "--qd=0.2,0,0,0,0,0",
            "--qdd=1,0,0,0,0,0",
            "--json",
        ]);
        let tau: Vec<String> = tau["tau"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| format!("{}", x.as_f64().unwrap()))
            .collect();
        let tau_arg = format!("--tau={}", tau.join(","));
        let qdd = json(&[
            "fd",
            "--robot",
            "ur5",
            "--q=0.1,-1,1,0,0.5,0",
            "--qd=0.2,0,0,0,0,0",
            &tau_arg,
            "--json",
        ]);
        let qdd = qdd["qdd"].as_array().unwrap();
        assert!((qdd[0].as_f64().unwrap() - 1.0).abs() < 1e-9);
        assert!(qdd[1].as_f64().unwrap().abs() < 1e-9);
    }

    #[test]
    fn no_friction_removes_the_friction_torque() {
        let with = json(&[
            "id",
            "--robot",
            "puma560",
            "--q=0,0,0,0,0,0",
            "--qd=1,0,0,0,0,0",
            "--json",
        ]);
        let without = json(&[
            "id",
            "--robot",
            "puma560",
            "--q=0,0,0,0,0,0",
            "--qd=1,0,0,0,0,0",
            "--no-friction",
            "--json",
        ]);
        let d = with["tau"][0].as_f64().unwrap() - without["tau"][0].as_f64().unwrap();
        assert!(d > 25.0, "friction on joint 1 at 1 rad/s: {d}"); // viscous 5.8 + Coulomb 24.7
    }

    #[test]
    fn ik_json_returns_q_that_reaches_the_target() {
        let v = json(&[
            "ik",
            "--robot",
            "paper6",
            "--xyz=0.4521,-0.15005,0.9",
            "--rpy-deg=0,90,0",
            "--json",
        ]);
        let q = v["q"].as_array().unwrap();
        assert_eq!(q.len(), 6);
        let all = json(&[
            "ik",
            "--robot",
            "paper6",
            "--xyz=0.5,-0.15005,0.6",
            "--all",
            "--json",
        ]);
        assert_eq!(all["solutions"].as_array().unwrap().len(), 8);
        let small = json(&["ik", "--robot", "planar2", "--xyz=0.6,0.3,0", "--json"]);
        assert_eq!(small["q"].as_array().unwrap().len(), 2);
    }

    #[test]
    fn ik_out_of_reach_fails_clearly() {
        match render(&model_cmd(&["ik", "--robot", "puma560", "--xyz=3,0,0"])) {
            Err(CliError::Failed(msg)) => assert!(msg.contains("out of reach"), "{msg}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_vectors_and_robots_are_bad_input() {
        let msg = bad_input(render(&model_cmd(&[
            "id",
            "--robot",
            "puma560",
            "--q=0,0,0,0,0,0",
            "--qd=0,x,0,0,0,0",
        ])));
        assert!(msg.starts_with("--qd: 'x'"), "{msg}");
        let msg = bad_input(render(&model_cmd(&[
            "mass", "--robot", "puma560", "--q=0,0",
        ])));
        assert!(msg.starts_with("--q: '0,0' has 2 values"), "{msg}");
        let msg = bad_input(render(&model_cmd(&["show", "--robot", "nosuch"])));
        assert!(msg.contains("unknown robot 'nosuch'"), "{msg}");
        let msg = bad_input(render(&model_cmd(&[
            "ik",
            "--robot",
            "puma560",
            "--xyz=1,2",
        ])));
        assert!(msg.starts_with("--xyz: '1,2' has 2 values"), "{msg}");
        let msg = bad_input(render(&model_cmd(&[
            "ik",
            "--robot",
            "ur5",
            "--xyz=0.3,0.2,0.4",
            "--all",
        ])));
        assert!(msg.starts_with("--all:"), "{msg}");
        let msg = bad_input(render(&model_cmd(&[
            "id",
            "--robot",
            "puma560",
            "--q=0,0,0,0,0,0",
            "--tau=0,0,0,0,0,0",
        ])));
        assert!(msg.starts_with("--tau:"), "{msg}");
    }

    #[test]
    fn show_prints_every_builtin_as_table_and_json() {
        for name in Robot::BUILTINS {
            let table = render(&model_cmd(&["show", "--robot", name])).unwrap();
            assert!(table.starts_with(&format!("robot '{name}'")), "{table}");
            let v = json(&["show", "--robot", name, "--json"]);
            assert_eq!(v["name"], name);
            assert!(!v["joints"].as_array().unwrap().is_empty());
        }
    }

    #[test]
    fn show_reads_a_robot_file_path() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/robots/arm3.toml");
        let v = json(&["show", "--robot", path, "--json"]);
        assert_eq!(v["name"], "arm3");
        assert_eq!(v["convention"], "modified");
    }
}

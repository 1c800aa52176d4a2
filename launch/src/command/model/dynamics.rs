//! `arm model id|mass|gravity|fd`: inverse and forward dynamics, the mass matrix and gravity
//! at a joint state.

use super::{json_line, load, optional_vector, parse_joint_vector, vector_output};
use super::{DynamicsArgs, StateArgs};
use crate::CliError;
use arm_model::rnea::{rnea_with, Terms};
use arm_model::{crba, dynamics, JointVector, Robot};
use serde_json::json;
use std::fmt::Write as _;

/// `arm model id`: inverse dynamics τ, N·m.
pub(super) fn id(a: &DynamicsArgs) -> Result<String, CliError> {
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

/// `arm model mass`: the mass matrix M(q), kg·m².
pub(super) fn mass(a: &StateArgs) -> Result<String, CliError> {
    let robot = load(&a.robot)?;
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

/// `arm model gravity`: the gravity torque G(q), N·m.
pub(super) fn gravity(a: &StateArgs) -> Result<String, CliError> {
    let robot = load(&a.robot)?;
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

/// `arm model fd`: forward dynamics q̈, rad/s².
pub(super) fn fd(a: &DynamicsArgs) -> Result<String, CliError> {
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

fn terms(a: &DynamicsArgs) -> Terms {
    if a.no_friction {
        Terms::NO_FRICTION
    } else {
        Terms::ALL
    }
}

fn dynamics_state(a: &DynamicsArgs) -> Result<(Robot, JointVector, JointVector), CliError> {
    let robot = load(&a.state.robot)?;
    let q = parse_joint_vector("--q", &a.state.q, &robot)?;
    let qd = optional_vector("--qd", a.qd.as_deref(), &robot)?;
    Ok((robot, q, qd))
}

//! `arm model fk` and `arm model ik`: the tool pose at a joint position, and joint positions
//! that put the tool at a pose.

use super::{fmt_vec, json_line, load, matrix4, optional_vector, parse_joint_vector, parse_triple};
use super::{IkArgs, StateArgs};
use crate::CliError;
use arm_model::ik::{self, IkError};
use arm_model::{kinematics, Transform};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `arm model fk`: the tool pose and every link frame.
pub(super) fn fk(a: &StateArgs) -> Result<String, CliError> {
    let robot = load(&a.robot)?;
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

/// `arm model ik`: the nearest solution, or every closed-form branch with `--all`.
pub(super) fn ik(a: &IkArgs) -> Result<String, CliError> {
    let robot = load(&a.robot)?;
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

//! `arm model show`: the robot description (D-H table or, for a URDF import, each joint's
//! origin; limits, inertial parameters, friction, tool) as a table or JSON.

use super::{json_line, load, matrix4, ShowArgs};
use crate::CliError;
use arm_model::{ik, DhConvention, Robot};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// `arm model show`: the description as a table or JSON.
pub(super) fn show(a: &ShowArgs) -> Result<String, CliError> {
    let robot = load(&a.robot)?;
    Ok(if a.robot.json {
        json_line(&show_json(&robot))
    } else {
        show_table(&robot)
    })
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
                "origin": { "xyz": [j.origin.xyz.x, j.origin.xyz.y, j.origin.xyz.z], "rpy": rpy(&j.origin.rot) },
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
        "convention": match robot.convention { DhConvention::Standard => "standard", DhConvention::Modified => "modified", DhConvention::General => "general" },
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
        DhConvention::General => "general form: link(i−1)_from_link(i) = origin · Rz(q)",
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
    if robot.convention == DhConvention::General {
        origin_table(&mut s, robot);
    } else {
        dh_table(&mut s, robot);
    }
    inertial_table(&mut s, robot);
    s
}

/// roll, pitch, yaw (rad) of a rotation matrix, `R = Rz(yaw) Ry(pitch) Rx(roll)`.
fn rpy(m: &arm_model::Mat3) -> [f64; 3] {
    let (r, p, y) = nalgebra::Rotation3::from_matrix_unchecked(*m).euler_angles();
    [r, p, y]
}

/// The general form: each joint's origin (xyz, rpy) and limits.
fn origin_table(s: &mut String, robot: &Robot) {
    let _ = writeln!(
        s,
        " j  {:<20} {:>30} {:>26} {:>8} {:>8} {:>9} {:>10} {:>8}",
        "name",
        "origin xyz [m]",
        "origin rpy [°]",
        "qmin [°]",
        "qmax [°]",
        "q̇max r/s",
        "q̈max r/s²",
        "τmax N·m"
    );
    for (i, j) in robot.joints.iter().enumerate() {
        let (p, r) = (j.origin.xyz, rpy(&j.origin.rot));
        let _ = writeln!(
            s,
            " {:<2} {:<20} {:>30} {:>26} {}",
            i + 1,
            j.name,
            format!("({:.5}, {:.5}, {:.5})", p.x, p.y, p.z),
            format!(
                "({:.2}, {:.2}, {:.2})",
                r[0].to_degrees(),
                r[1].to_degrees(),
                r[2].to_degrees()
            ),
            limit_cells(j)
        );
    }
    let _ = writeln!(s);
}

/// The limit columns of a joint row (qmin, qmax in °; q̇max, q̈max, τmax).
fn limit_cells(j: &arm_model::Joint) -> String {
    let l = &j.limits;
    format!(
        "{:>8.2} {:>8.2} {:>9.3} {:>10.2} {:>8.2}",
        l.q_min.to_degrees(),
        l.q_max.to_degrees(),
        l.qd_max,
        l.qdd_max,
        l.tau_max
    )
}

/// D-H parameters and limits.
fn dh_table(s: &mut String, robot: &Robot) {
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
            " {:<2} {:<13} {:>9.5} {:>8.2} {:>9.5} {:>8.2} {}",
            i + 1,
            j.name,
            j.dh.a,
            j.dh.alpha.to_degrees(),
            j.dh.d,
            j.dh.theta_offset.to_degrees(),
            limit_cells(j)
        );
    }
    let _ = writeln!(s);
}

/// Inertial parameters, armature and friction.
fn inertial_table(s: &mut String, robot: &Robot) {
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
}

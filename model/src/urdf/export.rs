//! [`Robot`] → URDF text ([`to_urdf`]).
//!
//! Links `base_link`, `link1` … `linkN`, `flange` and `tool0`; joint i keeps its name and turns
//! about z of `link{i}`; `flange` is the last link's D-H frame, `tool0` the tool frame. For a
//! standard D-H robot `link{i}` is D-H frame i−1 turned by θ_i (joint i's axis is z of frame
//! i−1) and the link's fixed part `Tz(d) Tx(a) Rx(α)` goes into the next joint's origin; for
//! modified D-H and the general form `link{i}` is link frame i itself. Inertials are written
//! in the D-H frame's axes (`<inertial><origin rpy>`). Armature, asymmetric Coulomb friction,
//! acceleration limits, gravity, the Coulomb smoothing and exempted inertias go into the
//! `<rbf_arm>` element, so that [`Robot::from_urdf_str`] gives back the same kinematics and
//! dynamics.

use super::import::Pose;
use crate::robot::{DhConvention, Joint, Robot};
use crate::{Mat3, Vec3};
use std::fmt::Write;

/// A number as text that parses back to the same f64 (shortest round-trip form).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn vec3(v: &Vec3) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// roll, pitch, yaw with `R = Rz(yaw) Ry(pitch) Rx(roll)`.
fn rpy(r: &Mat3) -> String {
    let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix_unchecked(*r).euler_angles();
    format!("{} {} {}", num(roll), num(pitch), num(yaw))
}

fn origin(p: &Pose) -> String {
    format!("<origin xyz=\"{}\" rpy=\"{}\"/>", vec3(&p.pos), rpy(&p.rot))
}

fn rot_x(alpha: f64) -> Mat3 {
    let (s, c) = crate::trig::sin_cos_exact(alpha);
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_z(theta: f64) -> Mat3 {
    let (s, c) = crate::trig::sin_cos_exact(theta);
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Standard D-H: the fixed part after joint i, `Tz(d) Tx(a) Rx(α)`.
fn std_fixed(j: &Joint) -> Pose {
    Pose {
        rot: rot_x(j.dh.alpha),
        pos: Vec3::new(j.dh.a, 0.0, j.dh.d),
    }
}

/// Per joint: (origin of joint i in link i−1, the D-H (inertial) frame of link i in URDF link
/// i), and the flange in the last URDF link.
fn frames(robot: &Robot) -> (Vec<(Pose, Pose)>, Pose) {
    let mut out = Vec::with_capacity(robot.n());
    let mut prev_fixed = Pose::IDENTITY;
    for j in &robot.joints {
        let offset = Pose {
            rot: rot_z(j.dh.theta_offset),
            pos: Vec3::zeros(),
        };
        match robot.convention {
            DhConvention::Standard => {
                out.push((prev_fixed.then(&offset), std_fixed(j)));
                prev_fixed = std_fixed(j);
            }
            DhConvention::Modified => {
                let (sa, ca) = crate::trig::sin_cos_exact(j.dh.alpha);
                let fixed = Pose {
                    rot: rot_x(j.dh.alpha),
                    pos: Vec3::new(j.dh.a, -sa * j.dh.d, ca * j.dh.d),
                };
                out.push((fixed.then(&offset), Pose::IDENTITY));
            }
            DhConvention::General => {
                let fixed = Pose {
                    rot: j.origin.rot,
                    pos: j.origin.xyz,
                };
                out.push((fixed.then(&offset), Pose::IDENTITY));
            }
        }
    }
    let flange = match robot.convention {
        DhConvention::Standard => prev_fixed,
        _ => Pose::IDENTITY,
    };
    (out, flange)
}

/// The robot as URDF text (the module doc says how frames are laid out).
pub fn to_urdf(robot: &Robot) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        w,
        "<!-- {} exported by `arm model export-urdf`; units m, kg, kg·m², rad, N·m. -->",
        robot.name
    );
    let _ = writeln!(w, "<robot name=\"{}\">", robot.name);
    let _ = writeln!(w, "  <link name=\"base_link\"/>");
    let (frames, flange) = frames(robot);
    for (i, (j, (joint_origin, dh_frame))) in robot.joints.iter().zip(&frames).enumerate() {
        let parent = if i == 0 {
            "base_link".to_string()
        } else {
            format!("link{i}")
        };
        let link = format!("link{}", i + 1);
        let m = &j.inertial;
        let com = dh_frame.pos + dh_frame.rot * m.com;
        let inertial = Pose {
            rot: dh_frame.rot,
            pos: com,
        };
        let t = &m.inertia;
        let _ = writeln!(
            w,
            "  <link name=\"{link}\">\n    <inertial>\n      {}",
            origin(&inertial)
        );
        let _ = writeln!(w, "      <mass value=\"{}\"/>", num(m.mass));
        let _ = writeln!(
            w,
            "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>\n    </inertial>\n  </link>",
            num(t[(0, 0)]),
            num(t[(0, 1)]),
            num(t[(0, 2)]),
            num(t[(1, 1)]),
            num(t[(1, 2)]),
            num(t[(2, 2)])
        );
        let _ = writeln!(w, "  <joint name=\"{}\" type=\"revolute\">", j.name);
        let _ = writeln!(w, "    {}", origin(joint_origin));
        let _ = writeln!(
            w,
            "    <parent link=\"{parent}\"/>\n    <child link=\"{link}\"/>"
        );
        let _ = writeln!(w, "    <axis xyz=\"0 0 1\"/>");
        let l = &j.limits;
        let _ = writeln!(
            w,
            "    <limit lower=\"{}\" upper=\"{}\" velocity=\"{}\" effort=\"{}\"/>",
            num(l.q_min),
            num(l.q_max),
            num(l.qd_max),
            num(l.tau_max)
        );
        let _ = writeln!(
            w,
            "    <dynamics damping=\"{}\" friction=\"{}\"/>\n  </joint>",
            num(j.viscous),
            num(j.coulomb_pos)
        );
    }
    let tool = Pose {
        rot: robot
            .flange_from_tool
            .rotation
            .to_rotation_matrix()
            .into_inner(),
        pos: robot.flange_from_tool.translation.vector,
    };
    let _ = writeln!(w, "  <link name=\"flange\"/>\n  <link name=\"tool0\"/>");
    let _ = writeln!(
        w,
        "  <joint name=\"flange_joint\" type=\"fixed\">\n    {}\n    <parent link=\"link{}\"/>\n    <child link=\"flange\"/>\n  </joint>",
        origin(&flange),
        robot.n()
    );
    let _ = writeln!(
        w,
        "  <joint name=\"tool_joint\" type=\"fixed\">\n    {}\n    <parent link=\"flange\"/>\n    <child link=\"tool0\"/>\n  </joint>",
        origin(&tool)
    );
    let _ = writeln!(
        w,
        "  <rbf_arm gravity=\"{}\" coulomb_smoothing=\"{}\">",
        vec3(&robot.gravity),
        num(robot.coulomb_smoothing)
    );
    for j in &robot.joints {
        let inertia = &j.inertial.inertia;
        let exempt = if crate::robot_file::inertia_problem(j.inertial.mass, inertia, false).is_err()
        {
            format!(" inertia_exemption=\"carried over from {}\"", robot.name)
        } else {
            String::new()
        };
        let _ = writeln!(
            w,
            "    <joint name=\"{}\" armature=\"{}\" coulomb_neg=\"{}\" qdd_max=\"{}\"{exempt}/>",
            j.name,
            num(j.armature),
            num(j.coulomb_neg),
            num(j.limits.qdd_max)
        );
    }
    let _ = writeln!(w, "  </rbf_arm>\n</robot>");
    s
}

//! URDF → [`Robot`] in the general joint form (the rules are in the module doc of
//! [`crate::urdf`]).

use super::extension;
use super::tree::{is_movable, Tree};
use super::{fault, Mesh, UrdfOptions};
use crate::robot::{Dh, DhConvention, Inertial, Joint, JointLimits, Origin, Robot};
use crate::{Mat3, RobotLoadError, Transform, Vec3};
use urdf_rs::JointType;

/// Acceleration limit when the URDF gives none, rad/s² (ASSUMED, as for the built-in UR5).
const DEFAULT_QDD_MAX: f64 = 15.0;

/// A rigid transform as a rotation matrix and a translation (m).
#[derive(Debug, Clone, Copy)]
pub(super) struct Pose {
    pub rot: Mat3,
    pub pos: Vec3,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rot: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        pos: Vec3::new(0.0, 0.0, 0.0),
    };

    /// A URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn of(p: &urdf_rs::Pose) -> Pose {
        Pose {
            rot: rpy_matrix(p.rpy[0], p.rpy[1], p.rpy[2]),
            pos: Vec3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        }
    }

    /// `self · other`.
    pub fn then(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            pos: self.pos + self.rot * other.pos,
        }
    }

    /// `Rᵀ · self`: the same pose seen from a frame turned by `r`.
    fn seen_from(&self, r: &Mat3) -> Pose {
        Pose {
            rot: r.tr_mul(&self.rot),
            pos: r.tr_mul(&self.pos),
        }
    }

    fn transform(&self) -> Transform {
        crate::kinematics::to_isometry(&self.rot, &self.pos)
    }
}

/// `Rz(yaw) Ry(pitch) Rx(roll)`, with exact zeros for zero angles.
fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Mat3 {
    let rx = |a: f64| {
        let (s, c) = crate::trig::sin_cos_exact(a);
        Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    };
    let ry = |a: f64| {
        let (s, c) = crate::trig::sin_cos_exact(a);
        Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    };
    let rz = |a: f64| {
        let (s, c) = crate::trig::sin_cos_exact(a);
        Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    };
    rz(yaw) * ry(pitch) * rx(roll)
}

/// The rotation taking z onto the unit vector `axis` (the smallest one; exact for ±x, ±y, ±z).
fn align_z(axis: &Vec3) -> Mat3 {
    let c = axis.z;
    if c <= -1.0 + 1e-15 {
        return Mat3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    }
    let v = Vec3::z().cross(axis);
    let k = Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0);
    Mat3::identity() + k + k * k * (1.0 / (1.0 + c))
}

/// The links of one rigid body: `start` and everything hanging from it except through
/// `stop` (the next chain joint), each with its pose in `start`'s frame (joints at 0).
fn body_links(tree: &Tree, start: usize, stop: Option<usize>) -> Vec<(usize, Pose)> {
    let mut out = Vec::new();
    let mut stack = vec![(start, Pose::IDENTITY)];
    while let Some((link, pose)) = stack.pop() {
        out.push((link, pose));
        for &j in tree.child_joints[link].iter().rev() {
            if Some(j) != stop {
                let o = Pose::of(&tree.urdf.joints[j].origin);
                stack.push((tree.ends[j].1, pose.then(&o)));
            }
        }
    }
    out
}

/// The merged inertial of a body in its (URDF) frame, each link's inertial checked.
fn merge_inertial(
    tree: &Tree,
    links: &[(usize, Pose)],
    exempt: bool,
    origin: &str,
) -> Result<Inertial, RobotLoadError> {
    let mut parts = Vec::with_capacity(links.len());
    for &(l, pose) in links {
        let link = &tree.urdf.links[l];
        let i = &link.inertial;
        let element = format!("link '{}'", link.name);
        let mass = i.mass.value;
        if !mass.is_finite() || mass < 0.0 {
            return Err(fault(
                origin,
                element,
                format!("<mass value=\"{mass}\"> must be finite and ≥ 0 (kg)"),
            ));
        }
        let t = &i.inertia;
        let inertia = Mat3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        if inertia.iter().any(|x| !x.is_finite()) {
            return Err(fault(
                origin,
                element,
                "an inertia entry is not finite".into(),
            ));
        }
        crate::robot_file::inertia_problem(mass, &inertia, exempt)
            .map_err(|reason| fault(origin, element, format!("<inertial>: {reason}")))?;
        let at = pose.then(&Pose::of(&i.origin));
        parts.push((mass, at.pos, at.rot * inertia * at.rot.transpose()));
    }
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = if mass > 0.0 {
        parts.iter().map(|p| p.1 * p.0).sum::<Vec3>() / mass
    } else {
        Vec3::zeros()
    };
    let mut inertia = Mat3::zeros();
    for (m, c, i) in &parts {
        let d = c - com;
        inertia += i + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * *m;
    }
    Ok(Inertial { mass, com, inertia })
}

/// Imports the URDF `text` (the module doc of [`crate::urdf`] has the rules).
pub(super) fn import(
    text: &str,
    origin: &str,
    options: &UrdfOptions,
) -> Result<Robot, RobotLoadError> {
    let extras = extension::read(text, origin)?;
    let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotLoadError::Syntax {
        origin: origin.to_string(),
        reason: format!("not a valid URDF: {e}"),
    })?;
    let tree = Tree::new(&urdf, origin)?;
    let tip = tree.tip(options.tip.as_deref(), origin)?;
    let path = tree.chain(tip, origin)?;

    // per movable joint: its frame at q = 0 in the previous body's frame (fixed joints folded)
    let mut movable = Vec::new();
    let mut before = Vec::new();
    let mut acc = Pose::IDENTITY;
    for &j in &path {
        let o = acc.then(&Pose::of(&urdf.joints[j].origin));
        if is_movable(&urdf.joints[j].joint_type) {
            movable.push(j);
            before.push(o);
            acc = Pose::IDENTITY;
        } else {
            acc = o;
        }
    }
    let body_from_tip = acc;

    let mut meshes = Vec::new();
    add_meshes(
        &tree,
        &body_links(&tree, tree.root, movable.first().copied()),
        0,
        &Mat3::identity(),
        &mut meshes,
    );
    let mut joints = Vec::with_capacity(movable.len());
    let mut prev_align = Mat3::identity();
    for (k, &j) in movable.iter().enumerate() {
        let uj = &urdf.joints[j];
        let element = format!("joint '{}'", uj.name);
        let axis = Vec3::new(uj.axis.xyz[0], uj.axis.xyz[1], uj.axis.xyz[2]);
        let norm = axis.norm();
        if !norm.is_finite() || norm == 0.0 {
            return Err(fault(
                origin,
                element,
                format!(
                    "<axis xyz=\"{} {} {}\"> is not a direction",
                    axis.x, axis.y, axis.z
                ),
            ));
        }
        let align = align_z(&(axis / norm));
        let body = tree.ends[j].1;
        let links = body_links(&tree, body, movable.get(k + 1).copied());
        if !links
            .iter()
            .any(|(l, _)| extras.has_inertial.contains(&urdf.links[*l].name))
        {
            return Err(fault(
                origin,
                format!("link '{}'", urdf.links[body].name),
                format!(
                    "moved by joint '{}' but has no <inertial> (nor has anything fixed to it)",
                    uj.name
                ),
            ));
        }
        let ext = extras.joints.get(&uj.name).cloned().unwrap_or_default();
        let merged = merge_inertial(&tree, &links, ext.inertia_exemption.is_some(), origin)?;
        add_meshes(&tree, &links, k + 1, &align, &mut meshes);
        let o = before[k];
        joints.push(Joint {
            name: uj.name.clone(),
            dh: Dh {
                a: 0.0,
                alpha: 0.0,
                d: 0.0,
                theta_offset: 0.0,
            },
            origin: Origin {
                xyz: prev_align.tr_mul(&o.pos),
                rot: prev_align.tr_mul(&o.rot) * align,
            },
            limits: limits(uj, &ext, origin)?,
            inertial: Inertial {
                mass: merged.mass,
                com: align.tr_mul(&merged.com),
                inertia: align.tr_mul(&merged.inertia) * align,
            },
            armature: nonnegative(
                ext.armature.unwrap_or(0.0),
                &element,
                "<rbf_arm> armature",
                origin,
            )?,
            viscous: 0.0,
            coulomb_pos: 0.0,
            coulomb_neg: 0.0,
        });
        if options.friction {
            let (damping, friction) = uj
                .dynamics
                .as_ref()
                .map_or((0.0, 0.0), |d| (d.damping, d.friction));
            let last = joints.last_mut().expect("just pushed");
            last.viscous = nonnegative(damping, &element, "<dynamics damping>", origin)?;
            last.coulomb_pos = nonnegative(friction, &element, "<dynamics friction>", origin)?;
            last.coulomb_neg = nonnegative(
                ext.coulomb_neg.unwrap_or(friction),
                &element,
                "<rbf_arm> coulomb_neg",
                origin,
            )?;
        }
        prev_align = align;
    }

    let n = joints.len();
    let last = joints.last_mut().expect("the chain has a movable joint");
    let tool = last_frame_onto_tip(last, &body_from_tip.seen_from(&prev_align), &mut meshes, n);
    let name = if urdf.name.trim().is_empty() {
        std::path::Path::new(origin)
            .file_stem()
            .map_or("urdf".into(), |s| s.to_string_lossy().into_owned())
    } else {
        urdf.name.clone()
    };
    let coulomb_smoothing = extras.coulomb_smoothing.unwrap_or(0.01);
    if coulomb_smoothing <= 0.0 {
        return Err(fault(
            origin,
            "robot".into(),
            format!("<rbf_arm> coulomb_smoothing = {coulomb_smoothing} must be > 0 (rad/s)"),
        ));
    }
    Ok(Robot {
        name,
        convention: DhConvention::General,
        joints,
        gravity: extras.gravity.unwrap_or(Vec3::new(0.0, 0.0, -9.81)),
        flange_from_tool: tool.transform(),
        coulomb_smoothing,
        meshes,
    })
}

/// Moves the last link's frame along its joint axis, and turns it about that axis, onto the
/// tip (the flange, where a payload is placed): by the tip's height along the axis, and, when
/// the tip's z is the axis, by its angle about it (a tip off the axis gets the projection).
/// The link's inertial and meshes follow; returns `flange_from_tool` in the moved frame.
fn last_frame_onto_tip(last: &mut Joint, tool: &Pose, meshes: &mut [Mesh], body: usize) -> Pose {
    let r = &tool.rot;
    let phi = if (r[(2, 2)] - 1.0).abs() <= 1e-12 {
        r[(1, 0)].atan2(r[(0, 0)])
    } else {
        0.0
    };
    let (sp, cp) = crate::trig::sin_cos_exact(phi);
    let rz = Mat3::new(cp, -sp, 0.0, sp, cp, 0.0, 0.0, 0.0, 1.0);
    let lift = Vec3::new(0.0, 0.0, tool.pos.z);
    // new frame = old · Tz(s) Rz(φ) (both commute with the joint's own Rz(q))
    last.origin.xyz += last.origin.rot * lift;
    last.origin.rot *= rz;
    last.inertial.com = rz.tr_mul(&(last.inertial.com - lift));
    last.inertial.inertia = rz.tr_mul(&last.inertial.inertia) * rz;
    let back = Pose {
        rot: rz.transpose(),
        pos: -rz.tr_mul(&lift),
    };
    for mesh in meshes.iter_mut().filter(|m| m.link == body) {
        mesh.link_from_mesh = back.transform() * mesh.link_from_mesh;
    }
    back.then(tool)
}

fn nonnegative(x: f64, element: &str, what: &str, origin: &str) -> Result<f64, RobotLoadError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(fault(
            origin,
            element.to_string(),
            format!("{what} = {x} must be finite and ≥ 0"),
        ))
    }
}

/// The joint's limits: position (rad), velocity (rad/s), acceleration (rad/s²), effort (N·m).
fn limits(
    j: &urdf_rs::Joint,
    ext: &extension::JointExtras,
    origin: &str,
) -> Result<JointLimits, RobotLoadError> {
    let element = format!("joint '{}'", j.name);
    let l = &j.limit;
    let (q_min, q_max) = if j.joint_type == JointType::Continuous {
        (-std::f64::consts::TAU, std::f64::consts::TAU)
    } else {
        (l.lower, l.upper)
    };
    if !(q_min.is_finite() && q_max.is_finite() && q_min < q_max) {
        return Err(fault(origin, element, format!("<limit lower=\"{q_min}\" upper=\"{q_max}\">: a revolute joint needs finite limits with lower < upper (rad)")));
    }
    let positive = |x: f64, what: &str| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(fault(
                origin,
                element.clone(),
                format!("<limit {what}=\"{x}\"> must be finite and > 0"),
            ))
        }
    };
    let accel = ext
        .qdd_max
        .unwrap_or(if l.acceleration.is_finite() && l.acceleration > 0.0 {
            l.acceleration
        } else {
            DEFAULT_QDD_MAX
        });
    Ok(JointLimits {
        q_min,
        q_max,
        qd_max: positive(l.velocity, "velocity")?,
        qdd_max: positive(accel, "acceleration")?,
        tau_max: positive(l.effort, "effort")?,
    })
}

/// Appends the visual meshes of a body's links (frames turned by `align` onto the z-aligned
/// link frame).
fn add_meshes(
    tree: &Tree,
    links: &[(usize, Pose)],
    body: usize,
    align: &Mat3,
    out: &mut Vec<Mesh>,
) {
    for &(l, pose) in links {
        for visual in &tree.urdf.links[l].visual {
            if let urdf_rs::Geometry::Mesh { filename, scale } = &visual.geometry {
                let at = pose.then(&Pose::of(&visual.origin)).seen_from(align);
                let s = scale.map_or(Vec3::new(1.0, 1.0, 1.0), |s| Vec3::new(s[0], s[1], s[2]));
                out.push(Mesh {
                    link: body,
                    filename: filename.clone(),
                    link_from_mesh: at.transform(),
                    scale: s,
                });
            }
        }
    }
}

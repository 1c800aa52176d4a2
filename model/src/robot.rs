//! [`Robot`]: the description of a serial manipulator, loaded from TOML, from URDF
//! ([`crate::urdf`]) or a built-in.
//!
//! # Examples
//!
//! ```
//! use arm_model::{Robot, Vec3};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! assert_eq!(puma.n(), 6);
//! // a file path works too: Robot::load("robots/my_arm.toml")
//! let same = Robot::load("puma560")?;
//! assert_eq!(puma, same);
//! // the controller's nominal model: 0.8× masses and inertias, plus a 1 kg payload at the flange
//! let nominal = puma.scaled(0.8, 0.8).with_payload(1.0, Vec3::new(0.0, 0.0, 0.05));
//! assert!(nominal.joints[5].inertial.mass > 1.0);
//! # Ok(()) }
//! ```
//!
//! # The robot file (TOML)
//!
//! Units are explicit: lengths m, masses kg, inertias kg·m², torques N·m, forces N. Every
//! angle-valued key carries its unit in its name, and either unit may be used:
//! `_deg` / `_rad` (angles), `_deg_s` / `_rad_s` (angular speed), `_deg_s2` / `_rad_s2`
//! (angular acceleration). Giving both spellings of one quantity is an error.
//!
//! ```toml
//! name = "my_arm"                 # required
//! convention = "standard"         # required: "standard" (distal) or "modified" (Craig) D-H
//! gravity = [0.0, 0.0, -9.81]     # optional, m/s², base frame (default shown)
//! coulomb_smoothing_rad_s = 0.01  # optional (default 0.01 rad/s): Tc·tanh(q̇ / this)
//!
//! [tool]                          # optional: flange_from_tool (default identity)
//! xyz = [0.0, 0.0, 0.1]           # m
//! rpy_deg = [0.0, 0.0, 0.0]       # roll, pitch, yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll)
//!
//! [[joint]]                       # 1 to 7 of these, base to tip; all joints are revolute
//! name = "shoulder"               # optional (default j1, j2, …)
//! a = 0.4318                      # m      (modified D-H: a(i−1))
//! alpha_deg = 0.0                 # twist  (modified D-H: α(i−1))
//! d = 0.0                         # m
//! theta_offset_deg = 0.0          # optional: θ = q + theta_offset
//! q_min_deg = -45.0               # position limits
//! q_max_deg = 225.0
//! qd_max_rad_s = 3.0              # |velocity| limit
//! qdd_max_rad_s2 = 15.0           # |acceleration| limit
//! tau_max = 186.4                 # |torque| limit, N·m
//! mass = 17.4                     # kg, ≥ 0
//! com = [-0.3638, 0.006, 0.2275]  # centre of mass in the link's D-H frame, m
//! inertia = { xx = 0.13, yy = 0.524, zz = 0.539 }  # about the COM, link axes; xy, xz, yz optional
//! armature = 2.3248               # optional: reflected rotor inertia G²·Jm, kg·m²
//! viscous = 9.4969                # optional: N·m·s/rad, joint side
//! coulomb_pos = 13.585            # optional: Coulomb friction for q̇ > 0, N·m, ≥ 0
//! coulomb_neg = 7.6549            # optional: magnitude for q̇ < 0, N·m, ≥ 0
//! # inertia_exemption = "why"     # optional: accept a published, physically inconsistent inertia
//! ```
//!
//! The link frame is the D-H frame of link i (after joint i): for the standard convention the
//! frame at the link's distal end, for the modified convention the frame on joint i's axis.
//!
//! # Validation
//!
//! A file is refused, naming the joint (1-based) and the field and quoting the value, when: a
//! key is unknown or a required one missing ([`RobotLoadError::Syntax`]); a number is not
//! finite; a mass, armature, viscous or Coulomb coefficient is negative; `q_min ≥ q_max`; a
//! velocity, acceleration or torque limit is not positive; an inertia is not positive definite
//! or its principal moments violate the triangle inequality (each ≤ the sum of the other two);
//! there are no joints or more than [`MAX_JOINTS`](crate::MAX_JOINTS).
//! ([`RobotLoadError::Invalid`]). A link with zero mass may have zero inertia (a virtual link).
//! `inertia_exemption = "reason"` relaxes the inertia check of one joint to positive
//! semi-definite, for published data sets that are inconsistent (the PUMA 560's links 1 and 3).
//!
//! # Built-ins
//!
//! `puma560`, `paper6`, `ur5`, `planar2`, `arm3`: TOML texts in `model/robots/`, compiled in and
//! parsed by the same code as files. Each file's header says where its values come from and
//! which are assumed.

use crate::{FileKind, FileLoadError, Mat3, Transform, Vec3, MAX_JOINTS};

/// Which Denavit–Hartenberg convention the joint parameters follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DhConvention {
    /// Standard (distal) D-H: link i's frame at its distal end;
    /// `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`.
    Standard,
    /// Modified (proximal, Craig) D-H: `T_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)`, with
    /// `a` and `alpha` of joint i holding `a_{i−1}` and `α_{i−1}`.
    Modified,
    /// No D-H: the general joint form of a URDF. Each joint's [`Joint::origin`] is a fixed
    /// transform from the parent link's frame, and the joint turns about the z axis of its own
    /// link frame: `link(i−1)_from_link(i) = origin_i · Rz(q_i + theta_offset_i)`. (An import
    /// turns each URDF axis onto z by a constant rotation of the link frame; see [`crate::urdf`].)
    /// The `dh` parameters of such joints are unused (zero).
    General,
}

/// The fixed part of a joint in the general form ([`DhConvention::General`]): the joint frame
/// at q = 0 in the parent link's frame, `parent_from_joint = (rot, xyz)`. For D-H joints it is
/// the identity and unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Origin {
    /// Position of the joint frame's origin in the parent link frame, m.
    pub xyz: Vec3,
    /// Orientation of the joint frame in the parent link frame (a rotation matrix).
    pub rot: Mat3,
}

impl Default for Origin {
    fn default() -> Self {
        Origin {
            xyz: Vec3::zeros(),
            rot: Mat3::identity(),
        }
    }
}

/// The D-H parameters of one revolute joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dh {
    /// Link length a, m.
    pub a: f64,
    /// Link twist α, rad.
    pub alpha: f64,
    /// Link offset d, m.
    pub d: f64,
    /// Joint angle offset: θ = q + theta_offset, rad.
    pub theta_offset: f64,
}

/// Joint limits (joint side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position, rad.
    pub q_min: f64,
    /// Highest position, rad.
    pub q_max: f64,
    /// Largest |velocity|, rad/s.
    pub qd_max: f64,
    /// Largest |acceleration|, rad/s².
    pub qdd_max: f64,
    /// Largest |torque|, N·m.
    pub tau_max: f64,
}

/// Inertial parameters of one link, in that link's D-H frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vec3,
    /// Inertia tensor about the centre of mass, in link-frame axes, kg·m².
    pub inertia: Mat3,
}

/// One revolute joint and the link it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (e.g. `shoulder`), defaults to `j1`, `j2`, ….
    pub name: String,
    /// Geometry (D-H conventions).
    pub dh: Dh,
    /// Geometry ([`DhConvention::General`]): the fixed transform before the joint's rotation.
    pub origin: Origin,
    /// Limits.
    pub limits: JointLimits,
    /// The link moved by this joint.
    pub inertial: Inertial,
    /// Motor (rotor) inertia reflected to the joint, G²·J_m, kg·m².
    pub armature: f64,
    /// Viscous friction coefficient (joint side), N·m·s/rad.
    pub viscous: f64,
    /// Coulomb friction for positive velocity (joint side), N·m (≥ 0).
    pub coulomb_pos: f64,
    /// Coulomb friction for negative velocity (joint side), N·m (≥ 0, applied as −coulomb_neg).
    pub coulomb_neg: f64,
}

/// A serial manipulator of 1 to `MAX_JOINTS` revolute joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Name (`puma560`, or the file's `name`).
    pub name: String,
    /// D-H convention of every joint.
    pub convention: DhConvention,
    /// The joints, base to tip.
    pub joints: Vec<Joint>,
    /// Gravity acceleration in the base frame, m/s² (e.g. `[0, 0, −9.81]`).
    pub gravity: Vec3,
    /// Tool frame relative to the last link frame (flange), `flange_from_tool`.
    pub flange_from_tool: Transform,
    /// Velocity scale of the Coulomb smoothing: friction = Tc · tanh(q̇ / coulomb_smoothing), rad/s.
    pub coulomb_smoothing: f64,
    /// Visual meshes of an imported URDF, for the viewer (empty for D-H robots).
    pub meshes: Vec<crate::urdf::Mesh>,
}

/// Why a robot description was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotLoadError {
    /// No built-in has that name and no file exists at that path.
    #[error("unknown robot '{0}': not a built-in ({builtins}) and no such file", builtins = Robot::BUILTINS.join(", "))]
    Unknown(String),
    /// The TOML is malformed, has an unknown key or a missing field.
    #[error("{origin}: {reason}")]
    Syntax {
        /// File path or built-in name.
        origin: String,
        /// The parser's message (names the key and line).
        reason: String,
    },
    /// A value is physically impossible or inconsistent.
    #[error("{origin}: joint {joint} ('{name}'), field '{field}': {reason}")]
    Invalid {
        /// File path or built-in name.
        origin: String,
        /// 1-based joint number (0 for robot-level fields).
        joint: usize,
        /// Joint name.
        name: String,
        /// The field, e.g. `inertia` or `limits.q_min`.
        field: String,
        /// What is wrong, quoting the value.
        reason: String,
    },
    /// A URDF was refused: the element (`link 'x'`, `joint 'y'`) and what is wrong with it.
    #[error("{origin}: {element}: {reason}")]
    Urdf {
        /// File path.
        origin: String,
        /// The link or joint at fault, e.g. `joint 'elbow'`.
        element: String,
        /// What is wrong.
        reason: String,
    },
}

/// [`crate::urdf::split_spec`], except that a file whose name holds a `#` is taken whole.
fn split_existing(spec: &str) -> Result<(&str, crate::urdf::UrdfOptions), String> {
    if std::path::Path::new(spec).is_file() {
        return Ok((spec, crate::urdf::UrdfOptions::default()));
    }
    crate::urdf::split_spec(spec)
}

impl Robot {
    /// Names of the built-in robots.
    pub const BUILTINS: [&'static str; 5] = ["puma560", "paper6", "ur5", "planar2", "arm3"];

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.joints.len()
    }

    /// The TOML text of a built-in robot (`model/robots/<name>.toml`), if `name` is one.
    pub fn builtin_toml(name: &str) -> Option<&'static str> {
        Some(match name {
            "puma560" => include_str!("../robots/puma560.toml"),
            "paper6" => include_str!("../robots/paper6.toml"),
            "ur5" => include_str!("../robots/ur5.toml"),
            "planar2" => include_str!("../robots/planar2.toml"),
            "arm3" => include_str!("../robots/arm3.toml"),
            _ => return None,
        })
    }

    /// A built-in robot by name (see [`Robot::BUILTINS`]).
    pub fn builtin(name: &str) -> Result<Robot, RobotLoadError> {
        match Robot::builtin_toml(name) {
            Some(text) => Robot::from_toml_str(text, name),
            None => Err(RobotLoadError::Unknown(name.to_string())),
        }
    }

    /// A built-in name, or else the path of a robot file: TOML, or URDF (a `.urdf` or `.xml`
    /// name, or text starting with `<`; see [`crate::urdf`]), with URDF options after a `#`
    /// (`arm.urdf#tip=tool0,no-friction`, [`crate::urdf::split_spec`]). A built-in name wins
    /// over a file of the same name in the working directory (write `./puma560` for the file).
    /// Errors are [`FileLoadError`]s of kind robot: unreadable file
    /// ([`crate::FileLoadCause::Io`]), or a [`RobotLoadError`] (unknown name, bad description)
    /// as [`crate::FileLoadCause::Invalid`].
    pub fn load(name_or_path: &str) -> Result<Robot, FileLoadError> {
        let invalid = |e: RobotLoadError| FileLoadError::invalid(FileKind::Robot, name_or_path, e);
        if let Some(text) = Robot::builtin_toml(name_or_path) {
            return Robot::from_toml_str(text, name_or_path).map_err(invalid);
        }
        let (file, options) = split_existing(name_or_path).map_err(|reason| {
            invalid(RobotLoadError::Syntax {
                origin: name_or_path.to_string(),
                reason,
            })
        })?;
        let path = std::path::Path::new(file);
        if !path.exists() {
            return Err(invalid(RobotLoadError::Unknown(name_or_path.to_string())));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| FileLoadError::read(FileKind::Robot, path, e))?;
        if crate::urdf::is_urdf(file, &text) {
            return Robot::from_urdf_str(&text, file, &options).map_err(invalid);
        }
        if !options.is_default() {
            return Err(invalid(RobotLoadError::Syntax {
                origin: file.to_string(),
                reason: "the options after '#' (tip, no-friction) apply to URDF files only".into(),
            }));
        }
        Robot::from_toml_str(&text, file).map_err(invalid)
    }

    /// As [`Robot::load`], with a relative file path resolved against `base_dir` (the folder of
    /// the scenario or task file that names the robot) when that file exists there.
    pub fn load_relative(
        name_or_path: &str,
        base_dir: Option<&std::path::Path>,
    ) -> Result<Robot, FileLoadError> {
        let file = split_existing(name_or_path).map_or(name_or_path, |(f, _)| f);
        let path = std::path::Path::new(file);
        match base_dir {
            Some(dir)
                if Robot::builtin_toml(name_or_path).is_none()
                    && path.is_relative()
                    && dir.join(path).exists() =>
            {
                Robot::load(&dir.join(name_or_path).to_string_lossy())
            }
            _ => Robot::load(name_or_path),
        }
    }

    /// Parses and validates a robot description (format: the module doc). `origin` (a path or
    /// a built-in name) prefixes every error message.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Robot, RobotLoadError> {
        crate::robot_file::parse(text, origin)
    }

    /// This robot with a point mass `mass_kg` at `com_in_flange` (m, in the last link's frame,
    /// i.e. the flange frame) added to the last link's inertial parameters: mass, centre of
    /// mass and inertia about the new centre of mass (parallel-axis theorem). A negative or
    /// zero mass returns the robot unchanged.
    pub fn with_payload(&self, mass_kg: f64, com_in_flange: Vec3) -> Robot {
        let mut robot = self.clone();
        if mass_kg.is_nan() || mass_kg <= 0.0 || robot.joints.is_empty() {
            return robot;
        }
        let link = &mut robot.joints.last_mut().expect("non-empty").inertial;
        let m0 = link.mass;
        let m = m0 + mass_kg;
        let com = (link.com * m0 + com_in_flange * mass_kg) / m;
        let shift = |mass: f64, r: Vec3| -> Mat3 {
            (Mat3::identity() * r.norm_squared() - r * r.transpose()) * mass
        };
        link.inertia =
            link.inertia + shift(m0, link.com - com) + shift(mass_kg, com_in_flange - com);
        link.mass = m;
        link.com = com;
        robot
    }

    /// This robot with every link mass multiplied by `mass_scale` and every link inertia
    /// tensor by `inertia_scale` (centres of mass, armature, friction and geometry unchanged).
    /// The controller's nominal model is `robot.scaled(0.8, 0.8)`.
    pub fn scaled(&self, mass_scale: f64, inertia_scale: f64) -> Robot {
        let mut robot = self.clone();
        for joint in &mut robot.joints {
            joint.inertial.mass *= mass_scale;
            joint.inertial.inertia *= inertia_scale;
        }
        robot
    }

    /// Position limits as two joint vectors `(q_min, q_max)`, rad (entries past `n` are 0).
    pub fn position_limits(&self) -> (crate::JointVector, crate::JointVector) {
        let mut lo = crate::JointVector::zeros();
        let mut hi = crate::JointVector::zeros();
        for (i, j) in self.joints.iter().enumerate().take(MAX_JOINTS) {
            lo[i] = j.limits.q_min;
            hi[i] = j.limits.q_max;
        }
        (lo, hi)
    }

    /// Whether every meaningful entry of `q` lies within the position limits (with `tol` rad).
    pub fn within_limits(&self, q: &crate::JointVector, tol: f64) -> bool {
        self.joints
            .iter()
            .enumerate()
            .all(|(i, j)| q[i] >= j.limits.q_min - tol && q[i] <= j.limits.q_max + tol)
    }
}

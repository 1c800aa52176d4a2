//! Robots from URDF, and built-ins written as URDF.
//!
//! # Import
//!
//! [`Robot::from_urdf_str`] (and [`Robot::load`] for a `.urdf` file) reads the file with the
//! `urdf-rs` crate and takes the chain from the root link to the tip link:
//!
//! - the tip is [`UrdfOptions::tip`], or else the end of the longest chain from the root (most
//!   revolute and continuous joints, then most joints, then the first in the file) among the
//!   chains that hold only revolute, continuous and fixed joints;
//! - the revolute and continuous joints on the chain become the robot's joints (1 to 7); fixed
//!   joints are folded into their parent; links hanging off the chain, through fixed joints or
//!   through movable joints that are not on it (grippers, fingers), are merged rigidly, at joint
//!   position 0, into the link they hang from (as Pinocchio's reduced model does); links fixed
//!   to the root are the base and carry no dynamics;
//! - the robot is in the general joint form ([`crate::DhConvention::General`]): joint i's link
//!   frame is the URDF frame of the link it moves, turned by a constant rotation that takes the
//!   URDF axis onto z (the identity for an axis `0 0 1`); inertials are expressed in that frame;
//!   the last link's frame is then moved along its axis, and turned about it, onto the tip (the
//!   flange, where the controller's and the plant's payload sits; a tip off the axis gets its
//!   projection), and the tool frame (`flange_from_tool`) is the tip link's frame;
//! - limits: `lower`/`upper` (continuous joints: ±2π rad), `velocity` (rad/s), `effort` (N·m);
//!   the acceleration limit is URDF 1.2's `acceleration` or else 15 rad/s² (ASSUMED: URDF 1.0
//!   has none); `<dynamics damping friction>` becomes viscous (N·m·s/rad) and Coulomb (N·m)
//!   friction, unless [`UrdfOptions::friction`] is off; gravity is (0, 0, −9.81) m/s²;
//! - visual meshes are kept in [`Robot::meshes`] for the viewer (not needed for dynamics).
//!
//! What URDF cannot say (armature, asymmetric Coulomb friction, acceleration limits, gravity,
//! the Coulomb smoothing, accepted inconsistent inertias) is read from an optional `<rbf_arm>`
//! element, which [`to_urdf`] writes and other URDF tools ignore.
//!
//! Refused, with an error ([`RobotLoadError::Urdf`]) naming the link or joint: no such tip, a
//! prismatic, planar or floating joint on the chain, more than 7 joints on it (or none), a link
//! moved by the chain without any `<inertial>`, a negative or non-finite mass, an inertia that is
//! not positive definite or violates the triangle inequality, a cycle, two roots, a joint naming
//! a missing link, missing or non-positive limits; a file that is not URDF is
//! [`RobotLoadError::Syntax`].
//!
//! # Robot specs with options
//!
//! Wherever a robot is named by a string (`--robot`, `robot = "…"` in task and scenario files),
//! URDF options may follow a `#`: `arm.urdf#tip=tool0`, `arm.urdf#no-friction`,
//! `arm.urdf#tip=tool0,no-friction` ([`split_spec`], [`spec_with_options`]).
//!
//! # Examples
//!
//! ```
//! use arm_model::{kinematics, urdf, JointVector, Robot};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let puma = Robot::builtin("puma560")?;
//! let text = urdf::to_urdf(&puma);
//! let back = Robot::from_urdf_str(&text, "puma560.urdf", &urdf::UrdfOptions::default())?;
//! let q = JointVector::from_column_slice(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.0]);
//! let (a, b) = (kinematics::fk(&puma, &q), kinematics::fk(&back, &q));
//! assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
//! # Ok(()) }
//! ```

mod export;
mod extension;
mod import;
mod tree;

pub use export::to_urdf;

use crate::{Robot, RobotLoadError, Transform, Vec3};

/// Options of a URDF import.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UrdfOptions {
    /// The link that ends the chain (default: the end of the longest chain).
    pub tip: Option<String>,
    /// Take `<dynamics damping friction>` as viscous and Coulomb friction (default true).
    pub friction: bool,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        UrdfOptions {
            tip: None,
            friction: true,
        }
    }
}

impl UrdfOptions {
    /// Whether these are the defaults (nothing to write after `#`).
    pub fn is_default(&self) -> bool {
        *self == UrdfOptions::default()
    }
}

/// A visual mesh of an imported link, for the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// The body it moves with: 0 the base, i the link moved by joint i.
    pub link: usize,
    /// The mesh file as the URDF names it (e.g. `package://ur_description/meshes/base.dae`).
    pub filename: String,
    /// The mesh frame in that link's frame.
    pub link_from_mesh: Transform,
    /// Scale factors along the mesh axes.
    pub scale: Vec3,
}

/// A robot spec split into its name or path and its URDF options: `arm.urdf#tip=tool0,no-friction`
/// gives `("arm.urdf", {tip: tool0, friction: false})`; a spec without `#` has the defaults.
/// An unknown option is an error (its text).
pub fn split_spec(spec: &str) -> Result<(&str, UrdfOptions), String> {
    let mut options = UrdfOptions::default();
    let Some((path, rest)) = spec.rsplit_once('#') else {
        return Ok((spec, options));
    };
    for item in rest.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if item == "no-friction" {
            options.friction = false;
        } else if let Some(tip) = item.strip_prefix("tip=") {
            options.tip = Some(tip.to_string());
        } else {
            return Err(format!(
                "unknown robot option '{item}' in '{spec}' (expected tip=LINK or no-friction)"
            ));
        }
    }
    Ok((path, options))
}

/// `spec` with a URDF `tip` written beside it in a file (`tip = "LINK"`) appended as an
/// option (`arm.urdf#tip=tool0`); `spec` unchanged without one.
pub fn with_tip(spec: &str, tip: Option<&str>) -> String {
    match tip {
        None => spec.to_string(),
        Some(tip) => {
            let (path, mut options) = split_spec(spec).unwrap_or((spec, UrdfOptions::default()));
            options.tip = Some(tip.to_string());
            spec_with_options(path, &options)
        }
    }
}

/// `path` with `options` appended after `#` (just `path` for the defaults): the inverse of
/// [`split_spec`].
pub fn spec_with_options(path: &str, options: &UrdfOptions) -> String {
    let mut items = Vec::new();
    if let Some(tip) = &options.tip {
        items.push(format!("tip={tip}"));
    }
    if !options.friction {
        items.push("no-friction".to_string());
    }
    if items.is_empty() {
        path.to_string()
    } else {
        format!("{path}#{}", items.join(","))
    }
}

/// Whether a robot file is to be read as URDF: a `.urdf` or `.xml` name, or text that starts
/// with `<`.
pub fn is_urdf(path: &str, text: &str) -> bool {
    let lower = path.to_ascii_lowercase();
    lower.ends_with(".urdf")
        || lower.ends_with(".xml")
        || text
            .trim_start_matches('\u{feff}')
            .trim_start()
            .starts_with('<')
}

impl Robot {
    /// Imports a robot from URDF text (see the module doc). `origin` (the file path) prefixes
    /// every error message, and its file stem names a robot whose URDF has no name.
    pub fn from_urdf_str(
        text: &str,
        origin: &str,
        options: &UrdfOptions,
    ) -> Result<Robot, RobotLoadError> {
        import::import(text, origin, options)
    }
}

/// The error for `element` (e.g. `joint 'elbow'`) of the URDF at `origin`.
pub(crate) fn fault(origin: &str, element: String, reason: String) -> RobotLoadError {
    RobotLoadError::Urdf {
        origin: origin.to_string(),
        element,
        reason,
    }
}

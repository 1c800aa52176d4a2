//! What `urdf-rs` does not give: which links have an `<inertial>` at all, and the `<rbf_arm>`
//! extension element (armature, asymmetric Coulomb friction, acceleration limits, gravity,
//! Coulomb smoothing, accepted inconsistent inertias), read from the raw XML.
//!
//! ```xml
//! <rbf_arm gravity="0 0 -9.81" coulomb_smoothing="0.01">
//!   <joint name="j1" armature="0.784" coulomb_neg="27.2" qdd_max="15" inertia_exemption="why"/>
//! </rbf_arm>
//! ```

use super::fault;
use crate::{RobotLoadError, Vec3};
use std::collections::{HashMap, HashSet};

/// The extension's values for one joint (each optional).
#[derive(Debug, Clone, Default)]
pub(super) struct JointExtras {
    /// Reflected rotor inertia, kg·m².
    pub armature: Option<f64>,
    /// Coulomb friction magnitude for q̇ < 0, N·m (else `<dynamics friction>`).
    pub coulomb_neg: Option<f64>,
    /// Acceleration limit, rad/s².
    pub qdd_max: Option<f64>,
    /// Why the link's inertia is accepted although inconsistent.
    pub inertia_exemption: Option<String>,
}

/// Everything read from the raw XML.
#[derive(Debug, Clone, Default)]
pub(super) struct Extras {
    /// Names of the links that have an `<inertial>` element.
    pub has_inertial: HashSet<String>,
    /// Gravity, m/s², base frame.
    pub gravity: Option<Vec3>,
    /// Coulomb smoothing, rad/s.
    pub coulomb_smoothing: Option<f64>,
    /// Per joint name.
    pub joints: HashMap<String, JointExtras>,
}

/// Parses the raw XML: refuses text that is not XML with a `<robot>` root.
pub(super) fn read(text: &str, origin: &str) -> Result<Extras, RobotLoadError> {
    let not_urdf = |reason: String| RobotLoadError::Syntax {
        origin: origin.to_string(),
        reason: format!("not a URDF file: {reason}"),
    };
    let root: xml::Element = text
        .trim_start_matches('\u{feff}')
        .parse()
        .map_err(|e| not_urdf(format!("{e}")))?;
    if root.name != "robot" {
        return Err(not_urdf(format!(
            "the root element is <{}>, not <robot>",
            root.name
        )));
    }
    let mut extras = Extras::default();
    for link in root.get_children("link", None) {
        if link.get_child("inertial", None).is_some() {
            if let Some(name) = link.get_attribute("name", None) {
                extras.has_inertial.insert(name.to_string());
            }
        }
    }
    let Some(ext) = root.get_child("rbf_arm", None) else {
        return Ok(extras);
    };
    let number =
        |element: &str, e: &xml::Element, key: &str| -> Result<Option<f64>, RobotLoadError> {
            match e.get_attribute(key, None) {
                None => Ok(None),
                Some(v) => match v.trim().parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(Some(x)),
                    _ => Err(fault(
                        origin,
                        element.to_string(),
                        format!("<rbf_arm> {key}=\"{v}\" is not a finite number"),
                    )),
                },
            }
        };
    if let Some(g) = ext.get_attribute("gravity", None) {
        let v: Vec<f64> = g
            .split_whitespace()
            .filter_map(|s| s.parse::<f64>().ok())
            .collect();
        if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
            return Err(fault(
                origin,
                "robot".into(),
                format!("<rbf_arm> gravity=\"{g}\" is not three finite numbers"),
            ));
        }
        extras.gravity = Some(Vec3::new(v[0], v[1], v[2]));
    }
    extras.coulomb_smoothing = number("robot", ext, "coulomb_smoothing")?;
    for joint in ext.get_children("joint", None) {
        let Some(name) = joint.get_attribute("name", None) else {
            continue;
        };
        let element = format!("joint '{name}'");
        let j = JointExtras {
            armature: number(&element, joint, "armature")?,
            coulomb_neg: number(&element, joint, "coulomb_neg")?,
            qdd_max: number(&element, joint, "qdd_max")?,
            inertia_exemption: joint
                .get_attribute("inertia_exemption", None)
                .map(str::to_string),
        };
        extras.joints.insert(name.to_string(), j);
    }
    Ok(extras)
}

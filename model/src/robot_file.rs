//! Parsing and validation of robot TOML files (the format is documented in [`crate::robot`]).
//!
//! The TOML is read into a generic table first and every key is then taken by hand, so that
//! each error can name the joint (1-based) and the field.

use crate::robot::{Dh, DhConvention, Inertial, Joint, JointLimits, Robot, RobotLoadError};
use crate::{Mat3, Transform, Vec3, MAX_JOINTS};
use toml::{Table, Value};

const ROBOT_KEYS: &[&str] = &[
    "name",
    "convention",
    "gravity",
    "coulomb_smoothing_rad_s",
    "coulomb_smoothing_deg_s",
    "tool",
    "joint",
];
const TOOL_KEYS: &[&str] = &["xyz", "rpy_deg", "rpy_rad"];
const JOINT_KEYS: &[&str] = &[
    "name",
    "a",
    "alpha_deg",
    "alpha_rad",
    "d",
    "theta_offset_deg",
    "theta_offset_rad",
    "q_min_deg",
    "q_min_rad",
    "q_max_deg",
    "q_max_rad",
    "qd_max_deg_s",
    "qd_max_rad_s",
    "qdd_max_deg_s2",
    "qdd_max_rad_s2",
    "tau_max",
    "mass",
    "com",
    "inertia",
    "armature",
    "viscous",
    "coulomb_pos",
    "coulomb_neg",
    "inertia_exemption",
];
const INERTIA_KEYS: &[&str] = &["xx", "yy", "zz", "xy", "xz", "yz"];

/// Where in the file a value sits: the robot level (`joint == 0`) or a joint.
#[derive(Clone)]
struct Ctx<'a> {
    origin: &'a str,
    joint: usize,
    name: String,
    /// Key prefix for nested tables, e.g. `tool.` or `inertia.`.
    prefix: &'static str,
}

impl Ctx<'_> {
    fn place(&self) -> String {
        if self.joint == 0 {
            String::new()
        } else {
            format!("joint {} ('{}'): ", self.joint, self.name)
        }
    }

    fn syntax(&self, reason: String) -> RobotLoadError {
        RobotLoadError::Syntax {
            origin: self.origin.to_string(),
            reason: format!("{}{}", self.place(), reason),
        }
    }

    fn invalid(&self, field: &str, reason: String) -> RobotLoadError {
        RobotLoadError::Invalid {
            origin: self.origin.to_string(),
            joint: self.joint,
            name: self.name.clone(),
            field: format!("{}{}", self.prefix, field),
            reason,
        }
    }

    fn check_keys(&self, table: &Table, allowed: &[&str]) -> Result<(), RobotLoadError> {
        for key in table.keys() {
            if !allowed.contains(&key.as_str()) {
                return Err(self.syntax(format!(
                    "unknown key '{}{}' (known keys: {})",
                    self.prefix,
                    key,
                    allowed.join(", ")
                )));
            }
        }
        Ok(())
    }

    fn missing(&self, key: &str) -> RobotLoadError {
        self.syntax(format!("missing field '{}{}'", self.prefix, key))
    }

    fn number(&self, table: &Table, key: &str) -> Result<Option<f64>, RobotLoadError> {
        match table.get(key) {
            None => Ok(None),
            Some(v) => self.as_number(key, v).map(Some),
        }
    }

    fn as_number(&self, key: &str, v: &Value) -> Result<f64, RobotLoadError> {
        let x = match v {
            Value::Float(x) => *x,
            Value::Integer(i) => *i as f64,
            other => {
                return Err(self.syntax(format!(
                    "field '{}{}' must be a number, got {}",
                    self.prefix, key, other
                )))
            }
        };
        if !x.is_finite() {
            return Err(self.invalid(key, format!("{x} is not a finite number")));
        }
        Ok(x)
    }

    fn required(&self, table: &Table, key: &str) -> Result<f64, RobotLoadError> {
        self.number(table, key)?.ok_or_else(|| self.missing(key))
    }

    fn vec3(&self, table: &Table, key: &str) -> Result<Option<Vec3>, RobotLoadError> {
        match table.get(key) {
            None => Ok(None),
            Some(Value::Array(items)) if items.len() == 3 => {
                let mut out = Vec3::zeros();
                for (i, item) in items.iter().enumerate() {
                    out[i] = self.as_number(key, item)?;
                }
                Ok(Some(out))
            }
            Some(other) => Err(self.syntax(format!(
                "field '{}{}' must be an array of 3 numbers, got {}",
                self.prefix, key, other
            ))),
        }
    }

    /// An angle-like quantity given as `<base>_<deg_suffix>` or `<base>_<rad_suffix>`: the value
    /// in rad and the quoted `key = value` as written.
    fn angle(
        &self,
        table: &Table,
        base: &str,
        deg: &str,
        rad: &str,
    ) -> Result<Option<(f64, String)>, RobotLoadError> {
        let key_deg = format!("{base}_{deg}");
        let key_rad = format!("{base}_{rad}");
        match (self.number(table, &key_deg)?, self.number(table, &key_rad)?) {
            (Some(_), Some(_)) => {
                Err(self.syntax(format!("both '{key_deg}' and '{key_rad}' given: use one")))
            }
            (Some(x), None) => Ok(Some((deg_to_rad(x), format!("{key_deg} = {x}")))),
            (None, Some(x)) => Ok(Some((x, format!("{key_rad} = {x}")))),
            (None, None) => Ok(None),
        }
    }

    fn required_angle(
        &self,
        table: &Table,
        base: &str,
        deg: &str,
        rad: &str,
    ) -> Result<(f64, String), RobotLoadError> {
        self.angle(table, base, deg, rad)?
            .ok_or_else(|| self.syntax(format!("missing field '{base}_{deg}' (or '{base}_{rad}')")))
    }
}

/// Degrees to radians, exact for multiples of 90° (so that cos 90° is exactly 0 downstream).
fn deg_to_rad(x: f64) -> f64 {
    let quarter = x / 90.0;
    if quarter == quarter.round() && quarter.abs() <= 16.0 {
        quarter * std::f64::consts::FRAC_PI_2
    } else {
        x.to_radians()
    }
}

/// The key of a quoted `key = value`.
fn key_of(quoted: &str) -> &str {
    quoted.split(" = ").next().unwrap_or(quoted)
}

pub(crate) fn parse(text: &str, origin: &str) -> Result<Robot, RobotLoadError> {
    let root: Table = text.parse::<Table>().map_err(|e| RobotLoadError::Syntax {
        origin: origin.to_string(),
        reason: e.to_string().trim_end().to_string(),
    })?;
    let top = Ctx {
        origin,
        joint: 0,
        name: String::new(),
        prefix: "",
    };
    top.check_keys(&root, ROBOT_KEYS)?;

    let name = match root.get("name") {
        Some(Value::String(s)) if !s.trim().is_empty() => s.clone(),
        Some(Value::String(_)) => return Err(top.invalid("name", "the name is empty".into())),
        Some(other) => {
            return Err(top.syntax(format!("field 'name' must be a string, got {other}")))
        }
        None => return Err(top.missing("name")),
    };
    let convention = match root.get("convention") {
        Some(Value::String(s)) if s == "standard" => DhConvention::Standard,
        Some(Value::String(s)) if s == "modified" => DhConvention::Modified,
        Some(other) => {
            return Err(top.invalid(
                "convention",
                format!("convention = {other}: expected \"standard\" or \"modified\""),
            ))
        }
        None => return Err(top.missing("convention")),
    };
    let gravity = top
        .vec3(&root, "gravity")?
        .unwrap_or(Vec3::new(0.0, 0.0, -9.81));
    let coulomb_smoothing = match top.angle(&root, "coulomb_smoothing", "deg_s", "rad_s")? {
        Some((x, quoted)) if x <= 0.0 => {
            return Err(top.invalid(key_of(&quoted), format!("{quoted} must be > 0")))
        }
        Some((x, _)) => x,
        None => 0.01,
    };

    let flange_from_tool = match root.get("tool") {
        None => Transform::identity(),
        Some(Value::Table(tool)) => {
            let ctx = Ctx {
                prefix: "tool.",
                ..top.clone()
            };
            ctx.check_keys(tool, TOOL_KEYS)?;
            let xyz = ctx.vec3(tool, "xyz")?.unwrap_or_else(Vec3::zeros);
            let rpy = match (ctx.vec3(tool, "rpy_deg")?, ctx.vec3(tool, "rpy_rad")?) {
                (Some(_), Some(_)) => {
                    return Err(
                        ctx.syntax("both 'tool.rpy_deg' and 'tool.rpy_rad' given: use one".into())
                    )
                }
                (Some(d), None) => d.map(deg_to_rad),
                (None, Some(r)) => r,
                (None, None) => Vec3::zeros(),
            };
            Transform::from_parts(
                nalgebra::Translation3::from(xyz),
                nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            )
        }
        Some(other) => return Err(top.syntax(format!("'tool' must be a table, got {other}"))),
    };

    let joint_tables: Vec<&Table> = match root.get("joint") {
        None => return Err(top.missing("joint")),
        Some(Value::Array(items)) => {
            let mut out = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                match item {
                    Value::Table(t) => out.push(t),
                    other => {
                        return Err(top.syntax(format!(
                            "joint {}: [[joint]] entries must be tables, got {other}",
                            i + 1
                        )))
                    }
                }
            }
            out
        }
        Some(other) => {
            return Err(top.syntax(format!(
                "'joint' must be an array of tables ([[joint]]), got {other}"
            )))
        }
    };
    if joint_tables.is_empty() {
        return Err(top.invalid("joint", "no joints: a robot needs 1 to 7".into()));
    }
    if joint_tables.len() > MAX_JOINTS {
        return Err(RobotLoadError::Invalid {
            origin: origin.to_string(),
            joint: MAX_JOINTS + 1,
            name: joint_name(joint_tables[MAX_JOINTS], MAX_JOINTS + 1),
            field: "joint".into(),
            reason: format!(
                "{} joints given, at most {MAX_JOINTS} are supported",
                joint_tables.len()
            ),
        });
    }

    let mut joints = Vec::with_capacity(joint_tables.len());
    for (i, table) in joint_tables.iter().enumerate() {
        joints.push(parse_joint(origin, i + 1, table)?);
    }

    Ok(Robot {
        name,
        convention,
        joints,
        gravity,
        flange_from_tool,
        coulomb_smoothing,
        meshes: Vec::new(),
    })
}

fn joint_name(table: &Table, number: usize) -> String {
    match table.get("name") {
        Some(Value::String(s)) => s.clone(),
        _ => format!("j{number}"),
    }
}

fn parse_joint(origin: &str, number: usize, table: &Table) -> Result<Joint, RobotLoadError> {
    let ctx = Ctx {
        origin,
        joint: number,
        name: joint_name(table, number),
        prefix: "",
    };
    ctx.check_keys(table, JOINT_KEYS)?;
    if let Some(v) = table.get("name") {
        if !v.is_str() {
            return Err(ctx.syntax(format!("field 'name' must be a string, got {v}")));
        }
    }

    let a = ctx.required(table, "a")?;
    let d = ctx.required(table, "d")?;
    let (alpha, _) = ctx.required_angle(table, "alpha", "deg", "rad")?;
    let theta_offset = ctx
        .angle(table, "theta_offset", "deg", "rad")?
        .map_or(0.0, |(x, _)| x);

    let (q_min, min_quoted) = ctx.required_angle(table, "q_min", "deg", "rad")?;
    let (q_max, max_quoted) = ctx.required_angle(table, "q_max", "deg", "rad")?;
    if q_min >= q_max {
        return Err(ctx.invalid(
            key_of(&min_quoted),
            format!("inverted limits: {min_quoted} is not below {max_quoted}"),
        ));
    }
    let (qd_max, quoted) = ctx.required_angle(table, "qd_max", "deg_s", "rad_s")?;
    if qd_max <= 0.0 {
        return Err(ctx.invalid(key_of(&quoted), format!("{quoted} must be > 0")));
    }
    let (qdd_max, quoted) = ctx.required_angle(table, "qdd_max", "deg_s2", "rad_s2")?;
    if qdd_max <= 0.0 {
        return Err(ctx.invalid(key_of(&quoted), format!("{quoted} must be > 0")));
    }
    let tau_max = ctx.required(table, "tau_max")?;
    if tau_max <= 0.0 {
        return Err(ctx.invalid("tau_max", format!("tau_max = {tau_max} must be > 0")));
    }

    let mass = ctx.required(table, "mass")?;
    if mass < 0.0 {
        return Err(ctx.invalid("mass", format!("negative mass: mass = {mass}")));
    }
    let com = ctx.vec3(table, "com")?.ok_or_else(|| ctx.missing("com"))?;
    let inertia = match table.get("inertia") {
        None => return Err(ctx.missing("inertia")),
        Some(Value::Table(t)) => {
            let ictx = Ctx {
                prefix: "inertia.",
                ..ctx.clone()
            };
            ictx.check_keys(t, INERTIA_KEYS)?;
            let xx = ictx.required(t, "xx")?;
            let yy = ictx.required(t, "yy")?;
            let zz = ictx.required(t, "zz")?;
            let xy = ictx.number(t, "xy")?.unwrap_or(0.0);
            let xz = ictx.number(t, "xz")?.unwrap_or(0.0);
            let yz = ictx.number(t, "yz")?.unwrap_or(0.0);
            Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
        }
        Some(other) => {
            return Err(ctx.syntax(format!(
                "field 'inertia' must be a table {{ xx = …, yy = …, zz = … }}, got {other}"
            )))
        }
    };
    let exemption = match table.get("inertia_exemption") {
        None => None,
        Some(Value::String(s)) if !s.trim().is_empty() => Some(s.clone()),
        Some(other) => {
            return Err(ctx.syntax(format!(
                "field 'inertia_exemption' must be a non-empty string (the reason), got {other}"
            )))
        }
    };
    check_inertia(&ctx, mass, &inertia, exemption.is_some())?;

    let nonneg = |key: &str| -> Result<f64, RobotLoadError> {
        let x = ctx.number(table, key)?.unwrap_or(0.0);
        if x < 0.0 {
            return Err(ctx.invalid(key, format!("{key} = {x} must be ≥ 0")));
        }
        Ok(x)
    };
    let armature = nonneg("armature")?;
    let viscous = nonneg("viscous")?;
    let coulomb_pos = nonneg("coulomb_pos")?;
    let coulomb_neg = nonneg("coulomb_neg")?;

    Ok(Joint {
        name: ctx.name.clone(),
        dh: Dh {
            a,
            alpha,
            d,
            theta_offset,
        },
        origin: crate::robot::Origin::default(),
        limits: JointLimits {
            q_min,
            q_max,
            qd_max,
            qdd_max,
            tau_max,
        },
        inertial: Inertial { mass, com, inertia },
        armature,
        viscous,
        coulomb_pos,
        coulomb_neg,
    })
}

fn format_inertia(i: &Mat3) -> String {
    let mut s = format!(
        "{{ xx = {}, yy = {}, zz = {}",
        i[(0, 0)],
        i[(1, 1)],
        i[(2, 2)]
    );
    for (name, v) in [("xy", i[(0, 1)]), ("xz", i[(0, 2)]), ("yz", i[(1, 2)])] {
        if v != 0.0 {
            s.push_str(&format!(", {name} = {v}"));
        }
    }
    s.push_str(" }");
    s
}

/// Positive definiteness and the triangle inequality of the principal moments.
fn check_inertia(ctx: &Ctx, mass: f64, inertia: &Mat3, exempt: bool) -> Result<(), RobotLoadError> {
    inertia_problem(mass, inertia, exempt).map_err(|reason| ctx.invalid("inertia", reason))
}

/// Why an inertia tensor (kg·m², about the centre of mass) is not that of a rigid body, if it
/// is not: not positive definite (semi-definite when `exempt`), or principal moments that
/// violate the triangle inequality. Zero mass with zero inertia (a virtual link) passes.
pub(crate) fn inertia_problem(mass: f64, inertia: &Mat3, exempt: bool) -> Result<(), String> {
    if mass == 0.0 && inertia.iter().all(|&x| x == 0.0) {
        return Ok(()); // a virtual link: no body at all
    }
    let eig = nalgebra::SymmetricEigen::new(*inertia).eigenvalues;
    let (lo, hi) = (eig.min(), eig.max());
    let scale = hi.abs().max(f64::MIN_POSITIVE);
    let quoted = format_inertia(inertia);
    if exempt {
        if lo < -1e-12 * scale {
            return Err(format!(
                "inertia = {quoted} is not positive semi-definite (smallest principal moment {lo:e})"
            ));
        }
        return Ok(());
    }
    if lo <= 0.0 {
        return Err(format!(
            "inertia = {quoted} is not positive definite (smallest principal moment {lo:e})"
        ));
    }
    let sum = eig.sum();
    for k in 0..3 {
        // each principal moment at most the sum of the other two
        if eig[k] > sum - eig[k] + 1e-9 * scale {
            return Err(format!(
                "inertia = {quoted} violates the triangle inequality: principal moment {} exceeds the sum of the other two ({}); no rigid body has it (set inertia_exemption = \"reason\" to accept published data)",
                eig[k],
                sum - eig[k]
            ));
        }
    }
    Ok(())
}

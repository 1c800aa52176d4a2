//! The environment torque τ_e: none, a constant tool wrench, or a spring-damper contact plane.

use crate::config::Environment;
use crate::JointVector;
use arm_model::{jacobian, kinematics, Robot, Vec3};

/// A validated environment model (plane normal normalised).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvironmentModel {
    kind: Environment,
    unit_normal: Vec3,
}

impl EnvironmentModel {
    /// Prepares `env` (the configuration must have passed `PlantConfig::validate`).
    pub fn new(env: &Environment) -> Self {
        let unit_normal = match env {
            Environment::PlaneContact { normal, .. } => {
                let n = Vec3::new(normal[0], normal[1], normal[2]);
                n / n.norm()
            }
            _ => Vec3::zeros(),
        };
        EnvironmentModel {
            kind: *env,
            unit_normal,
        }
    }

    /// True for [`Environment::None`].
    pub fn is_none(&self) -> bool {
        matches!(self.kind, Environment::None)
    }

    /// τ_e(q, q̇), N·m, in the sense `M q̈ + … = τ + τ_e`.
    pub fn torque(&self, robot: &Robot, q: &JointVector, qd: &JointVector) -> JointVector {
        match self.kind {
            Environment::None => JointVector::zeros(),
            Environment::Wrench { force_n, torque_nm } => {
                let j = jacobian::jacobian(robot, q);
                let w = nalgebra::Vector6::new(
                    force_n[0],
                    force_n[1],
                    force_n[2],
                    torque_nm[0],
                    torque_nm[1],
                    torque_nm[2],
                );
                j.transpose() * w
            }
            Environment::PlaneContact {
                point_m,
                stiffness_n_per_m,
                damping_n_s_per_m,
                ..
            } => {
                let p = kinematics::fk(robot, q).translation.vector;
                let n = self.unit_normal;
                let depth = (Vec3::new(point_m[0], point_m[1], point_m[2]) - p).dot(&n);
                if depth <= 0.0 {
                    return JointVector::zeros();
                }
                let j = jacobian::jacobian(robot, q);
                let jv = j.fixed_rows::<3>(0);
                let v = jv * qd;
                let f = (stiffness_n_per_m * depth - damping_n_s_per_m * v.dot(&n)).max(0.0);
                jv.transpose() * (n * f)
            }
        }
    }
}

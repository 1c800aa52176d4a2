//! [`ArmScene`]: the arm as Foxglove's 3-D panel draws it, from the model's forward kinematics
//! (`arm_model::kinematics::fk_frames`, paper eqs. 1–3).
//!
//! - [`ArmScene::frame_transforms`]: a `foxglove.FrameTransforms` with one transform per frame of
//!   the chain, each relative to its parent: [`BASE_FRAME`] → `link1` → … → `linkN` →
//!   [`TOOL_FRAME`] (`linkI` is link I's D-H frame, after joint I), translations in m.
//! - [`ArmScene::scene_update`]: a `foxglove.SceneUpdate` in the base frame: the arm as a thick
//!   line through the frame origins with a sphere at each joint, and, when a desired position is
//!   given, a thin translucent "ghost" of the arm at q_d (the tracking error seen in 3-D).
//!
//! Sizes follow the arm: the line is 2 % of the arm's length at q = 0 thick (5 mm to 8 cm).
//!
//! # Examples
//!
//! ```
//! use arm_viewer::scene::ArmScene;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let sut = ArmScene::new(arm_model::Robot::builtin("puma560")?);
//! let tf = sut.frame_transforms(&[0.0; 6], 1_000_000_000);
//! assert_eq!(tf.transforms.len(), 7); // base→link1 … link6→tool
//! let scene = sut.scene_update(&[0.0; 6], Some(&[0.1; 6]), 1_000_000_000);
//! assert_eq!(scene.entities.len(), 2); // the arm and its ghost at q_d
//! # Ok(()) }
//! ```

use arm_model::kinematics::fk_frames;
use arm_model::{JointVector, Robot, Transform, Vec3};
use foxglove::messages::{
    line_primitive, Color, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};

/// The root frame of the scene: the robot's base.
pub const BASE_FRAME: &str = "base";
/// The tool frame (after the robot's `flange_from_tool`).
pub const TOOL_FRAME: &str = "tool";
/// Scene entity id of the arm.
pub const ARM_ENTITY: &str = "arm";
/// Scene entity id of the arm drawn at the desired position.
pub const DESIRED_ENTITY: &str = "desired";

/// The frame name of link `i` (1-based): `link1`, `link2`, ….
pub fn link_frame(i: usize) -> String {
    format!("link{i}")
}

/// A `CLOCK_MONOTONIC` time (ns) as a Foxglove timestamp (the recording's time base).
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// The arm's frames and drawing (see the module doc).
#[derive(Debug, Clone)]
pub struct ArmScene {
    robot: Robot,
    /// Line thickness of the arm, m.
    thickness_m: f64,
}

impl ArmScene {
    /// The scene of `robot`.
    pub fn new(robot: Robot) -> Self {
        let at_zero = origins(&robot, &[]);
        let length: f64 = at_zero.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        ArmScene {
            robot,
            thickness_m: (0.02 * length).clamp(0.005, 0.08),
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Every frame of the chain at `q` (rad, the robot's joints; missing ones read as 0), each
    /// relative to its parent, stamped `stamp_ns` (`CLOCK_MONOTONIC`).
    pub fn frame_transforms(&self, q: &[f64], stamp_ns: u64) -> FrameTransforms {
        let frames = fk_frames(&self.robot, &joint_vector(q));
        let n = self.robot.n();
        let mut parent = (BASE_FRAME.to_string(), Transform::identity());
        let mut transforms = Vec::with_capacity(n + 1);
        let children = frames.base_from_link[..n]
            .iter()
            .enumerate()
            .map(|(i, t)| (link_frame(i + 1), *t))
            .chain(std::iter::once((
                TOOL_FRAME.to_string(),
                frames.base_from_tool,
            )));
        for (name, base_from_child) in children {
            let parent_from_child = parent.1.inverse() * base_from_child;
            transforms.push(frame_transform(
                &parent.0,
                &name,
                &parent_from_child,
                stamp_ns,
            ));
            parent = (name, base_from_child);
        }
        FrameTransforms { transforms }
    }

    /// The arm at `q` and, if given, its ghost at `q_desired` (rad), in the base frame.
    pub fn scene_update(&self, q: &[f64], q_desired: Option<&[f64]>, stamp_ns: u64) -> SceneUpdate {
        let mut entities = vec![self.entity(
            ARM_ENTITY,
            q,
            self.thickness_m,
            color(0.55, 0.62, 0.72, 1.0),
            true,
            stamp_ns,
        )];
        if let Some(qd) = q_desired {
            entities.push(self.entity(
                DESIRED_ENTITY,
                qd,
                0.3 * self.thickness_m,
                color(1.0, 0.6, 0.1, 0.6),
                false,
                stamp_ns,
            ));
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }

    fn entity(
        &self,
        id: &str,
        q: &[f64],
        thickness: f64,
        colour: Color,
        joints: bool,
        stamp_ns: u64,
    ) -> SceneEntity {
        let origins = origins(&self.robot, q);
        let line = LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(identity_pose()),
            thickness,
            scale_invariant: false,
            points: origins.iter().map(point).collect(),
            color: Some(colour),
            ..Default::default()
        };
        let spheres = if joints {
            origins[..origins.len() - 1]
                .iter()
                .map(|p| SpherePrimitive {
                    pose: Some(Pose {
                        position: Some(vector(p)),
                        orientation: Some(identity_rotation()),
                    }),
                    size: Some(vector(&Vec3::repeat(2.0 * thickness))),
                    color: Some(color(0.2, 0.25, 0.3, 1.0)),
                })
                .collect()
        } else {
            Vec::new()
        };
        SceneEntity {
            timestamp: Some(timestamp(stamp_ns)),
            frame_id: BASE_FRAME.to_string(),
            id: id.to_string(),
            lines: vec![line],
            spheres,
            ..Default::default()
        }
    }
}

/// The base origin, every link frame's origin and the tool's, in the base frame (m), at `q`.
fn origins(robot: &Robot, q: &[f64]) -> Vec<Vec3> {
    let frames = fk_frames(robot, &joint_vector(q));
    std::iter::once(Vec3::zeros())
        .chain(
            frames.base_from_link[..robot.n()]
                .iter()
                .map(|t| t.translation.vector),
        )
        .chain(std::iter::once(frames.base_from_tool.translation.vector))
        .collect()
}

/// `q` (rad) as a joint vector; entries past `q.len()` (or past the capacity) are 0.
fn joint_vector(q: &[f64]) -> JointVector {
    let mut v = JointVector::zeros();
    for (d, s) in v.iter_mut().zip(q) {
        *d = *s;
    }
    v
}

fn frame_transform(parent: &str, child: &str, t: &Transform, stamp_ns: u64) -> FrameTransform {
    let r = t.rotation.quaternion();
    FrameTransform {
        timestamp: Some(timestamp(stamp_ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(vector(&t.translation.vector)),
        rotation: Some(Quaternion {
            x: r.i,
            y: r.j,
            z: r.k,
            w: r.w,
        }),
    }
}

fn vector(v: &Vec3) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn point(v: &Vec3) -> Point3 {
    Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn identity_rotation() -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    }
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        orientation: Some(identity_rotation()),
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_model::kinematics::fk;
    use nalgebra::{Translation3, UnitQuaternion};

    fn to_transform(t: &FrameTransform) -> Transform {
        let (p, r) = (t.translation.unwrap(), t.rotation.unwrap());
        Transform::from_parts(
            Translation3::new(p.x, p.y, p.z),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
        )
    }

    #[test]
    fn the_chain_of_frame_transforms_composes_to_the_tool_pose() {
        let robot = Robot::builtin("puma560").unwrap();
        let q = [0.3, -0.7, 0.4, 1.1, -0.5, 0.9];
        let sut = ArmScene::new(robot.clone());
        let tf = sut.frame_transforms(&q, 5);
        let names: Vec<(&str, &str)> = tf
            .transforms
            .iter()
            .map(|t| (t.parent_frame_id.as_str(), t.child_frame_id.as_str()))
            .collect();
        assert_eq!(names[0], ("base", "link1"));
        assert_eq!(names[5], ("link5", "link6"));
        assert_eq!(names[6], ("link6", "tool"));
        let composed = tf
            .transforms
            .iter()
            .fold(Transform::identity(), |acc, t| acc * to_transform(t));
        let want = fk(&robot, &joint_vector(&q));
        assert!(
            (composed.translation.vector - want.translation.vector).norm() < 1e-12,
            "{composed} vs {want}"
        );
        assert!(composed.rotation.angle_to(&want.rotation) < 1e-9);
    }

    #[test]
    fn the_arm_is_drawn_through_every_frame_origin_up_to_the_tool() {
        let robot = Robot::builtin("planar2").unwrap();
        let sut = ArmScene::new(robot.clone());
        let q = [0.5, -0.2];
        let scene = sut.scene_update(&q, None, 0);
        assert_eq!(scene.entities.len(), 1);
        let arm = &scene.entities[0];
        assert_eq!((arm.id.as_str(), arm.frame_id.as_str()), ("arm", "base"));
        let pts = &arm.lines[0].points;
        assert_eq!(pts.len(), robot.n() + 2);
        let tip = fk(&robot, &joint_vector(&q)).translation.vector;
        let last = pts.last().unwrap();
        assert!((Vec3::new(last.x, last.y, last.z) - tip).norm() < 1e-12);
        assert_eq!(arm.spheres.len(), robot.n() + 1);
        assert!(arm.lines[0].thickness >= 0.005 && arm.lines[0].thickness <= 0.08);
    }

    #[test]
    fn monotonic_nanoseconds_become_seconds_and_nanoseconds() {
        let t = timestamp(12_345_678_901);
        assert_eq!((t.sec(), t.nsec()), (12, 345_678_901));
    }
}

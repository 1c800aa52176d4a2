//! Forward kinematics: every link frame and the tool pose (paper eqs. 1–3).

use crate::{JointVector, Robot, Transform, MAX_JOINTS};

/// `base_from_link[i]` for i = 0..n (link i's D-H frame, i.e. after joint i), and
/// `base_from_tool` (after the tool offset). Entries past `n` are the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// Frame of each link in the base frame.
    pub base_from_link: [Transform; MAX_JOINTS],
    /// The tool frame in the base frame.
    pub base_from_tool: Transform,
}

/// All link frames and the tool frame at `q` (rad; `q`: n meaningful entries).
pub fn fk_frames(robot: &Robot, q: &JointVector) -> Frames {
    let _ = (robot, q);
    todo!("model owner")
}

/// The tool pose `base_from_tool` at `q` (translation in m).
pub fn fk(robot: &Robot, q: &JointVector) -> Transform {
    fk_frames(robot, q).base_from_tool
}

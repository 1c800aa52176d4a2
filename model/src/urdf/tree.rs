//! The kinematic tree of a URDF: links, joints, the one root, and the chain root → tip.

use super::fault;
use crate::{RobotLoadError, MAX_JOINTS};
use std::collections::HashMap;
use urdf_rs::JointType;

/// Links and joints by index, with the tree's structure.
pub(super) struct Tree<'a> {
    /// The parsed file.
    pub urdf: &'a urdf_rs::Robot,
    /// Per link: the joint whose child it is (none for the root).
    pub parent_joint: Vec<Option<usize>>,
    /// Per link: the joints whose parent it is, in file order.
    pub child_joints: Vec<Vec<usize>>,
    /// Per joint: (parent link, child link).
    pub ends: Vec<(usize, usize)>,
    /// The root link.
    pub root: usize,
}

/// Whether a joint type becomes a robot joint.
pub(super) fn is_movable(t: &JointType) -> bool {
    matches!(t, JointType::Revolute | JointType::Continuous)
}

impl<'a> Tree<'a> {
    /// Indexes the file and checks that it is one tree (every joint's links exist, no link has
    /// two parents, one root, no cycle).
    pub fn new(urdf: &'a urdf_rs::Robot, origin: &str) -> Result<Tree<'a>, RobotLoadError> {
        let err = |element: String, reason: String| fault(origin, element, reason);
        if urdf.links.is_empty() {
            return Err(RobotLoadError::Syntax {
                origin: origin.to_string(),
                reason: "not a URDF robot: no <link> in <robot>".into(),
            });
        }
        let mut index: HashMap<&str, usize> = HashMap::new();
        for (i, link) in urdf.links.iter().enumerate() {
            if index.insert(link.name.as_str(), i).is_some() {
                return Err(err(format!("link '{}'", link.name), "defined twice".into()));
            }
        }
        let mut parent_joint = vec![None; urdf.links.len()];
        let mut child_joints = vec![Vec::new(); urdf.links.len()];
        let mut ends = Vec::with_capacity(urdf.joints.len());
        for (j, joint) in urdf.joints.iter().enumerate() {
            let find = |role: &str, name: &str| {
                index.get(name).copied().ok_or_else(|| {
                    err(
                        format!("joint '{}'", joint.name),
                        format!("its {role} link '{name}' does not exist"),
                    )
                })
            };
            let parent = find("parent", &joint.parent.link)?;
            let child = find("child", &joint.child.link)?;
            if let Some(other) = parent_joint[child] {
                let other: &urdf_rs::Joint = &urdf.joints[other];
                return Err(err(
                    format!("link '{}'", joint.child.link),
                    format!(
                        "child of two joints, '{}' and '{}': a URDF is a tree",
                        other.name, joint.name
                    ),
                ));
            }
            parent_joint[child] = Some(j);
            child_joints[parent].push(j);
            ends.push((parent, child));
        }
        let roots: Vec<usize> = (0..urdf.links.len())
            .filter(|&l| parent_joint[l].is_none())
            .collect();
        let tree = Tree {
            urdf,
            parent_joint,
            child_joints,
            ends,
            root: roots.first().copied().unwrap_or(0),
        };
        match roots.len() {
            0 => return Err(tree.cycle_error(0, origin)),
            1 => {}
            _ => {
                let names: Vec<String> = roots
                    .iter()
                    .map(|&l| format!("'{}'", urdf.links[l].name))
                    .collect();
                return Err(err(
                    format!("link '{}'", urdf.links[roots[1]].name),
                    format!(
                        "two roots: links {} have no parent joint (a URDF has one root)",
                        names.join(", ")
                    ),
                ));
            }
        }
        let mut reached = vec![false; urdf.links.len()];
        let mut stack = vec![tree.root];
        while let Some(l) = stack.pop() {
            reached[l] = true;
            stack.extend(tree.child_joints[l].iter().map(|&j| tree.ends[j].1));
        }
        if let Some(lost) = reached.iter().position(|r| !r) {
            return Err(tree.cycle_error(lost, origin));
        }
        Ok(tree)
    }

    /// The error for the cycle that `start` (a link with a parent) leads into.
    fn cycle_error(&self, start: usize, origin: &str) -> RobotLoadError {
        let mut seen = vec![false; self.urdf.links.len()];
        let mut link = start;
        while !seen[link] {
            seen[link] = true;
            match self.parent_joint[link] {
                Some(j) => link = self.ends[j].0,
                None => break,
            }
        }
        // `link` is on the cycle: walk it once more, naming its joints.
        let mut names = Vec::new();
        let first = link;
        while let Some(j) = self.parent_joint[link] {
            names.push(format!("'{}'", self.urdf.joints[j].name));
            link = self.ends[j].0;
            if link == first {
                break;
            }
        }
        let j = self.parent_joint[first].expect("a link on a cycle has a parent");
        fault(
            origin,
            format!("joint '{}'", self.urdf.joints[j].name),
            format!(
                "the joints {} form a cycle (a URDF is a tree)",
                names.join(", ")
            ),
        )
    }

    /// The joints from the root to `tip`, root first.
    pub fn path_to(&self, tip: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut link = tip;
        while let Some(j) = self.parent_joint[link] {
            path.push(j);
            link = self.ends[j].0;
        }
        path.reverse();
        path
    }

    /// The tip: the named link, or else the end of the longest chain (module doc).
    pub fn tip(&self, name: Option<&str>, origin: &str) -> Result<usize, RobotLoadError> {
        if let Some(name) = name {
            return self
                .urdf
                .links
                .iter()
                .position(|l| l.name == name)
                .ok_or_else(|| {
                    let names: Vec<&str> =
                        self.urdf.links.iter().map(|l| l.name.as_str()).collect();
                    fault(
                        origin,
                        format!("link '{name}'"),
                        format!("no such tip link (the links: {})", names.join(", ")),
                    )
                });
        }
        // depth-first, keeping (movable joints, joints) per link; chains through other joint
        // types are not candidates
        let mut best = (self.root, (0usize, 0usize));
        let mut stack = vec![(self.root, (0usize, 0usize))];
        while let Some((link, (movable, depth))) = stack.pop() {
            let better = (movable, depth) > best.1 || ((movable, depth) == best.1 && link < best.0);
            if better {
                best = (link, (movable, depth));
            }
            for &j in &self.child_joints[link] {
                let t = &self.urdf.joints[j].joint_type;
                if is_movable(t) || *t == JointType::Fixed {
                    stack.push((
                        self.ends[j].1,
                        (movable + is_movable(t) as usize, depth + 1),
                    ));
                }
            }
        }
        Ok(best.0)
    }

    /// The chain's joints, checked: only revolute, continuous and fixed ones, 1 to 7 movable.
    pub fn chain(&self, tip: usize, origin: &str) -> Result<Vec<usize>, RobotLoadError> {
        let path = self.path_to(tip);
        let mut movable = 0;
        for &j in &path {
            let joint = &self.urdf.joints[j];
            let element = format!("joint '{}'", joint.name);
            match joint.joint_type {
                JointType::Revolute | JointType::Continuous => {
                    movable += 1;
                    if movable > MAX_JOINTS {
                        return Err(fault(
                            origin,
                            element,
                            format!(
                                "the chain to tip '{}' has more than {MAX_JOINTS} revolute joints (this is the {}th); at most {MAX_JOINTS} are supported (choose a nearer tip)",
                                self.urdf.links[tip].name, movable
                            ),
                        ));
                    }
                }
                JointType::Fixed => {}
                ref other => {
                    return Err(fault(
                        origin,
                        element,
                        format!(
                            "a {} joint on the chain to tip '{}': only revolute, continuous and fixed joints can be on it",
                            format!("{other:?}").to_lowercase(),
                            self.urdf.links[tip].name
                        ),
                    ))
                }
            }
        }
        if movable == 0 {
            return Err(fault(
                origin,
                format!("link '{}'", self.urdf.links[tip].name),
                format!(
                    "no revolute or continuous joint between the root '{}' and this tip",
                    self.urdf.links[self.root].name
                ),
            ));
        }
        Ok(path)
    }
}

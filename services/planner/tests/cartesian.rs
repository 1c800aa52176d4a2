//! Cartesian nodes: the planned joint values put the tool exactly on the task's poses, and
//! IK keeps one branch from node to node.

use arm_planner::{plan, Task};
use std::path::Path;

fn pick_place() -> Task {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/tasks/puma560-pick-place.toml"
    );
    Task::load(Path::new(path)).expect("the pick-and-place task loads")
}

#[test]
fn planned_trajectory_reaches_every_cartesian_pose_within_a_nanometre() {
    let task = pick_place();
    let sut = plan(&task).expect("plans");
    let mut t = 0.0;
    let mut cartesian = 0;
    for (i, node) in task.nodes.iter().enumerate() {
        if i > 0 {
            t += sut.trajectory.durations[i - 1];
        }
        // Sample the wire trajectory at the node's time (the end of the last segment is held).
        let sp = sut.trajectory.sample_at(t);
        let mut q = arm_model::JointVector::zeros();
        q.as_mut_slice()[..6].copy_from_slice(&sp.q[..6]);
        if let Some(target) = &node.target {
            cartesian += 1;
            let reached = arm_model::kinematics::fk(&task.robot, &q);
            let dp = (reached.translation.vector - target.translation.vector).norm();
            let dr = reached.rotation.angle_to(&target.rotation);
            assert!(
                dp < 1e-9,
                "node {} ({:?}) missed by {dp} m",
                node.index,
                node.label
            );
            assert!(
                dr < 1e-9,
                "node {} ({:?}) turned by {dr} rad",
                node.index,
                node.label
            );
        }
    }
    assert_eq!(cartesian, 6, "the task exercises IK on six nodes");
}

#[test]
fn rpy_and_quaternion_nodes_of_the_same_pose_agree() {
    let task = pick_place();
    // Node 4 ("lift", rpy in rad) and node 2 ("above pick", rpy in deg) are the same pose.
    let (a, b) = (&task.nodes[1], &task.nodes[3]);
    let (ta, tb) = (a.target.unwrap(), b.target.unwrap());
    assert!((ta.translation.vector - tb.translation.vector).norm() < 1e-12);
    assert!(ta.rotation.angle_to(&tb.rotation) < 1e-12);
    // Node 5 (quaternion [0, 1, 0, 0]) has the same orientation as the rpy nodes.
    let tq = task.nodes[4].target.unwrap();
    assert!(ta.rotation.angle_to(&tq.rotation) < 1e-12);
}

#[test]
fn ik_stays_on_the_branch_of_the_previous_node() {
    let task = pick_place();
    // Going down to the pick and back up returns to exactly the same joint values, and no
    // joint jumps by more than 60° between neighbouring Cartesian nodes of one site.
    let (above, pick, lift) = (&task.nodes[1], &task.nodes[2], &task.nodes[3]);
    for j in 0..6 {
        assert!(
            (above.q[j] - lift.q[j]).abs() < 1e-9,
            "joint {} changed branch",
            j + 1
        );
        assert!(
            (above.q[j] - pick.q[j]).abs() < 60f64.to_radians(),
            "joint {} jumped",
            j + 1
        );
    }
}

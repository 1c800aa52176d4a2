//! Pins the wire layout of every message and shows that domains are isolated.
//!
//! A failing size, alignment or type name here means two binaries built from different versions
//! would disagree about the bytes: bump the `/vN` suffix of the type name with the change.

use arm_interfaces::domain::MAX_DOMAIN_LEN;
use arm_interfaces::*;
use iceoryx2::prelude::*;
use std::mem::{align_of, size_of};

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: only reads the static name set by `#[type_name]`.
    unsafe { <T as ZeroCopySend>::type_name() }
}

#[test]
fn every_message_has_a_pinned_size_alignment_and_type_name() {
    let pins: [(&str, usize, usize, &str); 8] = [
        (
            "RecorderProgress",
            size_of::<RecorderProgress>(),
            align_of::<RecorderProgress>(),
            type_name::<RecorderProgress>(),
        ),
        (
            "JointState",
            size_of::<JointState>(),
            align_of::<JointState>(),
            type_name::<JointState>(),
        ),
        (
            "JointCommand",
            size_of::<JointCommand>(),
            align_of::<JointCommand>(),
            type_name::<JointCommand>(),
        ),
        (
            "Trajectory",
            size_of::<Trajectory>(),
            align_of::<Trajectory>(),
            type_name::<Trajectory>(),
        ),
        (
            "PlannerStatus",
            size_of::<PlannerStatus>(),
            align_of::<PlannerStatus>(),
            type_name::<PlannerStatus>(),
        ),
        (
            "Diagnostics",
            size_of::<Diagnostics>(),
            align_of::<Diagnostics>(),
            type_name::<Diagnostics>(),
        ),
        (
            "OperatorRequest",
            size_of::<OperatorRequest>(),
            align_of::<OperatorRequest>(),
            type_name::<OperatorRequest>(),
        ),
        (
            "Counter",
            size_of::<Counter>(),
            align_of::<Counter>(),
            type_name::<Counter>(),
        ),
    ];
    let expected: [(&str, usize, usize, &str); 8] = [
        ("RecorderProgress", 24, 8, "rbf_arm::RecorderProgress/v1"),
        ("JointState", 320, 8, "rbf_arm::JointState/v4"),
        ("JointCommand", 136, 8, "rbf_arm::JointCommand/v4"),
        ("Trajectory", 22_040, 8, "rbf_arm::Trajectory/v1"),
        ("PlannerStatus", 136, 8, "rbf_arm::PlannerStatus/v1"),
        ("Diagnostics", 928, 8, "rbf_arm::Diagnostics/v2"),
        ("OperatorRequest", 32, 8, "rbf_arm::OperatorRequest/v2"),
        ("Counter", 24, 8, "rbf_arm::Counter/v1"),
    ];
    assert_eq!(pins, expected);
}

#[test]
fn capacities_cover_seven_joints_and_sixty_four_segments() {
    const _: () = assert!(MAX_JOINTS == 7 && MAX_SEGMENTS >= 64);
    let s = JointState::zeroed(6);
    assert_eq!(s.n(), 6);
    assert_eq!(s.q.len(), MAX_JOINTS);
}

#[test]
fn two_domains_do_not_see_each_other() {
    let a = Domain::unique("wire-a");
    let b = Domain::unique("wire-b");
    {
        let node_a = a.node("a").unwrap();
        let node_b = b.node("b").unwrap();
        let svc_a = services::joint_state(&node_a).unwrap();
        assert!(services::exists(&node_a, services::JOINT_STATE));
        assert!(!services::exists(&node_b, services::JOINT_STATE));

        // The same service name in domain b is a different service: a's sample never arrives.
        let svc_b = services::joint_state(&node_b).unwrap();
        let sub_b = svc_b.subscriber_builder().buffer_size(1).create().unwrap();
        let pub_a = svc_a.publisher_builder().create().unwrap();
        let sub_a = svc_a.subscriber_builder().buffer_size(1).create().unwrap();
        let mut msg = JointState::zeroed(6);
        msg.seq = 42;
        pub_a.send_copy(msg).unwrap();
        assert_eq!(sub_a.receive().unwrap().map(|s| s.seq), Some(42));
        assert!(sub_b.receive().unwrap().is_none());

        let names: Vec<String> = a.nodes().into_iter().map(|n| n.name).collect();
        assert_eq!(names, vec!["a".to_string()]);
    }
    a.remove_leftovers();
    b.remove_leftovers();
    assert!(a.leftovers().is_empty() && b.leftovers().is_empty());
    assert!(!a.root_dir().exists());
}

#[test]
fn a_second_publisher_on_the_command_channel_is_refused() {
    let d = Domain::unique("wire-pub");
    {
        let node = d.node("controller").unwrap();
        let svc = services::joint_command(&node).unwrap();
        let _first = svc.publisher_builder().create().unwrap();
        assert!(svc.publisher_builder().create().is_err());
    }
    d.remove_leftovers();
}

#[test]
fn bad_domain_names_are_refused_with_the_name_quoted() {
    for bad in ["", "a/b", "with space", &"x".repeat(MAX_DOMAIN_LEN + 1)] {
        let err = Domain::new(bad).unwrap_err();
        assert!(err.to_string().contains(&format!("'{bad}'")), "{err}");
    }
    assert!(Domain::new("cabinet-1_test").is_ok());
    // The longest unique name still fits.
    let d = Domain::unique("a-very-long-test-name");
    assert!(d.name().len() <= MAX_DOMAIN_LEN, "{}", d.name());
}

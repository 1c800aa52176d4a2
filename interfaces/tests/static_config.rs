//! A service that another process created first with other limits is refused after opening:
//! iceoryx2 takes `max_publishers` and the other limits on open as minimums, so without the
//! check a rogue creator's extra publisher slots would be a way onto the command channel.

use arm_interfaces::{services, Domain, JointCommand};
use iceoryx2::prelude::*;

#[test]
fn a_command_service_created_with_more_publisher_slots_is_refused_naming_the_field() {
    let domain = Domain::unique("sc");
    let node = domain.node("rogue").unwrap();
    let name = ServiceName::new(services::JOINT_COMMAND).unwrap();
    // The rogue creates the service first, with 16 publisher slots and otherwise rbf-arm's QoS.
    let _rogue = node
        .service_builder(&name)
        .publish_subscribe::<JointCommand>()
        .max_publishers(16)
        .max_subscribers(services::MAX_SUBSCRIBERS)
        .max_nodes(services::MAX_NODES)
        .subscriber_max_buffer_size(services::LOSSLESS_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let err = services::joint_command(&node).expect_err("the rogue's service was accepted");
    assert_eq!(err.service, services::JOINT_COMMAND);
    assert!(
        err.reason
            .contains("max_publishers = 16 (rbf-arm creates 1)"),
        "{}",
        err.reason
    );
    drop(_rogue);
    drop(node);
    domain.remove_leftovers();
}

#[test]
fn a_service_created_as_rbf_arm_creates_it_opens() {
    let domain = Domain::unique("so");
    let node = domain.node("a").unwrap();
    let first = services::joint_command(&node).unwrap();
    let again = services::joint_command(&node).unwrap();
    drop((first, again));
    let ev = services::event(&node, services::JOINT_COMMAND).unwrap();
    drop(ev);
    drop(node);
    domain.remove_leftovers();
}

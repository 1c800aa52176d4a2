//! Service names and quality of service, defined once for every process.
//!
//! Each function opens (or creates) one service with the QoS below; every process calls the
//! same function, so the settings always agree. Settings, per service:
//!
//! | service | publishers | subscribers | max buffer | history |
//! |---|---|---|---|---|
//! | joint state | 1 | 12 | 8192 | 1 |
//! | joint command | 1 | 12 | 8192 | 0 |
//! | trajectory | 1 | 12 | 4 | 1 |
//! | planner status | 1 | 12 | 256 | 1 |
//! | diagnostics | 16 | 12 | 256 | 0 |
//! | operator | 4 | 12 | 16 | 0 |
//! | recorder progress | 1 | 12 | 1 | 1 |
//! | parameter event | 1 | 12 | 64 | 0 |
//!
//! Two request-response services carry live tuning ([`crate::tuning`]): [`TUNING`] (served by
//! the supervisor, one server, any `arm set` a client) and [`CONTROLLER_TUNING`] (served by
//! the controller, one server, the supervisor its client). One server each: a second process
//! cannot serve either in place of the real one.
//!
//! Control-loop subscribers use a buffer of 1 (always the newest sample); the recorder uses a
//! large buffer so it loses nothing while it writes. Safe overflow is on everywhere: a
//! publisher never blocks on a slow reader. A single publisher on the state and command
//! channels means a second (rogue) controller or plant cannot even connect.
//!
//! After opening, every process checks the service's static config against this table
//! ([`ServiceOpenError`] names what differs): iceoryx2 takes `max_publishers` and the other
//! limits on open as minimums, so a service another process created first with more slots
//! would otherwise be used as it is — and its extra publisher slot would be a way in.
//!
//! Wake-ups go through event services of the same names: the plant notifies
//! [`JOINT_STATE`] after each state, the controller notifies [`JOINT_COMMAND`] after each command.

use crate::tuning::{ParameterEvent, TuningRequest, TuningResponse};
use crate::{
    Diagnostics, JointCommand, JointState, OperatorRequest, PlannerStatus, RecorderProgress,
    Trajectory,
};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response, PortFactory};
use std::fmt::Debug;

/// Joint state, published by the plant or bridge.
pub const JOINT_STATE: &str = "rbf-arm/joint_state";
/// Joint torque commands, published by the controller.
pub const JOINT_COMMAND: &str = "rbf-arm/joint_command";
/// Trajectories, published by the planner.
pub const TRAJECTORY: &str = "rbf-arm/trajectory";
/// Planner progress and verdict.
pub const PLANNER_STATUS: &str = "rbf-arm/planner_status";
/// Per-process diagnostics.
pub const DIAGNOSTICS: &str = "rbf-arm/diagnostics";
/// Operator requests (enable, reset, e-stop).
pub const OPERATOR: &str = "rbf-arm/operator";

/// The recorder's progress (flow control of a lockstep plant; not recorded itself).
pub const RECORDER_PROGRESS: &str = "rbf-arm/recorder_progress";
/// Decided live-tuning requests, published by the controller ([`ParameterEvent`]).
pub const PARAMETER_EVENT: &str = "rbf-arm/parameter_event";
/// Live-tuning requests from `arm set` / `arm switch` to the supervisor (request-response).
pub const TUNING: &str = "rbf-arm/tuning";
/// Signed live-tuning requests from the supervisor to the controller (request-response).
pub const CONTROLLER_TUNING: &str = "rbf-arm/controller_tuning";

/// Every publish-subscribe service of a system, for the recorder and `arm top`.
pub const ALL: [&str; 7] = [
    JOINT_STATE,
    JOINT_COMMAND,
    TRAJECTORY,
    PLANNER_STATUS,
    DIAGNOSTICS,
    OPERATOR,
    PARAMETER_EVENT,
];

/// Event id sent with every "new sample" notification.
pub const EVENT_NEW_SAMPLE: EventId = EventId::new(1);
/// Event id emitted when a dead notifier is cleaned up.
pub const EVENT_PEER_DEAD: EventId = EventId::new(7);

/// Maximum nodes per service (every process of a system plus tools).
pub const MAX_NODES: usize = 32;
/// Maximum subscribers per publish-subscribe service.
pub const MAX_SUBSCRIBERS: usize = 12;
/// Maximum notifiers per event service.
pub const MAX_NOTIFIERS: usize = 4;
/// Maximum listeners per event service.
pub const MAX_LISTENERS: usize = 12;
/// Buffer size for subscribers that must not lose samples (recorder).
pub const LOSSLESS_BUFFER: usize = 8192;

/// A service could not be opened or created.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot open service '{service}' in iceoryx2's shared memory: {reason}")]
pub struct ServiceOpenError {
    /// The service name.
    pub service: &'static str,
    /// iceoryx2's reason.
    pub reason: String,
}

/// The publish-subscribe port factory of payload `T`.
pub type PubSub<S, T> = publish_subscribe::PortFactory<S, T, ()>;

#[allow(clippy::too_many_arguments)]
fn pubsub<S: iceoryx2::service::Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    name: &'static str,
    publishers: usize,
    buffer: usize,
    history: usize,
) -> Result<PubSub<S, T>, ServiceOpenError> {
    let err = |reason: String| ServiceOpenError {
        service: name,
        reason,
    };
    let sn = ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?;
    let svc = node
        .service_builder(&sn)
        .publish_subscribe::<T>()
        .max_publishers(publishers)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(format!("{e:?}")))?;
    let c = svc.static_config();
    let seen = [
        ("max_publishers", c.max_publishers(), publishers),
        ("max_subscribers", c.max_subscribers(), MAX_SUBSCRIBERS),
        ("max_nodes", c.max_nodes(), MAX_NODES),
        (
            "subscriber_max_buffer_size",
            c.subscriber_max_buffer_size(),
            buffer,
        ),
        ("history_size", c.history_size(), history),
        ("safe_overflow", c.has_safe_overflow() as usize, 1),
    ];
    check_created_as(name, &seen)?;
    Ok(svc)
}

/// Refuses a service whose static config differs from what rbf-arm creates.
fn check_created_as(
    service: &'static str,
    seen: &[(&str, usize, usize)],
) -> Result<(), ServiceOpenError> {
    let wrong: Vec<String> = seen
        .iter()
        .filter(|(_, got, want)| got != want)
        .map(|(what, got, want)| format!("{what} = {got} (rbf-arm creates {want})"))
        .collect();
    if wrong.is_empty() {
        return Ok(());
    }
    Err(ServiceOpenError {
        service,
        reason: format!(
            "it was created by another process with {}: refusing it (stop that process and \
             remove the domain's files, or use another --domain)",
            wrong.join(", ")
        ),
    })
}

/// Opens the event service that goes with the pub-sub service `name`.
pub fn event<S: iceoryx2::service::Service>(
    node: &Node<S>,
    name: &'static str,
) -> Result<event::PortFactory<S>, ServiceOpenError> {
    let err = |reason: String| ServiceOpenError {
        service: name,
        reason,
    };
    let sn = ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?;
    let svc = node
        .service_builder(&sn)
        .event()
        .max_nodes(MAX_NODES)
        .max_notifiers(MAX_NOTIFIERS)
        .max_listeners(MAX_LISTENERS)
        .notifier_dead_event(EVENT_PEER_DEAD)
        .open_or_create()
        .map_err(|e| err(format!("{e:?}")))?;
    let c = svc.static_config();
    check_created_as(
        name,
        &[
            ("max_nodes", c.max_nodes(), MAX_NODES),
            ("max_notifiers", c.max_notifiers(), MAX_NOTIFIERS),
            ("max_listeners", c.max_listeners(), MAX_LISTENERS),
        ],
    )?;
    Ok(svc)
}

/// The joint-state channel.
pub fn joint_state<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, JointState>, ServiceOpenError> {
    pubsub(node, JOINT_STATE, 1, LOSSLESS_BUFFER, 1)
}

/// The joint-command channel.
pub fn joint_command<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, JointCommand>, ServiceOpenError> {
    pubsub(node, JOINT_COMMAND, 1, LOSSLESS_BUFFER, 0)
}

/// The trajectory channel (history 1: a late controller still gets the plan).
pub fn trajectory<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, Trajectory>, ServiceOpenError> {
    pubsub(node, TRAJECTORY, 1, 4, 1)
}

/// The planner-status channel.
pub fn planner_status<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, PlannerStatus>, ServiceOpenError> {
    pubsub(node, PLANNER_STATUS, 1, 256, 1)
}

/// The diagnostics channel (one publisher per process).
pub fn diagnostics<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, Diagnostics>, ServiceOpenError> {
    pubsub(node, DIAGNOSTICS, 16, 256, 0)
}

/// The operator-request channel.
pub fn operator<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, OperatorRequest>, ServiceOpenError> {
    pubsub(node, OPERATOR, 4, 16, 0)
}

/// True if the service `name` of `pattern` exists in the node's domain.
fn exists_as<S: iceoryx2::service::Service>(
    node: &Node<S>,
    name: &str,
    pattern: MessagingPattern,
) -> bool {
    let Ok(sn) = ServiceName::new(name) else {
        return false;
    };
    S::does_exist(&sn, node.config(), pattern).unwrap_or(false)
}

/// True if the publish-subscribe service `name` exists in the node's domain (a process has
/// created it).
pub fn exists<S: iceoryx2::service::Service>(node: &Node<S>, name: &str) -> bool {
    exists_as(node, name, MessagingPattern::PublishSubscribe)
}

/// The recorder-progress channel.
pub fn recorder_progress<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, RecorderProgress>, ServiceOpenError> {
    pubsub(node, RECORDER_PROGRESS, 1, 1, 1)
}

/// The parameter-event channel (the controller's decided tuning requests).
pub fn parameter_event<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<PubSub<S, ParameterEvent>, ServiceOpenError> {
    pubsub(node, PARAMETER_EVENT, 1, 64, 0)
}

/// The request-response port factory of live tuning.
pub type Tuning<S> = request_response::PortFactory<S, TuningRequest, (), TuningResponse, ()>;

/// Clients per tuning service (`arm set` instances at once, or the supervisor).
pub const TUNING_CLIENTS: usize = 4;

fn tuning_service<S: iceoryx2::service::Service>(
    node: &Node<S>,
    name: &'static str,
) -> Result<Tuning<S>, ServiceOpenError> {
    let err = |reason: String| ServiceOpenError {
        service: name,
        reason,
    };
    let sn = ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?;
    let svc = node
        .service_builder(&sn)
        .request_response::<TuningRequest, TuningResponse>()
        .max_servers(1)
        .max_clients(TUNING_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2)
        .enable_fire_and_forget_requests(false)
        .open_or_create()
        .map_err(|e| err(format!("{e:?}")))?;
    let c = svc.static_config();
    check_created_as(
        name,
        &[
            ("max_servers", c.max_servers(), 1),
            ("max_clients", c.max_clients(), TUNING_CLIENTS),
            ("max_nodes", c.max_nodes(), MAX_NODES),
        ],
    )?;
    Ok(svc)
}

/// The supervisor's tuning service (`arm set` / `arm switch` are its clients).
pub fn tuning<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<Tuning<S>, ServiceOpenError> {
    tuning_service(node, TUNING)
}

/// The controller's tuning service (the supervisor is its client).
pub fn controller_tuning<S: iceoryx2::service::Service>(
    node: &Node<S>,
) -> Result<Tuning<S>, ServiceOpenError> {
    tuning_service(node, CONTROLLER_TUNING)
}

/// True if the request-response service `name` exists in the node's domain.
pub fn request_response_exists<S: iceoryx2::service::Service>(node: &Node<S>, name: &str) -> bool {
    exists_as(node, name, MessagingPattern::RequestResponse)
}

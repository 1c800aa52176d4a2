//! The iceoryx2 ports of a clock master: joint state out (with its event), commands and
//! operator requests in, diagnostics (lockstep flow control's ports are in [`super::flow`]).

use super::flow::Flow;
use arm_interfaces::{
    services, Diagnostics, Domain, JointCommand, JointState, OperatorRequest, ProcessRole,
};
use arm_runtime::DiagnosticsReporter;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// An iceoryx2 set-up step that failed, with the error iceoryx2 gave.
#[derive(Debug, thiserror::Error)]
#[error("ipc: {what}: {source}")]
pub struct PortError {
    /// The port or service being opened, and a hint where one helps.
    pub what: &'static str,
    /// iceoryx2's error.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

pub(super) fn port<E: std::error::Error + Send + Sync + 'static>(
    what: &'static str,
) -> impl Fn(E) -> PortError {
    move |e| PortError {
        what,
        source: Box::new(e),
    }
}

/// The ports; see the module doc.
pub(crate) struct Ports {
    pub state_svc: services::PubSub<ipc::Service, JointState>,
    pub state_subscribers: usize,
    pub state_pub: Publisher<ipc::Service, JointState, ()>,
    pub state_notifier: Notifier<ipc::Service>,
    pub cmd_sub: Subscriber<ipc::Service, JointCommand, ()>,
    /// Lockstep and event-driven only: a listener nobody waits on would still cost the
    /// controller a notification syscall per command.
    pub cmd_listener: Option<Listener<ipc::Service>>,
    pub op_sub: Subscriber<ipc::Service, OperatorRequest, ()>,
    /// Lockstep flow control.
    pub flow: Flow,
    pub diag: DiagnosticsReporter<ipc::Service>,
}

/// Opens the ports of the process `name` (`plant` or `bridge`) in `domain`.
pub(crate) fn open(
    domain: &Domain,
    name: &'static str,
    role: ProcessRole,
    listen: bool,
    lockstep: bool,
) -> Result<(Node<ipc::Service>, Ports), PortError> {
    domain.cleanup_dead_nodes();
    let node = domain.node(name).map_err(port("node"))?;
    let state = services::joint_state(&node).map_err(port("joint state"))?;
    let state_pub = state.publisher_builder().create().map_err(port(
        "joint state publisher (is another plant or bridge running in this domain?)",
    ))?;
    let state_notifier = services::event(&node, services::JOINT_STATE)
        .map_err(port("state event"))?
        .notifier_builder()
        .default_event_id(services::EVENT_NEW_SAMPLE)
        .create()
        .map_err(port("state notifier"))?;
    let cmd_sub = services::joint_command(&node)
        .map_err(port("joint command"))?
        .subscriber_builder()
        .buffer_size(4)
        .create()
        .map_err(port("command subscriber"))?;
    let cmd_listener = if listen {
        Some(
            services::event(&node, services::JOINT_COMMAND)
                .map_err(port("command event"))?
                .listener_builder()
                .create()
                .map_err(port("command listener"))?,
        )
    } else {
        None
    };
    let op_sub = services::operator(&node)
        .map_err(port("operator"))?
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .map_err(port("operator subscriber"))?;
    let flow = Flow::open(&node, lockstep)?;
    let diag = DiagnosticsReporter::new(&node, Diagnostics::new(role, name), 1_000_000_000)
        .map_err(port("diagnostics"))?;
    Ok((
        node,
        Ports {
            state_svc: state,
            state_subscribers: 0,
            state_pub,
            state_notifier,
            cmd_sub,
            cmd_listener,
            op_sub,
            flow,
            diag,
        },
    ))
}

//! The process side of live tuning: the controller serves [`services::CONTROLLER_TUNING`]
//! (request-response) and publishes each decided request on [`services::PARAMETER_EVENT`].
//! What is allowed and how it is applied is decided by the library
//! ([`crate::controller::tuning`]); this file only carries requests to it.
//!
//! Off the command path: [`TuningPort::after_command`] runs once the cycle's command is
//! published and its learning step done. It looks for requests at most every
//! [`POLL_INTERVAL_NS`] (a non-blocking `receive`, which allocates nothing when none is
//! waiting), and decides a waiting one at this boundary, or at the first boundary whose state
//! is stamped at or after the request's `at_stamp_ns`. With a launch key, a request without
//! its tag, or one not numbered above the last, is refused unapplied.

use crate::controller::tuning::{parse_pairs, LoopCondition, TuningError};
use crate::controller::Controller;
use arm_interfaces::{
    clock::monotonic_ns, services, ControlLaw, JointState, LaunchKey, ParameterEvent, StatusBits,
    Trajectory, TuningKind, TuningOutcome, TuningRequest, TuningResponse,
};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{ipc, Node};

/// How often the server is looked at, ns (10 ms: a person's request waits at most that).
pub const POLL_INTERVAL_NS: u64 = 10_000_000;

type Active = ActiveRequest<ipc::Service, TuningRequest, (), TuningResponse, ()>;

/// The controller's tuning server, the event publisher and a request waiting for its time.
pub struct TuningPort {
    server: Server<ipc::Service, TuningRequest, (), TuningResponse, ()>,
    events: Publisher<ipc::Service, ParameterEvent, ()>,
    key: Option<LaunchKey>,
    last_poll_ns: u64,
    last_seq: Option<u64>,
    event_seq: u64,
    scheduled: Option<(Active, TuningRequest)>,
}

/// What one decision did (for the shell's counters and its law code).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// Applied or refused.
    pub outcome: TuningOutcome,
    /// The law after it.
    pub law: ControlLaw,
}

impl TuningPort {
    /// Opens the server and the publisher on `node`; requests must carry `key`'s tag when
    /// there is a key.
    pub fn open(
        node: &Node<ipc::Service>,
        key: Option<LaunchKey>,
    ) -> Result<Self, services::ServiceOpenError> {
        let err = |service: &'static str| {
            move |e: &dyn std::fmt::Debug| services::ServiceOpenError {
                service,
                reason: format!("{e:?}"),
            }
        };
        let server = services::controller_tuning(node)?
            .server_builder()
            .create()
            .map_err(|e| err(services::CONTROLLER_TUNING)(&e))?;
        let events = services::parameter_event(node)?
            .publisher_builder()
            .create()
            .map_err(|e| err(services::PARAMETER_EVENT)(&e))?;
        Ok(TuningPort {
            server,
            events,
            key,
            last_poll_ns: 0,
            last_seq: None,
            event_seq: 0,
            scheduled: None,
        })
    }

    /// At the boundary after the command answering `state` was sent: takes a waiting request
    /// (at most every [`POLL_INTERVAL_NS`]) and decides what is due. Returns what was decided.
    pub fn after_command(
        &mut self,
        controller: &mut Controller,
        state: &JointState,
        trajectory: Option<&Trajectory>,
    ) -> Option<Decision> {
        let now = monotonic_ns();
        if self.scheduled.is_none() && now.saturating_sub(self.last_poll_ns) < POLL_INTERVAL_NS {
            return None;
        }
        self.last_poll_ns = now;
        if self.scheduled.is_none() {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                _ => return None,
            };
            let req = *active.payload();
            if let Some(why) = self.foreign(&req) {
                tracing::warn!(seq = req.seq, "tuning request refused: {why}");
                reply(
                    &active,
                    TuningResponse::new(req.seq, state.stamp_ns, TuningOutcome::Refused, &why),
                );
                return None;
            }
            self.last_seq = Some(req.seq);
            self.scheduled = Some((active, req));
        } else {
            // One waits for its time: a second is answered at once.
            if let Ok(Some(other)) = self.server.receive() {
                let seq = other.payload().seq;
                reply(
                    &other,
                    TuningResponse::new(
                        seq,
                        state.stamp_ns,
                        TuningOutcome::Refused,
                        "another change is scheduled: wait for its answer",
                    ),
                );
            }
        }
        let due = self
            .scheduled
            .as_ref()
            .is_some_and(|(_, r)| state.stamp_ns >= r.at_stamp_ns);
        if !due {
            return None;
        }
        let (active, req) = self.scheduled.take()?;
        Some(self.decide(controller, state, trajectory, &active, &req))
    }

    /// Why `req` is not obeyed (no valid tag under the launch's key, or a replayed number).
    fn foreign(&self, req: &TuningRequest) -> Option<String> {
        if let Some(k) = &self.key {
            if !k.verify_tuning(req) {
                return Some(
                    "not signed with the launch's key (only `arm launch` may tune)".into(),
                );
            }
        }
        if self.last_seq.is_some_and(|last| req.seq <= last) {
            return Some(format!(
                "request {} is not newer than the last one",
                req.seq
            ));
        }
        None
    }

    fn decide(
        &mut self,
        controller: &mut Controller,
        state: &JointState,
        trajectory: Option<&Trajectory>,
        active: &Active,
        req: &TuningRequest,
    ) -> Decision {
        let before = controller.law();
        let condition = LoopCondition {
            enabled: state.status_bits().has(StatusBits::ENABLED),
            holding: state.is_holding() || state.status_bits().has(StatusBits::FAULT),
        };
        let checked = match req.kind() {
            Some(TuningKind::Set) => {
                parse_pairs(req.text()).and_then(|pairs| controller.check_set(&pairs))
            }
            Some(TuningKind::Switch) => match req.text().trim().parse::<ControlLaw>() {
                Ok(law) => controller.check_switch(law, condition, trajectory),
                Err(e) => Err(TuningError::Malformed(e.to_string())),
            },
            None => Err(TuningError::Malformed(format!("request kind {}", req.kind))),
        };
        let (outcome, text) = match checked {
            Ok(change) => {
                let text = change
                    .changes()
                    .iter()
                    .map(|c| c.to_string())
                    .collect::<Vec<_>>()
                    .join("\n");
                controller.apply(change, trajectory);
                (TuningOutcome::Applied, text)
            }
            Err(e) => (TuningOutcome::Refused, e.to_string()),
        };
        let t = state.time_s();
        match outcome {
            TuningOutcome::Applied => {
                tracing::info!(t_s = t, "tuning applied: {}", text.replace('\n', "; "))
            }
            _ => tracing::warn!(t_s = t, "tuning refused: {text}"),
        }
        reply(
            active,
            TuningResponse::new(req.seq, state.stamp_ns, outcome, &text),
        );
        let mut ev = ParameterEvent::empty();
        ev.seq = self.event_seq;
        ev.stamp_ns = state.stamp_ns;
        ev.state_seq = state.seq;
        ev.request_seq = req.seq;
        ev.kind = req.kind;
        ev.outcome = outcome as u32;
        ev.law_before = before as u32;
        ev.law_after = controller.law() as u32;
        ev.request = req.text;
        ev.result = arm_interfaces::text::to_fixed(&text);
        ev.publish_mono_ns = monotonic_ns();
        if self.events.send_copy(ev).is_ok() {
            self.event_seq += 1;
        }
        Decision {
            outcome,
            law: controller.law(),
        }
    }
}

/// Sends `answer` to the supervisor; a failure is logged (its `arm set` sees no answer).
fn reply(active: &Active, answer: TuningResponse) {
    if let Err(e) = active.send_copy(answer) {
        tracing::warn!(request = answer.request_seq, "tuning answer lost: {e:?}");
    }
}

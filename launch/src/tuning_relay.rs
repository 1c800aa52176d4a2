//! The supervisor's side of live tuning: it serves [`services::TUNING`] for `arm set` and
//! `arm switch`, signs each request with the launch's key and forwards it to the controller
//! ([`services::CONTROLLER_TUNING`]), then hands the controller's answer back.
//!
//! Why through the supervisor: the controller obeys only requests tagged with the launch's
//! key, and the key is only in the supervisor and the processes it started (their stdin); a
//! standalone `arm set` cannot have it without the key being on a command line, in an
//! environment or in a file. The supervisor numbers what it forwards (the controller refuses a
//! replayed number). Anyone who may run `arm set` as the launching user may tune: it is that
//! user's launch, as Ctrl-C on it is theirs. One request is in flight at a time; the others
//! wait in the service's buffer. Never blocks: [`TuningRelay::poll`] runs in the supervisor's
//! loop.

use crate::CliError;
use arm_interfaces::{services, LaunchKey, TuningOutcome, TuningRequest, TuningResponse};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{ipc, Node};

type Active = ActiveRequest<ipc::Service, TuningRequest, (), TuningResponse, ()>;
type Pending = PendingResponse<ipc::Service, TuningRequest, (), TuningResponse, ()>;

/// The relay: the supervisor's server, its client of the controller, the request in flight.
pub struct TuningRelay {
    server: Server<ipc::Service, TuningRequest, (), TuningResponse, ()>,
    client: Option<Client<ipc::Service, TuningRequest, (), TuningResponse, ()>>,
    key: LaunchKey,
    seq: u64,
    inflight: Option<(Active, Pending)>,
}

impl TuningRelay {
    /// Creates the supervisor's tuning service on `node` (one server: a second launch in the
    /// domain cannot take it).
    pub fn open(node: &Node<ipc::Service>, key: LaunchKey) -> Result<Self, CliError> {
        let server = services::tuning(node)
            .map_err(|e| CliError::ipc("tuning service", e))?
            .server_builder()
            .create()
            .map_err(|e| CliError::ipc("tuning server", e))?;
        Ok(TuningRelay {
            server,
            client: None,
            key,
            seq: 0,
            inflight: None,
        })
    }

    /// Forwards a waiting request, or hands back the controller's answer to the one in flight.
    pub fn poll(&mut self, node: &Node<ipc::Service>) {
        if let Some((active, pending)) = &self.inflight {
            // Connected first: an answer sent just before the controller let go is received.
            let connected = pending.is_connected();
            match pending.receive() {
                Ok(Some(answer)) => {
                    let mut a = *answer.payload();
                    a.request_seq = active.payload().seq;
                    reply(active, a);
                    self.inflight = None;
                }
                Ok(None) if connected => {}
                _ => {
                    reply(
                        active,
                        TuningResponse::new(
                            active.payload().seq,
                            0,
                            TuningOutcome::Unreachable,
                            "the controller went away before it answered",
                        ),
                    );
                    self.inflight = None;
                }
            }
            return;
        }
        let Ok(Some(active)) = self.server.receive() else {
            return;
        };
        let mut req = *active.payload();
        if self.client.is_none()
            && services::request_response_exists(node, services::CONTROLLER_TUNING)
        {
            self.client = services::controller_tuning(node)
                .ok()
                .and_then(|s| s.client_builder().create().ok());
        }
        let Some(client) = &self.client else {
            reply(
                &active,
                TuningResponse::new(
                    req.seq,
                    0,
                    TuningOutcome::Unreachable,
                    "no controller serves live tuning in this launch",
                ),
            );
            return;
        };
        self.seq += 1;
        req.seq = self.seq;
        req.mac = 0;
        self.key.sign_tuning(&mut req);
        match client.send_copy(req) {
            // the service exists from the controller's first call, its server a moment later
            Ok(pending) if pending.number_of_server_connections() == 0 => reply(
                &active,
                TuningResponse::new(
                    req.seq,
                    0,
                    TuningOutcome::Unreachable,
                    "the controller does not serve live tuning yet: try again",
                ),
            ),
            Ok(pending) => self.inflight = Some((active, pending)),
            Err(e) => {
                reply(
                    &active,
                    TuningResponse::new(
                        req.seq,
                        0,
                        TuningOutcome::Unreachable,
                        &format!("cannot reach the controller: {e:?}"),
                    ),
                );
            }
        }
    }
}

/// Sends `answer` to the asking `arm set`; a failure is said (that `arm set` sees no answer).
fn reply(active: &Active, answer: TuningResponse) {
    if let Err(e) = active.send_copy(answer) {
        eprintln!(
            "arm: warning: the answer to tuning request {} was lost: {e:?}",
            answer.request_seq
        );
    }
}

//! `arm set KEY=VALUE …`: change `[controller]` keys of the running controller (the same keys
//! as `--set`; [`arm_controller::controller::tuning::LIVE_KEYS`] lists the ones that may change
//! while it runs), all or none, and print what was applied (`key: old -> new`) or why not.
//!
//! The request goes to the running `arm launch` of the domain ([`services::TUNING`]), which
//! signs it with the launch's key and forwards it to the controller
//! ([`crate::tuning_relay`]); the controller decides it at a cycle boundary (`--at T`: the
//! first whose state is stamped at or after T s of plant time) and answers. Exit 0 when
//! applied, 1 when refused (nothing changed), 3 when no controller answered, 5 when no launch
//! runs in the domain.

use crate::CliError;
use arm_interfaces::{services, Domain, TuningKind, TuningOutcome, TuningRequest, TuningResponse};
use iceoryx2::prelude::{ipc, MessagingPattern, ServiceName};
use iceoryx2::service::Service;
use std::time::{Duration, Instant};

/// Where and when a request goes (shared by `arm set` and `arm switch`).
#[derive(Debug, Clone, clap::Args)]
pub struct TuneTarget {
    /// iceoryx2 domain of the running launch.
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Apply at the first cycle whose state is stamped at or after this plant time, s
    /// (default: the next cycle).
    #[arg(long, value_name = "SECONDS")]
    pub at: Option<f64>,
    /// Wait up to this long for a launch to serve the domain, s (default 0: it must run).
    #[arg(long, default_value_t = 0.0)]
    pub wait_s: f64,
    /// Give up waiting for the answer after this long, s.
    #[arg(long, default_value_t = 60.0)]
    pub timeout_s: f64,
}

/// Arguments of `arm set`.
#[derive(Debug, Clone, clap::Args)]
pub struct SetArgs {
    /// `key=value` pairs of `[controller]` (dotted keys, TOML values), e.g. `lambda=30`
    /// `robust.phi=0.1` `kv=[120,200,80,10,10,5]`.
    #[arg(required = true, value_name = "KEY=VALUE")]
    pub pairs: Vec<String>,
    /// Where and when.
    #[command(flatten)]
    pub target: TuneTarget,
}

/// Checks a seconds argument: finite, ≥ 0, at most a day (`what` names the flag).
fn seconds(what: &str, v: f64) -> Result<f64, CliError> {
    if !v.is_finite() || !(0.0..=86_400.0).contains(&v) {
        return Err(CliError::BadInput(format!(
            "{what} {v}: expected a number of seconds in 0..=86400"
        )));
    }
    Ok(v)
}

/// Sends one request of `kind` with `text` through the domain's launch and waits for the
/// answer; prints it; maps a refusal and a missing peer to their exit codes.
pub fn request(kind: TuningKind, text: &str, target: &TuneTarget) -> Result<(), CliError> {
    let wait = seconds("--wait-s", target.wait_s)?;
    let timeout = seconds("--timeout-s", target.timeout_s)?;
    let at_ns = match target.at {
        Some(t) => (seconds("--at", t)? * 1e9).round() as u64,
        None => TuningRequest::NOW,
    };
    let req = TuningRequest::new(kind, text, at_ns).ok_or_else(|| {
        CliError::BadInput(format!(
            "the request is {} bytes: at most {} fit",
            text.len(),
            arm_interfaces::tuning::REQUEST_TEXT
        ))
    })?;
    let domain = Domain::new(&target.domain).map_err(|e| CliError::BadInput(e.to_string()))?;
    // No node before a launch serves: a node would make `arm launch` see a live peer.
    let name = ServiceName::new(services::TUNING).map_err(|e| CliError::Ipc(format!("{e:?}")))?;
    let until = Instant::now() + Duration::from_secs_f64(wait);
    loop {
        let up =
            ipc::Service::does_exist(&name, domain.config(), MessagingPattern::RequestResponse)
                .unwrap_or(false);
        if up {
            break;
        }
        if Instant::now() >= until {
            return Err(CliError::Ipc(format!(
                "no `arm launch` runs in domain '{}' (nothing serves {}): start one, or pass its --domain",
                domain.name(),
                services::TUNING
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let node = domain
        .node("arm-tune")
        .map_err(|e| CliError::ipc("node 'arm-tune'", e))?;
    let client = services::tuning(&node)
        .map_err(|e| CliError::ipc("tuning service", e))?
        .client_builder()
        .create()
        .map_err(|e| CliError::ipc("tuning client", e))?;
    let pending = client
        .send_copy(req)
        .map_err(|e| CliError::ipc("tuning request", e))?;
    let until = Instant::now() + Duration::from_secs_f64(timeout);
    let answer: TuningResponse = loop {
        // Connected is read before receiving: an answer sent just before the other side let
        // go of the request is still received.
        let connected = pending.is_connected();
        match pending.receive() {
            Ok(Some(a)) => break *a.payload(),
            Ok(None) if connected && Instant::now() < until => {
                std::thread::sleep(Duration::from_millis(5));
            }
            Ok(None) if Instant::now() >= until => {
                return Err(CliError::PeerLost(format!(
                    "no answer within {timeout} s (the change may still be applied at its time: see the run's log)"
                )))
            }
            Ok(None) => {
                return Err(CliError::PeerLost(
                    "the launch went away before the controller answered".into(),
                ))
            }
            Err(e) => {
                return Err(CliError::PeerLost(format!(
                    "the answer could not be received: {e:?}"
                )))
            }
        }
    };
    let t = answer.stamp_ns as f64 * 1e-9;
    match answer.outcome() {
        Some(TuningOutcome::Applied) => {
            println!("applied at t = {t:.3} s:");
            for line in answer.text().lines() {
                println!("  {line}");
            }
            Ok(())
        }
        Some(TuningOutcome::Refused) => Err(CliError::Failed(format!(
            "refused at t = {t:.3} s, nothing changed: {}",
            answer.text()
        ))),
        _ => Err(CliError::PeerLost(answer.text().to_string())),
    }
}

/// Runs `arm set`.
pub fn run(args: SetArgs) -> Result<(), CliError> {
    for p in &args.pairs {
        if !p.contains('=') || p.contains('\n') {
            return Err(CliError::BadInput(format!("'{p}': expected KEY=VALUE")));
        }
    }
    request(TuningKind::Set, &args.pairs.join("\n"), &args.target)
}

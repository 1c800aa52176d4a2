//! Live tuning: [`TuningRequest`] (set `[controller]` keys, or switch the law, while the system
//! runs), its [`TuningResponse`], and the [`ParameterEvent`] the controller publishes for every
//! request it decided (applied or refused), which the recorder writes into the run's MCAP.
//!
//! The path, and why it has two hops:
//!
//! ```text
//!   arm set / arm switch ──(rbf-arm/tuning, request-response)──▶ supervisor (arm launch)
//!        ▲                                                           │ signs with the launch key
//!        └───────────── the controller's answer, relayed ◀───────────┤
//!                                                                    ▼
//!                               (rbf-arm/controller_tuning, request-response)  controller
//!                                                                    │ checks the tag, decides at
//!                                                                    │ a cycle boundary, answers
//!                                                                    ▼
//!                                         (rbf-arm/parameter_event, pub-sub) recorder, viewer
//! ```
//!
//! The controller obeys only requests tagged with the launch's key ([`crate::LaunchKey`]), and
//! that key lives only in the supervisor and the processes it started (on their stdin). A
//! standalone `arm set` cannot know it, so it asks the supervisor, which forwards and signs.
//! Texts are fixed-size, NUL-padded UTF-8 ([`crate::text`]); `key=value` pairs are one per
//! line.

use crate::text::{from_fixed, to_fixed};
use iceoryx2::prelude::ZeroCopySend;

/// Capacity of a request's text (the `key=value` lines, or the law's name), bytes.
pub const REQUEST_TEXT: usize = 512;
/// Capacity of an answer's or event's result text, bytes.
pub const RESULT_TEXT: usize = 1024;

/// What a [`TuningRequest`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TuningKind {
    /// Set one or more `[controller]` keys (`key=value` lines), all or none.
    Set = 1,
    /// Switch to the law named in the text, bumplessly.
    Switch = 2,
}

impl TuningKind {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(TuningKind::Set),
            2 => Some(TuningKind::Switch),
            _ => None,
        }
    }

    /// `set` or `switch`.
    pub fn name(self) -> &'static str {
        match self {
            TuningKind::Set => "set",
            TuningKind::Switch => "switch",
        }
    }
}

/// One live-tuning request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::TuningRequest/v1")]
#[repr(C)]
pub struct TuningRequest {
    /// Request number, set by the supervisor (+1 per forwarded request); the controller
    /// refuses one not above the last it decided (a replay).
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when sent, ns.
    pub publish_mono_ns: u64,
    /// Apply at the first cycle whose state is stamped at or after this plant time, ns
    /// ([`TuningRequest::NOW`]: the next cycle boundary).
    pub at_stamp_ns: u64,
    /// Tag of every other field under the launch's key; 0 from `arm set` (the supervisor
    /// signs what it forwards).
    pub mac: u64,
    /// [`TuningKind`] as `u32`.
    pub kind: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// `key=value` lines (set) or the law's name (switch), NUL-padded.
    pub text: [u8; REQUEST_TEXT],
}

impl TuningRequest {
    /// `at_stamp_ns` of a request applied at the next cycle boundary.
    pub const NOW: u64 = 0;

    /// A request for `kind` with `text`, stamped now; `None` if `text` does not fit.
    pub fn new(kind: TuningKind, text: &str, at_stamp_ns: u64) -> Option<Self> {
        if text.len() > REQUEST_TEXT {
            return None;
        }
        Some(TuningRequest {
            seq: 0,
            publish_mono_ns: crate::clock::monotonic_ns(),
            at_stamp_ns,
            mac: 0,
            kind: kind as u32,
            reserved: 0,
            text: to_fixed(text),
        })
    }

    /// The kind, if known.
    pub fn kind(&self) -> Option<TuningKind> {
        TuningKind::from_u32(self.kind)
    }

    /// The request's text.
    pub fn text(&self) -> &str {
        from_fixed(&self.text)
    }
}

/// How a request was decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TuningOutcome {
    /// Applied at a cycle boundary; the text lists `key: old -> new`.
    Applied = 1,
    /// Refused, nothing changed; the text says why.
    Refused = 2,
    /// Not decided by the controller: the supervisor could not reach it (text says why).
    Unreachable = 3,
}

impl TuningOutcome {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(TuningOutcome::Applied),
            2 => Some(TuningOutcome::Refused),
            3 => Some(TuningOutcome::Unreachable),
            _ => None,
        }
    }

    /// `applied`, `refused` or `unreachable`.
    pub fn name(self) -> &'static str {
        match self {
            TuningOutcome::Applied => "applied",
            TuningOutcome::Refused => "refused",
            TuningOutcome::Unreachable => "unreachable",
        }
    }
}

/// The answer to one [`TuningRequest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::TuningResponse/v1")]
#[repr(C)]
pub struct TuningResponse {
    /// `seq` of the request answered.
    pub request_seq: u64,
    /// Plant time of the cycle at which it was decided, ns.
    pub stamp_ns: u64,
    /// [`TuningOutcome`] as `u32`.
    pub outcome: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// What was applied (`key: old -> new` per line) or why not.
    pub text: [u8; RESULT_TEXT],
}

impl TuningResponse {
    /// An answer.
    pub fn new(request_seq: u64, stamp_ns: u64, outcome: TuningOutcome, text: &str) -> Self {
        TuningResponse {
            request_seq,
            stamp_ns,
            outcome: outcome as u32,
            reserved: 0,
            text: to_fixed(text),
        }
    }

    /// The outcome, if known.
    pub fn outcome(&self) -> Option<TuningOutcome> {
        TuningOutcome::from_u32(self.outcome)
    }

    /// The answer's text.
    pub fn text(&self) -> &str {
        from_fixed(&self.text)
    }
}

/// A decided tuning request, as the controller publishes it for the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::ParameterEvent/v1")]
#[repr(C)]
pub struct ParameterEvent {
    /// Event number, +1 per event of this controller.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when published, ns (the recording's log time).
    pub publish_mono_ns: u64,
    /// Plant time of the state at whose cycle boundary it was decided, ns.
    pub stamp_ns: u64,
    /// `seq` of the state at that boundary; the change acts from the next command on.
    pub state_seq: u64,
    /// `seq` of the request.
    pub request_seq: u64,
    /// [`TuningKind`] as `u32`.
    pub kind: u32,
    /// [`TuningOutcome`] as `u32`.
    pub outcome: u32,
    /// The law before, as [`crate::ControlLaw`] `u32`.
    pub law_before: u32,
    /// The law after (the same as before unless a switch was applied).
    pub law_after: u32,
    /// The request's text.
    pub request: [u8; REQUEST_TEXT],
    /// What was applied or why not (as in the [`TuningResponse`]).
    pub result: [u8; RESULT_TEXT],
}

impl ParameterEvent {
    /// An empty event (the value decoding starts from).
    pub fn empty() -> Self {
        ParameterEvent {
            seq: 0,
            publish_mono_ns: 0,
            stamp_ns: 0,
            state_seq: 0,
            request_seq: 0,
            kind: 0,
            outcome: 0,
            law_before: 0,
            law_after: 0,
            request: [0; REQUEST_TEXT],
            result: [0; RESULT_TEXT],
        }
    }

    /// The request's text.
    pub fn request_text(&self) -> &str {
        from_fixed(&self.request)
    }

    /// The result's text.
    pub fn result_text(&self) -> &str {
        from_fixed(&self.result)
    }

    /// Plant time of the decision, s.
    pub fn time_s(&self) -> f64 {
        self.stamp_ns as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texts_round_trip_and_a_request_too_long_is_not_made() {
        let r = TuningRequest::new(TuningKind::Set, "lambda=30\nrobust.phi=0.1", 5).unwrap();
        assert_eq!(r.text(), "lambda=30\nrobust.phi=0.1");
        assert_eq!(r.kind(), Some(TuningKind::Set));
        assert!(TuningRequest::new(TuningKind::Set, &"x".repeat(REQUEST_TEXT + 1), 0).is_none());
        let a = TuningResponse::new(3, 7, TuningOutcome::Refused, "unknown key 'x'");
        assert_eq!(a.outcome(), Some(TuningOutcome::Refused));
        assert_eq!(a.text(), "unknown key 'x'");
        assert_eq!(TuningOutcome::from_u32(9), None);
        assert_eq!(TuningKind::from_u32(0), None);
    }

    #[test]
    fn the_wire_layouts_are_pinned() {
        assert_eq!(std::mem::size_of::<TuningRequest>(), 4 * 8 + 4 + 4 + 512);
        assert_eq!(std::mem::size_of::<TuningResponse>(), 8 + 8 + 4 + 4 + 1024);
        assert_eq!(
            std::mem::size_of::<ParameterEvent>(),
            5 * 8 + 4 * 4 + 512 + 1024
        );
        assert_eq!(std::mem::align_of::<ParameterEvent>(), 8);
    }
}

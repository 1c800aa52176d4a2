//! Lockstep flow control: a lockstep loop runs no faster than its slowest lossless reader of
//! the joint state, so that none misses a state however fast the loop could go.
//!
//! The readers waited for:
//! - the **recorder**, by its progress reports ([`RecorderProgress`]: the newest state written);
//! - the **planner**, by its status reports ([`PlannerStatus`]: the plant time of the newest
//!   state it observed, every `status_hz` of plant time). Its verdict rests on every state;
//!   one that fell a whole subscriber buffer behind would judge, and report, on fewer.
//!
//! A reader is waited for once it has reported, while it is more than half its subscriber
//! buffer behind ([`SLACK_STATES`]). One that makes no progress for [`GIVE_UP_NS`] is no longer
//! waited for (the supervisor handles a dead process); the planner not after its verdict.
//! Looked at every [`CHECK_EVERY_STATES`] states, so that the loop pays the receives once in a
//! while rather than on every step.

use super::ports::{port, PortError};
use arm_interfaces::{services, PlannerStatus, RecorderProgress};
use arm_runtime::StopFlag;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::Duration;

/// How far a reader may fall behind before the loop waits for it, states (half the lossless
/// subscriber buffer).
pub const SLACK_STATES: u64 = (services::LOSSLESS_BUFFER / 2) as u64;

/// Progress-free time after which a reader is no longer waited for, ns.
pub const GIVE_UP_NS: u64 = 1_000_000_000;

/// States between two looks at the readers' reports.
pub const CHECK_EVERY_STATES: u64 = 64;

/// The readers a lockstep loop waits for; see the module doc.
pub(crate) struct Flow {
    recorder: Option<Subscriber<ipc::Service, RecorderProgress, ()>>,
    planner: Option<Subscriber<ipc::Service, PlannerStatus, ()>>,
    /// `seq` of the newest state the recorder wrote, once it reported.
    recorded_seq: Option<u64>,
    /// Plant time of the newest state the planner observed, ns, once it reported and until
    /// its verdict.
    observed_ns: Option<u64>,
}

impl Flow {
    /// The subscribers of the readers' reports (none unless `lockstep`).
    pub fn open(node: &Node<ipc::Service>, lockstep: bool) -> Result<Self, PortError> {
        let mut flow = Flow {
            recorder: None,
            planner: None,
            recorded_seq: None,
            observed_ns: None,
        };
        if !lockstep {
            return Ok(flow);
        }
        flow.recorder = Some(
            services::recorder_progress(node)
                .map_err(port("recorder progress"))?
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .map_err(port("recorder progress subscriber"))?,
        );
        flow.planner = Some(
            services::planner_status(node)
                .map_err(port("planner status"))?
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .map_err(port("planner status subscriber"))?,
        );
        Ok(flow)
    }

    /// Takes the newest reports; true if a reader moved on.
    fn refresh(&mut self) -> bool {
        let mut moved = false;
        if let Some(sub) = &self.recorder {
            while let Ok(Some(p)) = sub.receive() {
                moved |= self.recorded_seq != Some(p.state_seq);
                self.recorded_seq = Some(p.state_seq);
            }
        }
        if let Some(sub) = &self.planner {
            let mut finished = false;
            while let Ok(Some(s)) = sub.receive() {
                finished = s.phase().is_some_and(|p| p.is_final());
                moved |= self.observed_ns != Some(s.stamp_ns);
                self.observed_ns = Some(s.stamp_ns);
            }
            if finished {
                // The verdict is out: the planner reads no more states.
                self.planner = None;
                self.observed_ns = None;
            }
        }
        moved
    }

    fn recorder_behind(&self, seq: u64) -> bool {
        self.recorded_seq
            .is_some_and(|r| seq.saturating_sub(r) > SLACK_STATES)
    }

    fn planner_behind(&self, stamp_ns: u64, period_ns: u64) -> bool {
        self.observed_ns
            .is_some_and(|o| stamp_ns.saturating_sub(o) > SLACK_STATES * period_ns)
    }

    /// After the loop published the state `seq` at plant time `stamp_ns` (period `period_ns`),
    /// before the next: waits while a reader is more than [`SLACK_STATES`] behind.
    pub fn wait(&mut self, seq: u64, stamp_ns: u64, period_ns: u64, stop: &StopFlag) {
        if seq % CHECK_EVERY_STATES != 0 {
            return;
        }
        self.refresh();
        let mut since = arm_interfaces::clock::monotonic_ns();
        loop {
            let recorder = self.recorder_behind(seq);
            let planner = self.planner_behind(stamp_ns, period_ns);
            if !(recorder || planner) || stop.is_set() {
                return;
            }
            let now = arm_interfaces::clock::monotonic_ns();
            if now - since > GIVE_UP_NS {
                let who = if recorder { "recorder" } else { "planner" };
                tracing::warn!(
                    "the {who} stopped reporting its progress: no longer waiting for it"
                );
                if recorder {
                    self.recorder = None;
                    self.recorded_seq = None;
                } else {
                    self.planner = None;
                    self.observed_ns = None;
                }
                since = now;
                continue;
            }
            std::thread::sleep(Duration::from_micros(200));
            if self.refresh() {
                since = arm_interfaces::clock::monotonic_ns();
            }
        }
    }
}

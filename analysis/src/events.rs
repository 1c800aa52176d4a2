//! Live-tuning events of a run (`arm set`, `arm switch`): what the controller decided and
//! when, from the recording's `rbf-arm/parameter_event` topic, for the report and the summary.

use crate::mcap_read::Run;
use arm_interfaces::{ControlLaw, TuningKind, TuningOutcome};
use serde::{Deserialize, Serialize};

/// One decided live-tuning request.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TuningEvent {
    /// Plant time of the cycle boundary it was decided at, from the trajectory's start, s
    /// (negative: before the trajectory started).
    pub t_s: f64,
    /// `set` or `switch`.
    pub kind: String,
    /// `applied` or `refused`.
    pub outcome: String,
    /// The law after it.
    pub law: String,
    /// The request (`key=value` per line, or the law).
    pub request: String,
    /// What was applied (`key: old -> new` per line) or why not.
    pub result: String,
}

impl TuningEvent {
    /// True if it changed something.
    pub fn applied(&self) -> bool {
        self.outcome == TuningOutcome::Applied.name()
    }

    /// One line: `5.750 s  switch applied: law: pd -> rbf`.
    pub fn line(&self) -> String {
        format!(
            "{:.3} s  {} {}: {}",
            self.t_s,
            self.kind,
            self.outcome,
            self.result.replace('\n', "; ")
        )
    }
}

/// The run's tuning events in recorded order, times from `start_ns` (plant time, ns).
pub fn tuning_events(run: &Run, start_ns: u64) -> Vec<TuningEvent> {
    run.parameter_events
        .iter()
        .map(|e| {
            let m = &e.msg;
            TuningEvent {
                t_s: (m.stamp_ns as f64 - start_ns as f64) * 1e-9,
                kind: TuningKind::from_u32(m.kind)
                    .map(|k| k.name())
                    .unwrap_or("unknown")
                    .into(),
                outcome: TuningOutcome::from_u32(m.outcome)
                    .map(|o| o.name())
                    .unwrap_or("unknown")
                    .into(),
                law: ControlLaw::from_u32(m.law_after)
                    .map(|l| l.name().to_string())
                    .unwrap_or_else(|| format!("unknown-{}", m.law_after)),
                request: m.request_text().into(),
                result: m.result_text().into(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_read::Stamped;
    use arm_interfaces::text::to_fixed;
    use arm_interfaces::ParameterEvent;

    #[test]
    fn events_come_with_their_time_from_the_trajectory_start_and_one_line_each() {
        let mut run = Run::default();
        let mut e = ParameterEvent::empty();
        e.stamp_ns = 5_750_000_000;
        e.kind = TuningKind::Switch as u32;
        e.outcome = TuningOutcome::Applied as u32;
        e.law_before = ControlLaw::Pd as u32;
        e.law_after = ControlLaw::Rbf as u32;
        e.request = to_fixed("rbf");
        e.result = to_fixed("law: pd -> rbf");
        run.parameter_events.push(Stamped {
            log_time_ns: 1,
            msg: e,
        });
        let ev = tuning_events(&run, 250_000_000);
        assert_eq!(ev.len(), 1);
        assert!((ev[0].t_s - 5.5).abs() < 1e-12);
        assert!(ev[0].applied());
        assert_eq!(ev[0].law, "rbf");
        assert_eq!(ev[0].line(), "5.500 s  switch applied: law: pd -> rbf");
        let m = crate::metrics::Metrics {
            tuning_events: ev,
            ..Default::default()
        };
        let text = crate::report::format_metrics(&m);
        assert!(
            text.contains("live changes             5.500 s  switch applied: law: pd -> rbf"),
            "{text}"
        );
    }
}

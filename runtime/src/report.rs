//! [`DiagnosticsReporter`]: publishes a process's [`Diagnostics`] once a second.

use crate::stats::Summary;
use arm_interfaces::{clock::monotonic_ns, services, Diagnostics};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

/// Holds the diagnostics publisher and the report being filled; call [`Self::due`] each cycle
/// and [`Self::publish`] when it says so.
pub struct DiagnosticsReporter<S: iceoryx2::service::Service> {
    publisher: Publisher<S, Diagnostics, ()>,
    /// The report; fill its fields before publishing.
    pub report: Diagnostics,
    period_ns: u64,
    next_ns: u64,
}

impl<S: iceoryx2::service::Service> DiagnosticsReporter<S> {
    /// Opens the diagnostics channel on `node`; reports every `period_ns` (normally 1 s).
    pub fn new(
        node: &Node<S>,
        report: Diagnostics,
        period_ns: u64,
    ) -> Result<Self, services::ServiceOpenError> {
        let svc = services::diagnostics(node)?;
        let publisher =
            svc.publisher_builder()
                .create()
                .map_err(|e| services::ServiceOpenError {
                    service: services::DIAGNOSTICS,
                    reason: format!("{e:?}"),
                })?;
        Ok(DiagnosticsReporter {
            publisher,
            report,
            period_ns,
            next_ns: monotonic_ns() + period_ns,
        })
    }

    /// True once a report period has passed since the last publish.
    #[inline]
    pub fn due(&self) -> bool {
        monotonic_ns() >= self.next_ns
    }

    /// Fills the report's timing from this window's statistics: the cycle period (clock
    /// masters only), the execution time and the loop latency, all in s.
    pub fn set_timing(&mut self, period: Option<&Summary>, exec: &Summary, latency: &Summary) {
        let r = &mut self.report;
        if let Some(p) = period {
            r.period_mean_s = p.mean;
            r.period_p99_s = p.p99;
            r.period_max_s = p.max;
        }
        r.exec_mean_s = exec.mean;
        r.exec_p99_s = exec.p99;
        r.exec_max_s = exec.max;
        r.latency_p50_s = latency.p50;
        r.latency_p99_s = latency.p99;
        r.latency_max_s = latency.max;
    }

    /// Stamps and publishes the report (errors are ignored: diagnostics never stop the loop).
    pub fn publish(&mut self) {
        let now = monotonic_ns();
        self.report.seq += 1;
        self.report.publish_mono_ns = now;
        let _ = self.publisher.send_copy(self.report);
        self.next_ns = now + self.period_ns;
    }
}

//! [`DiagnosticsReporter`]: publishes a process's [`Diagnostics`] once a second.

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

    /// Stamps and publishes the report (errors are ignored: diagnostics never stop the loop).
    pub fn publish(&mut self) {
        let now = monotonic_ns();
        self.report.seq += 1;
        self.report.publish_mono_ns = now;
        let _ = self.publisher.send_copy(self.report);
        self.next_ns = now + self.period_ns;
    }
}

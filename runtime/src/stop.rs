//! [`StopFlag`]: SIGINT and SIGTERM as a flag checked every cycle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set when the process received SIGINT or SIGTERM (or was asked to stop in-process).
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A flag that only [`StopFlag::request`] sets (tests, in-process composition).
    pub fn new() -> Self {
        Self::default()
    }

    /// Installs the process's SIGINT/SIGTERM handler and returns its flag. Call once per process.
    pub fn install() -> Result<Self, ctrlc::Error> {
        let flag = StopFlag::new();
        let f = flag.clone();
        ctrlc::set_handler(move || f.request())?;
        Ok(flag)
    }

    /// Asks the loop to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst)
    }

    /// True once a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

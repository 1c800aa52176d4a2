//! [`RecorderProgress`]: how far the recorder has written, so a lockstep plant never outruns it.
//!
//! In lockstep the loop runs as fast as the IPC allows, which can be faster than the recorder
//! writes. The recorder's subscribers have a large but finite buffer; with safe overflow the
//! oldest samples would be overwritten and lost. So the recorder publishes the `seq` of the last
//! joint state it wrote, and a lockstep plant waits while it is more than half a buffer ahead.
//! In realtime nothing waits: the loop never blocks on a reader.

use iceoryx2::prelude::ZeroCopySend;

/// The recorder's progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rbf_arm::RecorderProgress/v1")]
#[repr(C)]
pub struct RecorderProgress {
    /// Report number, +1 per report.
    pub seq: u64,
    /// `seq` of the newest [`crate::JointState`] written to the recording.
    pub state_seq: u64,
    /// `CLOCK_MONOTONIC` when sent, ns.
    pub publish_mono_ns: u64,
}

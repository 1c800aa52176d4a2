//! The `arm-recorder` process: one subscriber per channel, one MCAP file per run.
//!
//! Stages: [`Args`] (command line) → [`run`]: the node and every subscriber are created first
//! (so that once the file exists — the supervisor's readiness signal — nothing published
//! afterwards is missed), then the file; then the loop until SIGINT/SIGTERM:
//! 1. drain every subscriber (at most [`DRAIN_BATCH`] samples each per pass), writing each
//!    message into the current chunk and counting sequence gaps;
//! 2. once `flush_ms` (≤ 100 ms) have passed since the last flush, close the chunk, write it and
//!    flush the file to the OS, so a `kill -9` of any process keeps everything up to it;
//!    once `sync_ms` (1 s by default) have passed since the last sync, also `fdatasync` it, so
//!    a power loss keeps everything up to then;
//! 3. wait [`POLL`] when nothing arrived (no per-sample wake-ups: the recorder stays off the
//!    control loop's CPU budget).
//!
//! On stop it drains until every subscriber is empty (at most [`FINAL_DRAIN_PASSES`] more
//! passes), so the last states of a lockstep run are in the file, then writes its counts as an
//! MCAP metadata record (`rbf-arm.recorder`), finishes the file (summary, footer, fsync) and
//! returns. A write error returns at once with [`RecorderError::Write`]; the control loop never
//! notices, because every channel has safe overflow.

use crate::loss::SeqTracker;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, Diagnostics, Domain, JointCommand, JointState, OperatorRequest, ParameterEvent,
    PlannerStatus, ProcessRole, RecorderProgress, Trajectory,
};
use arm_recording::{Recordable, RunWriteError, RunWriter};
use arm_runtime::{exit, DiagnosticsReporter, StopFlag};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Debug;
use std::path::PathBuf;
use std::time::Duration;

/// Largest flush interval allowed, ms (the crash-safety promise).
pub const MAX_FLUSH_MS: u64 = 100;
/// Largest sync interval allowed, ms.
pub const MAX_SYNC_MS: u64 = 60_000;
/// Wait between passes when nothing arrived.
pub const POLL: Duration = Duration::from_millis(2);
/// Samples taken from one subscriber per pass, so that flushes stay on time under load.
pub const DRAIN_BATCH: usize = 2048;
/// Passes of [`DRAIN_BATCH`] at most after a stop request, until the buffers are empty: more
/// than a full lossless buffer, and a bound if a publisher kept sending meanwhile.
pub const FINAL_DRAIN_PASSES: usize = 64;

/// The command line of `arm-recorder`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-recorder",
    version,
    about = "rbf-arm recorder: every channel of a domain into one MCAP file"
)]
pub struct Args {
    /// The system's domain (iceoryx2 prefix and root path).
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// The MCAP file to write (created; an existing file is refused, never truncated; its
    /// directory must exist).
    #[arg(long)]
    pub out: PathBuf,
    /// Flush a complete chunk at least this often, ms (1..=100).
    #[arg(long, default_value_t = 50)]
    pub flush_ms: u64,
    /// Sync the flushed file to disk (fdatasync) at least this often, ms (1..=60000).
    #[arg(long, default_value_t = 1000)]
    pub sync_ms: u64,
}

/// Why the recorder stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecorderError {
    /// A command-line value is invalid.
    #[error("{0}")]
    BadInput(String),
    /// iceoryx2 refused the node, a service or a subscriber.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// Receiving from a channel failed.
    #[error("cannot receive from '{service}': {reason}")]
    Receive {
        /// The service.
        service: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The file could not be created or written (unwritable path, disk full).
    #[error("{0}")]
    Write(#[from] RunWriteError),
}

impl RecorderError {
    /// The process exit code (see `arm_runtime::exit`).
    pub fn process_exit_code(&self) -> u8 {
        match self {
            RecorderError::BadInput(_) => exit::BAD_INPUT,
            RecorderError::Ipc(_) | RecorderError::Receive { .. } => exit::IPC,
            RecorderError::Write(_) => exit::FAILED,
        }
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages written, per topic.
    pub messages: BTreeMap<&'static str, u64>,
    /// Samples lost (sequence gaps), per topic.
    pub lost: BTreeMap<&'static str, u64>,
    /// Chunks flushed.
    pub chunks: u64,
}

impl std::fmt::Display for RecordSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total: u64 = self.messages.values().sum();
        let lost: u64 = self.lost.values().sum();
        write!(
            f,
            "recorded {total} messages in {} chunks to '{}' ({lost} lost)",
            self.chunks,
            self.path.display()
        )?;
        for (topic, n) in &self.messages {
            write!(f, "; {topic}: {n}")?;
            if let Some(l) = self.lost.get(topic).filter(|l| **l > 0) {
                write!(f, " ({l} lost)")?;
            }
        }
        Ok(())
    }
}

/// One recorded channel: its subscriber and its loss counter.
struct Channel<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    seq: SeqTracker,
    /// Sequence number of the newest message written.
    last_seq: Option<u64>,
}

impl<T: Recordable + Debug + Copy + ZeroCopySend + 'static> Channel<T> {
    fn open(
        factory: Result<services::PubSub<ipc::Service, T>, services::ServiceOpenError>,
        buffer: usize,
    ) -> Result<Self, RecorderError> {
        let factory = factory.map_err(|e| RecorderError::Ipc(e.to_string()))?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| RecorderError::Ipc(format!("subscriber on '{}': {e:?}", T::TOPIC)))?;
        Ok(Channel {
            subscriber,
            seq: SeqTracker::new(),
            last_seq: None,
        })
    }

    /// Writes up to `max` waiting samples; returns how many.
    fn drain(&mut self, writer: &mut RunWriter, max: usize) -> Result<usize, RecorderError> {
        let mut n = 0;
        while n < max {
            let msg: T = match self.subscriber.receive() {
                Ok(Some(sample)) => *sample.payload(),
                Ok(None) => break,
                Err(e) => {
                    return Err(RecorderError::Receive {
                        service: T::TOPIC,
                        reason: format!("{e:?}"),
                    })
                }
            };
            if let Some((sender, seq)) = msg.sequence() {
                self.seq.observe(sender, seq);
                self.last_seq = Some(seq);
            }
            writer.write(&msg, monotonic_ns())?;
            n += 1;
        }
        Ok(n)
    }
}

/// Every channel of `services::ALL`.
struct Channels {
    state: Channel<JointState>,
    command: Channel<JointCommand>,
    trajectory: Channel<Trajectory>,
    status: Channel<PlannerStatus>,
    diagnostics: Channel<Diagnostics>,
    operator: Channel<OperatorRequest>,
    parameter: Channel<ParameterEvent>,
}

impl Channels {
    fn open(node: &Node<ipc::Service>) -> Result<Self, RecorderError> {
        Ok(Channels {
            state: Channel::open(services::joint_state(node), services::LOSSLESS_BUFFER)?,
            command: Channel::open(services::joint_command(node), services::LOSSLESS_BUFFER)?,
            trajectory: Channel::open(services::trajectory(node), 4)?,
            status: Channel::open(services::planner_status(node), 256)?,
            diagnostics: Channel::open(services::diagnostics(node), 256)?,
            operator: Channel::open(services::operator(node), 16)?,
            parameter: Channel::open(services::parameter_event(node), 64)?,
        })
    }

    fn drain(&mut self, w: &mut RunWriter) -> Result<usize, RecorderError> {
        // The trajectory first: a report samples it at every state's time.
        Ok(self.trajectory.drain(w, DRAIN_BATCH)?
            + self.state.drain(w, DRAIN_BATCH)?
            + self.command.drain(w, DRAIN_BATCH)?
            + self.status.drain(w, DRAIN_BATCH)?
            + self.diagnostics.drain(w, DRAIN_BATCH)?
            + self.operator.drain(w, DRAIN_BATCH)?
            + self.parameter.drain(w, DRAIN_BATCH)?)
    }

    fn lost(&self) -> BTreeMap<&'static str, u64> {
        BTreeMap::from([
            (JointState::TOPIC, self.state.seq.lost()),
            (JointCommand::TOPIC, self.command.seq.lost()),
            (Trajectory::TOPIC, self.trajectory.seq.lost()),
            (PlannerStatus::TOPIC, self.status.seq.lost()),
            (Diagnostics::TOPIC, self.diagnostics.seq.lost()),
            (OperatorRequest::TOPIC, self.operator.seq.lost()),
            (ParameterEvent::TOPIC, self.parameter.seq.lost()),
        ])
    }
}

/// Records the domain `args.domain` into `args.out` until `stop` is set (see the module doc).
pub fn run(args: &Args, stop: &StopFlag) -> Result<RecordSummary, RecorderError> {
    if args.flush_ms == 0 || args.flush_ms > MAX_FLUSH_MS {
        return Err(RecorderError::BadInput(format!(
            "--flush-ms {}: expected 1..={MAX_FLUSH_MS}",
            args.flush_ms
        )));
    }
    if args.sync_ms == 0 || args.sync_ms > MAX_SYNC_MS {
        return Err(RecorderError::BadInput(format!(
            "--sync-ms {}: expected 1..={MAX_SYNC_MS}",
            args.sync_ms
        )));
    }
    let domain = Domain::new(&args.domain).map_err(|e| RecorderError::BadInput(e.to_string()))?;
    let node = domain
        .node("recorder")
        .map_err(|e| RecorderError::Ipc(e.to_string()))?;
    let mut channels = Channels::open(&node)?;
    // Flow control: a lockstep plant waits while it is far ahead of what is written.
    let progress = services::recorder_progress(&node)
        .map_err(|e| RecorderError::Ipc(e.to_string()))?
        .publisher_builder()
        .create()
        .map_err(|e| RecorderError::Ipc(format!("progress publisher: {e:?}")))?;
    let mut progress_seq = 0u64;
    let mut reported_state: Option<u64> = None;
    let mut writer = RunWriter::create(&args.out)?;
    let mut reporter = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Recorder, "recorder"),
        1_000_000_000,
    )
    .map_err(|e| RecorderError::Ipc(e.to_string()))?;
    tracing::info!(
        "recording domain '{}' into '{}'",
        args.domain,
        args.out.display()
    );

    let (flush_ns, sync_ns) = (args.flush_ms * 1_000_000, args.sync_ms * 1_000_000);
    let mut last_flush = monotonic_ns();
    let mut last_sync = last_flush;
    let mut unsynced = false;
    let (mut chunks, mut syncs) = (0u64, 0u64);
    loop {
        let stopping = stop.is_set();
        let started = monotonic_ns();
        let mut n = channels.drain(&mut writer)?;
        if stopping {
            // Everything published before the stop is in the subscribers' buffers: take it
            // all, not one batch, so a lockstep run ends in the file at its last state.
            let mut extra = n;
            for _ in 0..FINAL_DRAIN_PASSES {
                if extra == 0 {
                    break;
                }
                extra = channels.drain(&mut writer)?;
                n += extra;
            }
        }
        if channels.state.last_seq != reported_state {
            if let Some(state_seq) = channels.state.last_seq {
                progress_seq += 1;
                let _ = progress.send_copy(RecorderProgress {
                    seq: progress_seq,
                    state_seq,
                    publish_mono_ns: monotonic_ns(),
                });
            }
            reported_state = channels.state.last_seq;
        }
        let now = monotonic_ns();
        if now - last_flush >= flush_ns {
            if writer.unflushed() > 0 {
                writer.flush_chunk()?;
                chunks += 1;
                unsynced = true;
            }
            last_flush = now;
        }
        if unsynced && now - last_sync >= sync_ns {
            writer.sync()?;
            (syncs, unsynced, last_sync) = (syncs + 1, false, now);
        }
        if reporter.due() {
            let lost: u64 = channels.lost().values().sum();
            let total: u64 = writer.counts().values().sum();
            let r = &mut reporter.report;
            r.cycles += 1;
            r.exec_max_s = r.exec_max_s.max((monotonic_ns() - started) as f64 * 1e-9);
            r.set_counter(0, "messages", total);
            r.set_counter(1, "lost", lost);
            r.set_counter(2, "chunks", chunks);
            r.set_counter(3, "syncs", syncs);
            reporter.publish();
        }
        if stopping {
            break;
        }
        if n == 0 {
            std::thread::sleep(POLL);
        }
    }

    let lost = channels.lost();
    let mut meta = BTreeMap::new();
    meta.insert("domain".to_string(), args.domain.clone());
    for (topic, n) in writer.counts() {
        meta.insert(format!("messages:{topic}"), n.to_string());
    }
    for (topic, n) in &lost {
        meta.insert(format!("lost:{topic}"), n.to_string());
    }
    writer.write_metadata("rbf-arm.recorder", meta)?;
    let summary = RecordSummary {
        path: args.out.clone(),
        messages: writer.counts().clone(),
        lost,
        chunks: chunks + 1,
    };
    writer.finish()?;
    Ok(summary)
}

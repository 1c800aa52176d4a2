//! The `arm-viewer` process: one subscriber per channel of the domain, one Foxglove WebSocket
//! server.
//!
//! Stages: [`Settings`] (checked command line, the robot loaded) → [`run`]: the node and every
//! subscriber first, then the Foxglove channels ([`Outputs`]) and the server; once it listens,
//! the ready file; then the loop until SIGINT/SIGTERM:
//! 1. drain every subscriber (at most [`DRAIN_BATCH`] samples each per pass), as the recorder
//!    does: polling, never an event listener, so the loop's processes never wake the viewer
//!    and never wait for it;
//! 2. forward what a client can see: every trajectory, planner status, diagnostics report and
//!    operator request; the joint states the [`Decimator`] admits, with the commands that
//!    answer them and the desired sample and tracking error derived from each
//!    ([`crate::derived`]); at `scene_hz`, the arm's frames and drawing ([`crate::scene`]);
//! 3. wait [`POLL`] when nothing arrived.
//!
//! Every recorded topic is sent with the recording's topic name, `ros2msg` schema and the very
//! CDR bytes the recorder writes (`arm_recording::Recordable::encode`), with the same log time
//! (the publish stamp, `CLOCK_MONOTONIC`), so one Foxglove layout serves a live and a recorded
//! run. With no client connected nothing is encoded.
//!
//! The viewer never touches the control loop: every channel has safe overflow, so a slow,
//! stopped or dead viewer only loses its own samples (counted as `lost`), and a slow client only
//! loses its own messages (the server's per-client queue drops the oldest).

use crate::config::Settings;
use crate::derived::{self, DesiredSample, TrackingError};
use crate::forward::{Decimator, Forwarded};
use crate::scene::ArmScene;
use arm_interfaces::clock::monotonic_ns;
use arm_interfaces::{
    services, Diagnostics, Domain, JointCommand, JointState, OperatorRequest, PlannerStatus,
    ProcessRole, Trajectory,
};
use arm_recording::format::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use arm_recording::Recordable;
use arm_runtime::{exit, DiagnosticsReporter, StopFlag};
use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Debug;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

/// Wait between passes when nothing arrived.
pub const POLL: Duration = Duration::from_millis(2);
/// Samples taken from one subscriber per pass.
pub const DRAIN_BATCH: usize = 2048;
/// Topic of the arm's frame transforms (`foxglove.FrameTransforms`).
pub const FRAMES: &str = "rbf-arm/tf";
/// Topic of the arm's drawing (`foxglove.SceneUpdate`).
pub const SCENE: &str = "rbf-arm/scene";

/// Why the viewer stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewerError {
    /// A command-line value is invalid, or the scenario or robot could not be loaded.
    #[error(transparent)]
    Settings(#[from] crate::config::SettingsError),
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
    /// A Foxglove channel could not be made.
    #[error("Foxglove channel '{topic}': {reason}")]
    Channel {
        /// The topic.
        topic: &'static str,
        /// The SDK's reason.
        reason: String,
    },
    /// The server could not listen (port in use, address not on this machine).
    #[error("cannot listen on {address}: {reason}")]
    Listen {
        /// `ip:port`.
        address: String,
        /// The reason.
        reason: String,
    },
    /// A recording could not be read or its export written.
    #[error("export: {0}")]
    Export(String),
    /// The ready file could not be written.
    #[error("cannot write the ready file '{path}': {source}")]
    ReadyFile {
        /// The path.
        path: String,
        /// The OS's reason.
        #[source]
        source: std::io::Error,
    },
}

impl ViewerError {
    /// The process exit code (see `arm_runtime::exit`).
    pub fn process_exit_code(&self) -> u8 {
        match self {
            ViewerError::Settings(_) => exit::BAD_INPUT,
            ViewerError::Ipc(_) | ViewerError::Receive { .. } => exit::IPC,
            ViewerError::Listen { .. } => exit::ENVIRONMENT,
            ViewerError::Channel { .. }
            | ViewerError::ReadyFile { .. }
            | ViewerError::Export(_) => exit::FAILED,
        }
    }
}

/// What a viewer forwarded, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ViewSummary {
    /// Messages forwarded (sent to the server while a client was connected), per topic.
    pub forwarded: BTreeMap<&'static str, u64>,
    /// Joint states received and not forwarded (decimation, rate limit, no client).
    pub skipped: u64,
    /// Joint states lost before the viewer read them (sequence gaps).
    pub lost: u64,
}

impl std::fmt::Display for ViewSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total: u64 = self.forwarded.values().sum();
        write!(
            f,
            "forwarded {total} messages ({} states skipped, {} lost)",
            self.skipped, self.lost
        )?;
        for (topic, n) in &self.forwarded {
            write!(f, "; {topic}: {n}")?;
        }
        Ok(())
    }
}

/// The Foxglove channels of a viewer: one per recorded topic (CDR, `ros2msg`), the two derived
/// topics, the frames and the scene.
pub struct Outputs {
    raw: HashMap<&'static str, Arc<RawChannel>>,
    frames: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    buf: Vec<u8>,
    forwarded: BTreeMap<&'static str, u64>,
}

impl Debug for Outputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outputs")
            .field("forwarded", &self.forwarded)
            .finish()
    }
}

impl Outputs {
    /// Every channel, in `ctx`.
    pub fn create(ctx: &Arc<Context>) -> Result<Self, ViewerError> {
        let mut sut = Self::create_derived(ctx)?;
        for (topic, channel) in [
            cdr_channel::<JointState>(ctx)?,
            cdr_channel::<JointCommand>(ctx)?,
            cdr_channel::<Trajectory>(ctx)?,
            cdr_channel::<PlannerStatus>(ctx)?,
            cdr_channel::<Diagnostics>(ctx)?,
            cdr_channel::<OperatorRequest>(ctx)?,
        ] {
            sut.raw.insert(topic, channel);
        }
        Ok(sut)
    }

    /// Only the channels the viewer derives (desired sample, tracking error, frames, scene), in
    /// `ctx`: what a recording lacks (see [`crate::export`]).
    pub fn create_derived(ctx: &Arc<Context>) -> Result<Self, ViewerError> {
        let mut raw = HashMap::new();
        for (topic, channel) in [
            cdr_channel::<DesiredSample>(ctx)?,
            cdr_channel::<TrackingError>(ctx)?,
        ] {
            raw.insert(topic, channel);
        }
        Ok(Outputs {
            raw,
            frames: ctx.channel_builder(FRAMES).build::<FrameTransforms>(),
            scene: ctx.channel_builder(SCENE).build::<SceneUpdate>(),
            buf: Vec::with_capacity(4096),
            forwarded: BTreeMap::new(),
        })
    }

    /// Sends `msg` as the recorder writes it: its CDR bytes, logged at its publish stamp (or
    /// `receive_ns`, `CLOCK_MONOTONIC`).
    pub fn send<T: Recordable>(&mut self, msg: &T, receive_ns: u64) {
        let Some(channel) = self.raw.get(T::TOPIC) else {
            return;
        };
        self.buf.clear();
        msg.encode(&mut self.buf);
        let log_time = msg.publish_stamp_ns().unwrap_or(receive_ns);
        channel.log_with_meta(&self.buf, PartialMetadata::with_log_time(log_time));
        *self.forwarded.entry(T::TOPIC).or_insert(0) += 1;
    }

    /// Sends the arm's frames and drawing at `q` (and its ghost at `q_desired`), stamped
    /// `stamp_ns`.
    pub fn send_scene(
        &mut self,
        scene: &ArmScene,
        q: &[f64],
        q_desired: Option<&[f64]>,
        stamp_ns: u64,
    ) {
        let meta = PartialMetadata::with_log_time(stamp_ns);
        self.frames
            .log_with_meta(&scene.frame_transforms(q, stamp_ns), meta);
        self.scene
            .log_with_meta(&scene.scene_update(q, q_desired, stamp_ns), meta);
        *self.forwarded.entry(FRAMES).or_insert(0) += 1;
        *self.forwarded.entry(SCENE).or_insert(0) += 1;
    }

    /// Messages sent so far, per topic.
    pub fn forwarded(&self) -> &BTreeMap<&'static str, u64> {
        &self.forwarded
    }
}

/// The channel of recorded type `T`: its topic, CDR, its `ros2msg` schema.
fn cdr_channel<T: Recordable>(
    ctx: &Arc<Context>,
) -> Result<(&'static str, Arc<RawChannel>), ViewerError> {
    let schema = Schema::new(
        T::SCHEMA_NAME,
        SCHEMA_ENCODING,
        T::schema_text().into_bytes(),
    );
    let channel = ctx
        .channel_builder(T::TOPIC)
        .message_encoding(MESSAGE_ENCODING)
        .schema(schema)
        .build_raw()
        .map_err(|e| ViewerError::Channel {
            topic: T::TOPIC,
            reason: e.to_string(),
        })?;
    Ok((T::TOPIC, channel))
}

/// One subscriber of the domain.
struct Input<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: Recordable + Debug + Copy + ZeroCopySend + 'static> Input<T> {
    fn open(
        factory: Result<services::PubSub<ipc::Service, T>, services::ServiceOpenError>,
        buffer: usize,
    ) -> Result<Self, ViewerError> {
        let factory = factory.map_err(|e| ViewerError::Ipc(e.to_string()))?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| ViewerError::Ipc(format!("subscriber on '{}': {e:?}", T::TOPIC)))?;
        Ok(Input { subscriber })
    }

    /// Hands up to `max` waiting samples to `each`; returns how many.
    fn drain(&self, max: usize, mut each: impl FnMut(&T)) -> Result<usize, ViewerError> {
        let mut n = 0;
        while n < max {
            match self.subscriber.receive() {
                Ok(Some(sample)) => each(sample.payload()),
                Ok(None) => break,
                Err(e) => {
                    return Err(ViewerError::Receive {
                        service: T::TOPIC,
                        reason: format!("{e:?}"),
                    })
                }
            }
            n += 1;
        }
        Ok(n)
    }
}

/// Every channel of `services::ALL`.
struct Inputs {
    state: Input<JointState>,
    command: Input<JointCommand>,
    trajectory: Input<Trajectory>,
    status: Input<PlannerStatus>,
    diagnostics: Input<Diagnostics>,
    operator: Input<OperatorRequest>,
}

impl Inputs {
    fn open(node: &Node<ipc::Service>) -> Result<Self, ViewerError> {
        Ok(Inputs {
            state: Input::open(services::joint_state(node), services::LOSSLESS_BUFFER)?,
            command: Input::open(services::joint_command(node), services::LOSSLESS_BUFFER)?,
            trajectory: Input::open(services::trajectory(node), 4)?,
            status: Input::open(services::planner_status(node), 256)?,
            diagnostics: Input::open(services::diagnostics(node), 256)?,
            operator: Input::open(services::operator(node), 16)?,
        })
    }
}

/// What the loop keeps between passes.
struct View {
    decimator: Decimator,
    forwarded_states: Forwarded,
    trajectory: Option<Trajectory>,
    /// The newest forwarded state and its desired position, for the scene.
    latest: Option<(JointState, Option<[f64; arm_interfaces::MAX_JOINTS]>)>,
    scene_due: bool,
    last_state_seq: Option<u64>,
    skipped: u64,
    lost: u64,
}

impl View {
    fn on_state(&mut self, out: &mut Outputs, s: &JointState, live: bool) {
        let now = monotonic_ns();
        if let Some(last) = self.last_state_seq {
            if s.seq > last + 1 {
                self.lost += s.seq - last - 1;
            }
        }
        self.last_state_seq = Some(s.seq);
        // The loop's own clock: a batch drained at once still spaces its states a tick apart.
        let published = if s.publish_mono_ns > 0 {
            s.publish_mono_ns
        } else {
            now
        };
        if !live || !self.decimator.admit(published) {
            self.skipped += 1;
            return;
        }
        self.forwarded_states.note(s.seq);
        out.send(s, now);
        let mut q_desired = None;
        if let Some(traj) = &self.trajectory {
            let (desired, error) = derived::derive(traj, s);
            out.send(&desired, now);
            out.send(&error, now);
            q_desired = Some(desired.q);
        }
        self.latest = Some((*s, q_desired));
        self.scene_due = true;
    }
}

/// One pass over every subscriber (see the module doc); returns how many samples arrived.
fn drain_all(
    inputs: &Inputs,
    view: &mut View,
    out: &mut Outputs,
    live: bool,
) -> Result<usize, ViewerError> {
    let now = monotonic_ns();
    // The trajectory first: the desired sample of every state uses it.
    let mut n = inputs.trajectory.drain(DRAIN_BATCH, |t| {
        if t.validate().is_ok() {
            view.trajectory = Some(*t);
        }
        if live {
            out.send(t, now);
        }
    })?;
    n += inputs
        .state
        .drain(DRAIN_BATCH, |s| view.on_state(&mut *out, s, live))?;
    let forwarded = &view.forwarded_states;
    n += inputs.command.drain(DRAIN_BATCH, |c| {
        if live && forwarded.contains(c.state_seq) {
            out.send(c, now);
        }
    })?;
    n += inputs.status.drain(DRAIN_BATCH, |m| {
        if live {
            out.send(m, now)
        }
    })?;
    n += inputs.diagnostics.drain(DRAIN_BATCH, |m| {
        if live {
            out.send(m, now)
        }
    })?;
    n += inputs.operator.drain(DRAIN_BATCH, |m| {
        if live {
            out.send(m, now)
        }
    })?;
    Ok(n)
}

/// Writes the ready file (`{"url", "address", "port"}`) atomically: a reader sees all or nothing.
fn write_ready_file(path: &Path, settings: &Settings, port: u16) -> Result<(), ViewerError> {
    let url = match settings.bind {
        std::net::IpAddr::V6(a) => format!("ws://[{a}]:{port}"),
        a => format!("ws://{a}:{port}"),
    };
    let text = serde_json::json!({
        "url": url,
        "address": settings.bind.to_string(),
        "port": port,
    })
    .to_string();
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|source| ViewerError::ReadyFile {
            path: path.display().to_string(),
            source,
        })
}

/// Serves the domain `settings.domain` until `stop` is set (see the module doc).
pub fn run(settings: &Settings, stop: &StopFlag) -> Result<ViewSummary, ViewerError> {
    let domain = Domain::new(&settings.domain).map_err(|e| ViewerError::Ipc(e.to_string()))?;
    let node = domain
        .node("viewer")
        .map_err(|e| ViewerError::Ipc(e.to_string()))?;
    let inputs = Inputs::open(&node)?;
    let mut reporter = DiagnosticsReporter::new(
        &node,
        Diagnostics::new(ProcessRole::Supervisor, "viewer"),
        1_000_000_000,
    )
    .map_err(|e| ViewerError::Ipc(e.to_string()))?;

    let ctx = Context::new();
    let mut out = Outputs::create(&ctx)?;
    let scene = ArmScene::new(settings.robot.clone());
    let info = HashMap::from([
        ("domain".to_string(), settings.domain.clone()),
        ("robot".to_string(), settings.robot.name.clone()),
    ]);
    let address = format!("{}:{}", settings.bind, settings.port);
    let server = ctx
        .websocket_server()
        .name("rbf-arm viewer")
        .bind(settings.bind.to_string(), settings.port)
        .server_info(info)
        .start_blocking()
        .map_err(|e| ViewerError::Listen {
            address: address.clone(),
            reason: e.to_string(),
        })?;
    let port = server.port();
    if let Some(w) = settings.bind_warning() {
        tracing::warn!("{w}");
    }
    if let Some(path) = &settings.ready_file {
        write_ready_file(path, settings, port)?;
    }
    tracing::info!(
        "serving domain '{}' (robot '{}') to Foxglove at ws://{}:{port}",
        settings.domain,
        settings.robot.name,
        settings.bind
    );

    let mut view = View {
        decimator: Decimator::new(settings.decimate, settings.max_rate_hz),
        forwarded_states: Forwarded::new(),
        trajectory: None,
        latest: None,
        scene_due: false,
        last_state_seq: None,
        skipped: 0,
        lost: 0,
    };
    let scene_interval_ns = (1e9 / settings.scene_hz) as u64;
    let mut last_scene = 0u64;
    let result = loop {
        let stopping = stop.is_set();
        let started = monotonic_ns();
        let live = server.client_count() > 0;
        let n = match drain_all(&inputs, &mut view, &mut out, live) {
            Ok(n) => n,
            Err(e) => break Err(e),
        };
        let now = monotonic_ns();
        if live && view.scene_due && now - last_scene >= scene_interval_ns {
            if let Some((s, qd)) = &view.latest {
                let n_joints = s.n();
                out.send_scene(
                    &scene,
                    &s.q[..n_joints],
                    qd.as_ref().map(|q| &q[..n_joints]),
                    s.publish_mono_ns,
                );
            }
            view.scene_due = false;
            last_scene = now;
        }
        if reporter.due() {
            let total: u64 = out.forwarded().values().sum();
            let r = &mut reporter.report;
            r.cycles += 1;
            r.exec_max_s = r.exec_max_s.max((monotonic_ns() - started) as f64 * 1e-9);
            r.set_counter(0, "clients", server.client_count() as u64);
            r.set_counter(1, "forwarded", total);
            r.set_counter(2, "skipped", view.skipped);
            r.set_counter(3, "lost", view.lost);
            reporter.publish();
        }
        if stopping {
            break Ok(());
        }
        if n == 0 {
            std::thread::sleep(POLL);
        }
    };
    server.stop().wait_blocking();
    result?;
    Ok(ViewSummary {
        forwarded: out.forwarded().clone(),
        skipped: view.skipped,
        lost: view.lost,
    })
}

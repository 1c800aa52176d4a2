//! The process shell of a clock master (the plant and the bridge alike): iceoryx2 ports, the
//! realtime and lockstep clocks, signals and diagnostics around a [`LoopCore`].
//!
//! Clocks ([`Clock`]):
//! - **realtime**: ticks every period of `CLOCK_MONOTONIC` (absolute-deadline sleep, optionally a
//!   busy spin over the last `spin_ns`), applying the newest valid command. A tick that starts
//!   more than one period late is an overrun; the schedule then restarts from now instead of
//!   bursting. The whole periods it came late are cycles the loop missed, handed to the core
//!   before the cycle's commands ([`LoopCore::missed_cycles`]): on a cabinet the watchdog and
//!   the command freshness count wall-clock time, and a gap of the settings' `stall_cycles`
//!   while powered (the process was stopped, say by SIGSTOP) latches `loop-stalled`.
//! - **lockstep**: publishes state k, waits until a valid command answers k ([`LoopWait`]:
//!   `adaptive` polls the subscriber for 50 µs and then blocks on the command event, `event`
//!   blocks at once, `spin` only polls), then ticks and publishes k + 1. A state is notified
//!   only if the controller is no longer polling for it ([`arm_interfaces::wait`]). Before the first
//!   enable nothing ticks, so simulated time starts when control does, whatever the wall clock.
//!   The first answer after an enable gets `startup_timeout` of wall-clock grace, every later
//!   one `peer_timeout`; when it expires the loop latches `PeerLost`. While not running it
//!   publishes at 100 Hz so observers see the hold. It never hangs.
//!
//! On SIGINT/SIGTERM the core's stop sequence runs to its end (bounded), a last state is
//! published, and [`run`] returns the core (the bridge then shuts its bus down). After start-up
//! nothing on the loop allocates or logs, except on state transitions.

mod flow;
mod ports;

pub use ports::PortError;

use crate::core::{Latch, LoopCore, OperatorRequestError, Phase};
use crate::gate::CommandRejectError;
use crate::hardware::Hardware;
use arm_interfaces::clock::{monotonic_ns, sleep_until};
use arm_interfaces::diagnostics::joint_counters;
use arm_interfaces::{
    wait, Domain, JointCommand, LaunchKey, LoopWait, OperatorCommand, ProcessRole, MAX_JOINTS,
};
use arm_runtime::{CycleStats, StopFlag};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::service::port_factory::PortFactory;
use ports::Ports;
use std::time::Duration;

/// How the loop is clocked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Tick at the core's period from `CLOCK_MONOTONIC`.
    Realtime {
        /// Busy-spin over the last this many ns before each deadline (0 = sleep only).
        spin_ns: u64,
    },
    /// Wait for the command answering each state.
    Lockstep {
        /// Wall-clock grace for the first answer after an enable.
        startup_timeout: Duration,
        /// Wall-clock grace for every later answer.
        peer_timeout: Duration,
        /// How to wait for each answer.
        wait: LoopWait,
        /// Stop ticking once the state's simulated time reaches this, ns (then wait for the
        /// stop request): a run then ends at a fixed simulated time, not when the wall clock
        /// says, and two runs record the same states.
        end_ns: Option<u64>,
    },
}

/// What the shell needs besides the core.
#[derive(Debug, Clone)]
pub struct ShellConfig {
    /// The process's node name (`plant`, `bridge`), also its diagnostics name.
    pub name: &'static str,
    /// Its role in diagnostics.
    pub role: ProcessRole,
    /// The clock.
    pub clock: Clock,
    /// Enable at once instead of waiting for the supervisor's request (tests, benches).
    pub auto_enable: bool,
}

/// Longest the stop sequence may take before the shell gives up on it and returns (the
/// hardware's own timeouts end it much sooner).
const STOP_BOUND: Duration = Duration::from_secs(10);

struct Stats {
    period: CycleStats,
    exec: CycleStats,
    latency: CycleStats,
    overruns: u64,
    last_tick_ns: u64,
    cmd_age_max_ns: u64,
    last_cmd_publish_ns: u64,
    last_loop_latency_ns: u64,
    last_latch: Option<Latch>,
    last_phase: Phase,
    /// The last operator request accepted (`OperatorCommand` as `u32`), to log news only.
    last_request: Option<u32>,
}

struct Shell<H> {
    core: LoopCore<H>,
    ports: Ports,
    stats: Stats,
    stop: StopFlag,
    name: &'static str,
    /// How this loop waits for answers (lockstep; realtime reads commands at its tick).
    wait: Option<LoopWait>,
    /// Until when this loop polls for the answer to the state it last published, ns.
    spin_until: u64,
    /// Until when the controller polls for the next state, from its last accepted command.
    peer_spin_until: u64,
    /// This loop's adaptive polling (and its back-off on a busy CPU).
    poller: wait::Poller,
}

/// The shell's iceoryx2 ports, opened before the hardware starts (a bus in OP needs its
/// outputs every cycle from then on).
pub struct ShellPorts {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    ports: Ports,
    key: Option<LaunchKey>,
}

/// Opens the ports of `cfg.name` in `domain` (dead nodes of earlier runs are cleaned first),
/// and takes the launch's key when the supervisor hands one ([`LaunchKey::from_launch`]): the
/// core then obeys only the launch's controller and supervisor. Call it on the thread that
/// will [`run`] the cycle: that thread takes the profile's
/// real-time settings here (`arm_runtime::realtime::apply_cycle_thread_from_env`).
pub fn open(domain: &Domain, cfg: &ShellConfig) -> Result<ShellPorts, PortError> {
    arm_runtime::realtime::apply_cycle_thread_from_env(cfg.name).map_err(|e| PortError {
        what: "real-time settings",
        source: Box::new(e),
    })?;
    let (lockstep, listen) = match cfg.clock {
        Clock::Lockstep { wait, .. } => (true, wait.listens()),
        Clock::Realtime { .. } => (false, false),
    };
    let key = LaunchKey::from_launch().map_err(|e| PortError {
        what: "launch key",
        source: Box::new(e),
    })?;
    let (node, ports) = ports::open(domain, cfg.name, cfg.role, listen, lockstep)?;
    Ok(ShellPorts {
        _node: node,
        ports,
        key,
    })
}

/// Runs the loop on `ports` until `stop` is set and the stop sequence ends; returns the core.
pub fn run<H: Hardware>(
    ports: ShellPorts,
    core: LoopCore<H>,
    cfg: &ShellConfig,
    stop: StopFlag,
) -> LoopCore<H> {
    let ShellPorts { _node, ports, key } = ports;
    if key.is_none() {
        tracing::info!(
            "{}: no launch key (started by hand): commands and operator requests are not authenticated",
            cfg.name
        );
    }
    let core = core.with_key(key);
    let rate_hz = 1e9 / core.settings().period_ns as f64;
    let cap = (rate_hz as usize).clamp(1000, 100_000);
    let mut shell = Shell {
        core,
        ports,
        stats: Stats {
            period: CycleStats::with_capacity(cap),
            exec: CycleStats::with_capacity(cap),
            latency: CycleStats::with_capacity(cap),
            overruns: 0,
            last_tick_ns: 0,
            cmd_age_max_ns: 0,
            last_cmd_publish_ns: 0,
            last_loop_latency_ns: 0,
            last_latch: None,
            last_phase: Phase::Disabled,
            last_request: None,
        },
        stop,
        name: cfg.name,
        wait: match cfg.clock {
            Clock::Lockstep { wait, .. } => Some(wait),
            Clock::Realtime { .. } => None,
        },
        spin_until: 0,
        peer_spin_until: 0,
        poller: wait::Poller::default(),
    };
    shell.publish();
    if cfg.auto_enable {
        if let Err(e) = shell.core.operator(OperatorCommand::Enable as u32) {
            tracing::warn!("{}: auto-enable refused: {e}", cfg.name);
        }
    }
    match cfg.clock {
        Clock::Lockstep {
            startup_timeout,
            peer_timeout,
            end_ns,
            ..
        } => shell.lockstep(startup_timeout, peer_timeout, end_ns),
        Clock::Realtime { spin_ns } => shell.realtime(spin_ns),
    }
    shell.finish();
    shell.core
}

impl<H: Hardware> Shell<H> {
    fn publish(&mut self) {
        let mut s = *self.core.state();
        s.loop_latency_ns = self.stats.last_loop_latency_ns;
        s.publish_mono_ns = monotonic_ns();
        // Only a running lockstep loop waits for an answer within microseconds.
        self.spin_until = match self.wait {
            Some(w) if self.core.is_active() => self.poller.spin_until(w, s.publish_mono_ns),
            _ => 0,
        };
        s.spin_until_mono_ns = self.spin_until;
        let _ = self.ports.state_pub.send_copy(s);
        if wait::must_notify(self.peer_spin_until, monotonic_ns()) {
            let _ = self.ports.state_notifier.notify();
        }
        self.note_transition();
    }

    /// Logs phase changes and latches once, when they happen (never per cycle).
    fn note_transition(&mut self) {
        let phase = self.core.phase();
        if phase != self.stats.last_phase {
            tracing::info!(
                from = self.stats.last_phase.name(),
                to = phase.name(),
                "{} phase",
                self.name
            );
            self.stats.last_phase = phase;
        }
        let latch = self.core.latched();
        if latch != self.stats.last_latch {
            match latch {
                Some(l) => {
                    let seq = self.core.state().seq;
                    match l.joint {
                        Some(j) => {
                            tracing::warn!(seq, reason = %l.code, joint = j + 1, "{} fault latched: stop, then disable (until reset)", self.name)
                        }
                        None => {
                            tracing::warn!(seq, reason = %l.code, "{} fault latched: stop, then disable (until reset)", self.name)
                        }
                    }
                }
                None => tracing::info!(
                    "{} reset: disabled, waiting for an enable request",
                    self.name
                ),
            }
            self.stats.last_latch = latch;
        }
    }

    /// Offers every received operator request and command to the core.
    fn drain(&mut self) {
        while let Ok(Some(sample)) = self.ports.op_sub.receive() {
            let command = sample.payload().command;
            match self.core.operator_request(sample.payload()) {
                Ok(()) => {
                    // Senders repeat a request (20 times in 0.1 s) until they connect: logged
                    // every time, the repeats filled the log queue of the cycle thread, which
                    // then dropped the phase change they caused.
                    let repeat = self.stats.last_request.replace(command) == Some(command);
                    if let Some(c) = OperatorCommand::from_u32(command) {
                        if repeat {
                            tracing::debug!(request = ?c, "{}: operator request repeated", self.name);
                        } else {
                            tracing::info!(request = ?c, "{}: operator request accepted", self.name);
                        }
                    }
                }
                // A repeated enable (senders repeat requests until they connect) is no news.
                Err(e @ OperatorRequestError::NotDisabled(_)) => {
                    tracing::debug!("{}: operator request refused: {e}", self.name)
                }
                // A stream of them must not flood the cycle thread's log: 1st, 2nd, 4th, ...
                Err(e @ OperatorRequestError::Foreign) => {
                    let n = self.core.counters().foreign_requests;
                    if n.is_power_of_two() {
                        tracing::warn!("{}: {e} ({n} so far)", self.name)
                    }
                }
                Err(e) => tracing::warn!("{}: operator request refused: {e}", self.name),
            }
        }
        while let Ok(Some(sample)) = self.ports.cmd_sub.receive() {
            let cmd: &JointCommand = sample.payload();
            // Receipt is stamped before validation, as a transport baseline stamps it.
            let now = monotonic_ns();
            let r = self.core.offer(cmd);
            if let Err(e @ CommandRejectError::Foreign { .. }) = r {
                let n = self.core.gate_counters().foreign;
                if n.is_power_of_two() {
                    tracing::warn!("{}: {e} ({n} so far)", self.name)
                }
            }
            if r.is_ok() {
                if cmd.state_publish_mono_ns > 0 && now >= cmd.state_publish_mono_ns {
                    let rtt = now - cmd.state_publish_mono_ns;
                    self.stats.latency.record(rtt as f64 * 1e-9);
                    self.stats.last_loop_latency_ns = rtt;
                }
                self.stats.last_cmd_publish_ns = cmd.publish_mono_ns;
                self.peer_spin_until = cmd.spin_until_mono_ns;
            }
        }
    }

    fn tick(&mut self) {
        let start = monotonic_ns();
        let st = &mut self.stats;
        if st.last_tick_ns > 0 {
            st.period.record((start - st.last_tick_ns) as f64 * 1e-9);
        }
        st.last_tick_ns = start;
        if st.last_cmd_publish_ns > 0 && start > st.last_cmd_publish_ns {
            st.cmd_age_max_ns = st.cmd_age_max_ns.max(start - st.last_cmd_publish_ns);
        }
        self.core.tick();
        self.publish();
        // While the peer computes the answer to this state.
        self.core.hardware_mut().prepare();
        self.stats
            .exec
            .record((monotonic_ns() - start) as f64 * 1e-9);
        if self.ports.diag.due() {
            self.report();
        }
    }

    fn report(&mut self) {
        let st = &mut self.stats;
        let (p, e, l) = (st.period.summary(), st.exec.summary(), st.latency.summary());
        let g = self.core.gate_counters();
        let c = self.core.counters();
        let s = self.core.state();
        self.ports.diag.set_timing(Some(&p), &e, &l);
        let r = &mut self.ports.diag.report;
        r.cycles = c.cycles;
        r.overruns = st.overruns;
        r.faults = c.faults;
        r.last_fault = s.fault_code;
        r.set_counter(0, "rejected", g.rejected);
        r.set_counter(1, "gaps", g.sequence_gaps);
        r.set_counter(2, "stale", s.stale_ticks);
        r.set_counter(3, "cmd_age_max_us", st.cmd_age_max_ns / 1000);
        r.set_counter(4, "accepted", g.accepted);
        r.set_counter(5, "phase", self.core.phase().index());
        r.set_counter(6, "slew_limited", c.slew_limited);
        r.set_counter(7, "duplicates", g.duplicates);
        for (i, hc) in self.core.hardware().counters().iter().enumerate() {
            if let Some((name, value)) = hc {
                r.set_counter(8 + i, name, *value);
            }
        }
        // The safety net's activity per joint (0 in normal operation).
        let n = s.n();
        r.set_joint_counters(12, &joint_counters::CLAMPED, &c.clamped[..n]);
        r.set_joint_counters(12 + MAX_JOINTS, &joint_counters::SLEWED, &c.slewed[..n]);
        // Messages from processes other than the launch's (0 unless someone tries).
        r.set_counter(12 + 2 * MAX_JOINTS, "foreign_cmd", g.foreign);
        r.set_counter(13 + 2 * MAX_JOINTS, "foreign_op", c.foreign_requests);
        // Whole cycles the loop itself missed (realtime: frozen, or starved of the CPU).
        r.set_counter(14 + 2 * MAX_JOINTS, "missed_cycles", c.missed_cycles);
        // Times the adaptive wait lost its CPU and blocked for a while (`wait::Poller`).
        r.set_counter(15 + 2 * MAX_JOINTS, "wait_backoffs", self.poller.backoffs);
        self.ports.diag.publish();
        st.period.reset();
        st.exec.reset();
        st.latency.reset();
        st.cmd_age_max_ns = 0;
    }

    /// Waits on the command event for at most `timeout` (returns early on any notification).
    ///
    /// Before it waits, it connects late subscribers: iceoryx2 hands them the history (the
    /// current state) only on the publisher's next send or `update_connections`, and a lockstep
    /// loop does not send while it waits. A new subscriber also gets a wake-up notification, so
    /// a controller blocked on the state event sees the waiting state at once.
    ///
    /// `adaptive` first polls the command subscriber until the time the last state
    /// advertised. Without a listener (`spin`) it busy-polls instead, and connects late
    /// subscribers only when 4096 polls found nothing.
    fn wait_for_command(&mut self, timeout: Duration) {
        let ports = &mut self.ports;
        let until = std::mem::take(&mut self.spin_until);
        let ready = || ports.cmd_sub.has_samples().unwrap_or(true);
        let answered = match ports.cmd_listener {
            Some(_) => self.poller.poll_until(until, ready),
            None => wait::spin_polls(4096, ready),
        };
        if answered {
            return;
        }
        let _ = ports.state_pub.update_connections();
        let subscribers = ports.state_svc.dynamic_config().number_of_subscribers();
        if subscribers > ports.state_subscribers {
            let _ = ports.state_notifier.notify();
        }
        ports.state_subscribers = subscribers;
        if let Some(l) = &ports.cmd_listener {
            let _ = l.timed_wait(|_| {}, timeout.min(Duration::from_millis(5)));
        }
    }

    /// Waits while nothing is to be answered (before the enable, while holding, after the
    /// end): like [`Self::wait_for_command`], but a busy-polling loop sleeps too, since no
    /// answer is due within microseconds.
    fn idle(&mut self, timeout: Duration) {
        self.wait_for_command(timeout);
        if self.ports.cmd_listener.is_none() {
            std::thread::sleep(timeout.min(Duration::from_millis(1)));
        }
    }

    fn lockstep(&mut self, startup: Duration, peer: Duration, end_ns: Option<u64>) {
        const HOLD_PERIOD_NS: u64 = 10_000_000; // 100 Hz while not running
        let mut next_hold_tick = 0u64;
        let mut answered_since_enable = false;
        while !self.stop.is_set() {
            if end_ns.is_some_and(|end| self.core.state().stamp_ns >= end) {
                // The run's simulated end: the last state stays published until the stop.
                self.drain();
                self.idle(Duration::from_millis(10));
                continue;
            }
            if !self.core.is_active() {
                answered_since_enable = false;
                // Before the first enable time stands still; later, publish the hold slowly.
                let now = monotonic_ns();
                if self.core.ever_enabled() && now >= next_hold_tick {
                    self.tick();
                    next_hold_tick = now + HOLD_PERIOD_NS;
                }
                self.drain();
                let left = next_hold_tick.saturating_sub(monotonic_ns());
                self.idle(Duration::from_nanos(left.clamp(1_000_000, HOLD_PERIOD_NS)));
                continue;
            }
            let grace = if answered_since_enable { peer } else { startup };
            let deadline = monotonic_ns() + grace.as_nanos() as u64;
            loop {
                self.drain();
                if self.core.answered() || self.stop.is_set() || !self.core.is_active() {
                    break;
                }
                let now = monotonic_ns();
                if now >= deadline {
                    self.core.peer_lost();
                    break;
                }
                self.wait_for_command(Duration::from_nanos((deadline - now).min(10_000_000)));
            }
            if self.stop.is_set() {
                break;
            }
            if self.core.answered() {
                answered_since_enable = true;
                let (s, period) = (self.core.state(), self.core.settings().period_ns);
                self.ports.flow.wait(s.seq, s.stamp_ns, period, &self.stop);
                self.tick();
            } else {
                // Peer lost, or an operator stop: publish it at once, then slowly.
                self.tick();
                next_hold_tick = monotonic_ns() + HOLD_PERIOD_NS;
            }
        }
    }

    fn realtime(&mut self, spin_ns: u64) {
        let period = self.core.settings().period_ns;
        let mut next = monotonic_ns() + period;
        while !self.stop.is_set() {
            self.wait_until(next, spin_ns);
            let now = monotonic_ns();
            // Whole periods this tick comes late: cycles the loop did not run. The core counts
            // them before this cycle's commands are offered (their age is wall-clock time).
            let missed = now.saturating_sub(next) / period;
            if now > next + period {
                self.stats.overruns += 1;
                next = now;
            }
            if missed > 0 && self.core.missed_cycles(missed) {
                tracing::warn!(
                    missed,
                    gap_ms = (missed + 1) as f64 * period as f64 * 1e-6,
                    stall_cycles = self.core.settings().watchdog.stall_cycles,
                    "{}: the loop did not run for {missed} cycles (stopped, or starved of the CPU), at least its stall bound: the commands it holds are that old",
                    self.name
                );
            }
            self.drain();
            self.tick();
            next += period;
        }
    }

    fn wait_until(&self, deadline_ns: u64, spin_ns: u64) {
        sleep_until(deadline_ns.saturating_sub(spin_ns));
        while monotonic_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }

    /// The stop sequence to its end at the core's period (bounded), then a last state.
    fn finish(&mut self) {
        tracing::info!(
            wait_backoffs = self.poller.backoffs,
            "{}: stop requested: quick stop, then disable",
            self.name
        );
        self.core.request_stop();
        let period = self.core.settings().period_ns;
        let give_up = monotonic_ns() + STOP_BOUND.as_nanos() as u64;
        let mut next = monotonic_ns();
        while !self.core.is_stopped() && monotonic_ns() < give_up {
            self.wait_until(next, 0);
            self.drain();
            self.tick();
            next += period;
        }
        self.tick();
        let s = self.core.state();
        if self.core.is_stopped() {
            tracing::info!(
                seq = s.seq,
                t_s = s.time_s(),
                "{} stopped (disabled, brakes engaged)",
                self.name
            );
        } else {
            tracing::error!(
                seq = s.seq,
                "{}: the stop sequence did not end within {:?}",
                self.name,
                STOP_BOUND
            );
        }
    }
}

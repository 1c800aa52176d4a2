//! How a lockstep peer waits for its answer, and when a sender may skip the event.
//!
//! In lockstep the plant (or bridge) and the controller take turns: each publishes and then
//! waits for the other's answer, which comes within microseconds. An iceoryx2 event costs the
//! sender a socket send and the receiver a wake-up, two cross-CPU wake-ups per step on a
//! shared VM (~10 µs each). With [`LoopWait::Adaptive`] a side that has just published
//! busy-polls its subscriber for [`ADAPTIVE_SPIN_NS`] and only then blocks on the event; it
//! says so in the message it published (`spin_until_mono_ns`). The peer that answers before
//! that time sends no notification, since the sample is seen by the poll; an answer later than
//! that (a preempted peer, a long step) is notified as usual. So a fast loop pays neither a
//! syscall nor a wake-up, and no core burns for longer than the window when the peer is idle.
//!
//! Why skipping is safe: the receiver takes its final look at the subscriber *after* its
//! clock read reached the advertised time, and the sender decides *after* its send returned,
//! on the same machine-wide `CLOCK_MONOTONIC`. A sample sent before the advertised time (less
//! [`NOTIFY_MARGIN_NS`]) is therefore in the subscriber when the receiver looks last.

/// The wait strategy of a lockstep peer (`--wait` of `arm-plant` and `arm-controller`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoopWait {
    /// Block on the iceoryx2 event at once (every answer is notified).
    Event,
    /// Busy-poll for [`ADAPTIVE_SPIN_NS`] after each publish, then block on the event.
    #[default]
    Adaptive,
    /// Busy-poll only, no listener (a core each; isolated cores only).
    Spin,
}

/// How long an adaptive waiter busy-polls after its publish before it blocks, ns. Long enough
/// for a lockstep step (plant integration ~7 µs, control law ~2 µs, two hops ~1 µs) with
/// room for a short preemption; short enough that an idle peer costs little CPU.
pub const ADAPTIVE_SPIN_NS: u64 = 50_000;

/// A sender skips the notification only if it sent this much before the receiver's advertised
/// end of polling, ns (clock reads are not instantaneous).
pub const NOTIFY_MARGIN_NS: u64 = 2_000;

impl LoopWait {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LoopWait::Event => "event",
            LoopWait::Adaptive => "adaptive",
            LoopWait::Spin => "spin",
        }
    }

    /// Parses a command-line name ([`Self::name`]).
    pub fn from_name(name: &str) -> Option<LoopWait> {
        [LoopWait::Event, LoopWait::Adaptive, LoopWait::Spin]
            .into_iter()
            .find(|w| w.name() == name)
    }

    /// True if this waiter opens a listener (everything but [`LoopWait::Spin`]).
    pub fn listens(self) -> bool {
        self != LoopWait::Spin
    }

    /// The `spin_until_mono_ns` to put in a message published at `publish_mono_ns` whose
    /// answer this side will wait for: until when it polls (0: it blocks at once; `u64::MAX`:
    /// it never blocks).
    pub fn spin_until(self, publish_mono_ns: u64) -> u64 {
        match self {
            LoopWait::Event => 0,
            LoopWait::Adaptive => publish_mono_ns.saturating_add(ADAPTIVE_SPIN_NS),
            LoopWait::Spin => u64::MAX,
        }
    }
}

impl std::str::FromStr for LoopWait {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LoopWait::from_name(s)
            .ok_or_else(|| format!("unknown wait '{s}': expected event, adaptive or spin"))
    }
}

impl std::fmt::Display for LoopWait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// True if an answer sent by `sent_mono_ns` (read after the send returned) must be notified to
/// a receiver that polls until `peer_spin_until_mono_ns` (from the message answered).
pub fn must_notify(peer_spin_until_mono_ns: u64, sent_mono_ns: u64) -> bool {
    sent_mono_ns.saturating_add(NOTIFY_MARGIN_NS) >= peer_spin_until_mono_ns
}

/// A yield that kept the poller off its CPU for longer than this, ns, means another process
/// had the CPU (a yield to the peer costs a step, ~10 µs).
pub const LOST_CPU_NS: u64 = ADAPTIVE_SPIN_NS;

/// How long a poll spins between two yields, ns. A yield is a system call (0.4 µs on the
/// 2-vCPU KVM guests here, even with nothing else runnable): yielding at every look made the
/// waiter see an answer up to that late, a third of a lockstep round trip. Short enough that
/// a process queued on the waiter's CPU waits no longer than this for it.
pub const YIELD_INTERVAL_NS: u64 = 2_000;

/// Messages for which an adaptive waiter blocks at once after a first lost CPU; each loss
/// during or soon after a back-off doubles it, up to [`MAX_BACKOFF_MESSAGES`].
pub const MIN_BACKOFF_MESSAGES: u32 = 256;

/// The longest back-off; as many messages polled without a loss bring it back to the minimum.
pub const MAX_BACKOFF_MESSAGES: u32 = 4096;

/// One adaptive waiter's polling, with its back-off.
///
/// A poll that yields its CPU to another process (a compiler on a busy machine) is runnable
/// but not running: the peer's answer then waits for the CPU, and since the peer sent no event
/// nothing makes the scheduler hurry. A blocked waiter does not have that problem: the event
/// wakes it, and a woken task preempts. So once a poll loses its CPU for longer than
/// [`LOST_CPU_NS`], the waiter advertises 0 (block at once, every answer notified) for a
/// while, then polls again: [`MIN_BACKOFF_MESSAGES`] after a lone loss (a burst of the
/// recorder, a stall of the machine), doubling while the losses go on (a busy machine).
#[derive(Debug, Clone, Default)]
pub struct Poller {
    backoff: u32,
    /// The next back-off's length (0: the minimum).
    next_backoff: u32,
    /// Messages advertised with polling since the last loss.
    clean: u32,
    /// Times a poll lost its CPU and the waiter backed off.
    pub backoffs: u64,
    /// Yields made while polling.
    yields: u64,
}

impl Poller {
    /// [`LoopWait::spin_until`], or 0 while backing off.
    pub fn spin_until(&mut self, wait: LoopWait, publish_mono_ns: u64) -> u64 {
        if wait == LoopWait::Adaptive && self.backoff > 0 {
            self.backoff -= 1;
            return 0;
        }
        self.clean = self.clean.saturating_add(1);
        if self.clean >= MAX_BACKOFF_MESSAGES {
            self.next_backoff = MIN_BACKOFF_MESSAGES;
        }
        wait.spin_until(publish_mono_ns)
    }

    fn lost_cpu(&mut self) {
        let len = self.next_backoff.max(MIN_BACKOFF_MESSAGES);
        self.backoff = len;
        self.next_backoff = (len * 2).min(MAX_BACKOFF_MESSAGES);
        self.clean = 0;
        self.backoffs += 1;
    }

    /// Polls `ready` until it returns true (then true) or `CLOCK_MONOTONIC` reaches
    /// `until_mono_ns` (then the result of one last poll after that clock read).
    ///
    /// The first look that finds nothing yields the CPU: the peer woken by this side's event
    /// is often queued on this very CPU (wake-affine placement), and right after a publish is
    /// when its answer is least likely. Then it spins, and yields again every
    /// [`YIELD_INTERVAL_NS`] to whatever else waits for this CPU (the recorder).
    pub fn poll_until(&mut self, until_mono_ns: u64, mut ready: impl FnMut() -> bool) -> bool {
        let mut last = crate::clock::monotonic_ns();
        let mut yield_at = last;
        loop {
            if ready() {
                return true;
            }
            let now = crate::clock::monotonic_ns();
            // One look (and a yield or a pause): longer means the CPU went to someone else.
            if now - last > LOST_CPU_NS && self.backoff == 0 {
                self.lost_cpu();
            }
            if now >= until_mono_ns {
                return ready();
            }
            if now >= yield_at {
                // With nothing else runnable the yield returns at once.
                std::thread::yield_now();
                self.yields += 1;
                last = crate::clock::monotonic_ns();
                yield_at = last + YIELD_INTERVAL_NS;
            } else {
                std::hint::spin_loop();
                last = now;
            }
        }
    }
}

/// Polls between two yields of a [`LoopWait::Spin`] waiter (~20–50 µs of polling): often
/// enough that a process queued on the spinner's CPU (the recorder) is not shut out for a
/// whole time slice, rare enough to cost nothing on an isolated core.
pub const SPIN_POLLS_PER_YIELD: u32 = 1024;

/// Busy-polls `ready` up to `polls` times (yielding every [`SPIN_POLLS_PER_YIELD`]); true as
/// soon as it returns true.
pub fn spin_polls(polls: u32, mut ready: impl FnMut() -> bool) -> bool {
    for k in 1..=polls {
        if ready() {
            return true;
        }
        if k % SPIN_POLLS_PER_YIELD == 0 {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_adaptive_is_the_default() {
        for w in [LoopWait::Event, LoopWait::Adaptive, LoopWait::Spin] {
            assert_eq!(LoopWait::from_name(w.name()), Some(w));
        }
        assert_eq!(LoopWait::from_name("busy"), None);
        assert_eq!(LoopWait::default(), LoopWait::Adaptive);
    }

    #[test]
    fn an_answer_inside_the_window_is_not_notified_and_a_late_or_unannounced_one_is() {
        let t = 1_000_000;
        let until = LoopWait::Adaptive.spin_until(t);
        assert!(!must_notify(until, t + 10_000));
        assert!(must_notify(until, until - NOTIFY_MARGIN_NS));
        assert!(must_notify(until, until + 1));
        // A peer that blocks at once (0) is always notified; a spinner never.
        assert!(must_notify(LoopWait::Event.spin_until(t), t));
        assert!(!must_notify(
            LoopWait::Spin.spin_until(t),
            u64::MAX - NOTIFY_MARGIN_NS - 1
        ));
    }

    #[test]
    fn polling_stops_when_ready_or_with_one_last_look_after_the_window() {
        let mut p = Poller::default();
        let mut n = 0;
        assert!(p.poll_until(u64::MAX, || {
            n += 1;
            n == 3
        }));
        assert_eq!(n, 3);
        let mut looks = 0;
        assert!(!p.poll_until(0, || {
            looks += 1;
            false
        }));
        assert_eq!(looks, 2, "one look, then one after the clock read");
    }

    #[test]
    fn a_poll_yields_at_its_first_empty_look_and_then_only_every_interval() {
        let mut p = Poller::default();
        let mut looks = 0u64;
        let start = crate::clock::monotonic_ns();
        let window = 100_000;
        assert!(!p.poll_until(start + window, || {
            looks += 1;
            false
        }));
        let spent = crate::clock::monotonic_ns() - start;
        assert!(p.yields >= 1, "no yield at the first empty look");
        assert!(
            p.yields <= 1 + spent / YIELD_INTERVAL_NS,
            "{} yields in {spent} ns: more than one per {YIELD_INTERVAL_NS} ns",
            p.yields
        );
        // A yield at every look (the old poll) gives looks = yields + 2.
        assert!(
            looks > 2 * p.yields + 2,
            "{looks} looks for {} yields: the poll does not spin between yields",
            p.yields
        );
    }

    #[test]
    fn a_poll_that_loses_its_cpu_backs_off_to_blocking_for_a_while() {
        let t = crate::clock::monotonic_ns();
        let mut p = Poller::default();
        assert_eq!(p.spin_until(LoopWait::Adaptive, t), t + ADAPTIVE_SPIN_NS);
        // A prompt poll is no loss.
        let mut n = 0;
        p.poll_until(u64::MAX, || {
            n += 1;
            n == 3
        });
        assert_eq!(p.backoffs, 0);
        // A look that takes longer than LOST_CPU_NS stands for a yield that lost the CPU.
        let mut n = 0;
        p.poll_until(u64::MAX, || {
            n += 1;
            if n == 1 {
                std::thread::sleep(std::time::Duration::from_nanos(2 * LOST_CPU_NS));
            }
            n == 3
        });
        assert_eq!(p.backoffs, 1, "a lost CPU was not noticed");
        let blocked = |p: &mut Poller| {
            let mut n = 0;
            while p.spin_until(LoopWait::Adaptive, t) == 0 {
                n += 1;
            }
            n
        };
        assert_eq!(blocked(&mut p), MIN_BACKOFF_MESSAGES, "a lone loss");
        // Losses that go on double the back-off, up to its maximum ...
        let mut lengths = Vec::new();
        for _ in 0..6 {
            p.lost_cpu();
            lengths.push(blocked(&mut p));
        }
        assert_eq!(lengths, [512, 1024, 2048, 4096, 4096, 4096]);
        // ... and as many clean messages bring it back to the minimum.
        for _ in 0..MAX_BACKOFF_MESSAGES {
            assert_eq!(p.spin_until(LoopWait::Adaptive, t), t + ADAPTIVE_SPIN_NS);
        }
        p.lost_cpu();
        assert_eq!(blocked(&mut p), MIN_BACKOFF_MESSAGES);
        // Event and spin waiters never back off.
        assert_eq!(p.spin_until(LoopWait::Spin, t), u64::MAX);
        assert_eq!(p.spin_until(LoopWait::Event, t), 0);
    }

    #[test]
    fn spinning_stops_when_ready_or_after_its_polls() {
        let mut n = 0;
        assert!(spin_polls(5000, || {
            n += 1;
            n == 2000
        }));
        assert_eq!(n, 2000);
        let mut n = 0;
        assert!(!spin_polls(3000, || {
            n += 1;
            false
        }));
        assert_eq!(n, 3000);
    }
}

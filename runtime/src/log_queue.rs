//! The log's line queue: a bounded byte ring between the threads that log and the one thread
//! that writes to stderr.
//!
//! A cycle thread that logs (a transition, a latched fault) must neither wait on stderr (a pipe
//! the supervisor may stop reading) nor allocate. A line is copied into a ring allocated once.
//! The writer thread copies what is queued out under the ring's lock (one `memcpy`) and writes
//! it with the lock released.
//!
//! A SCHED_FIFO cycle thread that preempts the writer (or another logging thread) while it
//! holds that lock would spin on it in vain: the holder cannot run until the cycle thread
//! sleeps. So a line that finds the lock busy for a short spin goes to a lock-free queue of
//! whole-line slots ([`FALLBACK_SLOTS`] of [`FALLBACK_LINE_BYTES`], allocated once) that the
//! writer drains after the ring. A line is dropped (and counted, never waited for) only when
//! both are full; the writer prints the count when it ends.

use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, TryLockError};
use std::thread::JoinHandle;

/// Tries to take the ring's lock this many times before a line goes to the fallback queue.
const LOCK_SPINS: u32 = 256;

/// Lines the fallback queue holds.
pub const FALLBACK_SLOTS: usize = 64;

/// Bytes of one fallback line; a longer one is cut there and ends in "…\n".
pub const FALLBACK_LINE_BYTES: usize = 512;

/// The longest the writer sleeps without a notification, so that a fallback line whose
/// notification came between the writer's check and its wait is written within this.
const WRITER_POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// One line of the fallback queue.
struct Slot {
    len: usize,
    bytes: [u8; FALLBACK_LINE_BYTES],
}

impl Slot {
    fn new(line: &[u8]) -> Slot {
        let mut slot = Slot {
            len: line.len().min(FALLBACK_LINE_BYTES),
            bytes: [0; FALLBACK_LINE_BYTES],
        };
        slot.bytes[..slot.len].copy_from_slice(&line[..slot.len]);
        if line.len() > FALLBACK_LINE_BYTES {
            const CUT: &[u8] = "…\n".as_bytes();
            // cut before a character, not inside one (UTF-8 continuation bytes are 10xxxxxx)
            let mut at = FALLBACK_LINE_BYTES - CUT.len();
            while at > 0 && line[at] & 0xC0 == 0x80 {
                at -= 1;
            }
            slot.bytes[at..at + CUT.len()].copy_from_slice(CUT);
            slot.len = at + CUT.len();
        }
        slot
    }
}

struct Ring {
    buf: Box<[u8]>,
    /// Index of the oldest queued byte.
    head: usize,
    /// Bytes queued.
    len: usize,
    /// No more lines: the writer drains what is queued and ends.
    closed: bool,
}

impl Ring {
    /// Appends `line` whole, or nothing if it does not fit.
    fn push(&mut self, line: &[u8]) -> bool {
        let cap = self.buf.len();
        if line.len() > cap - self.len {
            return false;
        }
        let tail = (self.head + self.len) % cap;
        let first = line.len().min(cap - tail);
        self.buf[tail..tail + first].copy_from_slice(&line[..first]);
        self.buf[..line.len() - first].copy_from_slice(&line[first..]);
        self.len += line.len();
        true
    }

    /// Moves everything queued to the end of `out`.
    fn drain_into(&mut self, out: &mut Vec<u8>) {
        let cap = self.buf.len();
        let first = self.len.min(cap - self.head);
        out.extend_from_slice(&self.buf[self.head..self.head + first]);
        out.extend_from_slice(&self.buf[..self.len - first]);
        self.head = (self.head + self.len) % cap;
        self.len = 0;
    }
}

struct Shared {
    ring: Mutex<Ring>,
    fallback: crossbeam_queue::ArrayQueue<Slot>,
    queued: Condvar,
    dropped: AtomicU64,
}

impl Shared {
    /// Moves the fallback queue's lines to the end of `out`.
    fn drain_fallback_into(&self, out: &mut Vec<u8>) {
        while let Some(slot) = self.fallback.pop() {
            out.extend_from_slice(&slot.bytes[..slot.len]);
        }
    }
}

/// The logging side: hand it to `tracing_subscriber` as its writer (`MakeWriter`).
#[derive(Clone)]
pub struct LineQueue {
    shared: Arc<Shared>,
}

/// The writing side: the thread that drains the queue into its sink. Dropping it writes what
/// is still queued and ends the thread.
pub struct QueueWriter {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// A queue of `capacity_bytes` and its writer thread named `name`, writing to `sink`.
pub fn spawn(
    capacity_bytes: usize,
    name: &str,
    mut sink: impl Write + Send + 'static,
) -> std::io::Result<(LineQueue, QueueWriter)> {
    let shared = Arc::new(Shared {
        ring: Mutex::new(Ring {
            buf: vec![0; capacity_bytes.max(1)].into_boxed_slice(),
            head: 0,
            len: 0,
            closed: false,
        }),
        fallback: crossbeam_queue::ArrayQueue::new(FALLBACK_SLOTS),
        queued: Condvar::new(),
        dropped: AtomicU64::new(0),
    });
    let s = Arc::clone(&shared);
    let thread = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || {
            let mut out = Vec::with_capacity(capacity_bytes);
            loop {
                let closed = {
                    let mut ring = s.ring.lock().unwrap_or_else(|p| p.into_inner());
                    while ring.len == 0 && s.fallback.is_empty() && !ring.closed {
                        ring = s
                            .queued
                            .wait_timeout(ring, WRITER_POLL)
                            .unwrap_or_else(|p| p.into_inner())
                            .0;
                    }
                    ring.drain_into(&mut out);
                    ring.closed
                };
                // lines that found the ring's lock busy: after the ring's, which were queued
                // before the lock was taken
                s.drain_fallback_into(&mut out);
                // A sink that fails (a closed pipe) loses the lines; nothing else can be done.
                let _ = sink.write_all(&out).and_then(|()| sink.flush());
                out.clear();
                if closed {
                    let dropped = s.dropped.load(Ordering::Relaxed);
                    if dropped > 0 {
                        let _ = writeln!(
                            sink,
                            "({dropped} log lines dropped: the log queue was full)"
                        );
                    }
                    return;
                }
            }
        })?;
    Ok((
        LineQueue {
            shared: Arc::clone(&shared),
        },
        QueueWriter {
            shared,
            thread: Some(thread),
        },
    ))
}

impl LineQueue {
    /// Queues `line` whole (in the fallback queue, cut to [`FALLBACK_LINE_BYTES`], if the
    /// ring's lock stays busy), or drops it (counted) if the queue is full. Allocates nothing
    /// and never blocks for longer than a short spin.
    pub fn push(&self, line: &[u8]) -> bool {
        for _ in 0..LOCK_SPINS {
            match self.shared.ring.try_lock() {
                Ok(mut ring) => {
                    let closed = ring.closed;
                    let queued = !closed && ring.push(line);
                    drop(ring);
                    if queued {
                        self.shared.queued.notify_one();
                        return true;
                    }
                    if closed {
                        self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                        return false;
                    }
                    break; // the ring is full: the fallback queue, if it has room
                }
                Err(TryLockError::Poisoned(p)) => {
                    // A thread panicked while holding it: the ring is still consistent (every
                    // update is a copy, then the counts).
                    drop(p);
                    self.shared.ring.clear_poison();
                }
                Err(TryLockError::WouldBlock) => std::hint::spin_loop(),
            }
        }
        if self.shared.fallback.push(Slot::new(line)).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        self.shared.queued.notify_one();
        true
    }

    /// Lines dropped so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl Write for LineQueue {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        // Lossy: a dropped line is not the caller's error.
        self.push(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LineQueue {
    type Writer = LineQueue;

    fn make_writer(&'a self) -> Self::Writer {
        self.clone()
    }
}

impl Drop for QueueWriter {
    fn drop(&mut self) {
        self.shared
            .ring
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .closed = true;
        self.shared.queued.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sink the test can read.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);
    impl Write for Sink {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn lines_reach_the_sink_in_order_across_the_rings_wrap_and_all_are_written_at_the_end() {
        let sink = Sink::default();
        let (q, w) = spawn(64, "test-log", sink.clone()).unwrap();
        let mut want = Vec::new();
        for k in 0..200 {
            let line = format!("line {k}\n");
            // The ring holds a few lines: wait for room rather than drop, to test the order.
            while !q.push(line.as_bytes()) {
                std::thread::yield_now();
            }
            want.extend_from_slice(line.as_bytes());
        }
        drop(w);
        let got = sink.0.lock().unwrap().clone();
        let text = String::from_utf8(got).unwrap();
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("line ")).collect();
        assert_eq!(lines.join("\n") + "\n", String::from_utf8(want).unwrap());
    }

    #[test]
    fn a_line_that_does_not_fit_is_dropped_and_counted_never_waited_for() {
        // A sink that never returns until the test lets it: the writer thread is stuck.
        let gate = Arc::new((Mutex::new(false), Condvar::new()));
        struct Stuck(Arc<(Mutex<bool>, Condvar)>);
        impl Write for Stuck {
            fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
                let (m, c) = &*self.0;
                let mut open = m.lock().unwrap();
                while !*open {
                    open = c.wait(open).unwrap();
                }
                Ok(buf.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let (q, w) = spawn(32, "test-log", Stuck(Arc::clone(&gate))).unwrap();
        let mut accepted = 0;
        for _ in 0..100 {
            if q.push(b"0123456789\n") {
                accepted += 1;
            }
        }
        // The writer took at most one batch out before it got stuck; the ring holds 2 more,
        // the fallback queue its slots.
        assert!(
            accepted <= 6 + FALLBACK_SLOTS as u64,
            "{accepted} lines accepted"
        );
        assert_eq!(q.dropped(), 100 - accepted);
        *gate.0.lock().unwrap() = true;
        gate.1.notify_all();
        drop(w);
    }

    #[test]
    fn a_line_that_finds_the_lock_held_is_written_after_it_not_dropped() {
        let sink = Sink::default();
        let (q, w) = spawn(4096, "test-log", sink.clone()).unwrap();
        assert!(q.push(b"before\n"));
        // As a writer preempted by a SCHED_FIFO cycle thread would: the lock stays held.
        let held = q.shared.ring.lock().unwrap();
        let q2 = q.clone();
        // a three-byte character across the cut
        let long = format!("{}€€€\n", "x".repeat(FALLBACK_LINE_BYTES - 6));
        let pushed =
            std::thread::spawn(move || (q2.push(b"fault latched\n"), q2.push(long.as_bytes())))
                .join()
                .unwrap();
        assert_eq!(pushed, (true, true));
        drop(held);
        assert!(q.push(b"after\n"));
        drop(w);
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(
            lines.contains(&"before") && lines.contains(&"fault latched"),
            "{text}"
        );
        let cut = lines.iter().find(|l| l.starts_with('x')).unwrap();
        // the first € would end at byte 509, past the cut at 508: the line ends before it
        // (and the sink's text is valid UTF-8, or from_utf8 above would have failed)
        assert_eq!(cut.len(), FALLBACK_LINE_BYTES - 6 + "…".len(), "{cut}");
        assert!(cut.ends_with("x…"), "cut before the character: {cut}");
        assert_eq!(q.dropped(), 0);
    }
}

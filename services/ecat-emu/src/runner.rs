//! Running an [`EmulatedSegment`] on its own thread, attached either in-process to `ethercrab`'s
//! `PduTx`/`PduRx` pair (no privileges) or to a network interface through a raw `AF_PACKET`
//! socket (CAP_NET_RAW; a veth pair for tests).
//!
//! The thread answers each frame as soon as `ethercrab` queues it, and between frames polls the
//! segment (application ticks, inputs refresh, process-data watchdog) every
//! [`POLL_INTERVAL`]. In-process, a MainDevice may answer its own frames on its cycle thread
//! ([`EmulatorHandle::serve_now`]) and claim them for the cycle ([`EmulatorHandle::claim`]),
//! so that its answer never waits for the emulator's thread to be scheduled.
//!
//! # Examples
//!
//! ```no_run
//! use arm_ecat_emu::{runner, EmulatedSegment, EscConfig, SimpleAxis};
//! use ethercrab::PduStorage;
//! static STORAGE: PduStorage<16, { PduStorage::element_size(1100) }> = PduStorage::new();
//! let (tx, rx, pdu_loop) = STORAGE.try_split().expect("split once");
//! let segment = EmulatedSegment::new((0..3).map(|i| (EscConfig::default(), SimpleAxis::new(i))));
//! let emulator = runner::spawn_in_process(segment, tx, rx)?;
//! // ... build a MainDevice on `pdu_loop` and talk to three SubDevices ...
//! # let _ = pdu_loop;
//! emulator.with_segment(|s| assert_eq!(s.len(), 3));
//! # Ok::<(), std::io::Error>(())
//! ```

use crate::app::Application;
use crate::segment::EmulatedSegment;
use ethercrab::{PduRx, PduTx};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::task::{Wake, Waker};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// Longest time between two polls of the segment when no frame arrives.
pub const POLL_INTERVAL: Duration = Duration::from_micros(250);

struct Shared<A> {
    segment: Mutex<EmulatedSegment<A>>,
    /// In-process only: `ethercrab`'s side of the PDU loop, served by the emulator's thread
    /// and, through [`EmulatorHandle::serve_now`], by a MainDevice waiting for its answer.
    pdu: Mutex<Option<(PduTx<'static>, PduRx<'static>)>>,
    stop: AtomicBool,
    link_up: AtomicBool,
    /// Frames still to swallow (an injected loss of that many frames).
    drop_frames: AtomicU32,
    /// A frame was answered since the segment was last polled (its inputs not yet refreshed).
    unpolled: AtomicBool,
    /// In-process only: a caller holds a [`Claim`] and answers its own frames; the emulator's
    /// thread keeps off the frames and the segment meanwhile.
    claimed: AtomicBool,
    epoch: Instant,
}

impl<A> Shared<A> {
    /// True if this frame is to be answered: the cable is in and no injected loss is pending
    /// (a pending one is used up by this frame).
    fn answers(&self) -> bool {
        if !self.link_up.load(Ordering::Acquire) {
            return false;
        }
        let dropped = self
            .drop_frames
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| n.checked_sub(1));
        dropped.is_err()
    }

    fn now_ns(&self) -> u64 {
        // Offset so that the emulated clocks never start at zero.
        1_000_000_000 + self.epoch.elapsed().as_nanos() as u64
    }
    fn lock(&self) -> MutexGuard<'_, EmulatedSegment<A>> {
        self.segment.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl<A: Application> Shared<A> {
    /// Processes one frame in place; true if it is to be answered. A frame always reads the
    /// inputs refreshed after the frame before it (its outputs may have stepped the
    /// applications): if no poll came in between, one is made here. The flag is read and
    /// written only under the segment's lock, so a poll on another thread can never be
    /// taken for one made after the last frame.
    fn process(&self, frame: &mut [u8]) -> bool {
        let mut segment = self.lock();
        let now = self.now_ns();
        if self.unpolled.load(Ordering::Acquire) {
            segment.poll(now);
        }
        let ok = segment.process_frame(frame, now).is_ok();
        self.unpolled.store(true, Ordering::Release);
        ok
    }

    /// Advances the applications to now and refreshes the inputs the next frame reads.
    fn poll(&self) {
        let mut segment = self.lock();
        self.unpolled.store(false, Ordering::Release);
        segment.poll(self.now_ns());
    }
}

/// A running emulator thread. Dropping it stops the thread.
pub struct EmulatorHandle<A> {
    shared: Arc<Shared<A>>,
    thread: Option<JoinHandle<()>>,
}

impl<A> EmulatorHandle<A> {
    /// Runs `f` on the segment between two frames (to read a drive model, inject a fault, ...).
    pub fn with_segment<R>(&self, f: impl FnOnce(&mut EmulatedSegment<A>) -> R) -> R {
        f(&mut self.shared.lock())
    }

    /// Cuts (`false`) or restores (`true`) the cable: while cut, frames are swallowed without an
    /// answer, as on a broken line.
    pub fn set_link(&self, up: bool) {
        self.shared.link_up.store(up, Ordering::Release);
    }

    /// Swallows the next `n` frames without an answer (lost frames: the MainDevice times out on
    /// each), then answers again.
    pub fn drop_frames(&self, n: u32) {
        self.shared.drop_frames.store(n, Ordering::Release);
    }

    /// In-process: answers the frames the MainDevice has queued, on the calling thread (the
    /// MainDevice's own cycle thread, while it waits for its answer). The wire then costs no
    /// thread hand-over: on a loaded host the emulator's thread could wake late and the
    /// cycle's answer miss its PDU timeout, which a real wire (microseconds) never does. True
    /// if a frame was answered; false if there was none, or the emulator's thread is serving.
    pub fn serve_now(&self) -> bool
    where
        A: Application,
    {
        let Ok(mut pdu) = self.shared.pdu.try_lock() else {
            return false;
        };
        // The emulator's thread polls between frames (the applications tick and the inputs
        // the next frame reads are refreshed); a frame that comes before it has is polled for
        // as it is answered (`Shared::process`).
        match pdu.as_mut() {
            Some((tx, rx)) => serve_frames(&self.shared, tx, rx),
            None => false,
        }
    }

    /// Claims the frames for the calling thread until the claim is dropped: meanwhile only
    /// [`Self::serve_now`] answers them and the emulator's thread neither serves nor polls. A
    /// MainDevice that answers its own cycle then never waits for that thread, which a loaded
    /// host may deschedule for milliseconds while it holds the frames or the segment (the
    /// cycle would miss its PDU timeout: a lost cycle no real wire makes). A frame still
    /// answers the inputs refreshed after the frame before it (`Shared::process` polls).
    pub fn claim(&self) -> Claim<'_, A> {
        self.shared.claimed.store(true, Ordering::Release);
        // Waits out a pass of the emulator's thread over the frames that began before the
        // claim (it holds this lock for the pass); every later pass sees the claim.
        drop(self.shared.pdu.lock().unwrap_or_else(|p| p.into_inner()));
        Claim { handle: self }
    }

    /// Frames still to be swallowed by [`Self::drop_frames`].
    pub fn frames_to_drop(&self) -> u32 {
        self.shared.drop_frames.load(Ordering::Acquire)
    }

    /// Stops the thread and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

impl<A> Drop for EmulatorHandle<A> {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The frames claimed for one thread; see [`EmulatorHandle::claim`]. Dropping it hands them
/// back to the emulator's thread.
pub struct Claim<'a, A> {
    handle: &'a EmulatorHandle<A>,
}

impl<A> Drop for Claim<'_, A> {
    fn drop(&mut self) {
        self.handle.shared.claimed.store(false, Ordering::Release);
        if let Some(t) = &self.handle.thread {
            // Frames queued outside a claim (a configuration exchange) are the thread's again.
            t.thread().unpark();
        }
    }
}

struct ThreadWaker(Thread);

impl Wake for ThreadWaker {
    fn wake(self: Arc<Self>) {
        self.0.unpark();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        self.0.unpark();
    }
}

/// Largest Ethernet frame handled, bytes.
const MAX_FRAME: usize = 1536;

/// Answers every frame `ethercrab` has queued; true if there was one.
fn serve_frames<A: Application>(
    s: &Shared<A>,
    tx: &mut PduTx<'static>,
    rx: &mut PduRx<'static>,
) -> bool {
    let mut buf = [0u8; MAX_FRAME];
    let mut worked = false;
    while let Some(frame) = tx.next_sendable_frame() {
        let mut n = 0;
        let sent = frame.send_blocking(|data| {
            n = data.len().min(MAX_FRAME);
            buf[..n].copy_from_slice(&data[..n]);
            Ok(data.len())
        });
        worked = true;
        if sent.is_err() || !s.answers() {
            continue;
        }
        if s.process(&mut buf[..n]) {
            let _ = rx.receive_frame(&buf[..n]);
        }
    }
    worked
}

/// Attaches `segment` to `ethercrab`'s PDU loop in-process and runs it on a new thread named
/// `ecat-emu`.
pub fn spawn_in_process<A: Application + Send + 'static>(
    segment: EmulatedSegment<A>,
    tx: PduTx<'static>,
    rx: PduRx<'static>,
) -> std::io::Result<EmulatorHandle<A>> {
    let shared = Arc::new(Shared {
        segment: Mutex::new(segment),
        pdu: Mutex::new(Some((tx, rx))),
        stop: AtomicBool::new(false),
        link_up: AtomicBool::new(true),
        drop_frames: AtomicU32::new(0),
        unpolled: AtomicBool::new(false),
        claimed: AtomicBool::new(false),
        epoch: Instant::now(),
    });
    let s = Arc::clone(&shared);
    let thread = thread::Builder::new()
        .name("ecat-emu".into())
        .spawn(move || {
            let waker = Waker::from(Arc::new(ThreadWaker(thread::current())));
            while !s.stop.load(Ordering::Acquire) {
                if s.claimed.load(Ordering::Acquire) {
                    thread::park_timeout(POLL_INTERVAL);
                    continue;
                }
                let worked = {
                    let mut pdu = s.pdu.lock().unwrap_or_else(|p| p.into_inner());
                    let Some((tx, rx)) = pdu.as_mut() else { break };
                    if tx.should_exit() {
                        break;
                    }
                    tx.replace_waker(&waker);
                    // Read under the lock that `claim` waits for: a claim made since the
                    // check above is seen here.
                    !s.claimed.load(Ordering::Acquire) && serve_frames(&s, tx, rx)
                };
                if !s.claimed.load(Ordering::Acquire) {
                    s.poll();
                }
                if !worked {
                    thread::park_timeout(POLL_INTERVAL);
                }
            }
        })?;
    Ok(EmulatorHandle {
        shared,
        thread: Some(thread),
    })
}

pub use crate::raw_socket::RawSocketOpenError;

/// Serves `segment` on network interface `interface` through a raw socket (Linux, CAP_NET_RAW):
/// every EtherCAT frame arriving from the MainDevice is processed and sent back.
#[cfg(target_os = "linux")]
pub fn spawn_raw_socket<A: Application + Send + 'static>(
    segment: EmulatedSegment<A>,
    interface: &str,
) -> Result<EmulatorHandle<A>, RawSocketOpenError> {
    let socket = crate::raw_socket::RawSocket::open(interface, POLL_INTERVAL)?;
    let shared = Arc::new(Shared {
        segment: Mutex::new(segment),
        pdu: Mutex::new(None),
        stop: AtomicBool::new(false),
        link_up: AtomicBool::new(true),
        drop_frames: AtomicU32::new(0),
        unpolled: AtomicBool::new(false),
        claimed: AtomicBool::new(false),
        epoch: Instant::now(),
    });
    let s = Arc::clone(&shared);
    let thread = thread::Builder::new()
        .name("ecat-emu-raw".into())
        .spawn(move || {
            let mut buf = [0u8; MAX_FRAME];
            while !s.stop.load(Ordering::Acquire) {
                // ppoll: a timeout of POLL_INTERVAL as asked (a socket receive timeout would be
                // rounded up to the kernel's tick, 4 ms at HZ = 250, and the watchdog with it).
                if socket.wait(POLL_INTERVAL).is_err() {
                    thread::sleep(POLL_INTERVAL);
                }
                loop {
                    match socket.try_recv(&mut buf) {
                        Ok(Some(n)) if n > 14 && buf[6] & 0x02 == 0 => {
                            if s.answers() && s.process(&mut buf[..n]) {
                                let _ = socket.send(&buf[..n]);
                            }
                        }
                        Ok(Some(_)) => {}
                        Ok(None) | Err(_) => break,
                    }
                }
                s.poll();
            }
        })
        .map_err(|source| RawSocketOpenError::Io {
            interface: interface.into(),
            source,
        })?;
    Ok(EmulatorHandle {
        shared,
        thread: Some(thread),
    })
}

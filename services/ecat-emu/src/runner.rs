//! Running an [`EmulatedSegment`] on its own thread, attached either in-process to `ethercrab`'s
//! `PduTx`/`PduRx` pair (no privileges) or to a network interface through a raw `AF_PACKET`
//! socket (CAP_NET_RAW; a veth pair for tests).
//!
//! The thread answers each frame as soon as `ethercrab` queues it, and between frames polls the
//! segment (application ticks, inputs refresh, process-data watchdog) every
//! [`POLL_INTERVAL`].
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
    stop: AtomicBool,
    link_up: AtomicBool,
    /// Frames still to swallow (an injected loss of that many frames).
    drop_frames: AtomicU32,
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

/// Attaches `segment` to `ethercrab`'s PDU loop in-process and runs it on a new thread named
/// `ecat-emu`.
pub fn spawn_in_process<A: Application + Send + 'static>(
    segment: EmulatedSegment<A>,
    mut tx: PduTx<'static>,
    mut rx: PduRx<'static>,
) -> std::io::Result<EmulatorHandle<A>> {
    let shared = Arc::new(Shared {
        segment: Mutex::new(segment),
        stop: AtomicBool::new(false),
        link_up: AtomicBool::new(true),
        drop_frames: AtomicU32::new(0),
        epoch: Instant::now(),
    });
    let s = Arc::clone(&shared);
    let thread = thread::Builder::new()
        .name("ecat-emu".into())
        .spawn(move || {
            let waker = Waker::from(Arc::new(ThreadWaker(thread::current())));
            let mut buf = [0u8; MAX_FRAME];
            while !s.stop.load(Ordering::Acquire) && !tx.should_exit() {
                tx.replace_waker(&waker);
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
                    let now = s.now_ns();
                    let ok = s.lock().process_frame(&mut buf[..n], now).is_ok();
                    if ok {
                        let _ = rx.receive_frame(&buf[..n]);
                    }
                }
                let now = s.now_ns();
                s.lock().poll(now);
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

/// Why the raw-socket emulator could not start.
#[derive(Debug, thiserror::Error)]
pub enum RawSocketOpenError {
    /// The process lacks CAP_NET_RAW (or root).
    #[error(
        "opening a raw socket on {interface:?} needs CAP_NET_RAW: run as root or grant it with \
         `setcap cap_net_raw,cap_net_admin+ep <binary>` ({source})"
    )]
    NotPermitted {
        /// Interface name.
        interface: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The interface does not exist.
    #[error("network interface {interface:?} not found")]
    NoSuchInterface {
        /// Interface name.
        interface: String,
    },
    /// Any other socket error.
    #[error("raw socket on {interface:?}: {source}")]
    Io {
        /// Interface name.
        interface: String,
        /// The OS error.
        source: std::io::Error,
    },
}

#[cfg(target_os = "linux")]
mod raw {
    use super::RawSocketOpenError;
    use std::ffi::CString;
    use std::io;

    pub struct RawSocket(libc::c_int);

    impl Drop for RawSocket {
        fn drop(&mut self) {
            // SAFETY: the descriptor is owned by this struct and closed once.
            unsafe { libc::close(self.0) };
        }
    }

    impl RawSocket {
        pub fn open(interface: &str) -> Result<Self, RawSocketOpenError> {
            let io_err = |source| RawSocketOpenError::Io {
                interface: interface.into(),
                source,
            };
            let name =
                CString::new(interface).map_err(|_| RawSocketOpenError::NoSuchInterface {
                    interface: interface.into(),
                })?;
            // SAFETY: plain FFI calls with valid arguments; results are checked.
            let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
            if index == 0 {
                return Err(RawSocketOpenError::NoSuchInterface {
                    interface: interface.into(),
                });
            }
            let proto = (super::super::segment::ETHERTYPE_ETHERCAT).to_be() as libc::c_int;
            // SAFETY: as above.
            let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW, proto) };
            if fd < 0 {
                let e = io::Error::last_os_error();
                return Err(if e.kind() == io::ErrorKind::PermissionDenied {
                    RawSocketOpenError::NotPermitted {
                        interface: interface.into(),
                        source: e,
                    }
                } else {
                    io_err(e)
                });
            }
            let sock = Self(fd);
            // SAFETY: sockaddr_ll is plain data; zeroed is a valid initial value.
            let mut addr: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            addr.sll_family = libc::AF_PACKET as u16;
            addr.sll_protocol = (super::super::segment::ETHERTYPE_ETHERCAT).to_be();
            addr.sll_ifindex = index as i32;
            // SAFETY: addr is a valid sockaddr_ll of the given size.
            let r = unsafe {
                libc::bind(
                    fd,
                    &addr as *const libc::sockaddr_ll as *const libc::sockaddr,
                    std::mem::size_of::<libc::sockaddr_ll>() as u32,
                )
            };
            if r < 0 {
                return Err(io_err(io::Error::last_os_error()));
            }
            let tv = libc::timeval {
                tv_sec: 0,
                tv_usec: super::POLL_INTERVAL.as_micros() as libc::suseconds_t,
            };
            // SAFETY: tv is a valid timeval.
            unsafe {
                libc::setsockopt(
                    fd,
                    libc::SOL_SOCKET,
                    libc::SO_RCVTIMEO,
                    &tv as *const libc::timeval as *const libc::c_void,
                    std::mem::size_of::<libc::timeval>() as u32,
                )
            };
            Ok(sock)
        }

        /// Receives one incoming frame (outgoing copies are skipped); `Ok(None)` on timeout.
        pub fn recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
            // SAFETY: as above.
            let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            let mut len = std::mem::size_of::<libc::sockaddr_ll>() as u32;
            // SAFETY: buf and from are valid for the sizes passed.
            let n = unsafe {
                libc::recvfrom(
                    self.0,
                    buf.as_mut_ptr() as *mut libc::c_void,
                    buf.len(),
                    0,
                    &mut from as *mut libc::sockaddr_ll as *mut libc::sockaddr,
                    &mut len,
                )
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                return match e.kind() {
                    io::ErrorKind::WouldBlock
                    | io::ErrorKind::TimedOut
                    | io::ErrorKind::Interrupted => Ok(None),
                    _ => Err(e),
                };
            }
            if from.sll_pkttype == libc::PACKET_OUTGOING {
                return Ok(None);
            }
            Ok(Some(n as usize))
        }

        pub fn send(&self, frame: &[u8]) -> io::Result<()> {
            // SAFETY: frame is valid for its length.
            let n = unsafe {
                libc::send(
                    self.0,
                    frame.as_ptr() as *const libc::c_void,
                    frame.len(),
                    0,
                )
            };
            if n < 0 {
                Err(io::Error::last_os_error())
            } else {
                Ok(())
            }
        }
    }
}

/// Serves `segment` on network interface `interface` through a raw socket (Linux, CAP_NET_RAW):
/// every EtherCAT frame arriving from the MainDevice is processed and sent back.
#[cfg(target_os = "linux")]
pub fn spawn_raw_socket<A: Application + Send + 'static>(
    segment: EmulatedSegment<A>,
    interface: &str,
) -> Result<EmulatorHandle<A>, RawSocketOpenError> {
    let socket = raw::RawSocket::open(interface)?;
    let shared = Arc::new(Shared {
        segment: Mutex::new(segment),
        stop: AtomicBool::new(false),
        link_up: AtomicBool::new(true),
        drop_frames: AtomicU32::new(0),
        epoch: Instant::now(),
    });
    let s = Arc::clone(&shared);
    let thread = thread::Builder::new()
        .name("ecat-emu-raw".into())
        .spawn(move || {
            let mut buf = [0u8; MAX_FRAME];
            while !s.stop.load(Ordering::Acquire) {
                match socket.recv(&mut buf) {
                    Ok(Some(n)) if n > 14 && buf[6] & 0x02 == 0 => {
                        if s.answers() {
                            let now = s.now_ns();
                            let ok = s.lock().process_frame(&mut buf[..n], now).is_ok();
                            if ok {
                                let _ = socket.send(&buf[..n]);
                            }
                        }
                    }
                    Ok(_) => {}
                    Err(_) => thread::sleep(POLL_INTERVAL),
                }
                let now = s.now_ns();
                s.lock().poll(now);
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

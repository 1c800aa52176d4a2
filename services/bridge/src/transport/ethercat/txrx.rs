//! The MainDevice's frames on a NIC: a TX thread and an RX thread over one raw socket
//! ([`arm_ecat_emu::raw_socket::RawSocket`]), instead of ethercrab's `std::tx_rx_task`.
//!
//! Why not ethercrab's task: the cyclic exchange gives a frame up after `pdu_timeout_s` (≤ the
//! cycle) and counts the cycle lost; ethercrab's task ends at the first answer that arrives for
//! a frame already given up ("invalid PDU index"), and from then on no frame is sent or
//! received: one answer 1 ms late took the whole line down to a bus loss, and the bus could not
//! even be shut down (found over a veth pair on a loaded host, where the SubDevices answer from
//! another process). Here such an answer is dropped and counted; the cycle it belonged to was
//! already counted lost, as `bus_loss_cycles` expects.
//!
//! One thread (`ecat-txrx`) sends every frame ethercrab queues, then waits on the socket for
//! answers or for ethercrab's waker (which wakes the socket's eventfd), and hands every frame
//! received to ethercrab; what ethercrab refuses (late, foreign, damaged) is counted in
//! [`TxRxCounters::refused_frames`]. Sending and receiving stay on one thread, in that order, as
//! in ethercrab's task: an answer is never handed over before its frame is marked sent (with
//! a TX and an RX thread, a SubDevice that answers within microseconds raced the TX thread).
//!
//! The thread takes the cycle thread's real-time settings one priority above it, as ethercrab's
//! task did. It does not allocate per frame.

use crate::transport::TransportOpenError;
use arm_ecat_emu::raw_socket::{RawSocket, RawSocketOpenError};
use arm_runtime::realtime::ThreadRt;
use ethercrab::{PduRx, PduTx};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::task::{Wake, Waker};
use std::thread;
use std::time::Duration;

/// How long the thread waits without a frame or a wake-up before it looks whether to stop.
const IDLE: Duration = Duration::from_millis(10);
/// Largest Ethernet frame received, bytes.
const MAX_FRAME: usize = 2048;

/// Counters of the TX/RX thread.
#[derive(Debug, Default)]
pub struct TxRxCounters {
    /// Frames sent.
    pub sent_frames: AtomicU64,
    /// Frames that could not be sent (the OS refused them).
    pub send_errors: AtomicU64,
    /// EtherCAT frames received that ethercrab refused: answers to frames already given up
    /// (late), or frames that were not its own.
    pub refused_frames: AtomicU64,
}

/// ethercrab's TX waker: wakes the thread waiting on the socket.
struct WakeSocket(Arc<RawSocket>);

impl Wake for WakeSocket {
    fn wake(self: Arc<Self>) {
        self.0.wake();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        self.0.wake();
    }
}

fn open_error(interface: &str, e: RawSocketOpenError) -> TransportOpenError {
    let io = match e {
        RawSocketOpenError::NotPermitted { source, .. } | RawSocketOpenError::Io { source, .. } => {
            source
        }
        RawSocketOpenError::NoSuchInterface { .. } => {
            std::io::Error::from_raw_os_error(19) // ENODEV
        }
    };
    super::interface_error(interface, &io)
}

/// Starts the TX/RX thread (`ecat-txrx`) for ethercrab's `tx`/`rx` on `interface`, with the
/// real-time settings `rt`. It runs until ethercrab asks it to exit.
pub fn spawn(
    interface: &str,
    mut tx: PduTx<'static>,
    mut rx: PduRx<'static>,
    rt: ThreadRt,
) -> Result<Arc<TxRxCounters>, TransportOpenError> {
    let socket = Arc::new(RawSocket::open(interface, IDLE).map_err(|e| open_error(interface, e))?);
    let counters = Arc::new(TxRxCounters::default());
    let c = Arc::clone(&counters);
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
    thread::Builder::new()
        .name("ecat-txrx".into())
        .spawn(move || {
            let applied = rt.apply_to_current_thread("ecat-txrx");
            let ok = applied.is_ok();
            let _ = ready_tx.send(applied);
            if ok {
                serve(&socket, &mut tx, &mut rx, &c);
            }
        })
        .map_err(|e| TransportOpenError::Other(format!("tx/rx thread: {e}")))?;
    ready_rx
        .recv()
        .map_err(|_| TransportOpenError::Other("tx/rx thread ended at start".into()))?
        .map_err(|e| TransportOpenError::Other(e.to_string()))?;
    Ok(counters)
}

fn serve(
    socket: &Arc<RawSocket>,
    tx: &mut PduTx<'static>,
    rx: &mut PduRx<'static>,
    c: &TxRxCounters,
) {
    let waker = Waker::from(Arc::new(WakeSocket(Arc::clone(socket))));
    let mut buf = [0u8; MAX_FRAME];
    while !tx.should_exit() {
        tx.replace_waker(&waker);
        let mut failed = false;
        while let Some(frame) = tx.next_sendable_frame() {
            let sent = frame.send_blocking(|data| {
                socket
                    .send(data)
                    .map(|()| data.len())
                    .map_err(|_| ethercrab::error::Error::SendFrame)
            });
            if sent.is_ok() {
                c.sent_frames.fetch_add(1, Ordering::Relaxed);
            } else {
                // The frame stays queued: retried after the wait below.
                c.send_errors.fetch_add(1, Ordering::Relaxed);
                failed = true;
                break;
            }
        }
        let wait = if failed {
            Duration::from_millis(1)
        } else {
            IDLE
        };
        if socket.wait(wait).is_err() {
            thread::sleep(Duration::from_millis(1));
        }
        while let Ok(Some(n)) = socket.try_recv(&mut buf) {
            if rx.receive_frame(&buf[..n]).is_err()
                && c.refused_frames.fetch_add(1, Ordering::Relaxed) == 0
            {
                tracing::warn!(
                    "EtherCAT: an answer to a frame already given up (late) was dropped; its \
                     cycle was counted lost"
                );
            }
        }
    }
}

//! [`RawSocket`]: an `AF_PACKET` raw socket bound to one network interface for EtherType
//! 0x88A4 (Linux; root or CAP_NET_RAW). The emulator's raw-socket runner serves frames on it,
//! and the bridge's MainDevice uses it for its own TX/RX threads (ethercrab's `tx_rx_task` ends
//! at the first answer to a frame it has already given up, so one late answer would take the
//! whole line down).
//!
//! Receiving waits at most the timeout given at [`RawSocket::open`]; the frames the socket's
//! own host sent are skipped. A thread that both sends and receives waits in
//! [`RawSocket::wait`] for a frame or a [`RawSocket::wake`] from another thread (an eventfd).

/// Why a raw socket could not be opened.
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
pub use linux::{RawSocket, Readiness};

#[cfg(target_os = "linux")]
mod linux {
    use super::RawSocketOpenError;
    use crate::segment::ETHERTYPE_ETHERCAT;
    use std::ffi::CString;
    use std::io;
    use std::time::Duration;

    /// An `AF_PACKET` socket on one interface, EtherCAT frames only; see the module doc.
    #[derive(Debug)]
    pub struct RawSocket {
        fd: libc::c_int,
        /// The eventfd of [`RawSocket::wake`].
        wake_fd: libc::c_int,
    }

    impl Drop for RawSocket {
        fn drop(&mut self) {
            // SAFETY: the descriptors are owned by this struct and closed once.
            unsafe {
                libc::close(self.fd);
                libc::close(self.wake_fd);
            }
        }
    }

    /// One `recvfrom`.
    enum Got {
        Frame(usize),
        Nothing,
        /// A frame this host sent (seen by a packet socket too).
        Outgoing,
    }

    /// What [`RawSocket::wait`] returned for.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct Readiness {
        /// A frame can be received.
        pub frame: bool,
        /// [`RawSocket::wake`] was called.
        pub woken: bool,
    }

    impl RawSocket {
        /// Opens the socket on `interface`; [`Self::recv`] waits at most `recv_timeout`, rounded
        /// up by the kernel to its tick (4 ms at HZ = 250): wait with [`Self::wait`] for less.
        pub fn open(interface: &str, recv_timeout: Duration) -> Result<Self, RawSocketOpenError> {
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
            let proto = ETHERTYPE_ETHERCAT.to_be() as libc::c_int;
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
            // SAFETY: plain FFI call; the result is checked.
            let wake_fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
            if wake_fd < 0 {
                let e = io::Error::last_os_error();
                // SAFETY: fd was opened above and is not owned by anything else yet.
                unsafe { libc::close(fd) };
                return Err(io_err(e));
            }
            let sock = Self { fd, wake_fd };
            // SAFETY: sockaddr_ll is plain data; zeroed is a valid initial value.
            let mut addr: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            addr.sll_family = libc::AF_PACKET as u16;
            addr.sll_protocol = ETHERTYPE_ETHERCAT.to_be();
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
            let timeout = recv_timeout.max(Duration::from_micros(1));
            let tv = libc::timeval {
                tv_sec: timeout.as_secs() as libc::time_t,
                tv_usec: timeout.subsec_micros() as libc::suseconds_t,
            };
            // SAFETY: tv is a valid timeval.
            let r = unsafe {
                libc::setsockopt(
                    fd,
                    libc::SOL_SOCKET,
                    libc::SO_RCVTIMEO,
                    &tv as *const libc::timeval as *const libc::c_void,
                    std::mem::size_of::<libc::timeval>() as u32,
                )
            };
            if r < 0 {
                return Err(io_err(io::Error::last_os_error()));
            }
            Ok(sock)
        }

        /// Receives one incoming frame into `buf`; `Ok(None)` on timeout, on a signal, or for
        /// a frame this host sent.
        pub fn recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
            Ok(match self.recv_with(buf, 0)? {
                Got::Frame(n) => Some(n),
                Got::Nothing | Got::Outgoing => None,
            })
        }

        /// Receives one incoming frame into `buf` if one is queued, without waiting (frames
        /// this host sent are skipped); `Ok(None)` if none is.
        pub fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
            loop {
                match self.recv_with(buf, libc::MSG_DONTWAIT)? {
                    Got::Frame(n) => return Ok(Some(n)),
                    Got::Nothing => return Ok(None),
                    Got::Outgoing => {}
                }
            }
        }

        /// Waits up to `timeout` for a frame to receive or a [`Self::wake`]; consumes the
        /// wake-up.
        pub fn wait(&self, timeout: Duration) -> io::Result<Readiness> {
            let mut fds = [
                libc::pollfd {
                    fd: self.fd,
                    events: libc::POLLIN,
                    revents: 0,
                },
                libc::pollfd {
                    fd: self.wake_fd,
                    events: libc::POLLIN,
                    revents: 0,
                },
            ];
            // ppoll, not poll: the timeout is kept to the nanosecond (poll's is in ms).
            let ts = libc::timespec {
                tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
                tv_nsec: timeout.subsec_nanos() as libc::c_long,
            };
            // SAFETY: fds is a valid array of two pollfd, ts a valid timespec, no signal mask.
            let n = unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &ts, std::ptr::null()) };
            if n < 0 {
                let e = io::Error::last_os_error();
                return if e.kind() == io::ErrorKind::Interrupted {
                    Ok(Readiness::default())
                } else {
                    Err(e)
                };
            }
            let woken = fds[1].revents & libc::POLLIN != 0;
            if woken {
                let mut v = 0u64;
                // SAFETY: reads 8 bytes into v (non-blocking eventfd).
                unsafe { libc::read(self.wake_fd, &mut v as *mut u64 as *mut libc::c_void, 8) };
            }
            Ok(Readiness {
                frame: fds[0].revents & libc::POLLIN != 0,
                woken,
            })
        }

        /// Wakes a thread in [`Self::wait`] (or its next call); callable from any thread.
        pub fn wake(&self) {
            let v = 1u64;
            // SAFETY: writes 8 bytes from v (non-blocking eventfd; a full counter only means
            // a wake-up is already pending).
            unsafe { libc::write(self.wake_fd, &v as *const u64 as *const libc::c_void, 8) };
        }

        /// `recvfrom` with `flags`.
        fn recv_with(&self, buf: &mut [u8], flags: libc::c_int) -> io::Result<Got> {
            // SAFETY: as above.
            let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            let mut len = std::mem::size_of::<libc::sockaddr_ll>() as u32;
            // SAFETY: buf and from are valid for the sizes passed.
            let n = unsafe {
                libc::recvfrom(
                    self.fd,
                    buf.as_mut_ptr() as *mut libc::c_void,
                    buf.len(),
                    flags,
                    &mut from as *mut libc::sockaddr_ll as *mut libc::sockaddr,
                    &mut len,
                )
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                return match e.kind() {
                    io::ErrorKind::WouldBlock
                    | io::ErrorKind::TimedOut
                    | io::ErrorKind::Interrupted => Ok(Got::Nothing),
                    _ => Err(e),
                };
            }
            if from.sll_pkttype == libc::PACKET_OUTGOING {
                return Ok(Got::Outgoing);
            }
            Ok(Got::Frame(n as usize))
        }

        /// Sends one whole Ethernet frame.
        pub fn send(&self, frame: &[u8]) -> io::Result<()> {
            // SAFETY: frame is valid for its length.
            let n = unsafe {
                libc::send(
                    self.fd,
                    frame.as_ptr() as *const libc::c_void,
                    frame.len(),
                    0,
                )
            };
            if n < 0 {
                Err(io::Error::last_os_error())
            } else if n as usize != frame.len() {
                Err(io::Error::new(
                    io::ErrorKind::WriteZero,
                    format!("sent {n} of {} bytes", frame.len()),
                ))
            } else {
                Ok(())
            }
        }
    }
}

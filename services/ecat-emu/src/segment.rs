//! A line of emulated ESCs and the EtherCAT frame processing of a real ring.
//!
//! A frame (EtherType 0x88A4) passes the ESCs in line order; each ESC processes every datagram
//! in turn, as the hardware does on the fly:
//!
//! | command | addressed when | data | working counter |
//! |---|---|---|---|
//! | APRD/APWR/APRW (1/2/3) | position field is 0 on arrival (each ESC increments it) | read replaces / write | +1 read, +1 write, +3 both |
//! | FPRD/FPWR/FPRW (4/5/6) | position field equals the configured station address | as above | as above |
//! | BRD/BWR/BRW (7/8/9) | always (position incremented) | reads are OR-ed | +1 per ESC |
//! | LRD/LWR/LRW (10/11/12) | an enabled FMMU overlaps the logical range | through the FMMU | +1 read, +1 write (LRW: +2) |
//! | ARMW/FRMW (13/14) | the addressed ESC reads, all others write | | +1 per ESC |
//!
//! The returned frame carries the source MAC with the locally-administered bit set, as the first
//! SubDevice of a real line does (`ethercrab` ignores frames that still carry its own address).
//!
//! # Examples
//!
//! ```
//! use arm_ecat_emu::{EmulatedSegment, EscConfig, SimpleAxis};
//! let mut seg = EmulatedSegment::new((0..2).map(|i| (EscConfig::default(), SimpleAxis::new(i))));
//! assert_eq!(seg.len(), 2);
//! seg.poll(0);
//! ```

use crate::app::Application;
use crate::esc::{Esc, EscConfig};

/// EtherType of EtherCAT frames.
pub const ETHERTYPE_ETHERCAT: u16 = 0x88a4;

/// Modelled forwarding delay of one ESC (port to port), ns.
const HOP_NS: u64 = 600;

/// Why a frame was not processed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameProcessError {
    /// The frame is shorter than the Ethernet and EtherCAT headers, or a datagram runs past its
    /// end.
    #[error("frame truncated at byte {offset} (length {len})")]
    Truncated {
        /// Byte offset where the next header or datagram was expected.
        offset: usize,
        /// Frame length, bytes.
        len: usize,
    },
    /// The EtherType is not 0x88A4.
    #[error("not an EtherCAT frame: ethertype {0:#06x}")]
    NotEthercat(u16),
    /// The EtherCAT header does not announce DL PDUs (type 1).
    #[error("unsupported EtherCAT frame type {0}")]
    UnsupportedType(u8),
}

/// A line of emulated SubDevices, all with the same application type `A` (use
/// `Box<dyn Application + Send>` for a mixed line).
pub struct EmulatedSegment<A> {
    escs: Vec<Esc<A>>,
    frames: u64,
    reachable: usize,
}

impl<A: Application> EmulatedSegment<A> {
    /// Builds a line from `(config, application)` pairs, in wiring order (index 0 is next to the
    /// MainDevice).
    pub fn new(devices: impl IntoIterator<Item = (EscConfig, A)>) -> Self {
        let mut escs: Vec<Esc<A>> = devices
            .into_iter()
            .enumerate()
            .map(|(i, (c, a))| Esc::new(c, a, 1_000_000_007 * (i as u64 + 1)))
            .collect();
        let n = escs.len();
        for (i, esc) in escs.iter_mut().enumerate() {
            esc.set_links(i + 1 < n);
        }
        Self {
            escs,
            frames: 0,
            reachable: n,
        }
    }

    /// Breaks the line after the first `n` ESCs (`None` repairs it): ESC `n − 1` closes its
    /// port 1 and loops frames back, so the ESCs behind the break see nothing and the working
    /// counter only counts the first `n` — as a cable pulled between two drives.
    pub fn break_line_after(&mut self, n: Option<usize>) {
        let len = self.escs.len();
        self.reachable = n.unwrap_or(len).min(len);
        let reachable = self.reachable;
        for (i, esc) in self.escs.iter_mut().enumerate() {
            esc.set_links(i + 1 < reachable);
        }
    }

    /// Number of SubDevices.
    pub fn len(&self) -> usize {
        self.escs.len()
    }

    /// Whether the line is empty.
    pub fn is_empty(&self) -> bool {
        self.escs.is_empty()
    }

    /// ESC `i` in line order.
    pub fn esc(&self, i: usize) -> &Esc<A> {
        &self.escs[i]
    }

    /// ESC `i` in line order, mutably.
    pub fn esc_mut(&mut self, i: usize) -> &mut Esc<A> {
        &mut self.escs[i]
    }

    /// All ESCs in line order.
    pub fn escs(&self) -> &[Esc<A>] {
        &self.escs
    }

    /// Frames processed so far.
    pub fn frames_processed(&self) -> u64 {
        self.frames
    }

    /// Advances every application to `now_ns` and runs the ESC watchdogs (see [`Esc::poll`]).
    pub fn poll(&mut self, now_ns: u64) {
        for esc in &mut self.escs {
            esc.poll(now_ns);
        }
    }

    /// Processes one Ethernet frame in place, as it would come back from the end of the line,
    /// at host time `now_ns`.
    pub fn process_frame(
        &mut self,
        frame: &mut [u8],
        now_ns: u64,
    ) -> Result<(), FrameProcessError> {
        let len = frame.len();
        if len < 16 {
            return Err(FrameProcessError::Truncated { offset: 0, len });
        }
        let ethertype = u16::from_be_bytes([frame[12], frame[13]]);
        if ethertype != ETHERTYPE_ETHERCAT {
            return Err(FrameProcessError::NotEthercat(ethertype));
        }
        let header = u16::from_le_bytes([frame[14], frame[15]]);
        let kind = (header >> 12) as u8;
        if kind != 1 {
            return Err(FrameProcessError::UnsupportedType(kind));
        }
        let payload_len = usize::from(header & 0x07ff);
        let end = 16 + payload_len;
        if end > len {
            return Err(FrameProcessError::Truncated { offset: 16, len });
        }
        // Validate the datagram chain once before touching any ESC.
        let mut offsets = [0usize; 64];
        let mut count = 0;
        let mut off = 16;
        loop {
            if off + 12 > end || count == offsets.len() {
                return Err(FrameProcessError::Truncated { offset: off, len });
            }
            let lf = u16::from_le_bytes([frame[off + 6], frame[off + 7]]);
            let dlen = usize::from(lf & 0x07ff);
            if off + 10 + dlen + 2 > end {
                return Err(FrameProcessError::Truncated { offset: off, len });
            }
            offsets[count] = off;
            count += 1;
            off += 10 + dlen + 2;
            if lf & 0x8000 == 0 {
                break;
            }
        }
        let n = self.reachable as u64;
        for (pos, esc) in self.escs.iter_mut().enumerate().take(self.reachable) {
            let p = pos as u64;
            let port0 = now_ns + p * HOP_NS;
            let port1 = (p + 1 < n).then(|| now_ns + (2 * (n - 1) - p) * HOP_NS + HOP_NS / 2);
            esc.set_frame_times(port0, port1);
            for &o in &offsets[..count] {
                process_datagram(esc, &mut frame[o..], now_ns);
            }
        }
        // Returned by the line: locally administered source address.
        frame[6] |= 0x02;
        self.frames += 1;
        Ok(())
    }
}

fn process_datagram<A: Application>(esc: &mut Esc<A>, d: &mut [u8], now_ns: u64) {
    let cmd = d[0];
    let adp = u16::from_le_bytes([d[2], d[3]]);
    let ado = u16::from_le_bytes([d[4], d[5]]) as usize;
    let laddr = u32::from_le_bytes([d[2], d[3], d[4], d[5]]);
    let dlen = usize::from(u16::from_le_bytes([d[6], d[7]]) & 0x07ff);
    let (head, rest) = d.split_at_mut(10);
    let (data, tail) = rest.split_at_mut(dlen);
    let mut wkc = u16::from_le_bytes([tail[0], tail[1]]);
    let bump_adp = |head: &mut [u8]| {
        let v = adp.wrapping_add(1).to_le_bytes();
        head[2] = v[0];
        head[3] = v[1];
    };
    match cmd {
        // APRD, APWR, APRW
        1..=3 => {
            if adp == 0 {
                wkc += register_access(esc, cmd - 1 + 4, ado, data, false, now_ns);
            }
            bump_adp(head);
        }
        // FPRD, FPWR, FPRW
        4..=6 if adp == esc.station_address() => {
            wkc += register_access(esc, cmd, ado, data, false, now_ns);
        }
        // BRD, BWR, BRW
        7..=9 => {
            wkc += register_access(esc, cmd - 7 + 4, ado, data, true, now_ns);
            bump_adp(head);
        }
        // LRD, LWR, LRW
        10..=12 => wkc += esc.logical(cmd, laddr, data, now_ns),
        // ARMW
        13 => {
            let op = if adp == 0 { 4 } else { 5 };
            wkc += register_access(esc, op, ado, data, false, now_ns);
            bump_adp(head);
        }
        // FRMW
        14 => {
            let op = if adp == esc.station_address() { 4 } else { 5 };
            wkc += register_access(esc, op, ado, data, false, now_ns);
        }
        _ => {}
    }
    tail[..2].copy_from_slice(&wkc.to_le_bytes());
}

/// `op`: 4 = read, 5 = write, 6 = read-write (the original data is written, the memory
/// returned).
fn register_access<A: Application>(
    esc: &mut Esc<A>,
    op: u8,
    ado: usize,
    data: &mut [u8],
    broadcast: bool,
    now_ns: u64,
) -> u16 {
    match op {
        4 => u16::from(esc.read(ado, data, broadcast, now_ns)),
        5 => u16::from(esc.write(ado, data, now_ns)),
        _ => {
            let mut scratch = [0u8; 1500];
            let n = data.len().min(scratch.len());
            scratch[..n].copy_from_slice(&data[..n]);
            let mut wkc = 0;
            if esc.read(ado, &mut data[..n], broadcast, now_ns) {
                wkc += 1;
            }
            if esc.write(ado, &scratch[..n], now_ns) {
                wkc += 2;
            }
            wkc
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::{al_code, AlState};
    use crate::SimpleAxis;

    fn sut(n: u32) -> EmulatedSegment<SimpleAxis> {
        EmulatedSegment::new((0..n).map(|i| (EscConfig::default(), SimpleAxis::new(i))))
    }

    /// One frame with one datagram; returns (data, wkc, frame) after the line processed it.
    fn exchange(
        seg: &mut EmulatedSegment<SimpleAxis>,
        cmd: u8,
        adp: u16,
        ado: u16,
        data: &[u8],
    ) -> (Vec<u8>, u16, Vec<u8>) {
        let mut f = vec![0xffu8; 6];
        f.extend_from_slice(&[0x10; 6]);
        f.extend_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        let payload = (10 + data.len() + 2) as u16;
        f.extend_from_slice(&(payload | 0x1000).to_le_bytes());
        f.extend_from_slice(&[cmd, 0x01]);
        f.extend_from_slice(&adp.to_le_bytes());
        f.extend_from_slice(&ado.to_le_bytes());
        f.extend_from_slice(&(data.len() as u16).to_le_bytes());
        f.extend_from_slice(&[0, 0]);
        f.extend_from_slice(data);
        f.extend_from_slice(&[0, 0]);
        seg.process_frame(&mut f, 1_000_000).expect("valid frame");
        let d = f[26..26 + data.len()].to_vec();
        let w = u16::from_le_bytes([f[26 + data.len()], f[27 + data.len()]]);
        (d, w, f)
    }

    #[test]
    fn a_broadcast_read_counts_every_subdevice_and_marks_the_frame_as_returned() {
        let mut sut = sut(3);
        let (data, wkc, frame) = exchange(&mut sut, 7, 0, 0x0000, &[0]);
        assert_eq!(wkc, 3);
        assert_eq!(data, vec![0x11], "ESC type, OR-ed");
        assert_eq!(frame[6], 0x12, "locally administered source address");
        assert_eq!(
            u16::from_le_bytes([frame[18], frame[19]]),
            3,
            "position field incremented"
        );
    }

    #[test]
    fn auto_increment_addresses_the_subdevice_at_that_position_only() {
        let mut sut = sut(3);
        let (_, wkc, _) = exchange(
            &mut sut,
            2,
            0u16.wrapping_sub(1),
            0x0010,
            &0x1001u16.to_le_bytes(),
        );
        assert_eq!(wkc, 1);
        assert_eq!(sut.esc(1).station_address(), 0x1001);
        assert_eq!(sut.esc(0).station_address(), 0);
        let (data, wkc, _) = exchange(&mut sut, 4, 0x1001, 0x0130, &[0, 0]);
        assert_eq!((data, wkc), (vec![1, 0], 1), "FPRD of AL status: INIT");
    }

    #[test]
    fn a_broken_line_counts_only_the_subdevices_before_the_break() {
        let mut sut = sut(4);
        sut.break_line_after(Some(2));
        let (_, wkc, _) = exchange(&mut sut, 7, 0, 0x0000, &[0]);
        assert_eq!(wkc, 2);
        sut.break_line_after(None);
        let (_, wkc, _) = exchange(&mut sut, 7, 0, 0x0000, &[0]);
        assert_eq!(wkc, 4);
    }

    #[test]
    fn a_pre_op_request_without_mailbox_sync_managers_is_refused() {
        let mut sut = sut(1);
        let (_, wkc, _) = exchange(&mut sut, 8, 0, 0x0120, &[0x02, 0]);
        assert_eq!(wkc, 1);
        assert_eq!(sut.esc(0).al_state(), AlState::Init);
        assert!(sut.esc(0).al_error());
        assert_eq!(sut.esc(0).al_status_code(), al_code::INVALID_MAILBOX_CONFIG);
        // Going up is blocked until the error is acknowledged; INIT + ack clears it.
        exchange(&mut sut, 8, 0, 0x0120, &[0x11, 0]);
        assert!(!sut.esc(0).al_error());
    }

    fn sm(start: u16, len: u16, control: u8) -> Vec<u8> {
        let mut v = start.to_le_bytes().to_vec();
        v.extend_from_slice(&len.to_le_bytes());
        v.extend_from_slice(&[control, 0, 1, 0]);
        v
    }

    #[test]
    fn a_safe_op_request_with_an_outputs_length_unlike_the_mapping_is_refused_with_0x001d() {
        let mut sut = sut(1);
        let c = EscConfig::default();
        exchange(
            &mut sut,
            8,
            0,
            0x0800,
            &sm(c.mailbox_out_start, c.mailbox_size, 0x26),
        );
        exchange(
            &mut sut,
            8,
            0,
            0x0808,
            &sm(c.mailbox_in_start, c.mailbox_size, 0x22),
        );
        exchange(&mut sut, 8, 0, 0x0120, &[0x02, 0]);
        assert_eq!(sut.esc(0).al_state(), AlState::PreOp);
        // SimpleAxis maps 6 output bytes and 10 input bytes by default; give SM2 5.
        exchange(&mut sut, 8, 0, 0x0810, &sm(c.outputs_start, 5, 0x64));
        exchange(&mut sut, 8, 0, 0x0818, &sm(c.inputs_start, 10, 0x20));
        exchange(&mut sut, 8, 0, 0x0120, &[0x04, 0]);
        assert_eq!(sut.esc(0).al_state(), AlState::PreOp);
        assert_eq!(sut.esc(0).al_status_code(), al_code::INVALID_OUTPUT_CONFIG);
        // With the right length it goes.
        exchange(&mut sut, 8, 0, 0x0810, &sm(c.outputs_start, 6, 0x64));
        exchange(&mut sut, 8, 0, 0x0120, &[0x14, 0]);
        assert_eq!(sut.esc(0).al_state(), AlState::SafeOp);
        assert!(!sut.esc(0).al_error());
    }

    #[test]
    fn a_truncated_frame_is_rejected_without_touching_the_line() {
        let mut sut = sut(1);
        let mut f = vec![0u8; 20];
        f[12..14].copy_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        f[14..16].copy_from_slice(&(0x1000u16 | 40).to_le_bytes());
        assert!(matches!(
            sut.process_frame(&mut f, 0),
            Err(FrameProcessError::Truncated { .. })
        ));
        assert_eq!(sut.frames_processed(), 0);
    }
}

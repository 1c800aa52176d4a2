//! One emulated EtherCAT SubDevice controller (ESC): a flat register and process-RAM space with
//! the side effects of the registers `ethercrab` uses.
//!
//! (Over 600 lines: one register map and its side effects; split by register it would scatter
//! the one address space.)
//!
//! | address | register | behaviour |
//! |---|---|---|
//! | 0x0000–0x0009 | type, revision, FMMU/SM count, RAM size, ports, features | read-only; DC and 64-bit DC advertised |
//! | 0x0010 / 0x0012 | configured station address / alias | alias loaded from EEPROM word 4 |
//! | 0x0110 | DL status | link on port 0, and port 1 unless last in the line |
//! | 0x0120 / 0x0130 / 0x0134 | AL control / status / status code | INIT→PRE-OP→SAFE-OP→OP, error flag and acknowledge |
//! | 0x0400 / 0x0420 / 0x0440 / 0x0442 | watchdog divider / SM watchdog time / status / counter | process-data watchdog |
//! | 0x0500–0x050F | SII EEPROM interface | reads 8 bytes at once, writes one word |
//! | 0x0600 + 16·n | FMMU n | logical → physical mapping for LRD/LWR/LRW |
//! | 0x0800 + 8·n | SM n | mailbox (one buffer, full flag) and buffered process data |
//! | 0x0900–0x09A7 | DC | receive-time latch, system time with offset, SYNC0 registers stored |
//! | 0x1000–0x1FFF | process RAM | mailboxes and process data |
//!
//! Time enters explicitly (`now_ns`, a monotonic clock in nanoseconds), so the ESC is
//! deterministic under test.

use crate::app::{al_code, AlState, Application};
use crate::{coe, sii};
use std::time::Duration;

/// Size of the emulated address space (registers and 4 KiB of process RAM), bytes.
pub const MEMORY_BYTES: usize = 0x2000;

/// Register addresses used by the emulator.
pub mod reg {
    /// ESC type (u8).
    pub const TYPE: u16 = 0x0000;
    /// Number of FMMUs (u8).
    pub const FMMU_COUNT: u16 = 0x0004;
    /// Number of sync managers (u8).
    pub const SM_COUNT: u16 = 0x0005;
    /// Process RAM size in KiB (u8).
    pub const RAM_SIZE: u16 = 0x0006;
    /// Port descriptor (u8).
    pub const PORT_DESCRIPTOR: u16 = 0x0007;
    /// ESC features supported (u16).
    pub const FEATURES: u16 = 0x0008;
    /// Configured station address (u16).
    pub const STATION_ADDRESS: u16 = 0x0010;
    /// Configured station alias (u16).
    pub const STATION_ALIAS: u16 = 0x0012;
    /// DL status (u16).
    pub const DL_STATUS: u16 = 0x0110;
    /// AL control (u16).
    pub const AL_CONTROL: u16 = 0x0120;
    /// AL status (u16).
    pub const AL_STATUS: u16 = 0x0130;
    /// AL status code (u16).
    pub const AL_STATUS_CODE: u16 = 0x0134;
    /// Watchdog divider (u16), in 40 ns units minus 2.
    pub const WATCHDOG_DIVIDER: u16 = 0x0400;
    /// PDI watchdog time (u16).
    pub const WATCHDOG_PDI: u16 = 0x0410;
    /// Process-data (SM) watchdog time (u16), in divider units.
    pub const WATCHDOG_SM: u16 = 0x0420;
    /// Process-data watchdog status (u16): bit 0 set while the watchdog has not expired.
    pub const WATCHDOG_STATUS: u16 = 0x0440;
    /// Process-data watchdog expiry counter (u8).
    pub const WATCHDOG_COUNTER: u16 = 0x0442;
    /// SII configuration/owner (u16).
    pub const SII_CONFIG: u16 = 0x0500;
    /// SII control/status (u16).
    pub const SII_CONTROL: u16 = 0x0502;
    /// SII word address (u32).
    pub const SII_ADDRESS: u16 = 0x0504;
    /// SII data (8 bytes).
    pub const SII_DATA: u16 = 0x0508;
    /// FMMU 0; FMMU n at `FMMU0 + 16 n`.
    pub const FMMU0: u16 = 0x0600;
    /// SM 0; SM n at `SM0 + 8 n`.
    pub const SM0: u16 = 0x0800;
    /// DC receive time port 0 (u32); ports 1–3 follow.
    pub const DC_TIME_PORT0: u16 = 0x0900;
    /// DC system time (u64).
    pub const DC_SYSTEM_TIME: u16 = 0x0910;
    /// DC receive time of the processing unit (u64).
    pub const DC_RECEIVE_TIME: u16 = 0x0918;
    /// DC system time offset (u64).
    pub const DC_SYSTEM_TIME_OFFSET: u16 = 0x0920;
    /// DC system time difference (u32, sign in bit 31).
    pub const DC_SYSTEM_TIME_DIFFERENCE: u16 = 0x092c;
    /// DC sync activation (u8).
    pub const DC_SYNC_ACTIVE: u16 = 0x0981;
    /// DC SYNC0 cycle time (u32), ns.
    pub const DC_SYNC0_CYCLE: u16 = 0x09a0;
}

/// Static description of one emulated SubDevice: identity (as in its EEPROM) and the sync-manager
/// layout of its process RAM.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EscConfig {
    /// Short name (EEPROM string 1, shown by `ethercrab` as `name()`).
    pub name: String,
    /// Long description (EEPROM string 2).
    pub description: String,
    /// EtherCAT vendor id.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
    /// Station alias stored in the EEPROM (word 4).
    pub station_alias: u16,
    /// Physical start of the receive mailbox (SM0, MainDevice → SubDevice).
    pub mailbox_out_start: u16,
    /// Physical start of the send mailbox (SM1, SubDevice → MainDevice).
    pub mailbox_in_start: u16,
    /// Size of each mailbox, bytes.
    pub mailbox_size: u16,
    /// Physical start of the outputs buffer (SM2).
    pub outputs_start: u16,
    /// Physical start of the inputs buffer (SM3).
    pub inputs_start: u16,
    /// Whether the ESC advertises distributed clocks (64 bit, SYNC0/1).
    pub dc_supported: bool,
}

impl Default for EscConfig {
    fn default() -> Self {
        Self {
            name: "ARM-EMU".into(),
            description: "rbf-arm emulated SubDevice".into(),
            vendor_id: 0x0000_0e5a,
            product_code: 0x0000_0001,
            revision: 1,
            serial: 0,
            station_alias: 0,
            mailbox_out_start: 0x1000,
            mailbox_in_start: 0x1080,
            mailbox_size: 128,
            outputs_start: 0x1100,
            inputs_start: 0x1400,
            dc_supported: true,
        }
    }
}

/// A decoded sync-manager channel.
#[derive(Debug, Clone, Copy)]
struct Sm {
    start: usize,
    len: usize,
    control: u8,
    enabled: bool,
}

impl Sm {
    fn is_mailbox(&self) -> bool {
        self.control & 0x03 == 0x02
    }
    fn master_writes(&self) -> bool {
        (self.control >> 2) & 0x03 == 0x01
    }
    fn covers(&self, a: usize, n: usize) -> bool {
        self.enabled && self.len > 0 && a < self.start + self.len && self.start < a + n
    }
    fn end(&self) -> usize {
        self.start + self.len
    }
}

/// Counters an ESC keeps for tests and diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EscStats {
    /// Complete writes of the outputs buffer (SM2) accepted in OP.
    pub outputs_received: u64,
    /// SDO requests answered.
    pub sdo_requests: u64,
    /// Times the process-data watchdog took the ESC out of OP.
    pub watchdog_expiries: u32,
}

/// One emulated ESC with its application.
pub struct Esc<A> {
    mem: Vec<u8>,
    eeprom: Vec<u8>,
    config: EscConfig,
    app: A,
    state: AlState,
    error: bool,
    /// Local clock = `now_ns + local_clock_offset_ns` (each ESC powers up at a different time).
    local_clock_offset_ns: u64,
    last_outputs_ns: u64,
    last_tick_ns: Option<u64>,
    pending_response: Option<Vec<u8>>,
    /// Local receive times (port 0, port 1) of the frame being processed.
    frame_times: (u64, Option<u64>),
    stats: EscStats,
}

impl<A: Application> Esc<A> {
    /// Powers up an ESC: registers at their reset values, EEPROM generated from `config`,
    /// AL state INIT. `local_clock_offset_ns` is this ESC's free-running clock minus the host
    /// clock.
    pub fn new(config: EscConfig, app: A, local_clock_offset_ns: u64) -> Self {
        let eeprom = sii::generate(&config);
        let mut esc = Self {
            mem: vec![0; MEMORY_BYTES],
            eeprom,
            config,
            app,
            state: AlState::Init,
            error: false,
            local_clock_offset_ns,
            last_outputs_ns: 0,
            last_tick_ns: None,
            pending_response: None,
            frame_times: (0, None),
            stats: EscStats::default(),
        };
        esc.power_on_registers();
        esc
    }

    fn power_on_registers(&mut self) {
        self.mem[reg::TYPE as usize] = 0x11;
        self.mem[0x0001] = 0x01;
        self.w16(0x0002, 0x0001);
        self.mem[reg::FMMU_COUNT as usize] = 8;
        self.mem[reg::SM_COUNT as usize] = 8;
        self.mem[reg::RAM_SIZE as usize] = 4;
        self.mem[reg::PORT_DESCRIPTOR as usize] = 0x0f;
        let features: u16 = if self.config.dc_supported {
            // DC supported, 64-bit DC, enhanced DC sync.
            0x0004 | 0x0008 | 0x0100
        } else {
            0
        };
        self.w16(reg::FEATURES, features);
        let alias = u16::from_le_bytes([self.eeprom[8], self.eeprom[9]]);
        self.w16(reg::STATION_ALIAS, alias);
        self.w16(reg::WATCHDOG_DIVIDER, 0x09c2);
        self.w16(reg::WATCHDOG_PDI, 1000);
        self.w16(reg::WATCHDOG_SM, 1000);
        self.w16(reg::WATCHDOG_STATUS, 0x0001);
        self.w16(reg::SII_CONTROL, 0x0040);
        self.publish_al_status(al_code::NO_ERROR);
    }

    /// The static configuration this ESC was built from.
    pub fn config(&self) -> &EscConfig {
        &self.config
    }

    /// The application behind this ESC.
    pub fn app(&self) -> &A {
        &self.app
    }

    /// The application behind this ESC, mutably (for tests: inject a fault, read the model).
    pub fn app_mut(&mut self) -> &mut A {
        &mut self.app
    }

    /// The current AL state.
    pub fn al_state(&self) -> AlState {
        self.state
    }

    /// Whether the AL status error indication is set.
    pub fn al_error(&self) -> bool {
        self.error
    }

    /// The AL status code (register 0x0134).
    pub fn al_status_code(&self) -> u16 {
        self.r16(reg::AL_STATUS_CODE)
    }

    /// The configured station address (register 0x0010).
    pub fn station_address(&self) -> u16 {
        self.r16(reg::STATION_ADDRESS)
    }

    /// Counters for tests and diagnostics.
    pub fn stats(&self) -> EscStats {
        self.stats
    }

    /// The EEPROM image.
    pub fn eeprom(&self) -> &[u8] {
        &self.eeprom
    }

    /// Reads a register or RAM word, as the MainDevice would (for tests).
    pub fn register_u16(&self, address: u16) -> u16 {
        self.r16(address)
    }

    /// The process-data watchdog time programmed now (divider and SM watchdog registers).
    pub fn watchdog_time(&self) -> Duration {
        Duration::from_nanos(self.watchdog_ns())
    }

    fn r16(&self, a: u16) -> u16 {
        let a = a as usize;
        u16::from_le_bytes([self.mem[a], self.mem[a + 1]])
    }
    fn w16(&mut self, a: u16, v: u16) {
        let a = a as usize;
        self.mem[a..a + 2].copy_from_slice(&v.to_le_bytes());
    }
    fn r64(&self, a: u16) -> u64 {
        let a = a as usize;
        u64::from_le_bytes(self.mem[a..a + 8].try_into().expect("8 bytes"))
    }
    fn w64(&mut self, a: u16, v: u64) {
        let a = a as usize;
        self.mem[a..a + 8].copy_from_slice(&v.to_le_bytes());
    }

    fn sm(&self, n: usize) -> Sm {
        let base = reg::SM0 as usize + 8 * n;
        Sm {
            start: u16::from_le_bytes([self.mem[base], self.mem[base + 1]]) as usize,
            len: u16::from_le_bytes([self.mem[base + 2], self.mem[base + 3]]) as usize,
            control: self.mem[base + 4],
            enabled: self.mem[base + 6] & 0x01 != 0,
        }
    }

    fn sm_status_addr(n: usize) -> usize {
        reg::SM0 as usize + 8 * n + 5
    }

    fn watchdog_ns(&self) -> u64 {
        (u64::from(self.r16(reg::WATCHDOG_DIVIDER)) + 2)
            * 40
            * u64::from(self.r16(reg::WATCHDOG_SM))
    }

    fn local_time(&self, now_ns: u64) -> u64 {
        now_ns.wrapping_add(self.local_clock_offset_ns)
    }

    fn system_time(&self, now_ns: u64) -> u64 {
        self.local_time(now_ns)
            .wrapping_add(self.r64(reg::DC_SYSTEM_TIME_OFFSET))
    }

    /// Sets the local receive times (host clock, ns) of the frame about to pass this ESC; the
    /// segment computes them from the ring position.
    pub(crate) fn set_frame_times(&mut self, port0_ns: u64, port1_ns: Option<u64>) {
        self.frame_times = (
            self.local_time(port0_ns),
            port1_ns.map(|t| self.local_time(t)),
        );
    }

    /// Sets DL status for the ESC's position in a line: port 0 always linked, port 1 linked
    /// unless it is the last device.
    pub(crate) fn set_links(&mut self, port1_linked: bool) {
        // PDI operational, watchdog ok, link and signal on port 0 (and port 1).
        let mut v: u16 = 0x0001 | 0x0002 | 0x0010 | 0x0200;
        if port1_linked {
            v |= 0x0020 | 0x0800;
        }
        self.w16(reg::DL_STATUS, v);
    }

    fn publish_al_status(&mut self, code: u16) {
        let v = self.state as u16 | if self.error { 0x0010 } else { 0 };
        self.w16(reg::AL_STATUS, v);
        self.w16(reg::AL_STATUS_CODE, code);
    }

    fn set_state(&mut self, state: AlState, now_ns: u64) {
        if state == self.state {
            return;
        }
        if state == AlState::Op {
            self.last_outputs_ns = now_ns;
            let s = self.r16(reg::WATCHDOG_STATUS) | 0x0001;
            self.w16(reg::WATCHDOG_STATUS, s);
        }
        if state <= AlState::Init {
            self.clear_mailboxes();
        }
        self.state = state;
        let code = self.al_status_code();
        self.publish_al_status(code);
        self.app.al_state_changed(state, self.error);
    }

    fn refuse(&mut self, code: u16) {
        self.error = true;
        self.publish_al_status(code);
        self.app.al_state_changed(self.state, true);
    }

    fn clear_mailboxes(&mut self) {
        self.pending_response = None;
        for n in 0..2 {
            self.mem[Self::sm_status_addr(n)] &= !0x08;
        }
    }

    fn mailbox_config_valid(&self) -> bool {
        let out = self.sm(0);
        let inp = self.sm(1);
        let c = &self.config;
        out.enabled
            && inp.enabled
            && out.is_mailbox()
            && out.master_writes()
            && inp.is_mailbox()
            && !inp.master_writes()
            && out.start == c.mailbox_out_start as usize
            && inp.start == c.mailbox_in_start as usize
            && out.len == c.mailbox_size as usize
            && inp.len == c.mailbox_size as usize
    }

    fn outputs_sm(&self) -> Option<Sm> {
        (2..8)
            .map(|n| self.sm(n))
            .find(|s| s.enabled && s.len > 0 && !s.is_mailbox() && s.master_writes())
    }

    fn inputs_sm(&self) -> Option<Sm> {
        (2..8)
            .map(|n| self.sm(n))
            .find(|s| s.enabled && s.len > 0 && !s.is_mailbox() && !s.master_writes())
    }

    fn handle_al_control(&mut self, now_ns: u64) {
        let v = self.mem[reg::AL_CONTROL as usize];
        if v & 0x10 != 0 && self.error {
            self.error = false;
            self.publish_al_status(al_code::NO_ERROR);
        }
        let Some(requested) = AlState::from_nibble(v) else {
            self.refuse(al_code::UNKNOWN_STATE);
            return;
        };
        if requested == self.state {
            return;
        }
        if self.error && requested > self.state {
            // An error must be acknowledged before the device goes up again.
            return;
        }
        match (self.state, requested) {
            (_, AlState::Bootstrap) => self.refuse(al_code::BOOTSTRAP_NOT_SUPPORTED),
            (from, to) if to < from => self.set_state(to, now_ns),
            (AlState::Init, AlState::PreOp) => {
                if self.mailbox_config_valid() {
                    self.clear_mailboxes();
                    self.set_state(AlState::PreOp, now_ns);
                } else {
                    self.refuse(al_code::INVALID_MAILBOX_CONFIG);
                }
            }
            (AlState::PreOp, AlState::SafeOp) => {
                if let Some((out_len, in_len)) = self.app.process_data_sizes() {
                    let sm_out = self.outputs_sm().map_or(0, |s| s.len);
                    let sm_in = self.inputs_sm().map_or(0, |s| s.len);
                    if sm_out != out_len {
                        self.refuse(al_code::INVALID_OUTPUT_CONFIG);
                        return;
                    }
                    if sm_in != in_len {
                        self.refuse(al_code::INVALID_INPUT_CONFIG);
                        return;
                    }
                }
                self.set_state(AlState::SafeOp, now_ns);
            }
            (AlState::SafeOp, AlState::Op) => self.set_state(AlState::Op, now_ns),
            _ => self.refuse(al_code::INVALID_STATE_CHANGE),
        }
    }

    fn handle_sii_control(&mut self) {
        let ctl = self.r16(reg::SII_CONTROL);
        let read = ctl & 0x0100 != 0;
        let write = ctl & 0x0200 != 0;
        let word = u32::from_le_bytes(
            self.mem[reg::SII_ADDRESS as usize..reg::SII_ADDRESS as usize + 4]
                .try_into()
                .expect("4 bytes"),
        ) as usize;
        // Keep write access and address size; always 8-byte reads; clear busy and commands.
        let mut status = (ctl & 0x0081) | 0x0040;
        if read && write {
            status |= 0x2000;
        } else if read {
            for i in 0..8 {
                let b = self.eeprom.get(word * 2 + i).copied().unwrap_or(0xff);
                self.mem[reg::SII_DATA as usize + i] = b;
            }
        } else if write {
            if ctl & 0x0001 == 0 || word * 2 + 2 > self.eeprom.len() {
                status |= 0x2000;
            } else {
                let d = reg::SII_DATA as usize;
                self.eeprom[word * 2] = self.mem[d];
                self.eeprom[word * 2 + 1] = self.mem[d + 1];
            }
        }
        self.w16(reg::SII_CONTROL, status);
    }

    fn handle_system_time_write(&mut self, now_ns: u64) {
        let written = self.r64(reg::DC_SYSTEM_TIME);
        let own = self.system_time(now_ns);
        let diff = own.wrapping_sub(written) as i64;
        // An ideal time-control loop: adopt the written time at once, report the deviation.
        let offset = self
            .r64(reg::DC_SYSTEM_TIME_OFFSET)
            .wrapping_sub(diff as u64);
        self.w64(reg::DC_SYSTEM_TIME_OFFSET, offset);
        let magnitude = diff.unsigned_abs().min(0x7fff_ffff) as u32;
        let encoded = if diff < 0 {
            magnitude | 0x8000_0000
        } else {
            magnitude
        };
        let a = reg::DC_SYSTEM_TIME_DIFFERENCE as usize;
        self.mem[a..a + 4].copy_from_slice(&encoded.to_le_bytes());
    }

    fn latch_receive_times(&mut self) {
        let (p0, p1) = self.frame_times;
        let a = reg::DC_TIME_PORT0 as usize;
        self.mem[a..a + 4].copy_from_slice(&(p0 as u32).to_le_bytes());
        let t1 = p1.map_or(0, |t| t as u32);
        self.mem[a + 4..a + 8].copy_from_slice(&t1.to_le_bytes());
        self.mem[a + 8..a + 16].fill(0);
        self.w64(reg::DC_RECEIVE_TIME, p0);
    }

    fn is_read_only(a: usize) -> bool {
        let sm_area = reg::SM0 as usize..reg::SM0 as usize + 0x80;
        a < 0x0010
            || (0x0110..0x0112).contains(&a)
            || (0x0130..0x0136).contains(&a)
            || (0x0440..0x0444).contains(&a)
            || (0x0900..0x0910).contains(&a)
            || (0x0918..0x0920).contains(&a)
            || (sm_area.contains(&a) && matches!((a - reg::SM0 as usize) % 8, 5 | 7))
    }

    /// Physical read of `buf.len()` bytes at `a` into `buf` (replacing, or OR-ing for a
    /// broadcast read). Returns whether the access counts (working counter).
    pub(crate) fn read(&mut self, a: usize, buf: &mut [u8], or: bool, now_ns: u64) -> bool {
        let n = buf.len();
        if a + n > MEMORY_BYTES {
            return false;
        }
        if a < reg::DC_SYSTEM_TIME as usize + 8 && reg::DC_SYSTEM_TIME as usize <= a + n {
            let t = self.system_time(now_ns);
            self.w64(reg::DC_SYSTEM_TIME, t);
        }
        let mut mailbox_emptied = false;
        for i in 0..8 {
            let sm = self.sm(i);
            if !sm.covers(a, n) {
                continue;
            }
            if sm.is_mailbox() {
                if self.state < AlState::PreOp || sm.master_writes() {
                    return false;
                }
                if self.mem[Self::sm_status_addr(i)] & 0x08 == 0 {
                    return false;
                }
                if a + n >= sm.end() {
                    self.mem[Self::sm_status_addr(i)] &= !0x08;
                    mailbox_emptied = true;
                }
            } else if self.state < AlState::SafeOp {
                return false;
            }
        }
        let src = &self.mem[a..a + n];
        if or {
            buf.iter_mut().zip(src).for_each(|(d, s)| *d |= *s);
        } else {
            buf.copy_from_slice(src);
        }
        if mailbox_emptied {
            if let Some(resp) = self.pending_response.take() {
                self.deliver(&resp);
            }
        }
        true
    }

    /// Physical write of `data` at `a`. Returns whether the access counts (working counter).
    pub(crate) fn write(&mut self, a: usize, data: &[u8], now_ns: u64) -> bool {
        let n = data.len();
        if a + n > MEMORY_BYTES {
            return false;
        }
        let mut mailbox_complete = None;
        let mut outputs_complete = None;
        for i in 0..8 {
            let sm = self.sm(i);
            if !sm.covers(a, n) {
                continue;
            }
            if sm.is_mailbox() {
                if self.state < AlState::PreOp || !sm.master_writes() {
                    return false;
                }
                if self.mem[Self::sm_status_addr(i)] & 0x08 != 0 {
                    return false;
                }
                if a + n >= sm.end() {
                    mailbox_complete = Some(sm);
                }
            } else {
                if self.state < AlState::SafeOp || !sm.master_writes() {
                    return false;
                }
                if a + n >= sm.end() {
                    outputs_complete = Some(sm);
                }
            }
        }
        if a < 0x1000 {
            for (i, &b) in data.iter().enumerate() {
                if !Self::is_read_only(a + i) {
                    self.mem[a + i] = b;
                }
            }
        } else {
            self.mem[a..a + n].copy_from_slice(data);
        }
        let touches = |r: u16, len: usize| a < r as usize + len && (r as usize) < a + n;
        if touches(reg::AL_CONTROL, 1) {
            self.handle_al_control(now_ns);
        }
        if touches(reg::SII_CONTROL, 2) {
            self.handle_sii_control();
        }
        if touches(reg::DC_TIME_PORT0, 1) {
            self.latch_receive_times();
        }
        if touches(reg::DC_SYSTEM_TIME, 8) {
            self.handle_system_time_write(now_ns);
        }
        if touches(reg::SM0, 0x40) {
            // A reconfigured mailbox starts empty.
            for i in 0..2 {
                let base = reg::SM0 as usize + 8 * i;
                if a < base + 8 && base < a + n {
                    self.mem[Self::sm_status_addr(i)] &= !0x08;
                    if i == 1 {
                        self.pending_response = None;
                    }
                }
            }
        }
        if let Some(sm) = mailbox_complete {
            self.receive_mailbox(sm);
        }
        if let Some(sm) = outputs_complete {
            self.last_outputs_ns = now_ns;
            let s = self.r16(reg::WATCHDOG_STATUS) | 0x0001;
            self.w16(reg::WATCHDOG_STATUS, s);
            if self.state == AlState::Op {
                self.stats.outputs_received += 1;
                self.app.process_outputs(&self.mem[sm.start..sm.end()]);
            }
        }
        true
    }

    fn receive_mailbox(&mut self, sm: Sm) {
        let request = self.mem[sm.start..sm.end()].to_vec();
        let size = self.sm(1).len;
        if let Some(resp) = coe::handle_request(&mut self.app, &request, size) {
            self.stats.sdo_requests += 1;
            if self.mem[Self::sm_status_addr(1)] & 0x08 != 0 {
                self.pending_response = Some(resp);
            } else {
                self.deliver(&resp);
            }
        }
    }

    fn deliver(&mut self, resp: &[u8]) {
        let sm = self.sm(1);
        if !sm.enabled || sm.len < resp.len() {
            return;
        }
        self.mem[sm.start..sm.end()].fill(0);
        self.mem[sm.start..sm.start + resp.len()].copy_from_slice(resp);
        self.mem[Self::sm_status_addr(1)] |= 0x08;
    }

    /// Logical access (LRD = 10, LWR = 11, LRW = 12) through this ESC's FMMUs; returns the
    /// working-counter increment (+1 for a mapped read, +2 for a mapped write in LRW, +1 for
    /// LWR).
    pub(crate) fn logical(&mut self, cmd: u8, laddr: u32, data: &mut [u8], now_ns: u64) -> u16 {
        let mut did_read = false;
        let mut did_write = false;
        let n = data.len() as u64;
        let l0 = u64::from(laddr);
        for f in 0..8usize {
            let base = reg::FMMU0 as usize + 16 * f;
            let m = &self.mem[base..base + 16];
            if m[12] & 0x01 == 0 {
                continue;
            }
            let log_start = u64::from(u32::from_le_bytes([m[0], m[1], m[2], m[3]]));
            let len = u64::from(u16::from_le_bytes([m[4], m[5]]));
            let phys = u16::from_le_bytes([m[8], m[9]]) as usize;
            let readable = m[11] & 0x01 != 0;
            let writable = m[11] & 0x02 != 0;
            let lo = log_start.max(l0);
            let hi = (log_start + len).min(l0 + n);
            if lo >= hi {
                continue;
            }
            let d = (lo - l0) as usize..(hi - l0) as usize;
            let p = phys + (lo - log_start) as usize;
            if readable
                && matches!(cmd, 10 | 12)
                && self.read(p, &mut data[d.clone()], false, now_ns)
            {
                did_read = true;
            }
            if writable && matches!(cmd, 11 | 12) && self.write(p, &data[d], now_ns) {
                did_write = true;
            }
        }
        let mut wkc = 0;
        if did_read {
            wkc += 1;
        }
        if did_write {
            wkc += if cmd == 12 { 2 } else { 1 };
        }
        wkc
    }

    /// Advances the application to `now_ns`, refreshes the inputs buffer in SAFE-OP and OP, and
    /// runs the process-data watchdog: in OP, with SM2's watchdog enabled, no complete write of
    /// the outputs within the watchdog time drops the ESC to SAFE-OP with the error flag and
    /// AL status code 0x001B.
    pub fn poll(&mut self, now_ns: u64) {
        let dt = self
            .last_tick_ns
            .map_or(0, |last| now_ns.saturating_sub(last));
        self.last_tick_ns = Some(now_ns);
        self.app.tick(Duration::from_nanos(dt));
        if self.state == AlState::Op {
            if let Some(sm) = self.outputs_sm() {
                let wd = self.watchdog_ns();
                let enabled = sm.control & 0x40 != 0 && wd > 0;
                if enabled && now_ns.saturating_sub(self.last_outputs_ns) > wd {
                    self.stats.watchdog_expiries += 1;
                    let s = self.r16(reg::WATCHDOG_STATUS) & !0x0001;
                    self.w16(reg::WATCHDOG_STATUS, s);
                    let c = reg::WATCHDOG_COUNTER as usize;
                    self.mem[c] = self.mem[c].saturating_add(1);
                    self.error = true;
                    self.publish_al_status(al_code::SM_WATCHDOG);
                    self.set_state(AlState::SafeOp, now_ns);
                }
            }
        }
        if self.state >= AlState::SafeOp {
            if let Some(sm) = self.inputs_sm() {
                self.app.process_inputs(&mut self.mem[sm.start..sm.end()]);
            }
        }
    }
}

impl<A> std::fmt::Debug for Esc<A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Esc")
            .field("name", &self.config.name)
            .field("state", &self.state)
            .field("error", &self.error)
            .field("stats", &self.stats)
            .finish()
    }
}

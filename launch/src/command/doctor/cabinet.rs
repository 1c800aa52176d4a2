//! With `--cabinet FILE`: the cabinet file validates (`Cabinet::load`), its NIC exists and is up
//! (`/sys/class/net/IF/operstate`), interrupt coalescing is off (the `ETHTOOL_GCOALESCE`
//! ioctl), and this process may open a raw socket (CAP_NET_RAW, tried with `AF_PACKET`).
//! An emulated cabinet needs no NIC: those checks then pass with that said.

use super::check::{Check, Machine};
use arm_bridge::cabinet::{Cabinet, TransportKind};
use std::path::Path;

/// The NIC a cabinet drives, or `None` for an emulated line.
pub fn interface(c: &Cabinet) -> Option<String> {
    let emulated = c.transport.kind == TransportKind::Emulated
        || c.transport
            .options
            .get("emulator")
            .and_then(|v| v.as_str())
            .is_some();
    if emulated {
        None
    } else {
        c.transport.interface.clone()
    }
}

/// Loads the cabinet; the check says what it is, or why it was refused.
pub fn validates(path: &Path) -> (Check, Option<Cabinet>) {
    const NAME: &str = "cabinet file";
    match Cabinet::load(path) {
        Ok(c) => {
            let line = match (interface(&c), c.transport.kind) {
                (Some(i), _) => format!("EtherCAT on {i}"),
                (None, TransportKind::Ethercat) => "EtherCAT to the in-process emulator".into(),
                (None, TransportKind::Emulated) => "emulated drives".into(),
            };
            let check = Check::pass(
                NAME,
                format!(
                    "'{}': {} axes, {line}, cycle {:.3} ms",
                    c.name,
                    c.axes.len(),
                    c.cycle_time_s * 1e3
                ),
            );
            (check, Some(c))
        }
        Err(e) => (
            Check::fail(
                NAME,
                e.to_string(),
                "correct the field named (services/bridge/ETHERCAT.md)",
            ),
            None,
        ),
    }
}

/// The NIC exists and is up.
pub fn nic(m: &Machine, iface: Option<&str>) -> Check {
    const NAME: &str = "NIC";
    let Some(iface) = iface else {
        return Check::pass(NAME, "not needed: the cabinet is emulated");
    };
    let dir = m.path(format!("/sys/class/net/{iface}"));
    if !dir.exists() {
        let mut have: Vec<String> = std::fs::read_dir(m.path("/sys/class/net"))
            .map(|r| {
                r.flatten()
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .collect()
            })
            .unwrap_or_default();
        have.sort();
        return Check::fail(
            NAME,
            format!("no interface '{iface}' (present: {})", have.join(", ")),
            "set transport.interface to the line's NIC (ip -br link)",
        );
    }
    let state = m
        .read(format!("/sys/class/net/{iface}/operstate"))
        .unwrap_or_default();
    let up = format!("ip link set {iface} up; check the cable to the first drive");
    match state.as_str() {
        "up" => Check::pass(NAME, format!("{iface} up")),
        "unknown" | "" => Check::warn(
            NAME,
            format!("{iface}: operstate '{state}' (some drivers never report it)"),
            format!("ip -s link show {iface}: RX/TX counters must grow while the bridge runs"),
        ),
        other => Check::fail(NAME, format!("{iface} {other}"), up),
    }
}

/// Interrupt coalescing of a NIC, µs (rx, tx), by the `ETHTOOL_GCOALESCE` ioctl.
pub fn read_coalescing(iface: &str) -> Result<(u32, u32), String> {
    const ETHTOOL_GCOALESCE: u32 = 0x0e;
    if iface.len() >= libc::IFNAMSIZ {
        return Err("interface name too long".into());
    }
    // struct ethtool_coalesce: cmd then 22 u32; rx_coalesce_usecs is [1], tx_coalesce_usecs [5].
    let mut ec = [0u32; 23];
    ec[0] = ETHTOOL_GCOALESCE;
    // SAFETY: a datagram socket for the ioctl, closed below.
    let fd = unsafe { libc::socket(libc::AF_INET, libc::SOCK_DGRAM, 0) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error().to_string());
    }
    // SAFETY: ifreq is plain data; the name fits (checked) and stays NUL-terminated.
    let mut ifr: libc::ifreq = unsafe { std::mem::zeroed() };
    for (d, s) in ifr.ifr_name.iter_mut().zip(iface.bytes()) {
        *d = s as libc::c_char;
    }
    ifr.ifr_ifru.ifru_data = ec.as_mut_ptr().cast();
    // SAFETY: SIOCETHTOOL with a valid ifreq whose data points at a large enough buffer.
    let rc = unsafe { libc::ioctl(fd, libc::SIOCETHTOOL as _, &mut ifr) };
    let err = std::io::Error::last_os_error();
    // SAFETY: closes the socket opened above.
    unsafe { libc::close(fd) };
    if rc != 0 {
        return Err(err.to_string());
    }
    Ok((ec[1], ec[5]))
}

/// Coalescing off passes, some warns, a quarter cycle or more fails, unreadable warns.
pub fn judge_coalescing(
    iface: Option<&str>,
    read: Result<(u32, u32), String>,
    cycle_s: f64,
) -> Check {
    const NAME: &str = "interrupt coalescing";
    let Some(iface) = iface else {
        return Check::pass(NAME, "not needed: the cabinet is emulated");
    };
    let fix = format!("ethtool -C {iface} rx-usecs 0 tx-usecs 0 (and ethtool -K {iface} gro off lro off gso off tso off)");
    match read {
        Err(e) => Check::warn(
            NAME,
            format!("{iface}: unknown ({e})"),
            format!("check with ethtool -c {iface}; {fix}"),
        ),
        Ok((0, 0)) => Check::pass(NAME, format!("{iface}: off (rx-usecs 0, tx-usecs 0)")),
        Ok((rx, tx)) => {
            let detail = format!(
                "{iface}: rx-usecs {rx}, tx-usecs {tx}: frames wait that long before an interrupt"
            );
            if f64::from(rx.max(tx)) >= cycle_s * 1e6 / 4.0 {
                Check::fail(NAME, detail, fix)
            } else {
                Check::warn(NAME, detail, fix)
            }
        }
    }
}

/// Tries to open a raw `AF_PACKET` socket (closed at once).
pub fn try_raw_socket() -> Result<(), String> {
    let proto = (libc::ETH_P_ALL as u16).to_be() as libc::c_int;
    // SAFETY: socket(2); the descriptor is closed at once.
    let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW, proto) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error().to_string());
    }
    // SAFETY: closes the socket opened above.
    unsafe { libc::close(fd) };
    Ok(())
}

/// CAP_NET_RAW: the raw socket opened passes, refused fails; an emulated cabinet passes
/// (warn if even then the socket is refused: a real line will need it).
pub fn judge_raw_socket(iface: Option<&str>, tried: Result<(), String>) -> Check {
    const NAME: &str = "CAP_NET_RAW";
    let fix = "the unit's AmbientCapabilities=CAP_NET_RAW, or: sudo setcap cap_net_raw,cap_net_admin+ep target/release/arm-bridge";
    match (iface, tried) {
        (_, Ok(())) => Check::pass(NAME, "a raw AF_PACKET socket opened"),
        (None, Err(e)) => Check::warn(NAME, format!("raw socket refused ({e}); not needed by this emulated cabinet, a real line needs it"), fix),
        (Some(i), Err(e)) => Check::fail(NAME, format!("raw socket refused ({e}): the bridge cannot open {i}"), fix),
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::fake;
    use super::*;
    use crate::command::doctor::check::Status;

    #[test]
    fn a_nic_up_passes_unknown_warns_down_or_missing_fails() {
        let (_d, m) = fake(&[
            ("sys/class/net/enp3s0/operstate", "up\n"),
            ("sys/class/net/enp4s0/operstate", "unknown\n"),
            ("sys/class/net/enp5s0/operstate", "down\n"),
        ]);
        assert_eq!(nic(&m, Some("enp3s0")).status, Status::Pass);
        assert_eq!(nic(&m, Some("enp4s0")).status, Status::Warn);
        let c = nic(&m, Some("enp5s0"));
        assert_eq!(c.status, Status::Fail);
        assert!(c.fix.contains("ip link set enp5s0 up"), "{c:?}");
        let c = nic(&m, Some("eth9"));
        assert_eq!(c.status, Status::Fail);
        assert!(c.detail.contains("enp3s0, enp4s0, enp5s0"), "{c:?}");
        assert_eq!(nic(&m, None).status, Status::Pass);
    }

    #[test]
    fn coalescing_off_passes_some_warns_a_quarter_cycle_fails_unreadable_warns() {
        let j = |r| judge_coalescing(Some("enp3s0"), r, 0.001);
        assert_eq!(j(Ok((0, 0))).status, Status::Pass);
        assert_eq!(j(Ok((3, 0))).status, Status::Warn);
        assert_eq!(j(Ok((250, 0))).status, Status::Fail);
        let c = j(Err("Operation not supported".into()));
        assert_eq!(c.status, Status::Warn);
        assert!(c.detail.contains("unknown"), "{c:?}");
    }

    #[test]
    fn a_raw_socket_opened_passes_refused_fails_for_a_real_line() {
        assert_eq!(
            judge_raw_socket(Some("enp3s0"), Ok(())).status,
            Status::Pass
        );
        assert_eq!(
            judge_raw_socket(Some("enp3s0"), Err("EPERM".into())).status,
            Status::Fail
        );
        assert_eq!(
            judge_raw_socket(None, Err("EPERM".into())).status,
            Status::Warn
        );
    }

    #[test]
    fn the_emulated_cabinet_validates_and_needs_no_nic_a_broken_one_fails() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let (c, cab) = validates(&root.join("cabinets/ethercat-emulated.toml"));
        assert_eq!(c.status, Status::Pass, "{c:?}");
        assert_eq!(interface(&cab.unwrap()), None);
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, "name = 3\n").unwrap();
        assert_eq!(validates(&bad).0.status, Status::Fail);
    }

    #[test]
    fn coalescing_of_a_missing_interface_is_an_error_not_a_panic() {
        assert!(read_coalescing("nonexistent0").is_err());
    }
}

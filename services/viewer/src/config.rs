//! The command line of `arm-viewer` ([`Args`]) and its checked form ([`Settings`]).
//!
//! The stream is unauthenticated and unencrypted: the viewer binds the loopback address
//! (127.0.0.1) unless another one is asked for, and then [`Settings::bind_warning`] says so.
//!
//! # Examples
//!
//! ```
//! use arm_viewer::config::{Args, Settings};
//! use clap::Parser;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let args = Args::try_parse_from(["arm-viewer", "--robot", "planar2", "--decimate", "10"])?;
//! let s = Settings::from_args(&args)?;
//! assert_eq!((s.bind.to_string().as_str(), s.port, s.decimate), ("127.0.0.1", 8765, 10));
//! assert!(s.bind_warning().is_none());
//! # Ok(()) }
//! ```

use arm_model::{FileLoadError, Robot};
use arm_runtime::scenario_file::{RobotSpec, ScenarioFile};
use std::net::IpAddr;
use std::path::PathBuf;

/// The default port of the Foxglove WebSocket server.
pub const DEFAULT_PORT: u16 = 8765;
/// The default bind address: loopback only.
pub const DEFAULT_BIND: &str = "127.0.0.1";
/// The default largest forwarding rate of joint states, Hz.
pub const DEFAULT_MAX_RATE_HZ: f64 = 1000.0;
/// The default rate of the 3-D scene (frame transforms and the arm's drawing), Hz.
pub const DEFAULT_SCENE_HZ: f64 = 30.0;
/// The highest accepted rate, Hz.
pub const MAX_RATE_HZ: f64 = 100_000.0;

/// The command line of `arm-viewer`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "arm-viewer",
    version,
    about = "rbf-arm live view: a domain's channels and the arm's 3-D scene over the Foxglove WebSocket protocol"
)]
pub struct Args {
    /// The system's domain (iceoryx2 prefix and root path).
    #[arg(long, default_value = arm_interfaces::domain::DEFAULT_DOMAIN)]
    pub domain: String,
    /// Scenario file (its `robot` is drawn).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Robot (built-in name, robot TOML or URDF) when no scenario is given.
    #[arg(long, default_value = arm_runtime::scenario_file::DEFAULT_ROBOT)]
    pub robot: String,
    /// Address to listen on. Anything but loopback exposes the unauthenticated stream to the
    /// network.
    #[arg(long, default_value = DEFAULT_BIND)]
    pub bind: String,
    /// TCP port to listen on (0: any free port; the port is in the ready file).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// Forward every N-th joint state (and the commands, desired samples and errors that go
    /// with it), for slow links.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub decimate: u64,
    /// Forward joint states at most this often in wall-clock time, Hz.
    #[arg(long, default_value_t = DEFAULT_MAX_RATE_HZ, value_name = "HZ")]
    pub max_rate_hz: f64,
    /// Rate of the 3-D scene (frame transforms, the arm's drawing), Hz.
    #[arg(long, default_value_t = DEFAULT_SCENE_HZ, value_name = "HZ")]
    pub scene_hz: f64,
    /// Once listening, write `{"url", "address", "port"}` (JSON) into this file.
    #[arg(long, value_name = "FILE")]
    pub ready_file: Option<PathBuf>,
    /// Serve nothing: write the derived topics (frames, scene, desired sample, tracking error)
    /// of this finished run's recording into `--out`, to open beside it in Foxglove.
    #[arg(long, value_name = "RECORDING", requires = "out")]
    pub export: Option<PathBuf>,
    /// The MCAP file `--export` writes (never overwritten).
    #[arg(long, value_name = "FILE", requires = "export")]
    pub out: Option<PathBuf>,
}

/// Why the viewer's settings were refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SettingsError {
    /// `--bind` is not an IP address.
    #[error("--bind '{value}': not an IP address (e.g. 127.0.0.1, 0.0.0.0, ::1)")]
    Bind {
        /// The value given.
        value: String,
    },
    /// A rate or count is out of range.
    #[error("{flag} {value}: {reason}")]
    Range {
        /// The flag.
        flag: &'static str,
        /// The value given.
        value: String,
        /// The accepted range.
        reason: &'static str,
    },
    /// The scenario or the robot file could not be read (the file and the reason named).
    #[error(transparent)]
    File(#[from] FileLoadError),
}

/// The checked settings of one viewer.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The domain.
    pub domain: String,
    /// The robot drawn.
    pub robot: Robot,
    /// Listen address.
    pub bind: IpAddr,
    /// Listen port (0: any).
    pub port: u16,
    /// Forward every N-th state (≥ 1).
    pub decimate: u64,
    /// Largest state forwarding rate, Hz.
    pub max_rate_hz: f64,
    /// Scene rate, Hz.
    pub scene_hz: f64,
    /// The ready file.
    pub ready_file: Option<PathBuf>,
}

fn rate(flag: &'static str, v: f64) -> Result<f64, SettingsError> {
    if v.is_finite() && v > 0.0 && v <= MAX_RATE_HZ {
        Ok(v)
    } else {
        Err(SettingsError::Range {
            flag,
            value: v.to_string(),
            reason: "expected a rate in (0, 100000] Hz",
        })
    }
}

impl Settings {
    /// Checks `args` and loads the robot (the scenario's `robot` wins over `--robot`, as in
    /// every other process).
    pub fn from_args(args: &Args) -> Result<Settings, SettingsError> {
        let bind: IpAddr = args.bind.trim().parse().map_err(|_| SettingsError::Bind {
            value: args.bind.clone(),
        })?;
        if args.decimate == 0 {
            return Err(SettingsError::Range {
                flag: "--decimate",
                value: "0".into(),
                reason: "expected 1 or more (1: every state)",
            });
        }
        let max_rate_hz = rate("--max-rate-hz", args.max_rate_hz)?;
        let scene_hz = rate("--scene-hz", args.scene_hz)?;
        let mut robot = RobotSpec::from_arg(&args.robot);
        if let Some(path) = &args.scenario {
            let file = ScenarioFile::load(path)?;
            if file.robot_written {
                robot = file.robot.clone();
            }
        }
        Ok(Settings {
            domain: args.domain.clone(),
            robot: robot.load()?,
            bind,
            port: args.port,
            decimate: args.decimate,
            max_rate_hz,
            scene_hz,
            ready_file: args.ready_file.clone(),
        })
    }

    /// The warning to print when the stream is reachable from other machines (a bind address
    /// that is not loopback); `None` on loopback.
    pub fn bind_warning(&self) -> Option<String> {
        (!self.bind.is_loopback()).then(|| {
            format!(
                "listening on {}:{}, reachable from the network: the Foxglove WebSocket stream \
                 is unauthenticated and unencrypted; anyone who can reach this port sees the \
                 arm's state (use 127.0.0.1 and an SSH tunnel on untrusted networks)",
                self.bind, self.port
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn args(extra: &[&str]) -> Args {
        let mut v = vec!["arm-viewer", "--robot", "planar2"];
        v.extend_from_slice(extra);
        Args::try_parse_from(v).unwrap()
    }

    #[test]
    fn another_bind_address_than_loopback_is_warned_about() {
        let s = Settings::from_args(&args(&["--bind", "0.0.0.0"])).unwrap();
        let w = s.bind_warning().expect("a warning");
        assert!(
            w.contains("unauthenticated") && w.contains("0.0.0.0"),
            "{w}"
        );
        let s = Settings::from_args(&args(&["--bind", "::1"])).unwrap();
        assert!(s.bind_warning().is_none());
    }

    #[test]
    fn bad_values_are_refused_with_the_flag_named() {
        let cases: [(&[&str], &str); 4] = [
            (&["--bind", "localhost:80"], "--bind"),
            (&["--decimate", "0"], "--decimate"),
            (&["--max-rate-hz", "0"], "--max-rate-hz"),
            (&["--scene-hz", "NaN"], "--scene-hz"),
        ];
        for (extra, flag) in cases {
            let e = Settings::from_args(&args(extra)).unwrap_err();
            assert!(e.to_string().contains(flag), "{extra:?}: {e}");
        }
    }

    #[test]
    fn an_unknown_robot_is_refused_by_name() {
        let a = Args::try_parse_from(["arm-viewer", "--robot", "no-such-robot"]).unwrap();
        let e = Settings::from_args(&a).unwrap_err();
        assert!(e.to_string().contains("no-such-robot"), "{e}");
    }
}

//! `arm launch … --view`: the live viewer (`arm-viewer`) as one more process of the run.
//!
//! [`add_viewer`] puts it into the profile: started last and stopped first; ready once it has
//! written `{run_dir}/viewer.json` (its URL and port); normal scheduler, no real-time settings.
//! Last, because opening a channel creates it, and the supervisor takes a channel's existence as
//! the readiness of the process that publishes it: a viewer started first would make the plant
//! look ready before it runs. The state and trajectory channels keep their newest sample
//! (history 1), so the viewer starts with the current plan and state.
//!
//! The viewer is optional to the run: if it cannot start (the port is taken), `arm launch` stops
//! every process in order, with the viewer's log, before the supervise stage (on hardware the
//! drives are enabled only then, so the arm has not moved); once the run is going, a viewer that
//! dies is a warning ([`is_viewer`] tells `supervise` to go on), never a reason to stop the arm.

use crate::profile::{ProcessSpec, Profile, RtSpec};
use crate::CliError;
use std::net::IpAddr;

/// The viewer's process name in logs, messages and `stop_order`.
pub const VIEWER: &str = "viewer";

/// The viewer's flags of `arm launch`.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct ViewArgs {
    /// Serve the run live to Foxglove (WebSocket, `arm-viewer`); see the README's "Watching a
    /// run".
    #[arg(long)]
    pub view: bool,
    /// The viewer's TCP port (0: any free port, named in <run>/viewer.json).
    #[arg(long, default_value_t = 8765, requires = "view")]
    pub view_port: u16,
    /// The viewer's listen address; anything but loopback exposes the unauthenticated stream
    /// to the network.
    #[arg(long, default_value = "127.0.0.1", requires = "view")]
    pub view_bind: String,
    /// Forward every N-th joint state to the viewer (slow links).
    #[arg(long, default_value_t = 1, value_name = "N", requires = "view")]
    pub view_decimate: u64,
}

impl Default for ViewArgs {
    /// No viewer (the command line's defaults otherwise).
    fn default() -> Self {
        ViewArgs {
            view: false,
            view_port: 8765,
            view_bind: "127.0.0.1".into(),
            view_decimate: 1,
        }
    }
}

/// The viewer's checked options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ViewOptions {
    /// Listen address.
    pub bind: IpAddr,
    /// Listen port (0: any free port, named in `viewer.json`).
    pub port: u16,
    /// Forward every N-th joint state.
    pub decimate: u64,
}

impl ViewOptions {
    /// The options of `--view`, checked; `None` without `--view`.
    pub fn from_args(args: &ViewArgs) -> Result<Option<Self>, CliError> {
        if !args.view {
            return Ok(None);
        }
        Self::parse(&args.view_bind, args.view_port, args.view_decimate).map(Some)
    }

    /// Checks `--view-bind` and `--view-decimate` (nothing starts on a bad value).
    pub fn parse(bind: &str, port: u16, decimate: u64) -> Result<Self, CliError> {
        let bind = bind.trim().parse().map_err(|_| {
            CliError::BadInput(format!(
                "--view-bind '{bind}': not an IP address (e.g. 127.0.0.1, 0.0.0.0)"
            ))
        })?;
        if decimate == 0 {
            return Err(CliError::BadInput(
                "--view-decimate 0: expected 1 or more (1: every state)".into(),
            ));
        }
        Ok(ViewOptions {
            bind,
            port,
            decimate,
        })
    }
}

/// Adds the viewer to `profile`: last to start, first to stop (see the module doc).
pub fn add_viewer(profile: &mut Profile, opts: &ViewOptions) {
    let ready = "{run_dir}/viewer.json".to_string();
    let args = [
        "--domain",
        "{domain}",
        "--scenario",
        "{scenario}",
        "--bind",
        &opts.bind.to_string(),
        "--port",
        &opts.port.to_string(),
        "--decimate",
        &opts.decimate.to_string(),
        "--ready-file",
        &ready,
    ];
    profile.processes.push(ProcessSpec {
        name: VIEWER.to_string(),
        binary: "arm-viewer".to_string(),
        args: args.iter().map(|a| a.to_string()).collect(),
        ready_service: None,
        ready_file: Some(ready),
        rt: RtSpec::default(),
    });
    profile.stop_order.insert(0, VIEWER.to_string());
}

/// True if `name` is the viewer, whose death the run survives.
pub fn is_viewer(name: &str) -> bool {
    name == VIEWER
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_viewer_starts_last_stops_first_and_keeps_the_loop_closer_last() {
        let mut sut = Profile::load("sim").unwrap();
        let opts = ViewOptions::parse("127.0.0.1", 0, 1).unwrap();
        add_viewer(&mut sut, &opts);
        let viewer = sut.processes.last().unwrap();
        assert_eq!(viewer.name, VIEWER);
        assert_eq!(sut.stop_order[0], VIEWER);
        assert_eq!(sut.loop_closer(), "plant");
        assert!(viewer.rt.fifo_priority.is_none());
        let text = viewer.args.join(" ");
        assert!(
            text.contains("--port 0") && text.contains("--bind 127.0.0.1"),
            "{text}"
        );
    }

    #[test]
    fn a_bad_bind_address_or_decimation_is_refused_by_flag() {
        let e = ViewOptions::parse("cabinet-pc", 8765, 1).unwrap_err();
        assert!(e.to_string().contains("--view-bind"), "{e}");
        let e = ViewOptions::parse("0.0.0.0", 8765, 0).unwrap_err();
        assert!(e.to_string().contains("--view-decimate"), "{e}");
    }
}

//! # arm-viewer: the live view of a running rbf-arm system in Foxglove
//!
//! A process (started by `arm launch … --view`, or on its own) that reads every channel of a
//! domain the way the recorder does — polling, off the control loop — and serves it over the
//! Foxglove WebSocket protocol (the official `foxglove` crate; subprotocol `foxglove.sdk.v1`, the
//! SDK's name for the `foxglove.websocket.v1` messages, which current Foxglove apps speak):
//!
//! - every recorded topic (`rbf-arm/joint_state`, `…/joint_command`, `…/trajectory`,
//!   `…/planner_status`, `…/diagnostics`, `…/operator`) with the recording's `ros2msg` schema and
//!   the recorder's exact CDR bytes, so one layout serves a live and a recorded run;
//! - two derived topics, [`derived::DESIRED`] (the trajectory sampled at each state) and
//!   [`derived::TRACKING_ERROR`] (q_d − q, q̇_d − q̇);
//! - the arm in 3-D: `foxglove.FrameTransforms` of every link frame from the model's forward
//!   kinematics on [`service::FRAMES`], and a `foxglove.SceneUpdate` drawing the links on
//!   [`service::SCENE`].
//!
//! Modules: [`config`] (command line, bind warning), [`forward`] (decimation), [`derived`],
//! [`scene`] (pure), [`service`] (the process shell), [`export`] (the derived topics of a
//! finished run, for Foxglove beside its recording).
//!
//! # Examples
//!
//! ```no_run
//! use arm_viewer::config::{Args, Settings};
//! use clap::Parser;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let args = Args::try_parse_from(["arm-viewer", "--domain", "demo", "--robot", "paper6"])?;
//! let settings = Settings::from_args(&args)?;
//! let stop = arm_runtime::StopFlag::new();
//! let summary = arm_viewer::service::run(&settings, &stop)?; // returns once `stop` is set
//! println!("{summary}");
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod derived;
pub mod export;
pub mod forward;
pub mod scene;
pub mod service;

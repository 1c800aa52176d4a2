//! # arm-launch: the `arm` command-line tool
//!
//! Stages, as for every command: parse (clap, [`cli`]), validate into a plan (scenario, task,
//! robot, cabinet files; nothing runs on bad input), then act (spawn and supervise processes,
//! or compute offline), then report.
#![warn(missing_docs)]

pub mod bench;
pub mod cli;
pub mod command;
pub mod domain_lock;
pub mod error;
pub mod paths;
pub mod profile;
pub mod progress;
pub mod scenario_file;
pub mod supervisor;
pub mod tuning_relay;
pub mod viewer;

pub use error::CliError;

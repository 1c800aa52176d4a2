//! `arm-ecat-emu`: a cabinet's emulated EtherCAT drives on a network interface. All logic lives
//! in the library ([`arm_ecat_emu_process`]); this parses the command line and runs it.

use arm_ecat_emu_process::{run, Args, EmuSetup};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    arm_runtime::process::service_main("arm-ecat-emu", |stop| {
        EmuSetup::load(&args).and_then(|setup| run(&setup, stop))
    })
}

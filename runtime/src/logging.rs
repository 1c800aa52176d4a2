//! Process start-up: `tracing` to stderr (`RUST_LOG` filters, default `info`), and the
//! real-time settings the supervisor asked for through the environment.

/// Initialises the global subscriber once (later calls only re-apply the environment's
/// real-time requests). iceoryx2's own records
/// (target `iceoryx2_bb_loggers`) are kept at warnings unless `RUST_LOG` says otherwise.
pub fn init() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,iceoryx2_bb_loggers=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .without_time()
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
    crate::realtime::apply_from_env();
}

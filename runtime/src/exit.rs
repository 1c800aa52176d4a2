//! Exit codes: one table for every rbf-arm binary (`arm`, `arm-planner`, `arm-controller`,
//! `arm-plant`, `arm-bridge`, `arm-recorder`). The README's "Exit codes" table is [`TABLE`].
//!
//! Codes 4 and 5 each carry one family, so that later cases join a family instead of taking a
//! new number: 4 is "it ran, and something is wrong with the machine" (a fault stopped a
//! process safely; for `arm launch`, the goal was reached but the run was unhealthy), 5 is "the
//! environment refused what the process needs" (IPC set-up, another system in the domain, the
//! shared-memory root, the signal handler).

/// Success (or a clean stop on SIGINT/SIGTERM for services).
pub const OK: u8 = 0;
/// The job ran but did not succeed (e.g. goal not reached; an output file not written).
pub const FAILED: u8 = 1;
/// Bad input: command line, task, robot, scenario or cabinet file. Nothing moved.
pub const BAD_INPUT: u8 = 2;
/// A peer died or went silent; the process stopped safely.
pub const PEER_LOST: u8 = 3;
/// A fault (drive, bus, numerical) stopped the process safely.
pub const FAULT: u8 = 4;
/// `arm launch`: the goal was reached but the run was unhealthy (same code as [`FAULT`]).
pub const UNHEALTHY: u8 = FAULT;
/// IPC set-up failed (shared memory, another system in the domain).
pub const IPC: u8 = 5;
/// The environment refused what the process needs (the shared-memory root, the signal
/// handler; same code as [`IPC`]).
pub const ENVIRONMENT: u8 = IPC;
/// Interrupted by SIGINT (supervisor), as shells expect 128 + 2.
pub const INTERRUPTED: u8 = 130;

/// Every code with its name and meaning, in order.
pub const TABLE: [(u8, &str, &str); 7] = [
    (OK, "ok", "success; a service stopped cleanly by SIGINT/SIGTERM"),
    (FAILED, "failed", "the job ran and did not succeed (goal not reached, a check failed, an output file not written)"),
    (BAD_INPUT, "bad input", "command line, task, robot, scenario or cabinet file refused; nothing was started"),
    (PEER_LOST, "peer lost", "a process of the system died or went silent; the rest stopped safely"),
    (FAULT, "fault / unhealthy", "a fault (drive, bus, numerical) stopped the process safely; `arm launch`: reached, but the run was unhealthy"),
    (IPC, "ipc / environment", "IPC set-up failed (shared memory, another system in the domain) or the environment refused what the process needs (shared-memory root, signal handler)"),
    (INTERRUPTED, "interrupted", "`arm` stopped everything in order on Ctrl-C (128 + SIGINT)"),
];

/// The name of an exit code (`"peer lost"`), if it is one of [`TABLE`].
pub fn name(code: i32) -> Option<&'static str> {
    TABLE
        .iter()
        .find(|(c, _, _)| i32::from(*c) == code)
        .map(|(_, n, _)| *n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_each_code_once_in_order_and_names_it() {
        let codes: Vec<u8> = TABLE.iter().map(|(c, _, _)| *c).collect();
        assert_eq!(codes, [0, 1, 2, 3, 4, 5, 130]);
        assert_eq!(name(3), Some("peer lost"));
        assert_eq!(name(i32::from(UNHEALTHY)), name(i32::from(FAULT)));
        assert_eq!(name(7), None);
    }

    #[test]
    fn the_readme_table_is_this_table() {
        let readme = include_str!("../../README.md");
        for (code, name, _) in TABLE {
            let row = format!("| {code} | {name} |");
            assert!(readme.contains(&row), "README lacks the row '{row}'");
        }
    }
}

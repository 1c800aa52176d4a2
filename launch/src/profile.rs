//! Launch profiles (`launch/profiles/*.toml`): which processes run, with what arguments, in what
//! order they start and stop, how readiness is known, and their real-time settings.
//!
//! The built-in profiles `sim`, `sim-cabinet` and `hardware` are embedded in the binary; a path
//! to another TOML file works too. The only difference between `sim` and `hardware` is which
//! process closes the loop (plant or bridge); `sim-cabinet` (what `sim` becomes with a cabinet) is
//! `hardware` with the cabinet's drives emulated and a lockstep clock.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A launch profile.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Profile name.
    pub name: String,
    /// The process whose exit ends the run (normally the planner).
    pub job: String,
    /// Stop order; every process must appear once, the loop-closing one last.
    pub stop_order: Vec<String>,
    /// Send an operator Enable once this process is ready (hardware: drives start disabled).
    #[serde(default)]
    pub enable_after: Option<String>,
    /// The loop closer can run in lockstep (a simulator); default: it is the `plant`.
    #[serde(default)]
    pub lockstep: Option<bool>,
    /// The loop closer takes a cabinet file (`{cabinet}`); default: it is not the `plant`.
    #[serde(default)]
    pub cabinet: Option<bool>,
    /// The profile to run instead when a cabinet is named (`sim` → `sim-cabinet`).
    #[serde(default)]
    pub with_cabinet: Option<String>,
    /// The processes, in start order.
    #[serde(rename = "process")]
    pub processes: Vec<ProcessSpec>,
}

/// One process of a profile.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Name used in logs and messages.
    pub name: String,
    /// Binary name, looked up beside the `arm` executable.
    pub binary: String,
    /// Arguments, with `{placeholders}`.
    #[serde(default)]
    pub args: Vec<String>,
    /// Ready once this iceoryx2 service exists in the domain.
    #[serde(default)]
    pub ready_service: Option<String>,
    /// Ready once this file exists.
    #[serde(default)]
    pub ready_file: Option<String>,
    /// Real-time settings.
    #[serde(default)]
    pub rt: RtSpec,
}

/// Real-time settings of one process.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RtSpec {
    /// SCHED_FIFO priority (1..=99) of the process's cycle thread (the bridge's EtherCAT
    /// exchange thread runs one above it); every other thread keeps the normal scheduler.
    #[serde(default)]
    pub fifo_priority: Option<i32>,
    /// CPUs to pin the cycle thread (and the EtherCAT exchange thread) to.
    #[serde(default)]
    pub cpus: Vec<usize>,
    /// Lock memory (`mlockall`), applied by the process itself at start-up.
    #[serde(default)]
    pub mlockall: bool,
    /// Stop the process when a setting cannot be applied (default: a warning, the run goes on).
    #[serde(default)]
    pub required: bool,
    /// Ask for `fifo_priority` in a lockstep run too (default: in real time only). A lockstep
    /// loop polls for its peer's answer and never sleeps, so at SCHED_FIFO its two processes
    /// hold two CPUs outright: on a machine without spare cores the recorder and the planner,
    /// which the lockstep loop waits for, then only run while it waits for them.
    #[serde(default)]
    pub lockstep: bool,
}

impl RtSpec {
    /// The SCHED_FIFO priority to ask for in a run of `mode`.
    pub fn fifo_priority_in(&self, mode: arm_scenario::Mode) -> Option<i32> {
        match mode {
            arm_scenario::Mode::Lockstep if !self.lockstep => None,
            _ => self.fifo_priority,
        }
    }
}

/// Why a profile was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProfileLoadError {
    /// Not a built-in and not a readable file.
    #[error(
        "unknown profile '{0}' (built-ins: sim, sim-cabinet, hardware; or a path to a profile TOML)"
    )]
    Unknown(String),
    /// Malformed TOML or unknown key.
    #[error("profile '{origin}': {reason}")]
    Syntax {
        /// Name or path.
        origin: String,
        /// The parser's message.
        reason: String,
    },
    /// Inconsistent content.
    #[error("profile '{origin}': {reason}")]
    Invalid {
        /// Name or path.
        origin: String,
        /// What is wrong.
        reason: String,
    },
}

const SIM: &str = include_str!("../profiles/sim.toml");
const HARDWARE: &str = include_str!("../profiles/hardware.toml");
const SIM_CABINET: &str = include_str!("../profiles/sim-cabinet.toml");

impl Profile {
    /// Loads a built-in (`sim`, `sim-cabinet`, `hardware`) or a profile file.
    pub fn load(name_or_path: &str) -> Result<Profile, ProfileLoadError> {
        let text = match name_or_path {
            "sim" => SIM.to_string(),
            "sim-cabinet" => SIM_CABINET.to_string(),
            "hardware" => HARDWARE.to_string(),
            p if Path::new(p).is_file() => {
                std::fs::read_to_string(p).map_err(|_| ProfileLoadError::Unknown(p.to_string()))?
            }
            p => return Err(ProfileLoadError::Unknown(p.to_string())),
        };
        Profile::parse(&text, name_or_path)
    }

    /// Parses and checks a profile.
    pub fn parse(text: &str, origin: &str) -> Result<Profile, ProfileLoadError> {
        let p: Profile = toml::from_str(text).map_err(|e| ProfileLoadError::Syntax {
            origin: origin.to_string(),
            reason: e.to_string(),
        })?;
        let invalid = |reason: String| ProfileLoadError::Invalid {
            origin: origin.to_string(),
            reason,
        };
        if p.processes.is_empty() {
            return Err(invalid("no [[process]]".into()));
        }
        let names: Vec<&str> = p.processes.iter().map(|s| s.name.as_str()).collect();
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(invalid(format!("process '{n}' appears twice")));
            }
        }
        if !names.contains(&p.job.as_str()) {
            return Err(invalid(format!("job '{}' is not a process", p.job)));
        }
        let mut sorted_stop = p.stop_order.clone();
        sorted_stop.sort();
        let mut sorted_names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        sorted_names.sort();
        if sorted_stop != sorted_names {
            return Err(invalid(format!(
                "stop_order {:?} must name every process once ({:?})",
                p.stop_order, names
            )));
        }
        if let Some(e) = &p.enable_after {
            if !names.contains(&e.as_str()) {
                return Err(invalid(format!("enable_after '{e}' is not a process")));
            }
        }
        for s in &p.processes {
            if let Some(prio) = s.rt.fifo_priority {
                if !(1..=99).contains(&prio) {
                    return Err(invalid(format!(
                        "process '{}': rt.fifo_priority {prio} outside 1..=99",
                        s.name
                    )));
                }
            }
        }
        Ok(p)
    }

    /// The process that closes the loop (the last one stopped).
    pub fn loop_closer(&self) -> &str {
        self.stop_order.last().map(String::as_str).unwrap_or("")
    }

    /// True if the loop closer can run in lockstep (`lockstep`, default: it is the plant).
    pub fn can_lockstep(&self) -> bool {
        self.lockstep.unwrap_or(self.loop_closer() == "plant")
    }

    /// True if the loop closer takes a cabinet file (`cabinet`, default: it is not the plant).
    pub fn takes_cabinet(&self) -> bool {
        self.cabinet.unwrap_or(self.loop_closer() != "plant")
    }
}

/// Replaces `{key}` placeholders in `template` with `vars`; an unknown placeholder is an error.
pub fn expand(template: &str, vars: &BTreeMap<&str, String>) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(start) = rest.find('{') {
        out.push_str(&rest[..start]);
        let Some(end) = rest[start..].find('}') else {
            return Err(format!("unclosed '{{' in '{template}'"));
        };
        let key = &rest[start + 1..start + end];
        match vars.get(key) {
            Some(v) => out.push_str(v),
            None => return Err(format!("unknown placeholder '{{{key}}}' in '{template}'")),
        }
        rest = &rest[start + end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_profiles_differ_only_in_the_loop_closer() {
        let sim = Profile::load("sim").unwrap();
        let hw = Profile::load("hardware").unwrap();
        assert_eq!(sim.loop_closer(), "plant");
        assert_eq!(hw.loop_closer(), "bridge");
        let others = |p: &Profile| -> Vec<ProcessSpec> {
            p.processes
                .iter()
                .filter(|s| s.name != p.loop_closer())
                .cloned()
                .collect()
        };
        assert_eq!(others(&sim), others(&hw));
        assert_eq!(sim.processes[0].name, "plant");
        assert_eq!(hw.processes[0].name, "bridge");
    }

    #[test]
    fn the_cabinet_simulator_is_the_hardware_profile_with_emulated_drives_and_lockstep() {
        let sim = Profile::load("sim").unwrap();
        assert_eq!(sim.with_cabinet.as_deref(), Some("sim-cabinet"));
        assert!(sim.can_lockstep() && !sim.takes_cabinet());
        let hw = Profile::load("hardware").unwrap();
        assert!(!hw.can_lockstep() && hw.takes_cabinet());
        let sc = Profile::load("sim-cabinet").unwrap();
        assert!(sc.can_lockstep() && sc.takes_cabinet());
        assert_eq!(sc.loop_closer(), "bridge");
        assert_eq!(sc.stop_order, hw.stop_order);
        assert_eq!(
            sc.processes[1..],
            hw.processes[1..],
            "only the bridge differs"
        );
        let (a, b) = (&sc.processes[0], &hw.processes[0]);
        assert_eq!((&a.binary, &a.rt), (&b.binary, &b.rt));
        assert_eq!(
            a.args[..b.args.len()],
            b.args[..],
            "the hardware arguments first"
        );
        assert_eq!(
            a.args[b.args.len()..],
            ["--emulate", "--mode", "{mode}", "--end-s", "{end_s}"]
        );
    }

    #[test]
    fn the_loop_asks_for_sched_fifo_in_real_time_and_in_lockstep_only_when_told() {
        use arm_scenario::Mode;
        for name in ["sim", "sim-cabinet"] {
            let p = Profile::load(name).unwrap();
            let closer = p
                .processes
                .iter()
                .find(|s| s.name == p.loop_closer())
                .unwrap();
            assert!(closer.rt.fifo_priority.is_some(), "{name}");
            assert_eq!(
                closer.rt.fifo_priority_in(Mode::Realtime),
                closer.rt.fifo_priority
            );
            assert_eq!(closer.rt.fifo_priority_in(Mode::Lockstep), None, "{name}");
        }
        let text = SIM.replacen(
            "rt = { fifo_priority = 80, mlockall = true }",
            "rt = { fifo_priority = 80, mlockall = true, lockstep = true }",
            1,
        );
        let p = Profile::parse(&text, "custom").unwrap();
        assert_eq!(p.processes[0].rt.fifo_priority_in(Mode::Lockstep), Some(80));
    }

    #[test]
    fn a_profile_with_an_incomplete_stop_order_is_refused() {
        let text = SIM.replace(
            r#"stop_order = ["planner", "controller", "recorder", "plant"]"#,
            r#"stop_order = ["planner", "plant"]"#,
        );
        let err = Profile::parse(&text, "x").unwrap_err();
        assert!(err.to_string().contains("stop_order"), "{err}");
        let err = Profile::parse("name = 1", "y").unwrap_err();
        assert!(err.to_string().contains("profile 'y'"), "{err}");
    }

    #[test]
    fn placeholders_expand_and_unknown_ones_are_refused() {
        let mut vars = BTreeMap::new();
        vars.insert("domain", "d1".to_string());
        assert_eq!(expand("--domain={domain}", &vars).unwrap(), "--domain=d1");
        assert!(expand("{nope}", &vars).unwrap_err().contains("'{nope}'"));
    }
}

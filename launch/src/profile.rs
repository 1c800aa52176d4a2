//! Launch profiles (`launch/profiles/*.toml`): which processes run, with what arguments, in what
//! order they start and stop, how readiness is known, and their real-time settings.
//!
//! The built-in profiles `sim` and `hardware` are embedded in the binary; a path to another TOML
//! file works too. The only difference between `sim` and `hardware` is which process closes the
//! loop (plant or bridge).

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
}

/// Why a profile was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProfileLoadError {
    /// Not a built-in and not a readable file.
    #[error("unknown profile '{0}' (built-ins: sim, hardware; or a path to a profile TOML)")]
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

impl Profile {
    /// Loads a built-in (`sim`, `hardware`) or a profile file.
    pub fn load(name_or_path: &str) -> Result<Profile, ProfileLoadError> {
        let text = match name_or_path {
            "sim" => SIM.to_string(),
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

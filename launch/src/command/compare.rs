//! `arm compare`: run several control laws on the same scenario, as real processes in
//! lockstep, and compare them in the shape of the paper's Table 1. With `--cabinet FILE` every
//! law runs through that cabinet's simulator (still lockstep), with `--hardware` too through
//! the cabinet itself (realtime).
//!
//! Stages: (1) parse; (2) resolve the scenario (`--scenario`, else `launch/scenarios/<robot>.toml`
//! when `--robot` names one, else the paper scenario) and build one [`LaunchPlan`] per law —
//! every plan is validated before anything runs; (3) run each plan through the supervisor
//! ([`launch::launch_run`]: planner, controller, plant and recorder as processes) one after the
//! other; (4) report each run ([`arm_analysis::report::report_run`]: `metrics.json` and figures
//! in its run directory), then write `compare.md`, `compare.csv` and `error_norms.png` into the
//! output directory and print the markdown table.

use crate::command::launch::{self, LaunchArgs, LaunchPlan};
use crate::command::report::{report_error, run_robot};
use crate::{paths, CliError};
use arm_analysis::compare::{csv_table, markdown_table, plot_error_norms};
use arm_analysis::metrics::{Metrics, TrackingLog};
use arm_interfaces::ControlLaw;
use arm_runtime::StopFlag;
use arm_scenario::Mode;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Arguments of `arm compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Control laws to compare, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "rbf,rbf-no-robust,computed-torque,pd-gravity,pd,pid"
    )]
    pub laws: Vec<ControlLaw>,
    /// Robot (built-in name or robot TOML). Without --scenario, a built-in with its own scenario
    /// (`planar2`, `arm3`) runs that scenario: the paper's low-DOF comparisons.
    #[arg(long)]
    pub robot: Option<String>,
    /// Task file, overriding the scenario's.
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// Scenario file (default: the paper scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Output directory: one run directory per law, plus the tables and the overlay plot
    /// (default: runs/compare).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// iceoryx2 domain the runs use (one after the other).
    #[arg(long, default_value = "compare")]
    pub domain: String,
    /// Seconds each process may take to become ready.
    #[arg(long, default_value_t = 15.0)]
    pub ready_timeout_s: f64,
    /// Run every law through this cabinet's path: its simulator (drives emulated, lockstep, so
    /// the table is exact), or with `--hardware` the cabinet itself (realtime).
    #[arg(long)]
    pub cabinet: Option<PathBuf>,
    /// With `--cabinet`: run on the cabinet (the bridge, realtime) instead of its simulator.
    #[arg(long, requires = "cabinet")]
    pub hardware: bool,
    /// Stream the processes' logs to the terminal (they are always in <run>/logs/).
    #[arg(long)]
    pub verbose: bool,
}

/// One finished run of the comparison.
#[derive(Debug, Clone)]
pub struct CompareRun {
    /// The law.
    pub law: ControlLaw,
    /// Its run directory.
    pub run_dir: PathBuf,
    /// Its metrics.
    pub metrics: Metrics,
    /// Its tracking log (for the overlay).
    pub log: TrackingLog,
}

/// The scenario `arm compare` runs: `--scenario`, else the robot's own scenario if one exists
/// in `launch/scenarios/`, else the paper scenario.
pub fn scenario_for(args: &CompareArgs) -> PathBuf {
    scenario_in(&paths::project_root(), args)
}

/// [`scenario_for`] with the project root given.
fn scenario_in(root: &Path, args: &CompareArgs) -> PathBuf {
    if let Some(s) = &args.scenario {
        return s.clone();
    }
    if let Some(r) = &args.robot {
        let own = root.join("launch/scenarios").join(format!("{r}.toml"));
        if own.is_file() {
            return own;
        }
    }
    root.join("launch/scenarios/paper.toml")
}

/// Validates every law's launch (nothing runs yet).
pub fn plans(args: &CompareArgs, out: &Path) -> Result<Vec<LaunchPlan>, CliError> {
    if args.laws.is_empty() {
        return Err(CliError::BadInput("--laws: give at least one law".into()));
    }
    let scenario = scenario_for(args);
    // The robot's own scenario already names it; an override would only repeat it.
    let robot = if args.scenario.is_none() && scenario != paths::default_scenario() {
        None
    } else {
        args.robot.clone()
    };
    args.laws
        .iter()
        .map(|&law| {
            launch::plan(&LaunchArgs {
                profile: if args.hardware { "hardware" } else { "sim" }.into(),
                scenario: Some(scenario.clone()),
                task: args.task.clone(),
                robot: robot.clone(),
                tip: None,
                no_friction: false,
                law: Some(law),
                // The cabinet itself runs in real time only.
                mode: (!args.hardware).then_some(Mode::Lockstep),
                domain: args.domain.clone(),
                out: Some(out.to_path_buf()),
                cabinet: args.cabinet.clone(),
                ready_timeout_s: args.ready_timeout_s,
                quiet: !args.verbose,
                no_report: true,
                view: Default::default(),
            })
        })
        .collect()
}

/// Reports one finished run: its metrics (also written to its run directory with figures) and
/// its tracking log.
pub fn report_one(law: ControlLaw, run_dir: &Path) -> Result<CompareRun, CliError> {
    let robot = run_robot(run_dir, None)?;
    let metrics = arm_analysis::report::report_run(run_dir, &robot).map_err(report_error)?;
    let log = arm_analysis::report::load_tracking(run_dir)
        .map_err(report_error)?
        .log;
    Ok(CompareRun {
        law,
        run_dir: run_dir.to_path_buf(),
        metrics,
        log,
    })
}

/// Writes `compare.md`, `compare.csv` and `error_norms.png` into `out`; returns the markdown.
pub fn write_outputs(out: &Path, title: &str, runs: &[CompareRun]) -> Result<String, CliError> {
    let rows: Vec<Metrics> = runs.iter().map(|r| r.metrics.clone()).collect();
    let md = markdown_table(&rows);
    let io = |p: &Path, e: std::io::Error| CliError::output("write", p, e);
    let md_path = out.join("compare.md");
    std::fs::write(&md_path, format!("# {title}\n\n{md}")).map_err(|e| io(&md_path, e))?;
    let csv_path = out.join("compare.csv");
    std::fs::write(&csv_path, csv_table(&rows)).map_err(|e| io(&csv_path, e))?;
    let overlay: Vec<(String, &TrackingLog)> = runs
        .iter()
        .map(|r| (r.law.name().to_string(), &r.log))
        .collect();
    let steady_from = rows.first().map(|m| m.steady_state_from_s).unwrap_or(1.0);
    plot_error_norms(&out.join("error_norms.png"), title, &overlay, steady_from)
        .map_err(|e| CliError::Io(e.to_string()))?;
    Ok(md)
}

/// Runs `arm compare`.
pub fn run(args: CompareArgs) -> Result<(), CliError> {
    let stop = StopFlag::install().map_err(|e| CliError::Failed(format!("signal handler: {e}")))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/compare"));
    std::fs::create_dir_all(&out).map_err(|e| CliError::output("create", &out, e))?;
    let plans = plans(&args, &out)?;
    let mut runs = Vec::new();
    let mut failures = Vec::new();
    // A bar over the laws on a terminal; the same lines as always otherwise.
    let progress = crate::progress::Progress::new(
        "arm compare",
        plans.len() as u64,
        crate::progress::stderr_is_terminal(),
        true,
    );
    for plan in &plans {
        if stop.is_set() {
            return Err(CliError::Interrupted(
                "arm compare stopped before every law ran".into(),
            ));
        }
        progress.step(&format!("running {} ...", plan.law));
        match launch::launch_run(plan, &stop) {
            Ok(outcome) => match report_one(plan.law, &outcome.run_dir) {
                Ok(mut r) => {
                    // The supervisor saw the planner's verdict for sure; the recording may miss
                    // it when the planner exits before the recorder drains its last report.
                    r.metrics.reached = Some(outcome.verdict == launch::Verdict::Reached);
                    // A fault the loop latched is never a plain "yes".
                    r.metrics.unhealthy.extend(outcome.latched);
                    runs.push(r)
                }
                Err(e) => failures.push(format!("{}: report failed: {e}", plan.law)),
            },
            Err(e @ CliError::Interrupted(_)) => return Err(e),
            Err(e) => failures.push(format!("{}: {e}", plan.law)),
        }
        // Let the domain's files go before the next run opens it again.
        std::thread::sleep(Duration::from_millis(50));
    }
    progress.finish();
    let scenario = scenario_for(&args);
    let title = format!(
        "scenario {} on {}: {} laws in lockstep",
        scenario
            .file_stem()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        plans[0].robot,
        runs.len()
    );
    if !runs.is_empty() {
        let md = write_outputs(&out, &title, &runs)?;
        println!("{md}");
        eprintln!(
            "wrote compare.md, compare.csv and error_norms.png in {}",
            out.display()
        );
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "{} of {} laws failed: {}",
            failures.len(),
            plans.len(),
            failures.join("; ")
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::{Cli, Command};
    use clap::Parser;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    #[test]
    fn laws_parse_as_a_comma_separated_list_and_default_to_every_law() {
        let cli = Cli::try_parse_from(["arm", "compare", "--laws", "rbf,pd"]).unwrap();
        let Command::Compare(a) = cli.command else {
            panic!("not compare")
        };
        assert_eq!(a.laws, vec![ControlLaw::Rbf, ControlLaw::Pd]);
        let cli = Cli::try_parse_from(["arm", "compare"]).unwrap();
        let Command::Compare(a) = cli.command else {
            panic!("not compare")
        };
        assert_eq!(a.laws, ControlLaw::ALL.to_vec());
        let err = Cli::try_parse_from(["arm", "compare", "--laws", "rbf,lqr"]).unwrap_err();
        assert!(err.to_string().contains("'lqr'"), "{err}");
    }

    #[test]
    fn a_low_dof_robot_runs_its_own_scenario() {
        let cli = Cli::try_parse_from(["arm", "compare", "--robot", "planar2"]).unwrap();
        let Command::Compare(a) = cli.command else {
            panic!("not compare")
        };
        let s = scenario_in(&root(), &a);
        assert!(
            s.ends_with("launch/scenarios/planar2.toml"),
            "{}",
            s.display()
        );
        let cli = Cli::try_parse_from(["arm", "compare", "--robot", "puma560"]).unwrap();
        let Command::Compare(a) = cli.command else {
            panic!("not compare")
        };
        assert!(scenario_in(&root(), &a).ends_with("launch/scenarios/paper.toml"));
    }

    #[test]
    fn with_a_cabinet_every_law_runs_through_its_simulator_or_with_hardware_on_it() {
        let cabinet = root()
            .join("launch/cabinets/emulated.toml")
            .canonicalize()
            .unwrap();
        let cab = cabinet.to_str().unwrap();
        let paper = root().join("launch/scenarios/paper.toml");
        let paper = paper.to_str().unwrap();
        // Planning makes the domain's private root and a run directory per law: a domain and
        // an output directory of the test's own, both removed at the end.
        let domain = arm_interfaces::Domain::unique("cmp-plan");
        let out = tempfile::tempdir().unwrap();
        let parse = |extra: &[&str]| {
            let mut argv = vec!["arm", "compare", "--laws", "rbf,pid", "--cabinet", cab];
            argv.extend_from_slice(&["--scenario", paper, "--domain", domain.name()]);
            argv.extend_from_slice(extra);
            let Command::Compare(a) = Cli::try_parse_from(argv).unwrap().command else {
                panic!("not compare")
            };
            plans(&a, out.path()).unwrap()
        };
        let sim = parse(&[]);
        assert_eq!(sim.len(), 2);
        for p in &sim {
            assert_eq!(p.cabinet.as_deref(), Some(cabinet.as_path()));
            assert_eq!(p.mode, Mode::Lockstep);
        }
        let hw = parse(&["--hardware"]);
        assert!(hw
            .iter()
            .all(|p| p.mode == Mode::Realtime && p.cabinet.is_some()));
        assert_ne!(sim[0].profile.name, hw[0].profile.name);
        let err = Cli::try_parse_from(["arm", "compare", "--hardware"]).unwrap_err();
        assert!(err.to_string().contains("--cabinet"), "{err}");
        domain.remove_leftovers();
    }

    /// The table and the overlay from in-process runs of the same libraries (the real-process
    /// path differs only in how the logs are obtained): one row per law, in the given order.
    #[test]
    fn in_process_runs_give_one_row_per_law_and_an_overlay() {
        let path = root().join("launch/scenarios/planar2.toml");
        let mut runs = Vec::new();
        for law in [ControlLaw::Rbf, ControlLaw::Pd] {
            let mut s = arm_scenario::Scenario::load(&path).unwrap();
            s.set("law", law.name()).unwrap();
            let r = arm_scenario::run_in_process(&s).unwrap();
            runs.push(CompareRun {
                law,
                run_dir: PathBuf::new(),
                metrics: r.metrics(),
                log: r.log,
            });
        }
        let dir = std::env::temp_dir().join(format!("arm-compare-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let md = write_outputs(&dir, "planar2", &runs).unwrap();
        let rows: Vec<&str> = md.lines().skip(2).collect();
        assert_eq!(rows.len(), 2);
        assert!(rows[0].starts_with("| rbf | 2 |"), "{md}");
        assert!(rows[1].starts_with("| pd | 2 |"), "{md}");
        let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
        assert!(dir.join("error_norms.png").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

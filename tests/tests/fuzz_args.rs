//! Fuzz of scenario files and of command-line arguments: every input is a value or an error,
//! never a panic.
//!
//! - scenario files: random text and the paper scenario with random damage, through
//!   `Scenario::from_toml`, `validate` and `resolve`; and random `KEY=VALUE` overrides of the
//!   paper scenario (what `arm launch --set` and the services' `--set` feed it);
//! - command lines: argument vectors drawn from each binary's own flags and from hostile values
//!   (NaN, infinities, negative, huge, overflowing, random text), through each binary's parser
//!   and the validation it runs before it joins a domain: `arm` (clap, then `arm bench`'s checks
//!   and `arm model`'s number lists), `arm-plant` and `arm-bridge` (their whole set-up),
//!   `arm-controller` (its `--set` overrides into its set-up) and `arm-recorder` (its parser).
//!
//! A short run is part of the tests; the 100 000-case run is
//! `RBF_ARM_FUZZ_CASES=100000 cargo test --release -p arm-tests --test e2e fuzz_args`.

use arm_tests::workspace_root;
use clap::Parser;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn runner() -> TestRunner {
    let cases = std::env::var("RBF_ARM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    })
}

/// Hostile values for a numeric (or any) flag.
fn value() -> BoxedStrategy<String> {
    prop_oneof![
        prop::sample::select(vec![
            "nan",
            "NaN",
            "inf",
            "-inf",
            "infinity",
            "-1",
            "0",
            "-0",
            "1e300",
            "-1e300",
            "1e-320",
            "18446744073709551615",
            "18446744073709551616",
            "-9223372036854775809",
            "4096",
            "1e9",
            "",
            ",",
            "0,0,0,0,0,0",
            "nan,0,0,0,0,0",
            "1e300,1,2,3,4,5",
        ])
        .prop_map(String::from),
        "-?[0-9]{1,24}",
        "-?[0-9]{0,5}\\.[0-9]{0,5}(e-?[0-9]{1,4})?",
        "(-?[0-9]{1,4}(\\.[0-9]{1,3})?,){0,8}-?[0-9]{0,4}",
        "[ -~]{0,16}",
    ]
    .boxed()
}

/// An argument vector from `flags`: flags alone, `--flag value`, `--flag=value`, stray values.
fn argv(flags: &'static [&'static str]) -> BoxedStrategy<Vec<String>> {
    let flag = prop::sample::select(flags.to_vec());
    let token = prop_oneof![
        flag.clone().prop_map(|f| vec![f.to_string()]),
        (flag.clone(), value()).prop_map(|(f, v)| vec![f.to_string(), v]),
        (flag, value()).prop_map(|(f, v)| vec![format!("{f}={v}")]),
        value().prop_map(|v| vec![v]),
    ];
    proptest::collection::vec(token, 0..7)
        .prop_map(|v| v.concat())
        .boxed()
}

fn paper_scenario() -> String {
    std::fs::read_to_string(workspace_root().join("launch/scenarios/paper.toml")).unwrap()
}

/// Scenario files: random text and the paper scenario with random damage.
#[test]
fn fuzz_scenario_parser_never_panics() {
    let valid = paper_scenario();
    let base = workspace_root().join("launch/scenarios");
    let damaged =
        proptest::collection::vec((0..valid.len(), 0..24usize, "[ -~\n]{0,12}", 0..3u8), 0..4)
            .prop_map(move |edits| {
                let mut s = valid.clone().into_bytes();
                for (at, span, text, kind) in edits {
                    let at = at.min(s.len());
                    let end = (at + span).min(s.len());
                    match kind {
                        0 => {
                            s.splice(at..end, text.bytes());
                        }
                        1 => {
                            s.drain(at..end);
                        }
                        _ => {
                            let piece = s[at..end].to_vec();
                            s.splice(at..at, piece);
                        }
                    }
                }
                String::from_utf8_lossy(&s).into_owned()
            });
    let texts = prop_oneof![
        damaged,
        "[ -~\n]{0,200}",
        proptest::collection::vec(
            prop_oneof![
                Just("[plant]\n".to_string()),
                Just("[controller]\n".to_string()),
                Just("[plant.disturbance]\n".to_string()),
                "[a-z_]{1,14} = -?[0-9]{1,4}(\\.[0-9]{0,3})?(e[0-9]{1,3})?\n",
                "[a-z_]{1,14} = (nan|inf|-inf|1e300)\n",
                "[a-z_]{1,14} = \"[a-z0-9]{0,8}\"\n",
                "[a-z_]{1,14} = \\[(-?[0-9]{1,3}, ){0,7}\\]\n",
            ],
            0..20
        )
        .prop_map(|v| v.concat()),
    ];
    runner()
        .run(&texts, |text| {
            if let Ok(s) = arm_scenario::Scenario::from_toml(&text, "fuzz.toml", &base) {
                if s.validate().is_ok() {
                    let _ = s.resolve();
                }
            }
            Ok(())
        })
        .unwrap();
}

/// Scenario overrides (`KEY=VALUE` on the command line): keys of the paper scenario and
/// random ones, hostile values; each is applied or refused, and the result validates or not.
#[test]
fn fuzz_scenario_overrides_never_panic() {
    let base = workspace_root().join("launch/scenarios");
    let paper = arm_scenario::Scenario::from_toml(&paper_scenario(), "paper.toml", &base).unwrap();
    let key = prop_oneof![
        prop::sample::select(vec![
            "rate_hz",
            "mode",
            "law",
            "robot",
            "task",
            "end_s",
            "settle_s",
            "plant.initial.offset_rad",
            "plant.disturbance.amplitude",
            "controller.kp",
            "controller.kd",
            "controller.robust.phi",
            "controller.rbf.centres",
            "controller.saturation",
            "plant.sensors.noise_rad",
            "plant.substeps",
        ])
        .prop_map(String::from),
        "[a-z_.]{1,24}",
    ];
    let sets = proptest::collection::vec((key, value()), 1..4);
    runner()
        .run(&sets, |sets| {
            let mut s = paper.clone();
            for (k, v) in &sets {
                let _ = s.set(k, v);
            }
            if s.validate().is_ok() {
                let _ = s.resolve();
            }
            Ok(())
        })
        .unwrap();
}

/// `arm`: every subcommand's flags with hostile values through clap, then `arm bench`'s own
/// checks and `arm model`'s number lists.
#[test]
fn fuzz_arm_command_line_never_panics() {
    use arm_launch::cli::{Cli, Command};
    use arm_launch::command::bench::BenchCommand;
    const FLAGS: &[&str] = &[
        "--ready-timeout-s",
        "--interval-s",
        "--jitter-s",
        "--samples",
        "--rate",
        "--pin",
        "--law",
        "--laws",
        "--mode",
        "--domain",
        "--once",
        "--wait",
        "--q",
        "--qd",
        "--qdd",
        "--tau",
        "--robot",
        "--seed",
        "--xyz",
        "--rpy-deg",
        "--cpu",
        "--transport",
        "--addr",
        "--at",
        "--wait-s",
        "--timeout-s",
    ];
    let heads = prop::sample::select(vec![
        vec!["launch", "sim"],
        vec!["compare"],
        vec!["top", "--once"],
        vec!["doctor"],
        vec!["bench", "latency"],
        vec!["bench-peer"],
        vec!["model", "fk", "--robot", "paper6"],
        vec!["model", "id", "--robot", "paper6"],
        vec!["model", "ik", "--robot", "puma560"],
        vec!["plan"],
        vec!["report"],
        vec!["set", "lambda=30"],
        vec!["switch", "pd"],
    ]);
    runner()
        .run(&(heads, argv(FLAGS)), |(head, rest)| {
            let mut args = vec!["arm".to_string()];
            args.extend(head.iter().map(|s| s.to_string()));
            args.extend(rest.iter().cloned());
            if let Ok(cli) = Cli::try_parse_from(&args) {
                if let Command::Bench(BenchCommand::Latency(a)) = &cli.command {
                    let _ = arm_launch::command::bench::options(a);
                }
            }
            for v in &rest {
                let _ = arm_launch::command::model::parse_numbers("--q", v);
            }
            Ok(())
        })
        .unwrap();
}

/// `arm-plant` and `arm-bridge`: parser and the whole set-up before the domain (scenario,
/// robot, cabinet, rate, initial state, end time).
#[test]
fn fuzz_plant_and_bridge_command_lines_never_panic() {
    const FLAGS: &[&str] = &[
        "--rate-hz",
        "--q0",
        "--spin-us",
        "--end-s",
        "--mode",
        "--robot",
        "--domain",
        "--auto-enable",
        "--wait",
        "--scenario",
        "--cabinet",
        "--emulate",
    ];
    let root = workspace_root();
    let scenario = root
        .join("launch/scenarios/paper.toml")
        .display()
        .to_string();
    let cabinet = root
        .join("launch/cabinets/emulated.toml")
        .display()
        .to_string();
    runner()
        .run(&(argv(FLAGS), any::<bool>()), |(rest, with_files)| {
            let mut args: Vec<String> = Vec::new();
            if with_files {
                args.extend(["--scenario".into(), scenario.clone()]);
                args.extend(["--cabinet".into(), cabinet.clone()]);
            }
            args.extend(rest);
            let plant: Vec<String> = std::iter::once("arm-plant".to_string())
                .chain(args.iter().filter(|a| !a.starts_with("--cabinet")).cloned())
                .collect();
            if let Ok(a) = arm_plant::service::Args::try_parse_from(&plant) {
                let _ = arm_plant::service::PlantSetup::load(&a);
            }
            let bridge: Vec<String> = std::iter::once("arm-bridge".to_string())
                .chain(args.iter().cloned())
                .collect();
            if let Ok(a) = arm_bridge::service::Args::try_parse_from(&bridge) {
                let _ = arm_bridge::service::BridgeSetup::load(&a);
            }
            Ok(())
        })
        .unwrap();
}

/// `arm-ecat-emu`: parser and the whole set-up before the socket (cabinet, scenario).
#[test]
fn fuzz_ecat_emu_command_line_never_panics() {
    const FLAGS: &[&str] = &[
        "--interface",
        "--cabinet",
        "--scenario",
        "--events",
        "--fifo-priority",
    ];
    let root = workspace_root();
    let scenario = root
        .join("launch/scenarios/paper.toml")
        .display()
        .to_string();
    let cabinet = root
        .join("launch/cabinets/ethercat-veth.toml")
        .display()
        .to_string();
    runner()
        .run(&(argv(FLAGS), any::<bool>()), |(rest, with_files)| {
            let mut args: Vec<String> = vec!["arm-ecat-emu".into()];
            if with_files {
                args.extend(["--scenario".into(), scenario.clone()]);
                args.extend(["--cabinet".into(), cabinet.clone()]);
                args.extend(["--interface".into(), "lo".into()]);
                args.extend(["--events".into(), "/dev/null".into()]);
            }
            args.extend(rest);
            if let Ok(a) = arm_ecat_emu_process::Args::try_parse_from(&args) {
                let _ = arm_ecat_emu_process::EmuSetup::load(&a);
            }
            Ok(())
        })
        .unwrap();
}

/// `arm-controller` (`--set KEY=VALUE` into its set-up) and `arm-recorder` (its parser).
#[test]
fn fuzz_controller_and_recorder_command_lines_never_panic() {
    let scenario = workspace_root().join("launch/scenarios/paper.toml");
    let key = prop_oneof![
        prop::sample::select(vec![
            "law",
            "kp",
            "kd",
            "ki",
            "robust.phi",
            "robust.b_d",
            "rbf.centres",
            "rbf.width",
            "rbf.gamma",
            "saturation",
            "slew_hedge",
            "lambda",
            "gains.kp",
            "nominal.mass_scale",
            "nominal.inertia_scale",
        ])
        .prop_map(String::from),
        "[a-z_.]{1,20}",
    ];
    let sets = proptest::collection::vec((key, value()), 0..4);
    const REC: &[&str] = &["--flush-ms", "--sync-ms", "--out", "--domain"];
    runner()
        .run(
            &(sets, any::<bool>(), argv(REC)),
            |(set, with_scenario, rec)| {
                let args = arm_controller::service::ServiceArgs {
                    scenario: with_scenario.then(|| scenario.clone()),
                    set,
                    ..Default::default()
                };
                let _ = arm_controller::service::setup(&args);
                let rec: Vec<String> = std::iter::once("arm-recorder".to_string())
                    .chain(rec)
                    .collect();
                let _ = arm_recorder::service::Args::try_parse_from(&rec);
                Ok(())
            },
        )
        .unwrap();
}

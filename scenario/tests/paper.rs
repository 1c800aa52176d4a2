//! The paper scenario (`launch/scenarios/paper.toml`), in-process and deterministic: the `rbf`
//! law against the floors, against `pd` with the same Λ and K_v, and every baseline,
//! with the full metrics table printed (`cargo test -p arm-scenario -- --nocapture`).
//!
//! All runs of one scenario happen in one test, in parallel threads: each is 11.5 s of
//! simulated time at 1 kHz with RK4 substeps.

use arm_analysis::metrics::Metrics;
use arm_interfaces::ControlLaw;
use arm_scenario::{metrics_table, run_validated, RunLog, Scenario};
use std::path::PathBuf;

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../launch/scenarios")
        .join(name)
}

/// Runs `variants` (name, overrides) of a scenario in parallel; returns (name, log, metrics).
fn run_variants(
    file: &str,
    variants: &[(&str, Vec<(&str, &str)>)],
) -> Vec<(String, RunLog, Metrics)> {
    let base = Scenario::load(&scenario_path(file)).expect("scenario loads");
    std::thread::scope(|scope| {
        let handles: Vec<_> = variants
            .iter()
            .map(|(name, sets)| {
                let mut s = base.clone();
                for (k, v) in sets {
                    s.set(k, v).expect("override applies");
                }
                scope.spawn(move || {
                    let v = s.validate().expect("scenario is valid");
                    let run = run_validated(&s, &v);
                    let m = run.metrics();
                    (name.to_string(), run, m)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("run finished"))
            .collect()
    })
}

fn total_chattering(m: &Metrics) -> f64 {
    m.chattering_nm_per_s.iter().sum()
}

/// The acceptance for `rbf` on the paper scenario, checked in one pass over six runs:
/// every law (for the table and the PD comparison) plus `rbf` with the paper's sgn (φ = 0).
#[test]
fn paper_scenario_rbf_meets_the_floors_beats_pd_and_chatters_less_with_a_boundary_layer() {
    let mut variants: Vec<(&str, Vec<(&str, &str)>)> = ControlLaw::ALL
        .iter()
        .map(|l| (l.name(), vec![("law", l.name())]))
        .collect();
    variants.push((
        "rbf, phi = 0 (sgn)",
        vec![("law", "rbf"), ("controller.robust.phi", "0")],
    ));
    let runs = run_variants("paper.toml", &variants);
    let rows: Vec<(String, Metrics)> = runs
        .iter()
        .map(|(n, _, m)| (n.clone(), m.clone()))
        .collect();
    println!(
        "paper scenario (paper6, Table 2 task, 1 kHz lockstep, RK4):\n{}",
        metrics_table(&rows)
    );

    let find = |name: &str| runs.iter().find(|(n, _, _)| n == name).expect("run exists");
    let (_, rbf_log, rbf) = find("rbf");
    let (_, _, pd) = find("pd");
    let (_, _, sgn) = find("rbf, phi = 0 (sgn)");

    for (name, log, _) in &runs {
        assert!(log.all_finite(), "{name}: NaN or infinity in the log");
        assert!(
            log.torque_ratio() <= 1.0 + 1e-12,
            "{name}: |τ| over the limits ({})",
            log.torque_ratio()
        );
        assert_eq!(log.rejected, 0, "{name}: the plant rejected commands");
        assert!(!log.plant_latched, "{name}: the plant latched a hold");
    }
    let ta = rbf.approach_time_s.expect("rbf approaches within 0.01 rad");
    assert!(ta <= 0.2, "rbf approach time {ta} s > 0.2 s");
    for (i, e) in rbf.steady_state_max_error_per_joint_rad.iter().enumerate() {
        assert!(
            *e <= 0.002,
            "rbf joint {} steady-state max |e| = {e} rad > 0.002",
            i + 1
        );
    }
    assert!(
        rbf.steady_state_max_error_rad <= 0.5 * pd.steady_state_max_error_rad,
        "rbf {} rad is not at most half of pd's {} rad",
        rbf.steady_state_max_error_rad,
        pd.steady_state_max_error_rad
    );
    assert!(
        total_chattering(rbf) < total_chattering(sgn),
        "boundary layer {} N·m/s does not chatter less than sgn {} N·m/s",
        total_chattering(rbf),
        total_chattering(sgn)
    );
    assert!(rbf_log.log.len() > 11_000, "the run covers the whole task");
}

/// The same law serves low-DOF arms (the paper's claim): `rbf` converges on `planar2` and
/// `arm3` and beats `pd` there too.
#[test]
fn small_arms_converge_with_rbf() {
    for file in ["planar2.toml", "arm3.toml"] {
        let variants: Vec<(&str, Vec<(&str, &str)>)> = vec![
            ("rbf", vec![("law", "rbf")]),
            ("pd", vec![("law", "pd")]),
            ("computed-torque", vec![("law", "computed-torque")]),
        ];
        let runs = run_variants(file, &variants);
        let rows: Vec<(String, Metrics)> = runs
            .iter()
            .map(|(n, _, m)| (n.clone(), m.clone()))
            .collect();
        println!("{file}:\n{}", metrics_table(&rows));
        let (_, log, rbf) = &runs[0];
        let (_, _, pd) = &runs[1];
        assert!(
            log.all_finite() && log.torque_ratio() <= 1.0 + 1e-12,
            "{file}: bad log"
        );
        let ta = rbf
            .approach_time_s
            .unwrap_or_else(|| panic!("{file}: rbf never approaches"));
        assert!(ta <= 0.3, "{file}: approach time {ta} s");
        assert!(
            rbf.steady_state_max_error_rad <= 0.002,
            "{file}: {} rad",
            rbf.steady_state_max_error_rad
        );
        assert!(
            rbf.steady_state_max_error_rad < pd.steady_state_max_error_rad,
            "{file}: rbf no better than pd"
        );
    }
}

/// The plant's integration error in the paper scenario: the scenario's substeps (2, and 1 where
/// the motion is smooth: `smooth_substeps`) against 8 everywhere (RK4's error at 8 is below
/// 1e-10 rad once tracking). The largest difference comes in the saturated approach (the first
/// 0.1 s); once the arm tracks it must be negligible next to the tracking error the metrics
/// report (tens of µrad).
#[test]
fn paper_scenario_substeps_integrate_like_a_fine_reference() {
    let runs = run_variants(
        "paper.toml",
        &[
            ("scenario", vec![]),
            (
                "reference",
                vec![("plant.substeps", "8"), ("plant.smooth_substeps", "8")],
            ),
        ],
    );
    let (sut, reference) = (&runs[0].1.log, &runs[1].1.log);
    assert_eq!(sut.len(), reference.len());
    let n = sut.n_joints;
    let (mut worst, mut worst_tracking) = (0.0f64, 0.0f64);
    for k in 0..sut.len() {
        let d = (0..n)
            .map(|i| (sut.q[k][i] - reference.q[k][i]).abs())
            .fold(0.0, f64::max);
        worst = worst.max(d);
        if sut.t[k] >= 1.0 {
            worst_tracking = worst_tracking.max(d);
        }
    }
    eprintln!("max |q − q_ref| {worst:.2e} rad; for t ≥ 1 s {worst_tracking:.2e} rad");
    assert!(worst < 1e-5, "max |q − q_ref| = {worst:.2e} rad");
    assert!(
        worst_tracking < 1e-7,
        "max |q − q_ref| for t ≥ 1 s = {worst_tracking:.2e} rad"
    );
}

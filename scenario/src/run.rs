//! [`run_in_process`]: the deterministic lockstep composition of planner, controller and plant
//! libraries in one process — the same libraries the processes run, with the IPC taken out.
//!
//! Per tick k (period T = 1/`rate_hz`, zero-order hold): the plant core's state k (stamp k·T)
//! goes to the controller, which samples the planned trajectory at the stamp and answers with a
//! command echoing `seq`; the core takes it through its watchdog and integrates one period
//! (RK4 substeps). The trajectory starts `planner.lead_s` after state 0, as the planner process
//! does. The run ends `settle_s` after the trajectory. Nothing depends on wall-clock time except
//! the logged compute times.

// Errors name the file and field and are built once per run, never on a hot path.
#![allow(clippy::result_large_err)]

use crate::scenario::{Scenario, ScenarioValidateError, Validated};
use arm_analysis::metrics::{self, MetricOptions, Metrics, TrackingLog};
use arm_controller::{Controller, MeasuredState};
use arm_interfaces::{clock, JointCommand, StatusBits, Trajectory, MAX_JOINTS};
use arm_plant::{plant_core, Plant};
use std::time::Instant;

/// The log of one in-process run and what it ran.
#[derive(Debug, Clone)]
pub struct RunLog {
    /// The scenario's name.
    pub scenario: String,
    /// The law that ran.
    pub law: arm_interfaces::ControlLaw,
    /// The true robot's description (for metrics: FK of q and q_d).
    pub robot: arm_model::Robot,
    /// The trajectory tracked (`start_ns` = lead).
    pub trajectory: Trajectory,
    /// Per tick: t (s from the trajectory's start), q, q_d, q̇, q̇_d, τ (commanded, N·m),
    /// compute time (s); `loop_latency_s` is the compute time too (no IPC in-process).
    pub log: TrackingLog,
    /// Commands the plant's watchdog rejected.
    pub rejected: u64,
    /// Ticks without a fresh command.
    pub stale_ticks: u64,
    /// Cycles where the controller produced no command (non-finite output).
    pub controller_faults: u64,
    /// True if the plant latched a hold (timeout, numerical fault) during the run.
    pub plant_latched: bool,
}

impl RunLog {
    /// The metrics of the run ([`arm_analysis::metrics::compute`], threshold 0.01 rad, steady
    /// state from 1 s).
    pub fn metrics(&self) -> Metrics {
        let opts = MetricOptions {
            law: self.law.name().to_string(),
            ..MetricOptions::default()
        };
        metrics::compute(&self.log, &self.robot, &opts)
    }

    /// True if every logged q, q̇ and τ is finite.
    pub fn all_finite(&self) -> bool {
        let n = self.log.n_joints;
        let ok =
            |v: &Vec<[f64; MAX_JOINTS]>| v.iter().all(|a| a[..n].iter().all(|x| x.is_finite()));
        ok(&self.log.q) && ok(&self.log.qd) && ok(&self.log.tau)
    }

    /// Largest |τ_i| / τ_max,i over the run (≤ 1 when within the limits).
    pub fn torque_ratio(&self) -> f64 {
        let n = self.log.n_joints;
        let mut worst: f64 = 0.0;
        for tau in &self.log.tau {
            for (t, joint) in tau[..n].iter().zip(&self.robot.joints) {
                let lim = joint.limits.tau_max;
                if lim > 0.0 {
                    worst = worst.max(t.abs() / lim);
                }
            }
        }
        worst
    }
}

/// Why an in-process run could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioRunError {
    /// The scenario is invalid.
    #[error(transparent)]
    Invalid(#[from] ScenarioValidateError),
}

/// Runs `scenario` in one process, deterministically, in lockstep (whatever its `mode`).
pub fn run_in_process(scenario: &Scenario) -> Result<RunLog, ScenarioRunError> {
    let v = scenario.validate()?;
    Ok(run_validated(scenario, &v))
}

/// Like [`run_in_process`] with what [`Scenario::validate`] already loaded.
pub fn run_validated(scenario: &Scenario, v: &Validated) -> RunLog {
    let n = v.robot.n();
    let rate = scenario.rate_hz;
    let plant = Plant::new(&v.robot, &scenario.plant, v.q0).expect("validated plant");
    let mut core = plant_core(plant, &scenario.plant, rate, true);
    let period_ns = core.settings().period_ns;
    // Enabled from the start, as the supervisor enables a lockstep plant before time runs.
    core.operator(arm_interfaces::OperatorCommand::Enable as u32)
        .expect("a new plant core enables");
    let mut controller =
        Controller::new(&scenario.controller, &v.robot, rate).expect("validated controller");
    let mut trajectory = v.plan.trajectory;
    trajectory.id = 1;
    trajectory.start_ns = clock::s_to_ns(scenario.planner.lead_s);
    controller.prepare(&trajectory);

    let end_ns = trajectory.end_ns() + clock::s_to_ns(scenario.settle_s);
    let ticks = (end_ns / period_ns + 1) as usize;
    let mut log = TrackingLog::new(n);
    log.t.reserve(ticks);
    for buf in [
        &mut log.q,
        &mut log.q_des,
        &mut log.qd,
        &mut log.qd_des,
        &mut log.tau,
    ] {
        buf.reserve(ticks);
    }
    log.limited.reserve(ticks);
    log.compute_s.reserve(ticks);
    log.loop_latency_s.reserve(ticks);

    let mut seq = 0u64;
    let mut controller_faults = 0u64;
    let mut plant_latched = false;
    loop {
        let state = *core.state();
        if state.stamp_ns > end_ns {
            break;
        }
        let sp = trajectory.sample(controller.setpoint_stamp_ns(state.stamp_ns));
        controller
            .set_fault(state.status_bits().has(StatusBits::FAULT) || core.latched().is_some());
        let t0 = Instant::now();
        let result = controller.update(&MeasuredState::from_joint_state(&state), &sp);
        let compute_s = t0.elapsed().as_secs_f64();
        let mut tau = [0.0; MAX_JOINTS];
        let mut limited = state.limited;
        match result {
            Ok(out) => {
                let mut cmd = JointCommand::zeroed(n, controller.law());
                cmd.seq = seq;
                cmd.state_seq = state.seq;
                cmd.state_stamp_ns = state.stamp_ns;
                cmd.compute_ns = (compute_s * 1e9) as u64;
                cmd.tau[..n].copy_from_slice(&out.tau.as_slice()[..n]);
                cmd.limited = out.limited_joints(n);
                limited |= cmd.limited;
                tau = cmd.tau;
                seq += 1;
                let _ = core.offer(&cmd);
            }
            Err(_) => controller_faults += 1,
        }
        let t = (state.stamp_ns as f64 - trajectory.start_ns as f64) * 1e-9;
        log.t.push(t);
        log.q.push(state.q);
        log.qd.push(state.qd);
        log.q_des.push(sp.q);
        log.qd_des.push(sp.qd);
        log.tau.push(tau);
        log.limited.push(limited);
        log.compute_s.push(compute_s);
        log.loop_latency_s.push(compute_s);
        core.tick();
        plant_latched |= core.latched().is_some();
    }
    RunLog {
        scenario: scenario.name.clone(),
        law: controller.law(),
        robot: v.robot.clone(),
        trajectory,
        log,
        rejected: core.gate_counters().rejected,
        stale_ticks: core.state().stale_ticks,
        controller_faults,
        plant_latched,
    }
}

/// The metrics table of several runs, one row per run named by its label
/// ([`arm_analysis::compare::markdown_table`] with the label as the law column), followed by
/// the steady-state max |e| of every joint.
pub fn metrics_table(rows: &[(String, Metrics)]) -> String {
    use std::fmt::Write;
    let named: Vec<Metrics> = rows
        .iter()
        .map(|(label, m)| Metrics {
            law: label.clone(),
            ..m.clone()
        })
        .collect();
    let mut s = arm_analysis::compare::markdown_table(&named);
    let _ = writeln!(s, "\nsteady-state max |e| per joint (t >= 1 s), mrad:");
    for (label, m) in rows {
        let per_joint: Vec<String> = m
            .steady_state_max_error_per_joint_rad
            .iter()
            .map(|e| format!("{:.3}", e * 1e3))
            .collect();
        let _ = writeln!(s, "  {label:<24} {}", per_joint.join(", "));
    }
    s
}

//! [`Monitor`]: the paper's third stage — watching the measured state against the plan and
//! deciding whether the end effector reached the goal. Pure: fed joint states, it returns the
//! [`PlannerStatus`] reports to publish, so the process shell only moves messages.
//!
//! Phases by the state's time `t` (plant time base): before `start` *published*, until the end
//! *running*, then *settling* for `settle_s`, then the verdict on the first state at or after
//! `end + settle_s`: *reached* if the end-effector position error ‖p(q_d) − p(q)‖ is within
//! `tolerance_mm` and every |q_d − q| within `joint_tolerance_rad`, *not reached* otherwise.
//!
//! # Examples
//!
//! ```no_run
//! # use arm_planner::{Monitor, PlannerConfig};
//! # fn f(robot: arm_model::Robot, traj: arm_interfaces::Trajectory, s: arm_interfaces::JointState) {
//! let mut sut = Monitor::new(robot, traj, PlannerConfig::default(), 0.5);
//! let out = sut.observe(&s);
//! if let Some(status) = out.report { /* publish status */ }
//! # }
//! ```

use crate::config::PlannerConfig;
use arm_interfaces::clock::s_to_ns;
use arm_interfaces::{JointState, PlannerPhase, PlannerStatus, Trajectory};
use arm_model::{JointVector, Robot};

/// What one observed state produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// A report to publish now (periodic, or the final verdict).
    pub report: Option<PlannerStatus>,
    /// True when `report` is the final verdict.
    pub done: bool,
}

/// Tracks one trajectory and produces the progress reports and the verdict.
#[derive(Debug, Clone)]
pub struct Monitor {
    robot: Robot,
    trajectory: Trajectory,
    config: PlannerConfig,
    settle_ns: u64,
    period_ns: u64,
    next_report_ns: Option<u64>,
    status: PlannerStatus,
}

impl Monitor {
    /// A monitor for `trajectory` (with its `start_ns` and `id` set) on `robot`;
    /// `settle_s` (s) is the time after the end before the verdict.
    pub fn new(robot: Robot, trajectory: Trajectory, config: PlannerConfig, settle_s: f64) -> Self {
        let mut status = PlannerStatus::new(trajectory.n());
        status.trajectory_id = trajectory.id;
        status.n_segments = trajectory.n_segments;
        status.phase = PlannerPhase::Published as u32;
        status.ee_tolerance_m = config.tolerance_m();
        Monitor {
            robot,
            trajectory,
            config,
            settle_ns: s_to_ns(settle_s),
            period_ns: s_to_ns(1.0 / config.status_hz).max(1),
            next_report_ns: None,
            status,
        }
    }

    /// The latest report (also between publications).
    pub fn status(&self) -> &PlannerStatus {
        &self.status
    }

    /// Plant time of the verdict, ns: the trajectory's end plus the settle time.
    pub fn verdict_ns(&self) -> u64 {
        self.trajectory.end_ns() + self.settle_ns
    }

    /// Updates the errors with one measured state; returns a report when one is due.
    pub fn observe(&mut self, state: &JointState) -> Observation {
        let n = self.trajectory.n().min(state.n());
        let sp = self.trajectory.sample(state.stamp_ns);
        let mut q = JointVector::zeros();
        let mut qd = JointVector::zeros();
        let mut worst: f64 = 0.0;
        for j in 0..n {
            q[j] = state.q[j];
            qd[j] = sp.q[j];
            let e = sp.q[j] - state.q[j];
            self.status.joint_error[j] = e;
            worst = worst.max(e.abs());
        }
        let p_meas = arm_model::kinematics::fk(&self.robot, &q)
            .translation
            .vector;
        let p_des = arm_model::kinematics::fk(&self.robot, &qd)
            .translation
            .vector;
        let ee = (p_des - p_meas).norm();
        let s = &mut self.status;
        s.stamp_ns = state.stamp_ns;
        s.segment = sp.segment as u32;
        s.progress = sp.progress;
        s.ee_error_m = ee;
        s.max_joint_error = s.max_joint_error.max(worst);
        s.ee_max_error_m = s.ee_max_error_m.max(ee);
        let t = state.stamp_ns;
        let verdict_ns = self.trajectory.end_ns() + self.settle_ns;
        let phase = if t < self.trajectory.start_ns {
            PlannerPhase::Published
        } else if t < self.trajectory.end_ns() {
            PlannerPhase::Running
        } else if t < verdict_ns {
            PlannerPhase::Settling
        } else if ee <= self.config.tolerance_m() && worst <= self.config.joint_tolerance_rad {
            PlannerPhase::Reached
        } else {
            PlannerPhase::NotReached
        };
        s.phase = phase as u32;
        let done = phase.is_final();
        let due = match self.next_report_ns {
            None => true,
            Some(next) => t >= next,
        };
        if due {
            self.next_report_ns = Some(t + self.period_ns);
        }
        Observation {
            report: (due || done).then(|| self.next_report()),
            done,
        }
    }

    /// The final report when the state was lost: phase failed.
    pub fn fail(&mut self) -> PlannerStatus {
        self.status.phase = PlannerPhase::Failed as u32;
        self.next_report()
    }

    fn next_report(&mut self) -> PlannerStatus {
        self.status.seq += 1;
        self.status
    }
}

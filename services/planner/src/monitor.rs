//! [`Monitor`]: the paper's third stage — watching the measured state against the plan and
//! deciding whether the end effector reached the goal. Pure: fed joint states, it returns the
//! [`PlannerStatus`] reports to publish, so the process shell only moves messages.
//!
//! Phases by the state's time `t` (plant time base): before `start` *published*, until the end
//! *running*, then *settling* for `settle_s`, then the verdict on the first state at or after
//! `end + settle_s` (less [`VERDICT_SLACK_NS`], so that a lockstep plant told to stop at that
//! time in seconds, rounded to ns on its side, always publishes the verdict's state): *reached* if the end-effector position error ‖p(q_d) − p(q)‖ is within
//! `tolerance_mm` and every |q_d − q| within `joint_tolerance_rad`, *not reached* otherwise.
//! A state with a latched fault (the loop stopped the arm, and it stays stopped until an
//! operator reset) makes the phase *not reached* at once. In realtime the verdict is final
//! [`FAULT_LINGER_S`] later (at the usual verdict time if that comes first): there is nothing
//! left to track, and the run then holds the loop's reaction (quick stop, disable) and a
//! diagnostics report of every process after the fault, not the rest of the trajectory. In
//! lockstep it stays at the usual time, the run's fixed end.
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
use arm_interfaces::{JointState, PlannerPhase, PlannerStatus, StatusBits, Trajectory};
use arm_model::{JointVector, Robot};

/// How much earlier than `end + settle_s` a state may be and still take the verdict, ns (1 µs:
/// far below any tick period, far above the rounding of the supervisor's `--end-s` in s).
pub const VERDICT_SLACK_NS: u64 = 1_000;

/// How long after the first state with a latched fault the verdict is final, s (plant time):
/// two of the processes' once-a-second diagnostics reports, so that the recording holds their
/// counters at the fault, and far longer than a cabinet's quick stop.
pub const FAULT_LINGER_S: f64 = 2.0;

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
    /// Plant time of the first state with a latched fault, ns.
    fault_at_ns: Option<u64>,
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
            fault_at_ns: None,
        }
    }

    /// The latest report (also between publications).
    pub fn status(&self) -> &PlannerStatus {
        &self.status
    }

    /// Plant time of the first state with a latched fault, ns (`None`: none yet).
    pub fn fault_at_ns(&self) -> Option<u64> {
        self.fault_at_ns
    }

    /// Plant time of the verdict, ns: the trajectory's end plus the settle time; the first
    /// state within [`VERDICT_SLACK_NS`] before it or later takes it.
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
        let verdict_ns =
            (self.trajectory.end_ns() + self.settle_ns).saturating_sub(VERDICT_SLACK_NS);
        let first_fault = self.fault_at_ns.is_none() && state.status_bits().has(StatusBits::FAULT);
        if first_fault {
            self.fault_at_ns = Some(t);
        }
        let phase = if self.fault_at_ns.is_some() {
            PlannerPhase::NotReached
        } else if t < self.trajectory.start_ns {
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
        let done = match self.fault_at_ns {
            // lockstep keeps its fixed end (the closer stops ticking only there, and the run
            // goes by in a fraction of its plant time anyway)
            Some(_) if state.status_bits().has(StatusBits::LOCKSTEP) => t >= verdict_ns,
            Some(at) => t >= (at + s_to_ns(FAULT_LINGER_S)).min(verdict_ns),
            None => phase.is_final(),
        };
        let due = match self.next_report_ns {
            None => true,
            Some(next) => t >= next,
        };
        if due {
            self.next_report_ns = Some(t + self.period_ns);
        }
        Observation {
            report: (due || done || first_fault).then(|| self.next_report()),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{plan, Task};

    fn sut(status_hz: f64) -> (Monitor, Trajectory) {
        sut_settling(status_hz, 0.5)
    }

    /// [`sut`] with `settle_s` after the trajectory's 1 s.
    fn sut_settling(status_hz: f64, settle_s: f64) -> (Monitor, Trajectory) {
        let task = Task::from_toml(
            "robot = \"planar2\"\n[[node]]\njoints = [0, 0]\njoints_unit = \"deg\"\n\
             [[node]]\njoints = [30, -30]\njoints_unit = \"deg\"\nduration_s = 1.0\n",
            "t.toml",
            std::path::Path::new("."),
        )
        .unwrap();
        let mut traj = plan(&task).unwrap().trajectory;
        traj.id = 7;
        traj.start_ns = 1_000_000_000;
        let cfg = PlannerConfig {
            status_hz,
            ..PlannerConfig::default()
        };
        (Monitor::new(task.robot, traj, cfg, settle_s), traj)
    }

    fn at(t_ns: u64, traj: &Trajectory, offset: f64) -> JointState {
        let mut s = JointState::zeroed(2);
        s.stamp_ns = t_ns;
        let sp = traj.sample(t_ns);
        s.q[0] = sp.q[0] + offset;
        s.q[1] = sp.q[1];
        s
    }

    #[test]
    fn a_latched_fault_mid_run_is_not_reached_at_once_and_final_after_the_linger() {
        // the usual verdict at 1 + 1 + 10 s: after the linger
        let (mut sut, traj) = sut_settling(1000.0, 10.0);
        let running = sut.observe(&at(1_500_000_000, &traj, 0.0));
        assert!(!running.done);
        // tracking perfectly, but the loop has stopped the arm and will not resume
        let mut s = at(1_501_000_000, &traj, 0.0);
        s.status = StatusBits::FAULT | StatusBits::HOLDING;
        s.fault_code = arm_interfaces::FaultCode::EStop as u32;
        let out = sut.observe(&s);
        assert!(
            !out.done,
            "the verdict waits for the loop's reaction to be recorded"
        );
        assert_eq!(out.report.unwrap().phase(), Some(PlannerPhase::NotReached));
        // the fault stays latched; the verdict is final FAULT_LINGER_S after the first one
        let linger_ns = s_to_ns(FAULT_LINGER_S);
        s.stamp_ns += linger_ns - 1_000_000;
        let out = sut.observe(&s);
        assert!(!out.done);
        s.stamp_ns += 1_000_000;
        let out = sut.observe(&s);
        assert!(out.done);
        assert_eq!(out.report.unwrap().phase(), Some(PlannerPhase::NotReached));
    }

    #[test]
    fn a_fault_in_lockstep_keeps_the_fixed_end() {
        let (mut sut, traj) = sut_settling(1000.0, 10.0);
        let mut s = at(1_500_000_000, &traj, 0.0);
        s.status = StatusBits::FAULT | StatusBits::HOLDING | StatusBits::LOCKSTEP;
        let out = sut.observe(&s);
        assert_eq!(out.report.unwrap().phase(), Some(PlannerPhase::NotReached));
        s.stamp_ns += s_to_ns(FAULT_LINGER_S);
        assert!(!sut.observe(&s).done);
        s.stamp_ns = sut.verdict_ns();
        assert!(sut.observe(&s).done);
    }

    #[test]
    fn a_fault_near_the_end_takes_the_verdict_at_the_usual_time() {
        let (mut sut, traj) = sut(1000.0);
        let mut s = at(traj.end_ns(), &traj, 0.0);
        s.status = StatusBits::FAULT | StatusBits::HOLDING;
        assert!(!sut.observe(&s).done);
        // a lockstep plant stops at end + settle: the verdict cannot wait for later states
        s.stamp_ns = sut.verdict_ns();
        let out = sut.observe(&s);
        assert!(out.done);
        assert_eq!(out.report.unwrap().phase(), Some(PlannerPhase::NotReached));
    }

    #[test]
    fn phases_follow_the_plant_clock_and_end_with_reached() {
        let (mut sut, traj) = sut(1000.0);
        let phase = |o: Observation| o.report.unwrap().phase().unwrap();
        assert_eq!(
            phase(sut.observe(&at(500_000_000, &traj, 0.0))),
            PlannerPhase::Published
        );
        assert_eq!(
            phase(sut.observe(&at(1_500_000_000, &traj, 0.0))),
            PlannerPhase::Running
        );
        assert_eq!(
            phase(sut.observe(&at(2_200_000_000, &traj, 0.0))),
            PlannerPhase::Settling
        );
        let last = sut.observe(&at(2_500_000_000, &traj, 0.0));
        assert!(last.done);
        assert_eq!(phase(last), PlannerPhase::Reached);
        assert_eq!(sut.status().trajectory_id, 7);
    }

    #[test]
    fn the_verdict_comes_on_a_state_a_few_ns_before_its_time_not_earlier() {
        let (mut sut, traj) = sut(20.0);
        let verdict = sut.verdict_ns();
        // A plant stopping at `end_s` in seconds rounds it to ns on its side: 1 ns short.
        assert!(
            !sut.observe(&at(verdict - 2 * VERDICT_SLACK_NS, &traj, 0.0))
                .done
        );
        let o = sut.observe(&at(verdict - 1, &traj, 0.0));
        assert!(o.done);
        assert_eq!(o.report.unwrap().phase(), Some(PlannerPhase::Reached));
    }

    #[test]
    fn an_offset_beyond_tolerance_is_not_reached_and_names_the_error() {
        let (mut sut, traj) = sut(20.0);
        let o = sut.observe(&at(2_600_000_000, &traj, 0.01));
        assert!(o.done);
        let r = o.report.unwrap();
        assert_eq!(r.phase(), Some(PlannerPhase::NotReached));
        assert!((r.joint_error[0] + 0.01).abs() < 1e-12);
        assert!(
            r.ee_error_m > 1e-3,
            "1 cm of joint 1 moves the tool more than 1 mm"
        );
    }

    #[test]
    fn reports_come_at_the_status_rate_of_plant_time() {
        let (mut sut, traj) = sut(20.0);
        let mut reports = 0;
        for k in 0..1000u64 {
            // 1 s of plant time at 1 kHz from the start.
            if sut
                .observe(&at(1_000_000_000 + k * 1_000_000, &traj, 0.0))
                .report
                .is_some()
            {
                reports += 1;
            }
        }
        assert_eq!(reports, 20);
        assert_eq!(sut.fail().phase(), Some(PlannerPhase::Failed));
    }
}

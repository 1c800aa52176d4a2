//! [`PlannerStatus`]: the planner's progress report and its final verdict (the paper's third stage).

use crate::{JointArray, MAX_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

/// Where the planner is in its job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum PlannerPhase {
    /// Waiting for the first joint state.
    WaitingForState = 0,
    /// Trajectory published, not started yet (start time in the future).
    Published = 1,
    /// Trajectory running.
    Running = 2,
    /// Trajectory ended; settling before the verdict.
    Settling = 3,
    /// Final verdict: the end effector reached the goal within tolerance.
    Reached = 4,
    /// Final verdict: the goal was not reached within tolerance.
    NotReached = 5,
    /// The planner failed (bad task, lost state).
    Failed = 6,
}

impl PlannerPhase {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        use PlannerPhase::*;
        Some(match v {
            0 => WaitingForState,
            1 => Published,
            2 => Running,
            3 => Settling,
            4 => Reached,
            5 => NotReached,
            6 => Failed,
            _ => return None,
        })
    }

    /// True for the final phases (reached, not reached, failed).
    pub fn is_final(self) -> bool {
        matches!(
            self,
            PlannerPhase::Reached | PlannerPhase::NotReached | PlannerPhase::Failed
        )
    }

    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        use PlannerPhase::*;
        match self {
            WaitingForState => "waiting-for-state",
            Published => "published",
            Running => "running",
            Settling => "settling",
            Reached => "reached",
            NotReached => "not-reached",
            Failed => "failed",
        }
    }
}

/// Progress of the running trajectory, published by the planner a few times per second and
/// once more with the final verdict.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rbf_arm::PlannerStatus/v1")]
#[repr(C)]
pub struct PlannerStatus {
    /// Report number, +1 per report.
    pub seq: u64,
    /// Plant time of the joint state this report is computed from, ns.
    pub stamp_ns: u64,
    /// `id` of the trajectory being tracked (0 = none yet).
    pub trajectory_id: u64,
    /// [`PlannerPhase`] as `u32`.
    pub phase: u32,
    /// Number of meaningful joints.
    pub n_joints: u32,
    /// Active segment index.
    pub segment: u32,
    /// Number of segments of the trajectory.
    pub n_segments: u32,
    /// Fraction of the trajectory elapsed, 0..=1.
    pub progress: f64,
    /// Joint error q_d − q at `stamp_ns`, rad.
    pub joint_error: JointArray,
    /// Largest |joint error| seen so far, rad.
    pub max_joint_error: f64,
    /// End-effector position error ‖p(q_d) − p(q)‖ at `stamp_ns`, m.
    pub ee_error_m: f64,
    /// Largest end-effector position error seen so far, m.
    pub ee_max_error_m: f64,
    /// Tolerance of the final verdict on the end-effector position, m.
    pub ee_tolerance_m: f64,
}

impl PlannerStatus {
    /// A blank report for `n` joints.
    pub fn new(n_joints: usize) -> Self {
        assert!(n_joints <= MAX_JOINTS);
        PlannerStatus {
            seq: 0,
            stamp_ns: 0,
            trajectory_id: 0,
            phase: PlannerPhase::WaitingForState as u32,
            n_joints: n_joints as u32,
            segment: 0,
            n_segments: 0,
            progress: 0.0,
            joint_error: [0.0; MAX_JOINTS],
            max_joint_error: 0.0,
            ee_error_m: 0.0,
            ee_max_error_m: 0.0,
            ee_tolerance_m: 0.0,
        }
    }

    /// The phase, if known.
    pub fn phase(&self) -> Option<PlannerPhase> {
        PlannerPhase::from_u32(self.phase)
    }
}

//! The two messages the viewer derives, because no process publishes them: the desired
//! trajectory sample ([`DesiredSample`], topic [`DESIRED`]) and the tracking error
//! ([`TrackingError`], topic [`TRACKING_ERROR`]), each computed from the newest trajectory and
//! one joint state by [`derive`].
//!
//! Both are encoded like the recorded messages (ROS 2 CDR with a `ros2msg` schema, from one field
//! list through `arm_recording::record_message!`), so a Foxglove panel reads them the same way.
//! The desired sample is the planner's trajectory at the state's time, as the controller samples
//! it (paper eqs. 12–14), before the controller's own slew hedge.
//!
//! # Examples
//!
//! ```
//! use arm_interfaces::{JointState, Trajectory};
//! use arm_recording::Recordable;
//! use arm_viewer::derived::{derive, TrackingError};
//! let mut traj = Trajectory::empty(2);
//! traj.n_segments = 1;
//! traj.durations[0] = 1.0;
//! traj.coeffs[0][0][0] = 0.5; // joint 1 holds 0.5 rad
//! let state = JointState::zeroed(2);
//! let (desired, error) = derive(&traj, &state);
//! assert_eq!(desired.q[0], 0.5);
//! assert_eq!(error.e[0], 0.5); // q_d − q
//! let mut bytes = Vec::new();
//! error.encode(&mut bytes);
//! assert_eq!(TrackingError::decode(&bytes).unwrap(), error);
//! ```

use arm_interfaces::{JointArray, JointState, Trajectory, MAX_JOINTS};

/// Topic of the desired trajectory sample.
pub const DESIRED: &str = "rbf-arm/desired";
/// Topic of the tracking error.
pub const TRACKING_ERROR: &str = "rbf-arm/tracking_error";

/// The trajectory sampled at one joint state's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredSample {
    /// The joint state's `seq`.
    pub state_seq: u64,
    /// The joint state's plant time, ns.
    pub stamp_ns: u64,
    /// The joint state's publish time (`CLOCK_MONOTONIC`), ns: the message's log time.
    pub publish_mono_ns: u64,
    /// The sampled trajectory's id.
    pub trajectory_id: u64,
    /// Number of joints.
    pub n_joints: u32,
    /// Active segment (`n_segments` after the end).
    pub segment: u32,
    /// Fraction of the trajectory elapsed, 0..=1.
    pub progress: f64,
    /// Desired joint positions q_d, rad.
    pub q: JointArray,
    /// Desired joint velocities q̇_d, rad/s.
    pub qd: JointArray,
    /// Desired joint accelerations q̈_d, rad/s².
    pub qdd: JointArray,
}

impl DesiredSample {
    /// An empty sample of `n` joints (the value decoding starts from).
    pub fn zeroed(n: usize) -> Self {
        DesiredSample {
            state_seq: 0,
            stamp_ns: 0,
            publish_mono_ns: 0,
            trajectory_id: 0,
            n_joints: n.min(MAX_JOINTS) as u32,
            segment: 0,
            progress: 0.0,
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            qdd: [0.0; MAX_JOINTS],
        }
    }
}

/// The tracking error of one joint state against the trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingError {
    /// The joint state's `seq`.
    pub state_seq: u64,
    /// The joint state's plant time, ns.
    pub stamp_ns: u64,
    /// The joint state's publish time (`CLOCK_MONOTONIC`), ns: the message's log time.
    pub publish_mono_ns: u64,
    /// Number of joints.
    pub n_joints: u32,
    /// Position error e = q_d − q, rad.
    pub e: JointArray,
    /// Velocity error ė = q̇_d − q̇, rad/s.
    pub e_dot: JointArray,
    /// ‖e‖ over the joints, rad.
    pub e_norm: f64,
    /// max |e_i| over the joints, rad.
    pub e_max_abs: f64,
}

impl TrackingError {
    /// An empty error of `n` joints (the value decoding starts from).
    pub fn zeroed(n: usize) -> Self {
        TrackingError {
            state_seq: 0,
            stamp_ns: 0,
            publish_mono_ns: 0,
            n_joints: n.min(MAX_JOINTS) as u32,
            e: [0.0; MAX_JOINTS],
            e_dot: [0.0; MAX_JOINTS],
            e_norm: 0.0,
            e_max_abs: 0.0,
        }
    }
}

arm_recording::record_message! {
    DesiredSample as "rbf_arm/msg/DesiredSample" on DESIRED,
    new DesiredSample::zeroed(0),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((0, m.state_seq));
    {
        /// seq of the joint state it was sampled for
        state_seq: u64,
        /// plant time of that state, ns
        stamp_ns: u64,
        /// CLOCK_MONOTONIC at that state's publish, ns
        publish_mono_ns: u64,
        /// trajectory id
        trajectory_id: u64,
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// active segment
        segment: u32,
        /// fraction elapsed, 0..1
        progress: f64,
        /// desired joint positions, rad
        q: cut(n_joints),
        /// desired joint velocities, rad/s
        qd: cut(n_joints),
        /// desired joint accelerations, rad/s^2
        qdd: cut(n_joints),
    }
}

arm_recording::record_message! {
    TrackingError as "rbf_arm/msg/TrackingError" on TRACKING_ERROR,
    new TrackingError::zeroed(0),
    log_time |m| Some(m.publish_mono_ns), sequence |m| Some((0, m.state_seq));
    {
        /// seq of the joint state
        state_seq: u64,
        /// plant time of that state, ns
        stamp_ns: u64,
        /// CLOCK_MONOTONIC at that state's publish, ns
        publish_mono_ns: u64,
        /// number of joints
        n_joints: count(MAX_JOINTS),
        /// position error q_d - q, rad
        e: cut(n_joints),
        /// velocity error qd_d - qd, rad/s
        e_dot: cut(n_joints),
        /// norm of the position error, rad
        e_norm: f64,
        /// largest absolute joint position error, rad
        e_max_abs: f64,
    }
}

/// The desired sample and the tracking error of `state` against `trajectory`, sampled at the
/// state's plant time. Joints: the fewer of the two messages' counts. Allocation-free.
pub fn derive(trajectory: &Trajectory, state: &JointState) -> (DesiredSample, TrackingError) {
    let n = state.n().min(trajectory.n());
    let sp = trajectory.sample(state.stamp_ns);
    let mut desired = DesiredSample::zeroed(n);
    desired.state_seq = state.seq;
    desired.stamp_ns = state.stamp_ns;
    desired.publish_mono_ns = state.publish_mono_ns;
    desired.trajectory_id = trajectory.id;
    desired.segment = sp.segment as u32;
    desired.progress = sp.progress;
    desired.q[..n].copy_from_slice(&sp.q[..n]);
    desired.qd[..n].copy_from_slice(&sp.qd[..n]);
    desired.qdd[..n].copy_from_slice(&sp.qdd[..n]);

    let mut error = TrackingError::zeroed(n);
    error.state_seq = state.seq;
    error.stamp_ns = state.stamp_ns;
    error.publish_mono_ns = state.publish_mono_ns;
    let (mut sum_sq, mut max_abs) = (0.0f64, 0.0f64);
    for i in 0..n {
        let e = sp.q[i] - state.q[i];
        error.e[i] = e;
        error.e_dot[i] = sp.qd[i] - state.qd[i];
        sum_sq += e * e;
        max_abs = max_abs.max(e.abs());
    }
    error.e_norm = sum_sq.sqrt();
    error.e_max_abs = max_abs;
    (desired, error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_recording::{CdrFields, Recordable};

    /// A one-segment trajectory of `n` joints from 0 to `goal` rad (a quintic rest-to-rest
    /// of 1 s: 10 τ³ − 15 τ⁴ + 6 τ⁵).
    fn ramp(n: usize, goal: f64) -> Trajectory {
        let mut t = Trajectory::empty(n);
        t.id = 7;
        t.n_segments = 1;
        t.durations[0] = 1.0;
        for j in 0..n {
            t.coeffs[0][j] = [0.0, 0.0, 0.0, 10.0 * goal, -15.0 * goal, 6.0 * goal];
        }
        t
    }

    #[test]
    fn the_error_is_the_desired_minus_the_actual_at_the_states_time() {
        let sut = ramp(3, 1.0);
        let mut state = JointState::zeroed(3);
        state.seq = 500;
        state.stamp_ns = 500_000_000; // half way: q_d = 0.5, q̇_d = 1.875 rad/s
        state.q[..3].copy_from_slice(&[0.4, 0.5, 0.6]);
        let (d, e) = derive(&sut, &state);
        assert_eq!((d.state_seq, d.trajectory_id, d.n_joints), (500, 7, 3));
        assert!((d.q[0] - 0.5).abs() < 1e-12 && (d.qd[0] - 1.875).abs() < 1e-12);
        let want = [0.1, 0.0, -0.1];
        for (i, w) in want.iter().enumerate() {
            assert!((e.e[i] - w).abs() < 1e-12, "joint {i}: {}", e.e[i]);
            assert!((e.e_dot[i] - 1.875).abs() < 1e-12);
        }
        assert!((e.e_max_abs - 0.1).abs() < 1e-12);
        assert!((e.e_norm - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(e.e[3..], [0.0; MAX_JOINTS - 3]);
    }

    #[test]
    fn both_messages_round_trip_through_cdr_with_a_schema_naming_every_field() {
        let mut state = JointState::zeroed(2);
        state.stamp_ns = 250_000_000;
        state.publish_mono_ns = 42;
        let (d, e) = derive(&ramp(2, 0.3), &state);
        let mut buf = Vec::new();
        d.encode(&mut buf);
        assert_eq!(DesiredSample::decode(&buf).unwrap(), d);
        buf.clear();
        e.encode(&mut buf);
        assert_eq!(TrackingError::decode(&buf).unwrap(), e);
        assert_eq!(e.publish_stamp_ns(), Some(42));
        let schema = TrackingError::schema_text();
        for f in [
            "float64[] e ",
            "float64[] e_dot",
            "float64 e_norm",
            "uint32 n_joints",
        ] {
            assert!(schema.contains(f), "{f} in {schema}");
        }
        assert_eq!(DesiredSample::SCHEMA_NAME, "rbf_arm/msg/DesiredSample");
    }

    #[test]
    fn a_trajectory_with_fewer_joints_than_the_state_fills_only_its_joints() {
        let state = JointState::zeroed(6);
        let (d, e) = derive(&ramp(2, 1.0), &state);
        assert_eq!((d.n_joints, e.n_joints), (2, 2));
    }
}

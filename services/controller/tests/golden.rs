//! Bit-for-bit golden trace of every law on `paper6`: a fixed synthetic state sequence (on a
//! quintic trajectory, with offsets large enough to saturate some joints, a measured τ_e and
//! a fault episode) is run through [`Controller::command`] + [`Controller::learn`], and a hash
//! of the bits of every output (τ, τ before saturation, r, the network output, the saturation
//! flags) must equal the value recorded before the control laws were split into one file each
//! (issue 15, item 2). Any change of a single bit in any cycle changes the hash.
//!
//! The variants cover each code path of the laws: default gains (inertia-scaled, centres on the
//! trajectory), the τ_e estimator, the paper's sgn (φ = 0), fixed gains with uniform adaptation
//! and no anti-windup, the generic grid (no trajectory), the reset fault policy.

use arm_controller::config::{
    AdaptationScaling, CentrePlacement, FaultPolicy, GainScaling, TauEnvSource,
};
use arm_controller::{Controller, ControllerConfig, JointGains, MeasuredState};
use arm_interfaces::{ControlLaw, Trajectory};
use arm_model::Robot;

/// The five laws that existed when the trace was recorded.
const LAWS: [ControlLaw; 5] = [
    ControlLaw::Rbf,
    ControlLaw::RbfNoRobust,
    ControlLaw::ComputedTorque,
    ControlLaw::PdGravity,
    ControlLaw::Pd,
];

/// A 3-segment rest-to-rest quintic through alternating nodes, 1 s per segment.
fn trajectory(n: usize) -> Trajectory {
    let mut t = Trajectory::empty(n);
    t.id = 3;
    t.n_segments = 3;
    for k in 0..3 {
        t.durations[k] = 1.0;
        for j in 0..n {
            let p0 = 0.3 * ((k * 5 + j) as f64).sin();
            let h = 0.3 * ((k * 5 + 5 + j) as f64).sin() - p0;
            t.coeffs[k][j] = [p0, 0.0, 0.0, 10.0 * h, -15.0 * h, 6.0 * h];
        }
    }
    t
}

/// FNV-1a over 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Runs `cycles` cycles of `cfg` on paper6 (nominal 0.8×) and hashes every output bit.
fn trace(cfg: &ControllerConfig, prepare: bool, cycles: usize) -> u64 {
    let robot = Robot::builtin("paper6").unwrap();
    let n = robot.n();
    let traj = trajectory(n);
    let mut sut = Controller::new(cfg, &robot, 1000.0).unwrap();
    if prepare {
        sut.prepare(&traj);
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let mut state = MeasuredState::at_rest(0.0, &robot);
    for k in 0..cycles {
        state.t = k as f64 * 1e-3;
        let sp = traj.sample_at(state.t);
        // A decaying initial offset of 0.1 rad (saturates the base joints at first), a
        // wobble, and a measured environment torque on two joints.
        let decay = (-(k as f64) / 150.0).exp();
        for i in 0..n {
            let wobble = 2e-3 * ((k * (i + 2)) as f64 * 0.013).sin();
            state.q[i] = sp.q[i] - 0.1 * decay + wobble;
            state.qd[i] = sp.qd[i] + 2.0 * decay * ((k + i) as f64 * 0.07).cos();
        }
        state.tau_env[1] = 3.0 * (k as f64 * 0.01).sin();
        state.tau_env[4] = -0.5;
        sut.set_fault((300..320).contains(&k));
        let out = sut.command(&state, &sp).unwrap();
        sut.learn();
        for i in 0..n {
            h.word(out.tau[i].to_bits());
            h.word(out.tau_unsaturated[i].to_bits());
            h.word(out.r[i].to_bits());
            h.word(out.network[i].to_bits());
            h.word(out.saturated[i] as u64);
        }
    }
    h.0
}

fn variants() -> Vec<(&'static str, ControllerConfig, bool)> {
    let mut base = ControllerConfig::default();
    base.nominal.mass_scale = 0.8;
    base.nominal.inertia_scale = 0.8;
    let mut estimator = base.clone();
    estimator.tau_env.source = TauEnvSource::Estimator;
    let mut sgn = base.clone();
    sgn.robust.phi = 0.0;
    let mut fixed = base.clone();
    fixed.gain_scaling = GainScaling::Fixed;
    fixed.kv = JointGains::PerJoint(vec![300.0, 400.0, 100.0, 5.0, 5.0, 2.0]);
    fixed.lambda = JointGains::PerJoint(vec![30.0, 40.0, 20.0]);
    fixed.rbf.adaptation = AdaptationScaling::Uniform;
    fixed.rbf.gamma = 50.0;
    fixed.saturation.anti_windup = false;
    fixed.robust.limit_slope = false;
    let mut grid = base.clone();
    grid.rbf.centres = CentrePlacement::Grid;
    let mut reset = base.clone();
    reset.rbf.on_fault = FaultPolicy::Reset;
    reset.saturation.torque_limits = vec![40.0, 60.0, 30.0, 5.0, 5.0, 5.0];
    vec![
        ("default", base, true),
        ("estimator", estimator, true),
        ("sgn", sgn, true),
        ("fixed", fixed, true),
        ("grid", grid.clone(), true),
        ("unprepared", grid, false),
        ("reset+limits", reset, true),
    ]
}

/// The hashes recorded on the single-`match` controller (commit 52130bc), per variant and law
/// in the order of [`variants`] × [`LAWS`].
const GOLDEN: [(&str, [u64; 5]); 7] = [
    (
        "default",
        [
            0xebee762739293b51,
            0xd95d084f9f3755f7,
            0x7bff0db034b6b9f0,
            0xdee9646a7367b0ec,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "estimator",
        [
            0x4bb432b9ba7ce691,
            0x632eb64e0f61dc2c,
            0x3e7cfcf3247c965e,
            0x65bfaff389496001,
            0xa9a6722e4d366985,
        ],
    ),
    (
        "sgn",
        [
            0x356512f7ddf62081,
            0xd95d084f9f3755f7,
            0x7bff0db034b6b9f0,
            0xdee9646a7367b0ec,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "fixed",
        [
            0x75639f27e718ed1b,
            0x1d2e87975f25005c,
            0x568b689f35150129,
            0xc0f5aad1aa4f9296,
            0x1ca8b9a82e75527d,
        ],
    ),
    (
        "grid",
        [
            0xf9c2658568f7f1a8,
            0xa80d55f3b4e0546f,
            0x7bff0db034b6b9f0,
            0xdee9646a7367b0ec,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "unprepared",
        [
            0x6da2bf65f6ecd7ab,
            0xbaaa1f3a2dfeacd9,
            0x4b7999a33f74ead5,
            0x72689a2122608e6a,
            0x5fbb9249458d0339,
        ],
    ),
    (
        "reset+limits",
        [
            0xd73d64db79e66adc,
            0x688900a7795e3c71,
            0x80b05529a0e2d26,
            0x9dd0687df6051298,
            0xb3d88c6fa8414e4c,
        ],
    ),
];

#[test]
fn every_law_commands_bit_identical_torques_to_the_recorded_trace() {
    let mut got = Vec::new();
    for (name, cfg, prepare) in variants() {
        let mut row = [0u64; 5];
        for (slot, law) in row.iter_mut().zip(LAWS) {
            let cfg = ControllerConfig { law, ..cfg.clone() };
            *slot = trace(&cfg, prepare, 600);
        }
        got.push((name, row));
    }
    let text: String = got
        .iter()
        .map(|(n, r)| {
            format!(
                "    (\"{n}\", [{:#x}, {:#x}, {:#x}, {:#x}, {:#x}]),\n",
                r[0], r[1], r[2], r[3], r[4]
            )
        })
        .collect();
    for ((name, row), (gname, grow)) in got.iter().zip(GOLDEN) {
        assert_eq!(*name, gname);
        assert_eq!(*row, grow, "variant {name}: hashes changed; now:\n{text}");
    }
}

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

/// Whether the trace tells the controller the next setpoint ahead ([`Controller::prepare_next`]).
#[derive(Clone, Copy, PartialEq)]
enum Ahead {
    No,
    /// The setpoint that comes.
    Right,
    /// Every third cycle another one (2 ms later).
    SometimesWrong,
}

/// Runs `cycles` cycles of `cfg` on paper6 (nominal 0.8×) and hashes every output bit.
fn trace(cfg: &ControllerConfig, prepare: bool, cycles: usize) -> u64 {
    trace_ahead(cfg, prepare, cycles, Ahead::No)
}

fn trace_ahead(cfg: &ControllerConfig, prepare: bool, cycles: usize, ahead: Ahead) -> u64 {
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
        let next = (k + 1) as f64 * 1e-3;
        match ahead {
            Ahead::No => {}
            Ahead::SometimesWrong if k % 3 == 0 => sut.prepare_next(&traj.sample_at(next + 2e-3)),
            _ => sut.prepare_next(&traj.sample_at(next)),
        }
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

/// The next setpoint told ahead, right or wrong, changes no bit of any law's output: in every
/// variant, and with the actuator's slew and delay compensation (the hedged setpoint).
#[test]
fn the_next_setpoint_told_ahead_changes_no_bit_of_any_output() {
    let mut cases = variants();
    let mut shaped = cases[0].1.clone();
    shaped.actuator.slew_nm_per_cycle = [5.0; 7];
    shaped.actuator.resolution_nm = [0.02; 7];
    shaped.actuator.delay_cycles = 1;
    cases.push(("shaped", shaped, true));
    for (name, cfg, prepare) in cases {
        for law in LAWS {
            let cfg = ControllerConfig { law, ..cfg.clone() };
            let cold = trace_ahead(&cfg, prepare, 300, Ahead::No);
            for ahead in [Ahead::Right, Ahead::SometimesWrong] {
                assert_eq!(
                    trace_ahead(&cfg, prepare, 300, ahead),
                    cold,
                    "{name}, {}",
                    law.name()
                );
            }
        }
    }
}

/// The hashes recorded on the single-`match` controller (commit 52130bc), per variant and law
/// in the order of [`variants`] × [`LAWS`]. The RBF laws' columns were recorded again at the
/// network's prepared setpoint part (a Gaussian as the product of two exponentials: the same
/// activations to rounding, so the closed loop is unchanged — `arm launch sim` 0.088 mrad,
/// torque RMS to the hundredth of a N·m before and after). The model-based laws' columns
/// (computed torque, PD + gravity) were recorded again when the model took every joint's sine
/// and cosine in one pass (within 2⁻⁵² of glibc's `sincos`; `model/tests/dh_bit_identical.rs`
/// bounds what that moved in the model's outputs).
const GOLDEN: [(&str, [u64; 5]); 7] = [
    (
        "default",
        [
            0x81651a7892a137a2,
            0x4a69c1594b643eb7,
            0x7d35557c52d50b11,
            0xac7a54a3c7ce3f86,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "estimator",
        [
            0x3c3e43b77ff71c30,
            0x9e559b3c86722505,
            0xa0904af4a574d99d,
            0xdb0edbd49751898b,
            0xa9a6722e4d366985,
        ],
    ),
    (
        "sgn",
        [
            0x925c0603f8eac36a,
            0x4a69c1594b643eb7,
            0x7d35557c52d50b11,
            0xac7a54a3c7ce3f86,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "fixed",
        [
            0xea7208ba9d344564,
            0x2b0b59a8603ef26b,
            0x456eb9de85be4b5e,
            0x39285ad8c9f051c5,
            0x1ca8b9a82e75527d,
        ],
    ),
    (
        "grid",
        [
            0xc8adaf77dd94dabb,
            0xcc80e23e498f620e,
            0x7d35557c52d50b11,
            0xac7a54a3c7ce3f86,
            0xec929dfb8205b3f9,
        ],
    ),
    (
        "unprepared",
        [
            0xd37c014470a86cd8,
            0xc30ab4fbbfe58e11,
            0xae5ddd58743faa8f,
            0xbb1aaad7e75f07c5,
            0x5fbb9249458d0339,
        ],
    ),
    (
        "reset+limits",
        [
            0x2cb35b75cbb01c4a,
            0xb4727465890fba5a,
            0xa9df50cea427b7ea,
            0x468f074c1608cd02,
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

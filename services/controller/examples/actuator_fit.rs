//! What fitting the controller to the drive buys, in a self-contained closed loop (no
//! processes): `paper6` with a 1 kg payload and friction (RK4, 2 substeps per 1 ms cycle) under
//! the controller (nominal model 0.8×), along an 11-segment quintic path from a 0.1 rad offset,
//! through a model of a drive: a command delay of d cycles, a slew limit per cycle, torque
//! steps ρ (the applied torque is rounded to a multiple of ρ) and the torque limits.
//!
//! Rows: the ideal drive; the drive with the controller unaware of it (default configuration);
//! the controller given the same `ActuatorLimits` (shaping + error feedback, then also delay
//! compensation). Columns: steady-state max |e| (t ≥ 1 s), torque RMS and chattering
//! (Σ|Δτ| per second) of joint 2, and the cycles in which the drive's own slew limit acted.
//!
//! Run: `cargo run --release -p arm-controller --example actuator_fit [-- LAW]`.

use arm_controller::{Controller, ControllerConfig, MeasuredState};
use arm_interfaces::{ActuatorLimits, ControlLaw};
use arm_model::rnea::Terms;
use arm_model::{JointVector, Robot};
use std::collections::VecDeque;

#[path = "../benches/support/mod.rs"]
mod support;
use support::fixture_trajectory;

/// The drive: delay, slew, steps, limits; `applied` is what acts on the arm this cycle.
struct Drive {
    limits: ActuatorLimits,
    queue: VecDeque<JointVector>,
    applied: JointVector,
    slew_acts: u64,
}

impl Drive {
    fn new(limits: ActuatorLimits) -> Self {
        Drive {
            queue: (0..limits.delay_cycles)
                .map(|_| JointVector::zeros())
                .collect(),
            limits,
            applied: JointVector::zeros(),
            slew_acts: 0,
        }
    }

    /// Takes this cycle's command; returns the torque applied during the cycle.
    fn step(&mut self, cmd: JointVector, n: usize) -> JointVector {
        self.queue.push_back(cmd);
        let target = self.queue.pop_front().expect("one in, one out");
        for i in 0..n {
            let l = &self.limits;
            let mut t = target[i].clamp(-l.torque_limit_nm[i], l.torque_limit_nm[i]);
            let s = l.slew_nm_per_cycle[i];
            if (t - self.applied[i]).abs() > s {
                t = self.applied[i] + s.copysign(t - self.applied[i]);
                self.slew_acts += 1;
            }
            if l.resolution_nm[i] > 0.0 {
                t = (t / l.resolution_nm[i]).round() * l.resolution_nm[i];
            }
            self.applied[i] = t;
        }
        self.applied
    }
}

struct Row {
    ss_max_mrad: f64,
    tau_rms_j2: f64,
    chatter_j2: f64,
    drive_slew_acts: u64,
    ctrl_limited: u64,
}

fn run(law: ControlLaw, drive: ActuatorLimits, controller_knows: ActuatorLimits) -> Row {
    let robot = Robot::builtin("paper6").expect("built-in");
    let truth = robot.with_payload(1.0, nalgebra::Vector3::new(0.0, 0.0, 0.05));
    let n = robot.n();
    let mut cfg = ControllerConfig {
        law,
        actuator: controller_knows,
        ..Default::default()
    };
    cfg.nominal.mass_scale = 0.8;
    cfg.nominal.inertia_scale = 0.8;
    if let Ok(g) = std::env::var("DELAY_CORRECTION") {
        cfg.delay_correction = g.parse().expect("a number");
    }
    let mut ctrl = Controller::new(&cfg, &robot, 1000.0).expect("valid");
    let traj = fixture_trajectory(n);
    ctrl.prepare(&traj);
    let mut drive = Drive::new(drive);
    let terms = Terms {
        gravity: true,
        friction: true,
    };
    let (dt, sub) = (1e-3, 2);
    let mut s = MeasuredState::at_rest(0.0, &robot);
    let sp0 = traj.sample_at(0.0);
    for i in 0..n {
        s.q[i] = sp0.q[i] + 0.1;
    }
    let (mut ss_max, mut sq, mut tv, mut count) = (0.0f64, 0.0, 0.0, 0usize);
    let mut last_tau = 0.0;
    let steps = (traj.duration_s() / dt) as usize + 500;
    for k in 0..steps {
        s.t = k as f64 * dt;
        let sp = traj.sample_at(s.t);
        if s.t >= 1.0 {
            for i in 0..n {
                ss_max = ss_max.max((sp.q[i] - s.q[i]).abs());
            }
        }
        let sp_law = traj.sample_at(s.t + ctrl.lookahead_s());
        let out = ctrl.update(&s, &sp_law).expect("finite");
        let tau = drive.step(out.tau, n);
        if s.t >= 1.0 {
            sq += tau[1] * tau[1];
            tv += (tau[1] - last_tau).abs();
            count += 1;
        }
        last_tau = tau[1];
        // RK4 with the applied torque held over the cycle.
        let h = dt / sub as f64;
        for _ in 0..sub {
            let f = |q: &JointVector, qd: &JointVector| {
                arm_model::dynamics::forward_dynamics(&truth, q, qd, &tau, terms)
            };
            let (q0, v0) = (s.q, s.qd);
            let a1 = f(&q0, &v0);
            let (q2, v2) = (q0 + v0 * (h / 2.0), v0 + a1 * (h / 2.0));
            let a2 = f(&q2, &v2);
            let (q3, v3) = (q0 + v2 * (h / 2.0), v0 + a2 * (h / 2.0));
            let a3 = f(&q3, &v3);
            let (q4, v4) = (q0 + v3 * h, v0 + a3 * h);
            let a4 = f(&q4, &v4);
            s.q = q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
            s.qd = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
        }
    }
    let c = ctrl.limiter_counts();
    Row {
        ss_max_mrad: ss_max * 1e3,
        tau_rms_j2: (sq / count as f64).sqrt(),
        chatter_j2: tv / (count as f64 * dt),
        drive_slew_acts: drive.slew_acts,
        ctrl_limited: c.saturation.iter().sum::<u64>() + c.slew.iter().sum::<u64>(),
    }
}

fn main() {
    let law = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("a law name"))
        .unwrap_or(ControlLaw::Rbf);
    let robot = Robot::builtin("paper6").expect("built-in");
    let n = robot.n();
    let mut cabinet = ActuatorLimits::unlimited(n);
    for i in 0..n {
        cabinet.torque_limit_nm[i] = robot.joints[i].limits.tau_max;
        cabinet.slew_nm_per_cycle[i] = if i < 3 { 20.0 } else { 5.0 };
        cabinet.resolution_nm[i] = if i < 3 { 0.05 } else { 0.011 };
    }
    cabinet.delay_cycles = 1;
    let mut coarse = cabinet;
    for r in coarse.resolution_nm.iter_mut().take(n) {
        *r *= 2.0;
    }
    let none = ActuatorLimits::default();
    let no_delay = |a: ActuatorLimits| ActuatorLimits {
        delay_cycles: 0,
        ..a
    };
    let mut slow = cabinet;
    slow.delay_cycles = 4;
    let rows: [(&str, ActuatorLimits, ActuatorLimits); 8] = [
        ("ideal drive", none, none),
        ("cabinet, controller unaware", cabinet, none),
        (
            "cabinet, shaping, no delay comp.",
            cabinet,
            no_delay(cabinet),
        ),
        ("cabinet, shaping + delay comp.", cabinet, cabinet),
        ("2x coarser step, unaware", coarse, none),
        ("2x coarser step, shaping + delay", coarse, coarse),
        ("cabinet with 4 cycles delay, unaware", slow, none),
        ("4 cycles delay, shaping + delay comp.", slow, slow),
    ];
    println!(
        "law {law}; cabinet model: delay 1 cycle, slew 20/5 N·m per cycle, step 0.05/0.011 N·m\n"
    );
    println!("| drive, controller | ss max (mrad) | τ2 RMS (N·m) | τ2 chattering (N·m/s) | drive slew acts | controller limiter acts |");
    println!("|---|---:|---:|---:|---:|---:|");
    for (name, drive, knows) in rows {
        let r = run(law, drive, knows);
        println!(
            "| {name} | {:.3} | {:.2} | {:.0} | {} | {} |",
            r.ss_max_mrad, r.tau_rms_j2, r.chatter_j2, r.drive_slew_acts, r.ctrl_limited
        );
    }
}

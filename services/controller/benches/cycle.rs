//! One control cycle of every law for the 6-joint `paper6` arm on the paper task's kind of
//! trajectory (criterion). Run: `cargo bench -p arm-controller --bench cycle`.
//!
//! The fixture (robot, controller, a synthetic 11-segment quintic trajectory, 1000 states
//! along it) is built outside the timed loop; each iteration is one `Controller::update`
//! including the RBF adaptation step. The last case is `rbf` with actuator shaping (slew,
//! torque step) and one cycle of delay compensation (one forward-dynamics call).

use arm_controller::{Controller, ControllerConfig, MeasuredState};
use arm_interfaces::ControlLaw;
use arm_model::{JointVector, Robot};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

#[path = "support/mod.rs"]
mod support;
use support::fixture_trajectory;

fn bench_laws(c: &mut Criterion) {
    let robot = Robot::builtin("paper6").expect("built-in robot");
    let n = robot.n();
    let trajectory = fixture_trajectory(n);
    let mut group = c.benchmark_group("cycle_paper6");
    let mut cases: Vec<(String, ControllerConfig)> = ControlLaw::ALL
        .iter()
        .map(|law| {
            let cfg = ControllerConfig {
                law: *law,
                ..Default::default()
            };
            (law.name().to_string(), cfg)
        })
        .collect();
    // rbf fitted to a drive: slew, torque step, one cycle of delay compensated by prediction.
    let mut shaped = ControllerConfig::default();
    shaped.actuator.slew_nm_per_cycle = [20.0; 7];
    shaped.actuator.resolution_nm = [0.02; 7];
    shaped.actuator.delay_cycles = 1;
    cases.push(("rbf+actuator+d1".to_string(), shaped));
    for (name, mut cfg) in cases {
        cfg.nominal.mass_scale = 0.8;
        cfg.nominal.inertia_scale = 0.8;
        let mut sut = Controller::new(&cfg, &robot, 1000.0).expect("valid controller");
        sut.prepare(&trajectory);
        let states: Vec<(MeasuredState, arm_interfaces::Setpoint)> = (0..1000)
            .map(|k| {
                let t = k as f64 * 0.011;
                let sp = trajectory.sample_at(t);
                let mut s = MeasuredState::at_rest(t, &robot);
                for i in 0..n {
                    s.q[i] = sp.q[i] + 1e-3 * ((k + i) as f64).cos();
                    s.qd[i] = sp.qd[i] + 1e-2 * ((k * 3 + i) as f64).sin();
                }
                s.tau_env = JointVector::zeros();
                (s, sp)
            })
            .collect();
        // Per-cycle timing for the p99 criterion does not report.
        let mut samples: Vec<f64> = Vec::with_capacity(20_000);
        for k in 0..20_000 {
            let (s, sp) = &states[k % states.len()];
            let t0 = std::time::Instant::now();
            black_box(sut.update(black_box(s), black_box(sp)).expect("finite"));
            samples.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        samples.sort_by(f64::total_cmp);
        let p99 = samples[(0.99 * (samples.len() - 1) as f64).round() as usize];
        eprintln!(
            "{:<16} per-cycle over 20000 cycles: mean {mean:.3} µs, p50 {:.3} µs, p99 {p99:.3} µs (nodes {})",
            name,
            samples[samples.len() / 2],
            sut.network().map_or(0, |net| net.nodes())
        );
        let mut k = 0usize;
        group.bench_function(name.as_str(), |b| {
            b.iter(|| {
                let (s, sp) = &states[k % states.len()];
                k += 1;
                black_box(sut.update(black_box(s), black_box(sp)).expect("finite"))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_laws);
criterion_main!(benches);

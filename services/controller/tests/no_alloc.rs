//! `Controller::update` allocates nothing after start-up, for every law, with the τ_e
//! estimator and with actuator shaping and delay compensation: a counting global allocator
//! sees zero allocations over a thousand cycles (style: "Hot paths never allocate").

use arm_controller::{Controller, ControllerConfig, MeasuredState};
use arm_interfaces::{ControlLaw, Trajectory};
use arm_model::Robot;
use arm_testkit::{count_allocations, CountingAllocator};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn trajectory(n: usize) -> Trajectory {
    let mut t = Trajectory::empty(n);
    t.id = 1;
    t.n_segments = 3;
    for k in 0..3 {
        t.durations[k] = 1.0;
        for j in 0..n {
            let h = 0.2 * (k as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 };
            t.coeffs[k][j] = [0.1 * k as f64, 0.0, 0.0, 10.0 * h, -15.0 * h, 6.0 * h];
        }
    }
    t
}

#[test]
fn update_allocates_nothing_for_any_law() {
    let robot = Robot::builtin("paper6").unwrap();
    let n = robot.n();
    let traj = trajectory(n);
    for law in ControlLaw::ALL {
        for (estimator, shaped) in [(false, false), (true, false), (false, true)] {
            let mut cfg = ControllerConfig {
                law,
                ..Default::default()
            };
            if estimator {
                cfg.tau_env.source = arm_controller::config::TauEnvSource::Estimator;
            }
            if shaped {
                // Slew, torque step and a 2-cycle delay compensated by prediction.
                cfg.actuator.slew_nm_per_cycle = [5.0; 7];
                cfg.actuator.resolution_nm = [0.02; 7];
                cfg.actuator.delay_cycles = 2;
            }
            let mut sut = Controller::new(&cfg, &robot, 1000.0).unwrap();
            sut.prepare(&traj);
            let mut state = MeasuredState::at_rest(0.0, &robot);
            sut.update(&state, &traj.sample_at(0.0)).unwrap();
            let ((), allocations) = count_allocations(|| {
                for k in 1..1000 {
                    state.t = k as f64 * 1e-3;
                    let sp = traj.sample_at(state.t);
                    for i in 0..n {
                        state.q[i] = sp.q[i] + 1e-3;
                        state.qd[i] = sp.qd[i];
                    }
                    let out = sut.update(&state, &sp).unwrap();
                    std::hint::black_box(out);
                    sut.set_fault(k % 100 == 0);
                }
            });
            assert_eq!(
                allocations, 0,
                "law {law} (estimator {estimator}, shaped {shaped}) allocated in update"
            );
        }
    }
}

//! Properties of planned trajectories: continuity at interior nodes, rest at both ends, eq. 14
//! for a single segment, limits respected after stretching, the paper's Table 2 task.

use arm_interfaces::Trajectory;
use arm_model::JointVector;
use arm_planner::{plan, plan_from, plan_paths, DurationSource, InteriorRule, PathLimits, Task};
use std::path::Path;

fn paper_task() -> Task {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/tasks/paper-table2.toml"
    );
    Task::load(Path::new(path)).expect("the paper task loads")
}

fn task(text: &str) -> Task {
    Task::from_toml(text, "test.toml", Path::new(".")).expect("the test task is valid")
}

/// Boundary times of every segment (s from the start).
fn node_times(t: &Trajectory) -> Vec<f64> {
    let mut out = vec![0.0];
    for k in 0..t.segments() {
        out.push(out[k] + t.durations[k]);
    }
    out
}

/// Left and right limits of (q, q̇, q̈) at every interior node, each from its own segment's
/// polynomial, plus a numerical check by sampling the wire trajectory just before and after.
#[allow(clippy::needless_range_loop)] // k indexes segments, times and coefficients alike
fn assert_continuous(t: &Trajectory) {
    let times = node_times(t);
    for k in 1..t.segments() {
        for j in 0..t.n() {
            let left =
                arm_interfaces::trajectory::eval_quintic(&t.coeffs[k - 1][j], t.durations[k - 1]);
            let right = arm_interfaces::trajectory::eval_quintic(&t.coeffs[k][j], 0.0);
            let scale = 1.0 + left.0.abs() + left.1.abs() + left.2.abs();
            assert!(
                (left.0 - right.0).abs() < 1e-9 * scale,
                "q jumps at node {} joint {}",
                k + 1,
                j + 1
            );
            assert!(
                (left.1 - right.1).abs() < 1e-9 * scale,
                "q̇ jumps at node {} joint {}",
                k + 1,
                j + 1
            );
            assert!(
                (left.2 - right.2).abs() < 1e-8 * scale,
                "q̈ jumps at node {} joint {}",
                k + 1,
                j + 1
            );
        }
        // Numerically, through the wire type's sampler: the change across ±h is O(h).
        let h = 1e-7;
        let before = t.sample_at(times[k] - h);
        let after = t.sample_at(times[k] + h);
        for j in 0..t.n() {
            assert!(
                (before.q[j] - after.q[j]).abs() < 1e-5,
                "sampled q jumps at node {}",
                k + 1
            );
            assert!(
                (before.qd[j] - after.qd[j]).abs() < 1e-4,
                "sampled q̇ jumps at node {}",
                k + 1
            );
            assert!(
                (before.qdd[j] - after.qdd[j]).abs() < 1e-3,
                "sampled q̈ jumps at node {}",
                k + 1
            );
        }
    }
}

fn assert_rest_at_both_ends(t: &Trajectory) {
    let last = t.segments() - 1;
    for j in 0..t.n() {
        let (_, v0, a0) = arm_interfaces::trajectory::eval_quintic(&t.coeffs[0][j], 0.0);
        let (_, v1, a1) =
            arm_interfaces::trajectory::eval_quintic(&t.coeffs[last][j], t.durations[last]);
        for (what, x) in [
            ("start q̇", v0),
            ("start q̈", a0),
            ("end q̇", v1),
            ("end q̈", a1),
        ] {
            assert!(x.abs() < 1e-9, "{what} of joint {} is {x}", j + 1);
        }
    }
}

/// Every joint at 1 kHz stays within its velocity and acceleration limit.
fn assert_within_limits(t: &Trajectory, qd_max: &JointVector, qdd_max: &JointVector) {
    let total = t.duration_s();
    let steps = (total * 1000.0).ceil() as usize;
    for i in 0..=steps {
        let sp = t.sample_at((i as f64 * 1e-3).min(total - 1e-12));
        for j in 0..t.n() {
            assert!(
                sp.qd[j].abs() <= qd_max[j] * (1.0 + 1e-9),
                "q̇{} = {} at t = {} s",
                j + 1,
                sp.qd[j],
                i as f64 * 1e-3
            );
            assert!(
                sp.qdd[j].abs() <= qdd_max[j] * (1.0 + 1e-9),
                "q̈{} = {} at t = {} s",
                j + 1,
                sp.qdd[j],
                i as f64 * 1e-3
            );
        }
    }
}

#[test]
fn paper_task_is_continuous_at_every_interior_node_and_at_rest_at_both_ends() {
    let sut = plan(&paper_task()).expect("plans");
    assert_eq!(sut.trajectory.n_segments, 11);
    assert_eq!(sut.trajectory.n_joints, 6);
    assert!(sut.trajectory.validate().is_ok());
    assert_continuous(&sut.trajectory);
    assert_rest_at_both_ends(&sut.trajectory);
}

#[test]
fn paper_task_passes_through_every_node_of_table2() {
    let task = paper_task();
    let sut = plan(&task).expect("plans");
    let times = node_times(&sut.trajectory);
    for (i, node) in task.nodes.iter().enumerate() {
        let sp = sut
            .trajectory
            .sample_at(times[i] + if i == 0 { 0.0 } else { -1e-12 });
        for j in 0..6 {
            assert!(
                (sp.q[j] - node.q[j]).abs() < 1e-9,
                "node {} joint {}",
                i + 1,
                j + 1
            );
        }
    }
    assert!((task.nodes[0].q[0] - 32.0364f64.to_radians()).abs() < 1e-15);
}

#[test]
fn heuristic_rule_is_continuous_and_at_rest_too() {
    let mut task = paper_task();
    task.interior = InteriorRule::Heuristic;
    let sut = plan(&task).expect("plans");
    assert_continuous(&sut.trajectory);
    assert_rest_at_both_ends(&sut.trajectory);
}

#[test]
fn single_segment_is_exactly_eq14_at_rest() {
    let sut = plan(&task(
        "robot = \"planar2\"\n[[node]]\njoints = [0.0, 0.5]\njoints_unit = \"rad\"\n\
         [[node]]\njoints = [1.0, -0.5]\njoints_unit = \"rad\"\nduration_s = 2.0\n",
    ))
    .expect("plans");
    let t = 2.0f64;
    for (j, (q0, qf)) in [(0.0, 1.0), (0.5, -0.5)].into_iter().enumerate() {
        let h = qf - q0;
        // Eq. 14 with θ̇0 = θ̇f = θ̈0 = θ̈f = 0 (a4 with the sign corrected).
        let want = [
            q0,
            0.0,
            0.0,
            20.0 * h / (2.0 * t.powi(3)),
            -30.0 * h / (2.0 * t.powi(4)),
            12.0 * h / (2.0 * t.powi(5)),
        ];
        for (k, (got, want)) in sut.trajectory.coeffs[0][j].iter().zip(want).enumerate() {
            assert!(
                (got - want).abs() < 1e-15,
                "joint {} a{k}: {got} vs {want}",
                j + 1
            );
        }
    }
    assert!(!sut.report.stretched());
}

#[test]
fn given_durations_that_break_a_limit_are_stretched_and_reported() {
    let task = task(
        "robot = \"planar2\"\nsegment_duration_s = 0.1\n\
         [[node]]\njoints = [0, 0]\njoints_unit = \"deg\"\n\
         [[node]]\njoints = [90, -45]\njoints_unit = \"deg\"\n\
         [[node]]\njoints = [100, 30]\njoints_unit = \"deg\"\n\
         [[node]]\njoints = [-60, 0]\njoints_unit = \"deg\"\nduration_s = 5.0\n",
    );
    let sut = plan(&task).expect("plans");
    assert!(sut.report.stretched());
    for (seg, asked) in sut.report.segments.iter().zip([0.1, 0.1, 5.0]) {
        assert_eq!(seg.requested_s, asked);
        assert!(seg.duration_s >= asked, "never shortened");
        assert_eq!(seg.source, DurationSource::Given);
    }
    assert!(sut.report.segments[0].stretched);
    assert_within_limits(
        &sut.trajectory,
        &task.velocity_limits(),
        &task.acceleration_limits(),
    );
    assert_continuous(&sut.trajectory);
}

#[test]
fn durations_from_limits_touch_a_limit_on_some_joint() {
    let task = task(
        "robot = \"paper6\"\nvelocity_scale = 0.5\nacceleration_scale = 0.5\n\
         [[node]]\njoints = [0, 90, -90, 0, 0, 0]\njoints_unit = \"deg\"\n\
         [[node]]\njoints = [60, 60, -60, 20, 30, 40]\njoints_unit = \"deg\"\n\
         [[node]]\njoints = [-30, 45, -100, -40, 0, 90]\njoints_unit = \"deg\"\n",
    );
    let sut = plan(&task).expect("plans");
    let (qd, qdd) = (task.velocity_limits(), task.acceleration_limits());
    assert_within_limits(&sut.trajectory, &qd, &qdd);
    for seg in &sut.report.segments {
        assert_eq!(seg.source, DurationSource::FromLimits);
        let tightest = (0..6)
            .map(|j| (seg.peak_qd[j] / qd[j]).max(seg.peak_qdd[j] / qdd[j]))
            .fold(0.0, f64::max);
        // The rest-to-rest duration is tight for a segment alone; moving through a node
        // lowers the peaks, never above the limit.
        assert!(
            tightest > 0.5 && tightest <= 1.0 + 1e-9,
            "segment {}→{}: {tightest}",
            seg.from_node,
            seg.to_node
        );
    }
}

#[test]
fn stretching_ends_within_limits_for_many_random_paths() {
    use proptest::prelude::*;
    let mut runner = proptest::test_runner::TestRunner::new(proptest::test_runner::Config {
        cases: 64,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        ..Default::default()
    });
    let strategy = (2usize..10, 1usize..4).prop_flat_map(|(nodes, joints)| {
        (
            proptest::collection::vec(proptest::collection::vec(-3.0f64..3.0, nodes), joints),
            proptest::collection::vec(0.01f64..2.0, nodes - 1),
        )
    });
    runner
        .run(&strategy, |(paths, durations)| {
            let asked: Vec<Option<f64>> = durations.iter().map(|&d| Some(d)).collect();
            let mut qd = JointVector::zeros();
            let mut qdd = JointVector::zeros();
            for j in 0..paths.len() {
                qd[j] = 1.0 + j as f64;
                qdd[j] = 5.0 + 3.0 * j as f64;
            }
            for rule in [
                InteriorRule::MinimumJerk,
                InteriorRule::Heuristic,
                InteriorRule::Monotone,
            ] {
                let sut = plan_paths(&paths, &asked, &PathLimits::rates(qd, qdd), rule);
                for (seg, &d) in sut.report.segments.iter().zip(&durations) {
                    prop_assert!(seg.duration_s >= d);
                    for j in 0..paths.len() {
                        prop_assert!(seg.peak_qd[j] <= qd[j] * (1.0 + 1e-9));
                        prop_assert!(seg.peak_qdd[j] <= qdd[j] * (1.0 + 1e-9));
                    }
                }
                assert_continuous(&sut.trajectory);
                assert_rest_at_both_ends(&sut.trajectory);
            }
            Ok(())
        })
        .expect("every random path plans within its limits");
}

#[test]
fn prepended_segment_starts_at_the_measured_state() {
    let task = paper_task();
    let mut start = task.nodes[0].q;
    for j in 0..6 {
        start[j] += 0.1;
    }
    let sut = plan_from(&task, &start).expect("plans");
    assert_eq!(sut.trajectory.n_segments, 12);
    assert_eq!(sut.report.segments[0].from_node, 0);
    assert_eq!(sut.report.segments[0].source, DurationSource::FromLimits);
    let sp = sut.trajectory.sample_at(0.0);
    for j in 0..6 {
        assert!((sp.q[j] - start[j]).abs() < 1e-12);
    }
    assert_continuous(&sut.trajectory);
    assert_rest_at_both_ends(&sut.trajectory);
}

#[test]
fn report_table_names_every_segment_and_the_rule() {
    let sut = plan(&paper_task()).expect("plans");
    let text = sut.report.to_string();
    assert!(text.contains("minimum-jerk"), "{text}");
    assert!(text.contains("11→12"), "{text}");
    assert!(text.contains("qdd6"), "{text}");
}

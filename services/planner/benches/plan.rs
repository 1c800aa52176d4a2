//! Planning the paper's Table 2 task (12 nodes, `paper6`) and sampling one setpoint, per call.
//!
//! Run: `cargo bench -p arm-planner --bench plan`. The task is loaded once, outside the timed
//! loop; `plan` covers interior nodes, eq. 14, stretching checks and the path-limit check.

use arm_planner::{plan, InteriorRule, Task};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn paper_task() -> Task {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/tasks/paper-table2.toml"
    );
    Task::load(path.as_ref()).expect("paper task loads")
}

fn bench(c: &mut Criterion) {
    let task = paper_task();
    c.bench_function("plan paper-table2 (minimum-jerk)", |b| {
        b.iter(|| plan(black_box(&task)).expect("plans"))
    });
    let mut heuristic = task.clone();
    heuristic.interior = InteriorRule::Heuristic;
    c.bench_function("plan paper-table2 (heuristic)", |b| {
        b.iter(|| plan(black_box(&heuristic)).expect("plans"))
    });
    let traj = plan(&task).expect("plans").trajectory;
    let mut t_ns = 0u64;
    let end = arm_interfaces::clock::s_to_ns(traj.duration_s());
    c.bench_function("sample one setpoint", |b| {
        b.iter(|| {
            t_ns = (t_ns + 7_919_777) % end;
            black_box(traj.sample(black_box(t_ns)))
        })
    });
    c.bench_function("load paper-table2 task file", |b| b.iter(paper_task));
}

criterion_group!(benches, bench);
criterion_main!(benches);

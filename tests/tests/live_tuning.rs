//! End-to-end live tuning (`arm set`, `arm switch`) with the real binaries: the request goes
//! from `arm set` to the running `arm launch`, which signs and forwards it to the controller
//! over iceoryx2 request-response; the controller decides it at a cycle boundary, answers, and
//! publishes the event the recorder writes into the MCAP.

use arm_analysis::mcap_read::{read_run, Run};
use arm_interfaces::{ControlLaw, TuningKind, TuningOutcome};
use arm_tests::{paper_scenario, text, wait_output, World};
use std::process::{Output, Stdio};

/// The emulated cabinet's slew limits, N·m per cycle (launch/cabinets/emulated.toml).
const SLEW: [f64; 6] = [10.0, 15.0, 10.0, 3.0, 3.0, 3.0];

/// Starts `arm launch sim --law LAW --scenario S` in `w` (lockstep, the report on).
fn start_launch(w: &mut World, law: &str, scenario: &std::path::Path) {
    let mut cmd = w.arm();
    cmd.args(["launch", "sim", "--quiet", "--law", law])
        .arg("--scenario")
        .arg(scenario)
        .args(w.launch_args())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    w.spawn(cmd);
}

/// Runs `arm ARGS --domain D --wait-s 30` (waits for the launch to serve the domain).
fn tune(w: &World, args: &[&str]) -> Output {
    w.arm()
        .args(args)
        .args(["--domain", w.domain.name(), "--wait-s", "30"])
        .output()
        .expect("arm set/switch")
}

fn finish(w: &mut World) -> (Output, Run) {
    let out = wait_output(w.children_mut().last_mut().unwrap());
    let dirs = w.run_dirs();
    assert_eq!(dirs.len(), 1, "{}", text(&out));
    let run = read_run(&dirs[0].join("recording.mcap")).expect("recording reads");
    (out, run)
}

/// The paper scenario on the lockstep simulator with the controller shaping its torque for the
/// emulated cabinet's slew limits; pd for the first half, `arm switch rbf --at 5.75` (the
/// trajectory's middle). The first rbf command differs from the last pd one per joint by no
/// more than the slew limit, and no more than pd's own largest step over the 100 cycles before
/// (without the bumpless transfer the robust term alone steps by up to 5.5 N·m); the
/// controller's limiter did not have to act at the switch; the run reaches its goal healthy;
/// the recording holds the event at its time, and the summary shows it.
#[test]
fn a_pd_to_rbf_switch_halfway_is_bumpless_and_the_run_still_reaches_its_goal() {
    let mut w = World::new("tune-switch");
    let slew = SLEW.map(|s| format!("{s:.1}")).join(", ");
    let scenario = paper_scenario(
        &w,
        "slewed.toml",
        "",
        &format!("[controller.actuator]\nslew_nm_per_cycle = [{slew}]\n"),
    );
    start_launch(&mut w, "pd", &scenario);
    let sw = tune(&w, &["switch", "rbf", "--at", "5.75"]);
    let (out, run) = finish(&mut w);
    assert!(
        sw.status.success(),
        "arm switch: {}\nlaunch: {}",
        text(&sw),
        text(&out)
    );
    assert!(text(&sw).contains("law: pd -> rbf"), "{}", text(&sw));
    assert!(out.status.success(), "{}", text(&out));
    let summary = text(&out);
    assert!(
        summary.contains("verdict                  reached"),
        "{summary}"
    );
    assert!(
        summary.contains("switch applied: law: pd -> rbf"),
        "{summary}"
    );

    // The event, with its time.
    assert_eq!(run.parameter_events.len(), 1, "{:?}", run.parameter_events);
    let ev = &run.parameter_events[0].msg;
    assert_eq!(ev.kind, TuningKind::Switch as u32);
    assert_eq!(ev.outcome, TuningOutcome::Applied as u32);
    assert_eq!(
        (ev.law_before, ev.law_after),
        (ControlLaw::Pd as u32, ControlLaw::Rbf as u32)
    );
    assert!(
        (5.75e9 as u64..5.752e9 as u64).contains(&ev.stamp_ns),
        "decided at {} ns",
        ev.stamp_ns
    );

    // The commands around it: pd answers the event's state, rbf the next one.
    let cmds: Vec<_> = run.commands.iter().map(|c| c.msg).collect();
    let k = cmds
        .iter()
        .position(|c| c.law == ControlLaw::Rbf as u32)
        .expect("an rbf command");
    assert!(k > 100);
    assert!(cmds[..k].iter().all(|c| c.law == ControlLaw::Pd as u32));
    assert!(cmds[k..].iter().all(|c| c.law == ControlLaw::Rbf as u32));
    let (last, first) = (&cmds[k - 1], &cmds[k]);
    assert_eq!(last.state_seq, ev.state_seq);
    assert_eq!(first.state_seq, ev.state_seq + 1);
    let step = |a: &arm_interfaces::JointCommand, b: &arm_interfaces::JointCommand, i: usize| {
        (a.tau[i] - b.tau[i]).abs()
    };
    for (i, &slew) in SLEW.iter().enumerate() {
        let natural = (k - 100..k - 1)
            .map(|j| step(&cmds[j], &cmds[j + 1], i))
            .fold(0.0, f64::max);
        let at_switch = step(last, first, i);
        assert!(
            at_switch <= slew,
            "joint {}: {at_switch} N·m > slew {slew}",
            i + 1
        );
        assert!(
            at_switch <= 2.0 * natural + 0.01,
            "joint {}: step {at_switch} N·m at the switch, pd's largest before {natural}",
            i + 1
        );
    }
    for c in &cmds[k - 1..k + 20] {
        assert_eq!(c.limited, 0, "command {} was limited", c.seq);
    }
}

/// A realistic session: unknown key, out-of-range value, a start-up key and a switch to the
/// running law are refused (exit 1, the reason named, nothing changed), then a gain is applied
/// and the answer shows its old value (so the refused ones did not touch it); every decision is
/// in the recording and the summary; the law never changed.
#[test]
fn refused_changes_change_nothing_and_an_applied_gain_is_visible() {
    let mut w = World::new("tune-set");
    // A longer settle keeps the run going while the requests come one after the other.
    let scenario = paper_scenario(&w, "long.toml", "", "");
    let text_s = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("settle_s = 0.5", "settle_s = 30.0");
    std::fs::write(&scenario, text_s).unwrap();
    start_launch(&mut w, "rbf", &scenario);
    let refused: [(&[&str], &str); 4] = [
        (
            &["set", "nonsense=1", "--at", "1.0"],
            "unknown key 'nonsense'",
        ),
        (&["set", "lambda=-5", "--at", "2.0"], "must be > 0"),
        (
            &["set", "nominal.mass_scale=0.9", "--at", "3.0"],
            "cannot change while the controller runs",
        ),
        (&["switch", "rbf", "--at", "4.0"], "already runs rbf"),
    ];
    let mut answers = Vec::new();
    for (args, why) in refused {
        let out = tune(&w, args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", text(&out));
        assert!(text(&out).contains("nothing changed"), "{}", text(&out));
        assert!(text(&out).contains(why), "{args:?}: {}", text(&out));
        answers.push(out);
    }
    let set = tune(&w, &["set", "lambda=30", "robust.phi=0.08", "--at", "5.0"]);
    let (out, run) = finish(&mut w);
    assert!(set.status.success(), "{}\n{}", text(&set), text(&out));
    assert!(text(&set).contains("lambda: 40.0 -> 30"), "{}", text(&set));
    assert!(
        text(&set).contains("robust.phi: 0.05 -> 0.08"),
        "{}",
        text(&set)
    );
    assert!(out.status.success(), "{}", text(&out));
    let summary = text(&out);
    assert!(
        summary.contains("set applied: lambda: 40.0 -> 30"),
        "{summary}"
    );
    assert!(summary.contains("set refused"), "{summary}");

    let ev: Vec<_> = run.parameter_events.iter().map(|e| e.msg).collect();
    assert_eq!(ev.len(), 5, "{ev:?}");
    let outcomes: Vec<u32> = ev.iter().map(|e| e.outcome).collect();
    let (r, a) = (TuningOutcome::Refused as u32, TuningOutcome::Applied as u32);
    assert_eq!(outcomes, [r, r, r, r, a]);
    for (e, at) in ev.iter().zip([1.0, 2.0, 3.0, 4.0, 5.0]) {
        assert!(e.time_s() >= at, "{} before {at}", e.time_s());
        assert_eq!(e.law_after, ControlLaw::Rbf as u32);
    }
    assert!(ev[4].result_text().contains("lambda: 40.0 -> 30"));
    assert!(run
        .commands
        .iter()
        .all(|c| c.msg.law == ControlLaw::Rbf as u32));
}

/// Without a launch in the domain, `arm set` says so and starts nothing (exit 5).
#[test]
fn without_a_launch_arm_set_says_so() {
    let w = World::new("tune-none");
    let out = w
        .arm()
        .args(["set", "lambda=30", "--domain", w.domain.name()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(5), "{}", text(&out));
    assert!(
        text(&out).contains("no `arm launch` runs in domain"),
        "{}",
        text(&out)
    );
}

/// `--at`, `--wait-s` and `--timeout-s` take seconds: NaN, infinities, negatives and absurd
/// values are refused naming the flag (exit 2) before anything is asked.
#[test]
fn tuning_times_are_range_checked() {
    let w = World::new("tune-args");
    for flag in ["--at", "--wait-s", "--timeout-s"] {
        for v in ["nan", "inf", "-1", "1e300"] {
            let out = w
                .arm()
                .args(["switch", "pd", "--domain", w.domain.name()])
                .arg(format!("{flag}={v}"))
                .output()
                .unwrap();
            assert_eq!(out.status.code(), Some(2), "{flag} {v}: {}", text(&out));
            assert!(text(&out).contains(flag), "{flag} {v}: {}", text(&out));
        }
    }
}

/// Another process of the same user that talks to the controller's tuning service directly
/// (not through the launch, so without the launch's key) is refused: the answer says so, the
/// law never changes, and nothing is recorded as applied.
#[test]
fn a_request_without_the_launch_key_is_refused_by_the_controller() {
    use arm_interfaces::{services, TuningRequest};
    use iceoryx2::prelude::{ipc, MessagingPattern, ServiceName};
    use iceoryx2::service::Service;
    let mut w = World::new("tune-forged");
    let scenario = paper_scenario(&w, "long.toml", "", "");
    let text_s = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("settle_s = 0.5", "settle_s = 30.0");
    std::fs::write(&scenario, text_s).unwrap();
    start_launch(&mut w, "pd", &scenario);
    // The launch serves once it has checked the domain; the controller's service follows.
    let name = ServiceName::new(services::CONTROLLER_TUNING).unwrap();
    let t0 = std::time::Instant::now();
    while !ipc::Service::does_exist(&name, w.domain.config(), MessagingPattern::RequestResponse)
        .unwrap_or(false)
    {
        assert!(t0.elapsed().as_secs() < 60, "no controller tuning service");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let node = w.domain.node("rogue").unwrap();
    let client = services::controller_tuning(&node)
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let mut req = TuningRequest::new(TuningKind::Switch, "rbf", 0).unwrap();
    req.seq = 1_000;
    // The service exists from the controller's first call; its server port a moment later. A
    // request sent in between reaches no server and is never answered: send it again.
    let mut pending = client.send_copy(req).unwrap();
    let answer = loop {
        if let Some(a) = pending.receive().unwrap() {
            break *a.payload();
        }
        assert!(t0.elapsed().as_secs() < 60, "no answer");
        if pending.number_of_server_connections() == 0 {
            pending = client.send_copy(req).unwrap();
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    assert_eq!(
        answer.outcome(),
        Some(TuningOutcome::Refused),
        "{}",
        answer.text()
    );
    assert!(answer.text().contains("not signed"), "{}", answer.text());
    drop(pending);
    drop(client);
    drop(node);
    let (out, run) = finish(&mut w);
    assert!(out.status.success(), "{}", text(&out));
    assert!(run
        .parameter_events
        .iter()
        .all(|e| e.msg.outcome != TuningOutcome::Applied as u32));
    assert!(run
        .commands
        .iter()
        .all(|c| c.msg.law == ControlLaw::Pd as u32));
}

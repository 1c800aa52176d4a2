//! The parsers (task, robot, cabinet files) and the EtherCAT emulator's frame handling never
//! panic, whatever they are fed: random text, and valid files with random damage.
//!
//! A short run is part of the tests; the dedicated run is
//! `RBF_ARM_FUZZ_CASES=100000 cargo test --release -p arm-tests --test e2e fuzz`.

use arm_tests::workspace_root;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn cases() -> u32 {
    std::env::var("RBF_ARM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Valid text with up to four random edits: a byte range replaced by random text, deleted, or
/// duplicated, so the damage lands inside keys, numbers, strings and brackets alike.
fn damaged(valid: String) -> impl Strategy<Value = String> {
    let len = valid.len().max(1);
    proptest::collection::vec((0..len, 0..len.min(24), "[ -~\n]{0,12}", 0..3u8), 0..4).prop_map(
        move |edits| {
            let mut s = valid.clone().into_bytes();
            for (at, span, text, kind) in edits {
                let at = at.min(s.len());
                let end = (at + span).min(s.len());
                match kind {
                    0 => {
                        s.splice(at..end, text.bytes());
                    }
                    1 => {
                        s.drain(at..end);
                    }
                    _ => {
                        let piece: Vec<u8> = s[at..end].to_vec();
                        s.splice(at..at, piece);
                    }
                }
            }
            String::from_utf8_lossy(&s).into_owned()
        },
    )
}

fn any_text(valid: &str) -> BoxedStrategy<String> {
    prop_oneof![
        damaged(valid.to_string()),
        "[ -~\n]{0,200}",
        proptest::collection::vec(
            prop_oneof![
                Just("[[node]]\n".to_string()),
                Just("[[joint]]\n".to_string()),
                Just("[[axis]]\n".to_string()),
                "[a-z_]{1,12} = -?[0-9]{1,4}(\\.[0-9]{0,3})?\n",
                "[a-z_]{1,12} = \"[a-z0-9]{0,6}\"\n",
                "[a-z_]{1,12} = \\[(-?[0-9]{1,3}, ){0,7}\\]\n",
            ],
            0..20
        )
        .prop_map(|v| v.concat()),
    ]
    .boxed()
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(workspace_root().join(rel)).unwrap()
}

/// Task files: every input is either a task or an error, never a panic.
#[test]
fn fuzz_task_parser_never_panics() {
    let valid = read("launch/tasks/paper-table2.toml");
    let base = workspace_root().join("launch/tasks");
    runner()
        .run(&any_text(&valid), |text| {
            let _ = arm_planner::Task::from_toml(&text, "fuzz.toml", &base);
            Ok(())
        })
        .unwrap();
}

/// Robot files: every input is either a robot or an error, never a panic.
#[test]
fn fuzz_robot_parser_never_panics() {
    let dir = workspace_root().join("model/robots");
    let first = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "toml"))
        .expect("a robot file in model/robots");
    let valid = std::fs::read_to_string(first).unwrap();
    runner()
        .run(&any_text(&valid), |text| {
            let _ = arm_model::Robot::from_toml_str(&text, "fuzz.toml");
            Ok(())
        })
        .unwrap();
}

/// Cabinet files: every input is either a cabinet or an error, never a panic.
#[test]
fn fuzz_cabinet_parser_never_panics() {
    let valid = read("launch/cabinets/emulated.toml");
    runner()
        .run(&any_text(&valid), |text| {
            let _ = arm_bridge::cabinet::Cabinet::from_toml(&text, "fuzz.toml");
            Ok(())
        })
        .unwrap();
}

/// EtherCAT frames: random frames, and frames with a valid EtherCAT header and random
/// datagrams, are processed or refused, never a panic.
#[test]
fn fuzz_ethercat_frames_never_panic() {
    use arm_ecat_emu::{EmulatedSegment, EscConfig, SimpleAxis};
    let header = |len: usize| -> Vec<u8> {
        let mut f = vec![0xff; 12];
        f.extend_from_slice(&0x88a4u16.to_be_bytes());
        f.extend_from_slice(&((len as u16 & 0x07ff) | 0x1000).to_le_bytes());
        f
    };
    let frames = prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..200),
        proptest::collection::vec(any::<u8>(), 0..180).prop_map(move |body| {
            let mut f = header(body.len());
            f.extend(body);
            f
        }),
    ];
    // One segment across all cases, so state left by one frame meets the next.
    let segment = std::cell::RefCell::new(EmulatedSegment::new(
        (0..2).map(|i| (EscConfig::default(), SimpleAxis::new(i))),
    ));
    let now = std::cell::Cell::new(0u64);
    runner()
        .run(&frames, |mut frame| {
            now.set(now.get() + 1_000_000);
            let mut seg = segment.borrow_mut();
            let _ = seg.process_frame(&mut frame, now.get());
            seg.poll(now.get());
            Ok(())
        })
        .unwrap();
}

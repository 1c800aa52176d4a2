//! Recordings made before the CDR format (JSON messages with JSON Schemas) are still read:
//! `fixtures/json-v1.mcap` was written by that writer (values in `common/mod.rs`). A file in
//! an encoding this build does not know is refused with a message that says what happened.

mod common;

use arm_interfaces::services;
use arm_recording::{read_run, RunReadError};
use common::*;
use std::collections::BTreeMap;
use std::path::Path;

fn fixture() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/json-v1.mcap")
}

#[test]
fn an_old_json_recording_reads_back_every_message() {
    let sut = read_run(&fixture()).unwrap();
    assert!(sut.complete && sut.legacy_json, "{:?}", sut.stopped_by);
    assert_eq!((sut.messages, sut.unknown), (10, 0));
    let states: Vec<_> = sut.states.iter().map(|s| s.msg).collect();
    assert_eq!(states, (0..3).map(fixture_state).collect::<Vec<_>>());
    let commands: Vec<_> = sut.commands.iter().map(|s| s.msg).collect();
    assert_eq!(commands, (0..3).map(fixture_command).collect::<Vec<_>>());
    assert_eq!(sut.trajectories[0].msg, fixture_trajectory());
    assert_eq!(sut.trajectories[0].log_time_ns, 42);
    assert_eq!(sut.planner_status[0].msg, fixture_status());
    assert_eq!(sut.diagnostics[0].msg, fixture_diagnostics());
    assert_eq!(sut.operator[0].msg, fixture_operator());
    assert_eq!(sut.states[2].log_time_ns, 5_002);
}

#[test]
fn a_recording_in_an_unknown_encoding_says_the_format_changed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("future.mcap");
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(
            std::fs::File::create(&path).unwrap(),
        ))
        .unwrap();
    let sid = w
        .add_schema("rbf_arm.JointState", "flatbuffer", b"?")
        .unwrap();
    let cid = w
        .add_channel(sid, services::JOINT_STATE, "flatbuffer", &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: cid,
        sequence: 0,
        log_time: 1,
        publish_time: 1,
    };
    w.write_to_known_channel(&header, b"\x01\x02").unwrap();
    w.finish().unwrap();
    drop(w);
    let err = read_run(&path).unwrap_err();
    assert!(matches!(err, RunReadError::UnknownEncoding { .. }), "{err}");
    let text = err.to_string();
    for part in [
        "future.mcap",
        "flatbuffer",
        "format changed",
        services::JOINT_STATE,
    ] {
        assert!(text.contains(part), "{part} missing in: {text}");
    }
}

//! What [`RunWriter`] writes, [`read_run`] reads back: every message of every topic, with its
//! log time; a file cut by a crash up to its last complete chunk; and the summary an indexed
//! reader (Foxglove, `mcap info`) uses, with a `ros2msg` schema and a `cdr` channel per topic.

use arm_interfaces::{
    services, ControlLaw, Diagnostics, JointCommand, JointState, OperatorCommand, OperatorRequest,
    PlannerStatus, ProcessRole, Trajectory,
};
use arm_recording::{read_bytes, read_run, RunReadError, RunWriter};
use std::path::Path;

fn state(seq: u64) -> JointState {
    let mut s = JointState::zeroed(2);
    s.seq = seq;
    s.stamp_ns = seq * 1_000_000;
    s.publish_mono_ns = 1_000_000_000 + seq * 10_000;
    s.q[0] = seq as f64 * 1e-3;
    s
}

fn command(seq: u64) -> JointCommand {
    let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
    c.seq = seq;
    c.state_seq = seq;
    c.publish_mono_ns = 1_000_000_000 + seq * 10_000 + 3_000;
    c.tau[1] = seq as f64;
    c
}

/// Writes `chunks` chunks of `per_chunk` state/command pairs, plus one of every other type.
fn write_run(path: &Path, chunks: u64, per_chunk: u64) -> RunWriter {
    let mut w = RunWriter::create(path).unwrap();
    let mut traj = Trajectory::empty(2);
    traj.n_segments = 1;
    traj.durations[0] = 1.0;
    w.write(&traj, 42).unwrap();
    w.write(&PlannerStatus::new(2), 43).unwrap();
    w.write(&Diagnostics::new(ProcessRole::Plant, "plant"), 44)
        .unwrap();
    w.write(&OperatorRequest::new(1, OperatorCommand::Enable), 45)
        .unwrap();
    for c in 0..chunks {
        for k in 0..per_chunk {
            let seq = c * per_chunk + k;
            w.write(&state(seq), 0).unwrap();
            w.write(&command(seq), 0).unwrap();
        }
        w.flush_chunk().unwrap();
    }
    w
}

#[test]
fn a_finished_recording_gives_back_every_message_of_every_topic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let w = write_run(&path, 3, 100);
    assert_eq!(w.counts()[services::JOINT_STATE], 300);
    w.finish().unwrap();
    let sut = read_run(&path).unwrap();
    assert!(sut.complete, "{:?}", sut.stopped_by);
    assert!(!sut.legacy_json);
    assert_eq!(sut.messages, 604);
    assert_eq!((sut.states.len(), sut.commands.len()), (300, 300));
    let others = (
        sut.trajectories.len(),
        sut.planner_status.len(),
        sut.diagnostics.len(),
        sut.operator.len(),
    );
    assert_eq!(others, (1, 1, 1, 1));
    for (k, s) in sut.states.iter().enumerate() {
        assert_eq!(s.msg, state(k as u64));
        assert_eq!(s.log_time_ns, s.msg.publish_mono_ns);
    }
    for (k, c) in sut.commands.iter().enumerate() {
        assert_eq!(c.msg, command(k as u64));
    }
    // No publish stamp on a trajectory: the receive time is its log time.
    assert_eq!(sut.trajectories[0].log_time_ns, 42);
    assert_eq!(sut.unknown, 0);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.channels.len(), services::ALL.len());
    assert_eq!(summary.schemas.len(), services::ALL.len());
    for s in summary.schemas.values() {
        assert_eq!(s.encoding, "ros2msg");
        assert!(s.name.starts_with("rbf_arm/msg/"), "{}", s.name);
        assert!(
            std::str::from_utf8(&s.data).unwrap().contains("uint64 "),
            "{}",
            s.name
        );
    }
    for c in summary.channels.values() {
        assert_eq!(c.message_encoding, "cdr");
        assert!(services::ALL.contains(&c.topic.as_str()), "{}", c.topic);
    }
    assert_eq!(summary.stats.unwrap().message_count, 604);
}

#[test]
fn a_recording_cut_inside_a_chunk_reads_up_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let w = write_run(&path, 4, 50);
    // Simulate a crash: the file as flushed so far, without summary or footer...
    let flushed = std::fs::read(&path).unwrap();
    drop(w);
    let sut = read_bytes(&path, &flushed).unwrap();
    assert!(!sut.complete);
    assert_eq!(sut.states.len(), 200);
    // ...and cut in the middle of the last chunk.
    let mut sizes = Vec::new();
    for cut in [flushed.len() - 1, flushed.len() - 500, flushed.len() / 2] {
        let sut = read_bytes(&path, &flushed[..cut]).unwrap();
        assert!(!sut.complete);
        assert!(sut.stopped_by.is_some());
        // Every message read is one that was written, in order, none invented.
        for (k, s) in sut.states.iter().enumerate() {
            assert_eq!(s.msg, state(k as u64));
        }
        for (k, c) in sut.commands.iter().enumerate() {
            assert_eq!(c.msg, command(k as u64));
        }
        sizes.push(sut.states.len());
    }
    // At least the chunks before the damaged one are read whole.
    assert!(sizes[0] >= 150, "{sizes:?}");
    assert!(sizes[1] >= 150, "{sizes:?}");
    assert!(sizes[2] >= 50 && sizes[2] < 200, "{sizes:?}");
}

#[test]
fn a_file_that_is_not_mcap_is_refused_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"hello world, not mcap").unwrap();
    let err = read_run(&path).unwrap_err();
    assert!(matches!(err, RunReadError::NotMcap { .. }));
    assert!(err.to_string().contains("x.mcap"));
    let err = read_run(&dir.path().join("missing.mcap")).unwrap_err();
    assert!(matches!(err, RunReadError::Io { .. }));
}

/// Offsets of the records of `opcode` in a finished file's data section.
fn records(bytes: &[u8], opcode: u8) -> Vec<std::ops::Range<usize>> {
    let (mut at, mut found) = (8, Vec::new());
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == opcode {
            found.push(at + 9..at + 9 + len);
        }
        if bytes[at] == 0x0f {
            break;
        }
        at += 9 + len;
    }
    found
}

#[test]
fn damage_that_the_message_stream_skips_is_caught_by_the_data_section_crc() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_run(&path, 3, 100).finish().unwrap();
    let good = std::fs::read(&path).unwrap();
    assert!(read_bytes(&path, &good).unwrap().complete);
    // A message index sits between chunks; reading message by message never looks inside it.
    let index = records(&good, 0x07);
    assert!(!index.is_empty(), "no message index in the file");
    let mut bad = good.clone();
    bad[index[1].end - 1] ^= 0x5a;
    let err = read_bytes(&path, &bad).unwrap_err();
    assert!(matches!(err, RunReadError::Corrupted { .. }), "{err}");
    assert!(err.to_string().contains("CRC"), "{err}");
    assert!(err.to_string().contains("run.mcap"), "{err}");
}

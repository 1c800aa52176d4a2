//! Measures how fast [`arm_recording::RunWriter`] encodes and writes joint states and commands
//! (the recorder's per-message cost), and how fast they encode alone. Run:
//! `cargo run --release -p arm-recording --example record_rate -- [messages]`.

use arm_interfaces::{ControlLaw, JointCommand, JointState};
use arm_recording::{Recordable, RunWriter};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(100_000);
    let path = std::env::temp_dir().join(format!("record-rate-{}.mcap", std::process::id()));
    let mut w = RunWriter::create(&path)?;
    let start = Instant::now();
    let mut last_flush = Instant::now();
    for k in 0..n / 2 {
        let mut s = JointState::zeroed(6);
        s.seq = k;
        s.q[..6].copy_from_slice(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6 + k as f64 * 1e-6]);
        w.write(&s, 0)?;
        let mut c = JointCommand::zeroed(6, ControlLaw::Rbf);
        c.seq = k;
        c.tau[..6].copy_from_slice(&[1.5, -2.25, 3.0, 0.125, 0.5, k as f64 * 1e-3]);
        w.write(&c, 0)?;
        if last_flush.elapsed().as_millis() >= 50 {
            w.flush_chunk()?;
            last_flush = Instant::now();
        }
    }
    let written = start.elapsed().as_secs_f64();
    w.finish()?;
    let dt = start.elapsed().as_secs_f64();
    let size = std::fs::metadata(&path)?.len();
    println!(
        "{n} messages in {dt:.3} s: {:.2} µs per message, {:.0} messages/s, {:.0} bytes per message",
        dt / n as f64 * 1e6,
        n as f64 / dt,
        size as f64 / n as f64
    );
    println!(
        "of which writing: {:.2} µs per message; finishing (summary, footer, fsync): {:.3} s",
        written / n as f64 * 1e6,
        dt - written
    );
    std::fs::remove_file(&path)?;

    // The encoding alone, into a reused buffer.
    let mut s = JointState::zeroed(6);
    s.q[..6].copy_from_slice(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let mut c = JointCommand::zeroed(6, ControlLaw::Rbf);
    c.tau[..6].copy_from_slice(&[1.5, -2.25, 3.0, 0.125, 0.5, 0.0]);
    let mut buf = Vec::with_capacity(1024);
    let start = Instant::now();
    let mut bytes = 0;
    for k in 0..n / 2 {
        s.seq = k;
        c.seq = k;
        buf.clear();
        std::hint::black_box(&s).encode(&mut buf);
        bytes += buf.len();
        buf.clear();
        std::hint::black_box(&c).encode(&mut buf);
        bytes += buf.len();
    }
    let dt = start.elapsed().as_secs_f64();
    println!(
        "encoding alone: {:.3} µs per message, {:.0} payload bytes per message",
        dt / n as f64 * 1e6,
        bytes as f64 / n as f64
    );
    Ok(())
}

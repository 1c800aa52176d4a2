//! Writes a small recording with every message type, to open in Foxglove or check with another
//! decoder (e.g. Python's `mcap-ros2-support`). Run:
//! `cargo run -p arm-recording --example sample -- /tmp/sample.mcap` (the file must not exist).

use arm_interfaces::*;
use arm_recording::RunWriter;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: sample OUT.mcap")?;
    let mut w = RunWriter::create(std::path::Path::new(&path))?;
    let mut t = Trajectory::empty(2);
    (t.id, t.start_ns, t.n_segments) = (1, 10_000_000, 2);
    t.durations[..2].copy_from_slice(&[1.0, 0.5]);
    t.coeffs[0][0] = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
    t.coeffs[1][1] = [0.2, 0.0, 0.0, 0.0, 0.0, -0.25];
    w.write(&t, 1_000)?;
    for k in 0..100u64 {
        let mut s = JointState::zeroed(2);
        (s.seq, s.stamp_ns, s.publish_mono_ns) = (k, k * 1_000_000, 2_000 + k * 1_000_000);
        s.q[..2].copy_from_slice(&[(k as f64 * 0.01).sin(), -0.5]);
        w.write(&s, 0)?;
        let mut c = JointCommand::zeroed(2, ControlLaw::Rbf);
        (c.seq, c.state_seq, c.publish_mono_ns) = (k, k, s.publish_mono_ns + 5_000);
        c.tau[..2].copy_from_slice(&[1.5, -(k as f64) * 0.1]);
        w.write(&c, 0)?;
    }
    let mut p = PlannerStatus::new(2);
    (p.seq, p.phase, p.joint_error[1]) = (1, PlannerPhase::Reached as u32, 0.01);
    w.write(&p, 100_000_000)?;
    let mut d = Diagnostics::new(ProcessRole::Plant, "plant");
    d.set_counter(0, "rejected", 3);
    d.set_counter(1, "gaps", 7);
    d.publish_mono_ns = 50_000_000;
    w.write(&d, 0)?;
    let mut o = OperatorRequest::new(1, OperatorCommand::Enable);
    o.publish_mono_ns = 1_500;
    w.write(&o, 0)?;
    w.finish()?;
    println!("wrote {path}");
    Ok(())
}

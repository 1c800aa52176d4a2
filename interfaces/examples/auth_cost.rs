//! What the launch key costs the loop: signing a command (the controller) and verifying it
//! (the loop closer), per command, beside the cost of building the command itself, as the
//! minimum over 300 batches of 10 000 (robust when other work shares the CPU).
//!
//! ```sh
//! cargo run --release -p arm-interfaces --example auth_cost
//! ```
use arm_interfaces::{ControlLaw, JointCommand, LaunchKey};
use std::hint::black_box;
use std::time::Instant;

fn per_call_ns(mut f: impl FnMut(u64) -> u64) -> f64 {
    let mut best = f64::INFINITY;
    let mut sink = 0u64;
    for b in 0..300u64 {
        let t = Instant::now();
        for i in 0..10_000 {
            sink = sink.wrapping_add(f(b * 10_000 + i));
        }
        best = best.min(t.elapsed().as_secs_f64() / 10_000.0);
    }
    black_box(sink);
    best * 1e9
}

fn command(seq: u64) -> JointCommand {
    let mut c = JointCommand::zeroed(6, ControlLaw::Rbf);
    c.seq = seq;
    c.state_seq = seq;
    c.publish_mono_ns = seq * 1_000_000;
    for (j, t) in c.tau[..6].iter_mut().enumerate() {
        *t = (seq as f64 + j as f64) * 1e-3;
    }
    c
}

fn main() {
    let key = LaunchKey::generate().expect("/dev/urandom");
    let build = per_call_ns(|s| black_box(command(s)).seq);
    let sign = per_call_ns(|s| {
        let mut c = black_box(command(s));
        key.sign_command(&mut c);
        c.mac
    });
    let mut signed = command(7);
    key.sign_command(&mut signed);
    let verify = per_call_ns(|s| {
        let mut c = black_box(signed);
        c.compute_ns = s & 1;
        key.verify_command(&c) as u64
    });
    println!("build a 6-joint command (baseline): {build:6.1} ns");
    println!(
        "build + sign (controller):          {sign:6.1} ns  (sign alone {:.1} ns)",
        sign - build
    );
    println!("verify (loop closer):               {verify:6.1} ns");
}

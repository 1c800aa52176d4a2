//! Runs a scenario in-process for every law (or the laws given) and prints the metrics table.
//! `cargo run -p arm-scenario --release --example compare -- launch/scenarios/paper.toml [law…] [--set key=value…]`

use arm_scenario::{metrics_table, run_in_process, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let path = if args.is_empty() {
        "launch/scenarios/paper.toml".to_string()
    } else {
        args.remove(0)
    };
    let mut laws = Vec::new();
    let mut sets = Vec::new();
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        if a == "--set" {
            let kv = it.next().ok_or("--set needs key=value")?;
            let (k, v) = kv.split_once('=').ok_or("--set needs key=value")?;
            sets.push((k.to_string(), v.to_string()));
        } else {
            laws.push(a);
        }
    }
    if laws.is_empty() {
        laws = arm_interfaces::ControlLaw::ALL
            .iter()
            .map(|l| l.name().to_string())
            .collect();
    }
    let mut rows = Vec::new();
    for law in &laws {
        let mut s = Scenario::load(path.as_ref())?;
        for (k, v) in &sets {
            s.set(k, v)?;
        }
        s.set("law", law)?;
        let t0 = std::time::Instant::now();
        let run = run_in_process(&s)?;
        eprintln!(
            "{law}: {:.2} s wall, rejected {}, latched {}",
            t0.elapsed().as_secs_f64(),
            run.rejected,
            run.plant_latched
        );
        let m = run.metrics();
        eprintln!(
            "  chattering per joint (N·m/s): {:?}",
            m.chattering_nm_per_s
        );
        if let Ok(path) = std::env::var("DUMP_CSV") {
            use std::io::Write;
            let mut f =
                std::io::BufWriter::new(std::fs::File::create(format!("{path}-{law}.csv"))?);
            let n = run.log.n_joints;
            for k in 0..run.log.len() {
                write!(f, "{}", run.log.t[k])?;
                for i in 0..n {
                    write!(f, ",{}", run.log.q_des[k][i] - run.log.q[k][i])?;
                }
                for i in 0..n {
                    write!(f, ",{}", run.log.tau[k][i])?;
                }
                writeln!(f)?;
            }
        }
        rows.push((law.clone(), m));
    }
    println!("{}", metrics_table(&rows));
    Ok(())
}

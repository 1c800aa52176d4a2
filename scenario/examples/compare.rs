//! Runs a scenario in-process for every law (or the laws given) and prints the metrics table.
//! `cargo run -p arm-scenario --release --example compare -- launch/scenarios/paper.toml [law…] [--set key=value…]`

use arm_scenario::{metrics_table, run_in_process, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let path = if args.is_empty() { "launch/scenarios/paper.toml".to_string() } else { args.remove(0) };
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
        laws = arm_interfaces::ControlLaw::ALL.iter().map(|l| l.name().to_string()).collect();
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
        eprintln!("{law}: {:.2} s wall, rejected {}, latched {}", t0.elapsed().as_secs_f64(), run.rejected, run.plant_latched);
        rows.push((law.clone(), run.metrics()));
    }
    println!("{}", metrics_table(&rows));
    Ok(())
}

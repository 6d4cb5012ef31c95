//! The Rust side of `bench/python_overhead/simulate.py`: the time of
//! `robomach_postproc::pipeline::simulate::simulate` on a job, called in-process from Rust.
//!
//! `cargo run --release -p robomach-python --example simulate_rust -- JOB.toml [REPEATS]` loads
//! the job and its programs once (not timed), then runs `simulate` REPEATS times (default 5) and
//! prints one JSON object: the best wall-clock seconds of the call and the `model_seconds` of
//! that run.

use robomach_postproc::inputs::job::load_job;
use robomach_postproc::inputs::job_inputs::load_job_inputs;
use robomach_postproc::pipeline::NoProgress;
use robomach_postproc::pipeline::simulate::simulate;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: simulate_rust JOB.toml [REPEATS]")?;
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let job = load_job(std::path::Path::new(&path))?;
    let inputs = load_job_inputs(&job)?;
    let (mut best, mut model) = (f64::INFINITY, f64::NAN);
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let sim = simulate(&job, &inputs, &NoProgress)?;
        let s = t.elapsed().as_secs_f64();
        if s < best {
            best = s;
            model = sim.model_seconds;
        }
        std::hint::black_box(&sim);
    }
    println!("{{\"simulate_seconds\": {best:.6}, \"model_seconds\": {model:.6}, \"repeats\": {repeats}}}");
    Ok(())
}

//! Times the 2-DOF lobe diagram of the stability benchmark (`docs/data.md` section 3: 922 Hz,
//! zeta 0.011, 1.34e6 N/m in x and y, K_t 600, K_n 200 N/mm2, 2 teeth) by full discretization
//! with interval-averaged coefficients, m = 40, 200 spindle speeds 5-25 krpm, depth by the
//! coarse scan (0.2 mm) + bisection to 0.01 mm up to 10 mm, on the calling thread, and prints
//! one JSON line: immersion, mode, seconds (best of `repeats`), the critical depths [m].
//! Used by `bench/chatter_numpy/compare.py`; the criterion bench is `benches/chatter.rs`.
//!
//! `cargo run --release -p robomach --example chatter_lobes_timing -- 0.05 down 5`

use robomach::chatter::full_discretization::{DiscretizationSettings, lobes_sequential};
use robomach::chatter::{CutAxis, DirectionalMode, MillingCut, ToolPointModes, speed_grid};
use robomach::milling_forces::{MillingMode, Tool};
use std::time::Instant;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let ae_over_d: f64 = args.get(1).map_or(Ok(0.05), |s| s.parse()).map_err(|e| format!("immersion a_e/D: {e}"))?;
    let mode = match args.get(2).map(String::as_str).unwrap_or("down") {
        "down" => MillingMode::Down,
        "up" => MillingMode::Up,
        other => return Err(format!("milling mode: expected up or down, got {other}")),
    };
    let repeats: usize = args.get(3).map_or(Ok(5), |s| s.parse()).map_err(|e| format!("repeats: {e}"))?;
    let m = |axis| DirectionalMode { frequency_hz: 922.0, damping_ratio: 0.011, stiffness: 1.34e6, axis };
    let modes = ToolPointModes::from_directional(&[m(CutAxis::X), m(CutAxis::Y)]).map_err(|e| e.to_string())?;
    let tool = Tool::uniform("benchmark", 0.01, 2, 0.0);
    let cut = MillingCut::new(&tool, ae_over_d * 0.01, mode, 6e8, 2e8, 0.0).map_err(|e| e.to_string())?;
    let grid = speed_grid(5000.0, 25000.0, 200);
    let settings = DiscretizationSettings::default();
    let mut best = f64::INFINITY;
    let mut depths = Vec::new();
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let d = lobes_sequential(&modes, &cut, &grid, &settings).map_err(|e| e.to_string())?;
        best = best.min(t0.elapsed().as_secs_f64());
        depths = d.critical_depth;
    }
    let depths: Vec<String> = depths.iter().map(|d| if d.is_finite() { format!("{d:e}") } else { "null".into() }).collect();
    println!(
        "{{\"ae_over_d\": {ae_over_d}, \"mode\": \"{}\", \"seconds\": {best}, \"depths\": [{}]}}",
        if mode == MillingMode::Down { "down" } else { "up" },
        depths.join(", ")
    );
    Ok(())
}

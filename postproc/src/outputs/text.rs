//! The printed summaries of the commands (what the CLI prints, and what the CAM adapters show):
//! the deviation table of a simulation, the before/after table of an optimization and the
//! dynamic-vs-quasi-static comparison. Units at this edge: mm, um, s.

use crate::inputs::job::Job;
use crate::outputs::tidy;
use crate::pipeline::dynamic_simulation::{DynamicMode, DynamicSimulation};
use crate::pipeline::optimize::{COUNT, Optimization, row_improvement, same_points, table_rows};
use crate::pipeline::simulate::Simulation;
use crate::pipeline::verdict::{Verdict, coverage_note};
use std::fmt::Write as _;

/// `v` [m] in mm with `decimals`, right-aligned in `width`; "N/A" when not available (NaN).
pub fn mm_or_na(v: f64, width: usize, decimals: usize) -> String {
    if v.is_finite() { format!("{:>width$.decimals$}", v * 1e3) } else { format!("{:>width$}", "N/A") }
}

/// A short human summary of a run (the CLI prints it).
pub fn summary_text(job: &Job, sim: &Simulation) -> String {
    let s = &sim.summary;
    let mut t = String::new();
    t.push_str(&format!("{}\n", job.title));
    t.push_str(&format!(
        "  points: {} ({} cutting; {} ok, {} near singularity, {} out of limits, {} unreachable), model time {:.3} s\n",
        s.points, s.cutting_points, s.ok, s.near_singularity, s.out_of_limits, s.unreachable, sim.model_seconds
    ));
    t.push_str(&headline_table(s));
    t.push_str(&format!(
        "  surface location error [mm]: max {}, mean {}\n",
        mm_or_na(s.sle_max_abs, 0, 4),
        mm_or_na(s.sle_mean_abs, 0, 4)
    ));
    if s.left_out() > 0 {
        // Never a bare "0" for points nobody checked.
        t.push_str(&format!(
            "  points above the {:.3} mm tolerance: {} of the {} evaluated; {} cutting points not evaluated (N/A)\n",
            job.tolerance * 1e3,
            s.above_tolerance,
            s.evaluated,
            s.left_out()
        ));
    } else {
        t.push_str(&format!("  points above the {:.3} mm tolerance: {}\n", job.tolerance * 1e3, s.above_tolerance));
    }
    if let Some(c) = coverage_note(s) {
        t.push_str(&format!("  {c}\n"));
    }
    for w in &sim.warnings {
        t.push_str(&format!("  warning: {w}\n"));
    }
    t
}

/// The headline deviation table, one definition per row (the |d| column of a row is the
/// magnitude of the same quantity, so it is at least each of its components):
/// - "max period peak": over points, the largest |d_x(t)|, |d_y(t)|, |d_z(t)| and |d(t)| over the
///   tooth period (quasi-static: an upper bound of the real peak);
/// - "max period mean": over points, the largest |mean d_x|, ... and |mean d| (what the arm does);
/// - "mean period mean": the average over points of the same.
pub fn headline_table(s: &robomach::deviation::DeviationSummary) -> String {
    // N/A where no point was evaluated (NaN statistics).
    let mm = |v: f64| if v.is_finite() { format!("{:8.4}", tidy(v * 1e3, 4)) } else { format!("{:>8}", "N/A") };
    let mut t = String::from("  tool deviation [mm]                 X        Y        Z      |d|\n");
    for (name, a) in [("robot base", &s.base), ("part frame", &s.part)] {
        for (row, v, n) in [
            ("max period peak ", a.max_abs, a.max_peak_norm),
            ("max period mean ", a.max_mean_abs, a.max_norm),
            ("mean period mean", a.mean_abs, a.mean_norm),
        ] {
            t.push_str(&format!("  {name:<10} {row}  {} {} {} {}\n", mm(v.x), mm(v.y), mm(v.z), mm(n)));
        }
    }
    t
}

/// The verdict as text: printed last by `simulate`, `optimize`, `cam` and `demo`.
pub fn verdict_text(v: &Verdict) -> String {
    let mut t = format!("verdict: {}\n", v.headline);
    if let Some(c) = &v.coverage {
        let _ = writeln!(t, "  {c}");
    }
    for s in &v.stretches {
        let lines =
            if s.lines.0 == s.lines.1 { format!("line {}", s.lines.0) } else { format!("lines {}-{}", s.lines.0, s.lines.1) };
        let motions = if s.motions.0 == s.motions.1 {
            format!("motion {}", s.motions.0)
        } else {
            format!("motions {}-{}", s.motions.0, s.motions.1)
        };
        let worst = if s.worst.is_finite() { format!(", max {:.3} mm", s.worst * 1e3) } else { String::new() };
        let _ = writeln!(
            t,
            "  operation {} ({}), {lines}, {motions}: {} points{worst}; cause: {}",
            s.operation + 1,
            s.operation_name,
            s.points,
            s.cause.describe()
        );
    }
    if v.more_stretches > 0 {
        let _ = writeln!(t, "  ... and {} more stretches (see the points CSV, status and |d| columns)", v.more_stretches);
    }
    for a in &v.actions {
        let _ = writeln!(t, "  action: {a}");
    }
    let _ = writeln!(t, "  next: {}", v.next_command);
    t
}

/// The before/after table as text (what the CLI prints).
pub fn before_after_text(o: &Optimization) -> String {
    let mut t = String::new();
    let _ =
        writeln!(t, "{:<36} {:>12}  {:>12} {:>8}  {:>12} {:>8}", "", "initial", "published", "impr. %", "robomach", "impr. %");
    for row in table_rows() {
        let (name, unit, f) = row;
        let label = if unit == COUNT { name.to_string() } else { format!("{name} [{unit}]") };
        let decimals = if unit == COUNT { 0 } else { 4 };
        let value = |v: f64| if v.is_finite() { format!("{:.decimals$}", tidy(v, decimals as i32)) } else { "N/A".into() };
        let percent = |v: f64| if v.is_finite() { format!("{:.1}", tidy(v, 1)) } else { "N/A".into() };
        let i = f(&o.initial);
        let (pv, pi) = o.published.as_ref().map_or((f64::NAN, f64::NAN), |p| (f(p), row_improvement(&row, &o.initial, p)));
        let ov = f(&o.ours);
        let _ = writeln!(
            t,
            "{label:<36} {:>12}  {:>12} {:>8}  {:>12} {:>8}",
            value(i),
            value(pv),
            percent(pi),
            value(ov),
            percent(row_improvement(&row, &o.initial, &o.ours))
        );
    }
    if !same_points(&o.initial.summary, &o.ours.summary) {
        let _ = writeln!(
            t,
            "(improvements of deviation statistics are N/A: the initial plan leaves {} points without a pose, its statistics are not over the same points)",
            o.initial.summary.infeasible()
        );
    }
    for p in o.plans() {
        let pl = &p.cell.placement;
        let _ = writeln!(
            t,
            "setup {:<45} x {:8.1} mm, y {:8.1} mm, rotation {:7.2} deg, tool spin {:6.2} deg",
            p.name,
            tidy(pl.x * 1e3, 1),
            tidy(pl.y * 1e3, 1),
            tidy(pl.rotation.to_degrees(), 2),
            tidy(p.cell.tool_spin.to_degrees(), 2)
        );
    }
    if let Some(c) = &o.compensation {
        let _ = writeln!(
            t,
            "compensation: {} iterations, converged {}, max residual {:.6} mm",
            c.iterations,
            c.converged,
            tidy(c.max_residual() * 1e3, 6)
        );
    }
    t.push_str(&trade_off_text(o));
    for n in &o.notes {
        if n.starts_with("warning:") {
            let _ = writeln!(t, "{n}");
        } else {
            let _ = writeln!(t, "note: {n}");
        }
    }
    t
}

/// The schedules tried (points out of tolerance vs cycle time) and, where feed alone cannot
/// bring points into tolerance, the remedies with their predicted effect.
pub fn trade_off_text(o: &Optimization) -> String {
    let mut t = String::new();
    if !o.schedule_trials.is_empty() {
        let _ = writeln!(t, "schedules tried at the robomach placement    cycle-time bound  above tolerance  feed-move time [s]");
        for s in &o.schedule_trials {
            let _ = writeln!(
                t,
                "  {:<42} {:>16} {:>16} {:>19.2}{}",
                s.name,
                cycle_bound_text(s.max_cycle_time_ratio),
                s.above_tolerance,
                tidy(s.process_time, 2),
                if s.chosen { "  <- chosen" } else { "" }
            );
        }
    }
    if !o.remedies.is_empty() {
        let _ = writeln!(
            t,
            "feed alone leaves {} points above the tolerance; other remedies (predicted by the model):",
            o.ours.summary.above_tolerance
        );
        for r in &o.remedies {
            let time = if r.process_time.is_finite() { format!("{:.2} s", tidy(r.process_time, 2)) } else { "N/A".into() };
            let _ = writeln!(
                t,
                "  {}: {} points above the tolerance, feed-move time {time} ({})",
                r.action, r.above_tolerance, r.detail
            );
        }
    }
    t
}

/// A cycle-time bound as shown: "x1.50", "none", or "programmed" (NaN).
pub fn cycle_bound_text(ratio: f64) -> String {
    if ratio.is_nan() {
        "programmed".into()
    } else if ratio.is_infinite() {
        "none".into()
    } else {
        format!("x{:.2}", tidy(ratio, 2))
    }
}

/// Quasi-static vs dynamic, a few lines for the CLI: the dynamic peaks beside the quasi-static
/// bound (rows as in [`headline_table`]) and the lowest natural frequencies of the dynamic model.
pub fn comparison_text(sim: &Simulation, d: &DynamicSimulation) -> String {
    let (q, s) = (&sim.summary, &d.summary);
    let um = |v: f64| tidy(v * 1e6, 1);
    let mut t = format!(
        "  dynamic ({}) vs quasi-static [um]      quasi-static   dynamic   (model time {:.3} s{})\n",
        d.mode.as_str(),
        d.model_seconds,
        if d.mode == DynamicMode::Time { format!(", {:.2} s of process", d.process_seconds) } else { String::new() }
    );
    for (name, qv, dv) in [
        ("max period peak |d| (quasi-static: bound)", q.base.max_peak_norm, s.base.max_peak_norm),
        ("max period peak |d_x|", q.base.max_abs.x, s.base.max_abs.x),
        ("max period peak |d_y|", q.base.max_abs.y, s.base.max_abs.y),
        ("max period peak |d_z|", q.base.max_abs.z, s.base.max_abs.z),
        ("max period mean |d|", q.base.max_norm, s.base.max_norm),
        ("mean period mean |d|", q.base.mean_norm, s.base.mean_norm),
    ] {
        t.push_str(&format!("  {name:<42} {:>10.1} {:>9.1}\n", um(qv), um(dv)));
    }
    t.push_str(&format!("  {:<42} {:>10} {:>9}\n", "points above tolerance", q.above_tolerance, s.above_tolerance));
    if let Some(m) = &d.modes {
        let f: Vec<String> = m.frequencies_hz.iter().take(6).map(|f| format!("{:.2}", tidy(*f, 2))).collect();
        t.push_str(&format!("  natural frequencies [Hz], {}: {}\n", m.pose, f.join(", ")));
    }
    t
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use robomach::deviation::{AxisSummary, DeviationSummary};

    /// One definition per row: each row's |d| is the magnitude of the same quantity, so it is at
    /// least every component (the old "max (peak)" row put the period-mean |d| beside the peaks).
    #[test]
    fn headline_rows_have_one_definition_each() {
        let a = AxisSummary {
            max_abs: Vector3::new(0.2e-3, 0.3e-3, -0.0),
            max_peak_norm: 0.35e-3,
            max_mean_abs: Vector3::new(0.1e-3, 0.15e-3, 0.0),
            max_norm: 0.18e-3,
            mean_abs: Vector3::new(0.05e-3, 0.08e-3, 0.0),
            mean_norm: 0.1e-3,
        };
        let t = headline_table(&DeviationSummary { base: a, part: a, ..Default::default() });
        let rows: Vec<Vec<f64>> = t
            .lines()
            .skip(1)
            .map(|l| l.split_whitespace().rev().take(4).map(|v| v.parse().unwrap()).collect::<Vec<f64>>())
            .collect();
        assert_eq!(rows.len(), 6, "{t}");
        assert!(t.contains("robot base max period peak") && t.contains("part frame mean period mean"), "{t}");
        assert_eq!(rows[0], vec![0.35, 0.0, 0.3, 0.2], "peak row: |d| of the peak");
        assert_eq!(rows[1], vec![0.18, 0.0, 0.15, 0.1], "mean row");
        for r in &rows {
            assert!(r[1..].iter().all(|c| c.abs() <= r[0]), "{t}");
        }
        assert!(!t.contains("-0.0000"), "{t}");
    }
}

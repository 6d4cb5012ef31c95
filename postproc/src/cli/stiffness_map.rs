//! `robomach stiffness-map`: Eq. 15 stiffness maps and the principal (minimum eigen-)
//! stiffness on a grid above the rotary table (table frame, mm); writes `stiffness-map.csv` and,
//! where it fits a sheet, `stiffness-map.xlsx`. Eq. 15 values inflated by a deflection component
//! near zero are marked.

use crate::cli::progress::Bars;
use crate::cli::{load_job, outputs_text, parse_list};
use crate::outputs::stiffness_map_tables::{write_map_csv, write_map_workbook};
use crate::pipeline::stiffness::{StiffnessMapRun, stiffness_map_run};
use nalgebra::Vector3;
use robomach::cell::Cell;
use robomach::quasi_static::PathSettings;
use robomach::robot::{Joints, Robot};
use robomach::stiffness_map::{MapGrid, MapStatus};
use std::path::Path;

/// Robot, cell (table, placement, TCP) and path settings (limit margin, home pose) of a map:
/// `job`'s, else the GP225 demo cell with the home pose (0, 30, 0, 0, -60, 0) deg.
pub fn map_inputs(job: Option<&Path>) -> Result<(Robot, Cell, PathSettings), String> {
    Ok(match job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, j.cell, j.path)
        }
        None => {
            let cell = Cell::default_demo();
            let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
            (Robot::gp225(), cell, PathSettings { home, ..Default::default() })
        }
    })
}

/// The grid of the box `b` = (xmin, xmax, ymin, ymax, zmin, zmax) [mm] (table frame) every
/// `spacing_mm` [mm], checked; errors name the option and speak mm.
pub fn map_grid(b: &[f64; 6], spacing_mm: f64) -> Result<MapGrid, String> {
    if !(spacing_mm.is_finite() && spacing_mm > 0.0) {
        return Err(format!("--spacing-mm: expected a grid spacing > 0 mm, got {spacing_mm} mm"));
    }
    for (axis, k) in [("x", 0), ("y", 2), ("z", 4)] {
        if b[k] > b[k + 1] {
            return Err(format!(
                "--box-mm: expected {axis}min <= {axis}max in mm (xmin,xmax,ymin,ymax,zmin,zmax), got {axis} {} .. {} mm",
                b[k],
                b[k + 1]
            ));
        }
    }
    let grid = MapGrid {
        min: Vector3::new(b[0], b[2], b[4]) * 1e-3,
        max: Vector3::new(b[1], b[3], b[5]) * 1e-3,
        spacing: spacing_mm * 1e-3,
    };
    grid.validate().map_err(|e| format!("--box-mm/--spacing-mm: {e}"))?;
    Ok(grid)
}

/// The map of `box_mm` ("xmin,xmax,ymin,ymax,zmin,zmax", table frame) every `spacing_mm`; robot,
/// cell and TCP from `job`, else the GP225 demo cell ([`map_inputs`]); written into `out`.
pub fn run(
    job: Option<&Path>,
    box_mm: &str,
    spacing_mm: f64,
    best_spin: Option<usize>,
    out: &Path,
    progress: bool,
) -> Result<String, String> {
    let (robot, cell, path) = map_inputs(job)?;
    let grid = map_grid(&parse_list::<6>("--box-mm", box_mm, "mm")?, spacing_mm)?;
    let StiffnessMapRun { points, seconds } =
        stiffness_map_run(&robot, &cell, &path, &grid, best_spin, &Bars { enabled: progress })?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let csv = out.join("stiffness-map.csv");
    write_map_csv(&csv, &points).map_err(|e| e.to_string())?;
    let mut files = vec![csv];
    let [nx, ny, nz] = grid.counts();
    if nz <= 255 && (nx + 2) * 4 < 16000 {
        let xlsx = out.join("stiffness-map.xlsx");
        write_map_workbook(&xlsx, &grid, &points).map_err(|e| e.to_string())?;
        files.push(xlsx);
    }
    let ok: Vec<&robomach::stiffness_map::MapPoint> = points.iter().filter(|p| p.status == MapStatus::Ok).collect();
    let min = |i: usize| ok.iter().map(|p| p.stiffness[i]).fold(f64::INFINITY, f64::min) / 1e3;
    let max = |i: usize| ok.iter().map(|p| p.stiffness[i]).fold(0.0, f64::max) / 1e3;
    let mut t = format!(
        "stiffness map: {} points ({nx} x {ny} x {nz}, {spacing_mm} mm), {} ok, {} out of limits, {} unreachable, {:.2} s\n",
        points.len(),
        ok.len(),
        points.iter().filter(|p| p.status == MapStatus::OutOfLimits).count(),
        points.iter().filter(|p| p.status == MapStatus::Unreachable).count(),
        seconds
    );
    if !ok.is_empty() {
        t.push_str(&format!(
            "  K_x {:.1} .. {:.1}, K_y {:.1} .. {:.1}, K_z {:.1} .. {:.1} N/mm\n",
            min(0),
            max(0),
            min(1),
            max(1),
            min(2),
            max(2)
        ));
        let kmin = ok.iter().map(|p| p.principal_stiffness.x).fold(f64::INFINITY, f64::min) / 1e3;
        let kmax = ok.iter().map(|p| p.principal_stiffness.x).fold(0.0, f64::max) / 1e3;
        t.push_str(&format!("  principal (minimum eigen-) stiffness {kmin:.1} .. {kmax:.1} N/mm\n"));
        let inflated = ok.iter().filter(|p| p.any_eq15_inflated()).count();
        if inflated > 0 {
            t.push_str(&format!(
                "  warning: at {inflated} of {} points an Eq. 15 value exceeds the largest principal stiffness (deflection along that axis near 0 under the combined load): marked \"Eq. 15 inflated\" in the CSV and \"(d~0)\" in the workbook; read the principal stiffness there\n",
                ok.len()
            ));
        }
    }
    t.push_str(&outputs_text(&files));
    Ok(t)
}

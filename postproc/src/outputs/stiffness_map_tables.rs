//! Stiffness-map outputs (Eq. 15): one CSV in long form and a workbook with one sheet per
//! z-slice holding the K_x, K_y, K_z grids and the principal (minimum eigen-) stiffness grid
//! [N/mm] (rows = y, columns = x, table frame, mm). Unreachable and out-of-limit points are
//! marked, not dropped. An Eq. 15 value above the largest principal stiffness comes from a
//! deflection component near zero, not from a stiff arm ([`MapPoint::eq15_inflated`]): the CSV
//! names those axes in its `Eq. 15 inflated` column, the workbook writes them as text marked
//! "(d~0)" outside the colour scale.

use crate::outputs::atomic_write::{OutputError, save_workbook_atomic, write_atomic};
use robomach::stiffness_map::{MapGrid, MapPoint, MapStatus};
use rust_xlsxwriter::{Format, Workbook, XlsxError};
use std::io::Write;
use std::path::Path;

/// The status word of a map point as written ("ok", "out_of_limits", "unreachable").
pub fn status_str(s: MapStatus) -> &'static str {
    match s {
        MapStatus::Ok => "ok",
        MapStatus::OutOfLimits => "out_of_limits",
        MapStatus::Unreachable => "unreachable",
    }
}

/// Long-form CSV: one row per grid point.
pub fn write_map_csv(path: &Path, points: &[MapPoint]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "x table [mm],y table [mm],z table [mm],x base [mm],y base [mm],z base [mm],status,K_x [N/mm],K_y [N/mm],K_z [N/mm],K_min principal [N/mm],Eq. 15 inflated,tool spin [deg]")?;
        for p in points {
            let k = |v: f64| if v.is_finite() { format!("{:.3}", v / 1e3) } else { String::new() };
            writeln!(
                w,
                "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{:.3}",
                p.position_table.x * 1e3,
                p.position_table.y * 1e3,
                p.position_table.z * 1e3,
                p.position_base.x * 1e3,
                p.position_base.y * 1e3,
                p.position_base.z * 1e3,
                status_str(p.status),
                k(p.stiffness.x),
                k(p.stiffness.y),
                k(p.stiffness.z),
                k(p.principal_stiffness.x),
                inflated_axes(p),
                p.spin.to_degrees()
            )?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// The axes whose Eq. 15 value is inflated, e.g. "x" or "x;z" (empty for none).
pub fn inflated_axes(p: &MapPoint) -> String {
    ["x", "y", "z"].iter().enumerate().filter(|(i, _)| p.eq15_inflated(*i)).map(|(_, a)| *a).collect::<Vec<_>>().join(";")
}

/// Names of the workbook grids: Eq. 15 per axis, then the principal stiffness.
const GRIDS: [&str; 4] = ["K_x", "K_y", "K_z", "K_min principal"];

/// Workbook: a sheet per z-slice (`z=<mm>`), three grids side by side.
pub fn write_map_workbook(path: &Path, grid: &MapGrid, points: &[MapPoint]) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    build(&mut wb, grid, points).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

fn build(wb: &mut Workbook, grid: &MapGrid, points: &[MapPoint]) -> Result<(), XlsxError> {
    let [nx, ny, nz] = grid.counts();
    let bold = Format::new().set_bold();
    let num = Format::new().set_num_format("0.0");
    for k in 0..nz.min(255) {
        let ws = wb.add_worksheet();
        let z = (grid.min.z + k as f64 * grid.spacing) * 1e3;
        ws.set_name(format!("z={z:.0}"))?;
        ws.write_string_with_format(0, 0, format!("Eq. 15 stiffness [N/mm], F = (-100, -100, 100) N, tool down, and the principal (minimum eigen-) stiffness; table-frame z = {z:.1} mm; rows y [mm], columns x [mm]"), &bold)?;
        ws.write_string(1, 0, "\"(d~0)\": the Eq. 15 value exceeds the largest principal stiffness: the deflection along that axis is near zero under the combined load, the arm is not that stiff (left out of the colour scale).")?;
        for (b, name) in GRIDS.iter().enumerate() {
            let c0 = (b * (nx + 2)) as u16;
            ws.write_string_with_format(2, c0, *name, &bold)?;
            for i in 0..nx {
                ws.write_number_with_format(2, c0 + 1 + i as u16, (grid.min.x + i as f64 * grid.spacing) * 1e3, &bold)?;
            }
            for j in 0..ny {
                let row = 3 + j as u32;
                ws.write_number_with_format(row, c0, (grid.min.y + j as f64 * grid.spacing) * 1e3, &bold)?;
                for i in 0..nx {
                    let p = &points[i + nx * (j + ny * k)];
                    let col = c0 + 1 + i as u16;
                    match p.status {
                        MapStatus::Ok if b < 3 && p.eq15_inflated(b) => {
                            ws.write_string(row, col, format!("{:.1} (d~0)", p.stiffness[b] / 1e3))?;
                        }
                        MapStatus::Ok => {
                            let v = if b < 3 { p.stiffness[b] } else { p.principal_stiffness.x };
                            ws.write_number_with_format(row, col, v / 1e3, &num)?;
                        }
                        s => {
                            ws.write_string(row, col, status_str(s))?;
                        }
                    }
                }
            }
            // Heatmap in Excel: large stiffness green, small red.
            crate::outputs::workbook_charts::three_colour_scale(
                ws,
                3,
                2 + ny as u32,
                c0 + 1,
                c0 + nx as u16,
                crate::outputs::workbook_charts::SCALE_BAD_TO_GOOD,
            )?;
        }
        // The three stiffness profiles along x at the middle grid row.
        let mid = 3 + (ny / 2) as u32;
        let series: Vec<(String, u32)> = GRIDS.iter().map(|n| (n.to_string(), mid)).collect();
        let sheet = format!("z={z:.0}");
        let charts: Vec<rust_xlsxwriter::Chart> = (0..GRIDS.len())
            .map(|b| {
                let c0 = (b * (nx + 2)) as u16;
                let y = grid.min.y + (ny / 2) as f64 * grid.spacing;
                crate::outputs::workbook_charts::row_chart(
                    &format!("{} along x at y = {:.0} mm (cells without a pose or marked d~0 plot as 0)", GRIDS[b], y * 1e3),
                    "x table [mm]",
                    "stiffness [N/mm]",
                    &sheet,
                    (2, c0 + 1, c0 + nx as u16),
                    &series[b..b + 1],
                )
            })
            .collect();
        crate::outputs::workbook_charts::insert_charts(ws, 5 + ny as u32, 0, &charts)?;
    }
    Ok(())
}

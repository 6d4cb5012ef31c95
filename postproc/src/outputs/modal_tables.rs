//! The files of `robomach modes` and `robomach frf`: `modes.csv`, `mode-shapes.csv`,
//! `modes.xlsx`, `frf.csv`, `frf.xlsx`. Units at this edge: Hz, %, mm, um/N, deg.

use crate::outputs::atomic_write::{OutputError, save_workbook_atomic, write_atomic};
use crate::pipeline::modal::PoseModel;
use robomach::frequency_response::C64;
use robomach::linearized_model::LinearizedModel;
use robomach::modal_analysis::ModalAnalysis;
use rust_xlsxwriter::{Format, Workbook, XlsxError};
use std::io::Write;
use std::path::Path;

/// Axis names of the receptance components.
pub const AXES: [char; 3] = ['x', 'y', 'z'];

/// Columns of the modes table.
pub const MODES_HEADER: [&str; 8] = [
    "mode",
    "frequency [Hz]",
    "damping ratio [%]",
    "static tool compliance share [%]",
    "tool x [mm per unit modal amplitude]",
    "tool y [mm per unit modal amplitude]",
    "tool z [mm per unit modal amplitude]",
    "modal tool compliance |D p|^2/w^2 [um/N]",
];

/// The numbers of one row of the modes table ([`MODES_HEADER`]).
pub fn mode_row(modes: &ModalAnalysis, k: usize) -> [f64; 8] {
    let d = modes.tool_shapes[k];
    let w = 2.0 * std::f64::consts::PI * modes.frequencies_hz[k];
    [
        (k + 1) as f64,
        modes.frequencies_hz[k],
        100.0 * modes.damping_ratios[k],
        100.0 * modes.compliance_share[k],
        d.x * 1e3,
        d.y * 1e3,
        d.z * 1e3,
        d.norm_squared() / (w * w) * 1e6,
    ]
}

/// One row per mode (see [`MODES_HEADER`]); non-finite values (rigid-body modes) are left empty.
pub fn write_modes_csv(path: &Path, modes: &ModalAnalysis) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", MODES_HEADER.join(","))?;
        for k in 0..modes.frequencies_hz.len() {
            let row: Vec<String> =
                mode_row(modes, k).iter().map(|v| if v.is_finite() { format!("{v:.9e}") } else { String::new() }).collect();
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// Mode shapes: one row per generalized coordinate, one column per mode (M-normalised).
pub fn write_shapes_csv(path: &Path, model: &LinearizedModel, modes: &ModalAnalysis) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        let head: Vec<String> =
            (0..model.n_dof()).map(|k| format!("mode {} ({:.3} Hz)", k + 1, modes.frequencies_hz[k])).collect();
        writeln!(w, "coordinate,{}", head.join(","))?;
        for (j, name) in model.dof_names.iter().enumerate() {
            let row: Vec<String> = (0..model.n_dof()).map(|k| format!("{:.9e}", modes.shapes[(j, k)])).collect();
            writeln!(w, "{name},{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// `modes.xlsx`: the table (with a chart of the compliance shares), the mode shapes and the
/// model description (sheet "Model").
pub fn write_modes_workbook(path: &Path, pm: &PoseModel, modes: &ModalAnalysis) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    build_modes(&mut wb, pm, modes).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

/// The model description on its own sheet, so that every table's header is row 1 (frozen).
fn description_sheet(wb: &mut Workbook, pm: &PoseModel, extra: &str) -> Result<(), XlsxError> {
    let ws = wb.add_worksheet();
    ws.set_name("Model")?;
    ws.set_column_width(0, 90)?;
    for (r, l) in pm.description.iter().enumerate() {
        ws.write_string(r as u32, 0, l)?;
    }
    if !extra.is_empty() {
        ws.write_string(pm.description.len() as u32 + 1, 0, extra)?;
    }
    Ok(())
}

fn build_modes(wb: &mut Workbook, pm: &PoseModel, modes: &ModalAnalysis) -> Result<(), XlsxError> {
    use crate::outputs::workbook_charts::insert_charts;
    let bold = Format::new().set_bold();
    let ws = wb.add_worksheet();
    ws.set_name("Modes")?;
    for (c, h) in MODES_HEADER.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *h, &bold)?;
        ws.set_column_width(c as u16, 16)?;
    }
    ws.set_freeze_panes(1, 0)?;
    let n = modes.frequencies_hz.len();
    for k in 0..n {
        for (c, v) in mode_row(modes, k).iter().enumerate() {
            if v.is_finite() {
                ws.write_number(1 + k as u32, c as u16, *v)?;
            }
        }
    }
    if n > 0 {
        // The modes' share of the static tool compliance against their frequency.
        let last = n as u32;
        let mut chart = rust_xlsxwriter::Chart::new(rust_xlsxwriter::ChartType::Scatter);
        chart.title().set_name("Share of the static tool compliance per mode");
        chart.x_axis().set_name("natural frequency [Hz]");
        chart.y_axis().set_name("compliance share [%]");
        chart.set_width(720).set_height(300);
        chart.add_series().set_name("share").set_categories(("Modes", 1, 1, last, 1)).set_values(("Modes", 1, 3, last, 3));
        insert_charts(ws, 1, MODES_HEADER.len() as u16 + 1, &[chart])?;
    }
    let ws = wb.add_worksheet();
    ws.set_name("Mode shapes")?;
    ws.write_string_with_format(0, 0, "coordinate", &bold)?;
    ws.set_freeze_panes(1, 1)?;
    let n = pm.model.n_dof();
    for k in 0..n.min(16000) {
        ws.write_string_with_format(0, 1 + k as u16, format!("mode {} ({:.3} Hz)", k + 1, modes.frequencies_hz[k]), &bold)?;
    }
    for (j, name) in pm.model.dof_names.iter().enumerate() {
        ws.write_string(1 + j as u32, 0, name)?;
        for k in 0..n.min(16000) {
            ws.write_number(1 + j as u32, 1 + k as u16, modes.shapes[(j, k)])?;
        }
    }
    description_sheet(wb, pm, "")
}

/// Columns of the FRF table.
pub fn frf_header() -> Vec<String> {
    let mut head = vec!["frequency [Hz]".to_string()];
    for i in AXES {
        for j in AXES {
            head.push(format!("|H{i}{j}| [um/N]"));
            head.push(format!("phase H{i}{j} [deg]"));
        }
    }
    head
}

/// One row of the FRF table: the frequency, then |H_ij| [um/N] and its phase [deg].
pub fn frf_row(f: f64, h: &nalgebra::Matrix3<C64>) -> Vec<f64> {
    let mut row = vec![f];
    for i in 0..3 {
        for j in 0..3 {
            row.push(h[(i, j)].norm() * 1e6);
            row.push(h[(i, j)].arg().to_degrees());
        }
    }
    row
}

/// One row per frequency: magnitude [um/N] and phase [deg] of H_xx, H_xy, ..., H_zz.
pub fn write_frf_csv(path: &Path, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", frf_header().join(","))?;
        for (fk, hk) in f.iter().zip(h) {
            let row: Vec<String> = frf_row(*fk, hk).iter().map(|v| format!("{v:.9e}")).collect();
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// `frf.xlsx`: the receptance table with its Bode plot, and the model description (sheet
/// "Model").
pub fn write_frf_workbook(path: &Path, pm: &PoseModel, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    build_frf(&mut wb, pm, f, h).map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

fn build_frf(wb: &mut Workbook, pm: &PoseModel, f: &[f64], h: &[nalgebra::Matrix3<C64>]) -> Result<(), XlsxError> {
    use crate::outputs::workbook_charts::{ChartData, insert_charts, line_chart};
    let bold = Format::new().set_bold();
    let ws = wb.add_worksheet();
    ws.set_name("FRF")?;
    let header = frf_header();
    for (c, name) in header.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, name, &bold)?;
        ws.set_column_width(c as u16, 14)?;
    }
    ws.set_freeze_panes(1, 1)?;
    for (k, (fk, hk)) in f.iter().zip(h).enumerate() {
        for (c, v) in frf_row(*fk, hk).iter().enumerate() {
            ws.write_number(1 + k as u32, c as u16, *v)?;
        }
    }
    if !f.is_empty() {
        // Bode plot of the direct receptances: magnitude (log scale) and phase.
        let data = ChartData { sheet: "FRF", first_row: 1, last_row: f.len() as u32, x_col: 0 };
        let col = |name: &str| header.iter().position(|h| h == name).unwrap_or(0) as u16;
        let mut magnitude = line_chart(
            "Bode plot: |H| of the direct tool receptances",
            "frequency [Hz]",
            "|H| [um/N]",
            &data,
            &[("|Hxx|", col("|Hxx| [um/N]")), ("|Hyy|", col("|Hyy| [um/N]")), ("|Hzz|", col("|Hzz| [um/N]"))],
        );
        magnitude.y_axis().set_log_base(10);
        let phase = line_chart(
            "Bode plot: phase of the direct tool receptances",
            "frequency [Hz]",
            "phase [deg]",
            &data,
            &[("Hxx", col("phase Hxx [deg]")), ("Hyy", col("phase Hyy [deg]")), ("Hzz", col("phase Hzz [deg]"))],
        );
        insert_charts(ws, 1, header.len() as u16 + 1, &[magnitude, phase])?;
    }
    description_sheet(wb, pm, "receptance H_ij: tool displacement along i per unit force along j (robot base)")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::inputs::dynamics::DynamicsSettings;
    use crate::pipeline::modal::pose_model;
    use robomach::frequency_response::tool_receptance;
    use robomach::robot::{Frame, Joints, Robot};

    #[test]
    fn static_end_of_the_sweep_is_the_oracle_compliance() {
        // docs/data.md oracle pose: 1/C_yy = 156.4 N/mm, i.e. |H_yy(0)| = 6.394 um/N
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
        let pm = pose_model(&Robot::gp225(), &tcp, &DynamicsSettings::default(), &[], &q, "0,30,0,0,-60,0").unwrap();
        let h = tool_receptance(&pm.model, &[0.0]).unwrap();
        assert!((h[0][(1, 1)].norm() * 1e6 - 1e3 / 156.4).abs() < 4e-4 * 1e3 / 156.4);
        let row = frf_row(0.0, &h[0]);
        assert_eq!(row.len(), 19);
        assert!((row[9] - h[0][(1, 1)].norm() * 1e6).abs() < 1e-12, "|H_yy| is column 9");
    }
}

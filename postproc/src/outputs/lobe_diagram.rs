//! The lobe diagram of a lobe study ([`crate::pipeline::stability_lobes`]): `lobes.csv` (one row
//! per spindle speed: rpm, critical depth [mm] of the zero-order and the full-discretization
//! diagram, empty where no lobe limits the speed), the SVG drawing with the planned operating
//! point marked, a workbook with the same table and a chart, and a small HTML page with the
//! drawing and the stability and mode-coupling results. All written atomically.

use crate::outputs::atomic_write::{OutputError, save_workbook_atomic, write_atomic};
use crate::outputs::svg_plot::{Anchor, Axes, AxesSpec, Style, TextStyle, escape_xml};
use crate::outputs::workbook_charts::{ChartData, insert_charts, line_chart};
use crate::pipeline::stability_lobes::LobeStudy;
use rust_xlsxwriter::{Format, Workbook};
use std::io::Write;
use std::path::Path;

const HEADER: [&str; 3] = ["spindle_rpm", "zero_order_depth_mm", "discretization_depth_mm"];

fn mm(v: f64) -> String {
    if v.is_finite() { format!("{:.4}", v * 1e3) } else { String::new() }
}

/// `lobes.csv`.
pub fn write_lobes_csv(path: &Path, s: &LobeStudy) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", HEADER.join(","))?;
        for (i, n) in s.discretization.speeds_rpm.iter().enumerate() {
            writeln!(w, "{:.2},{},{}", n, mm(s.zero_order.critical_depth[i]), mm(s.discretization.critical_depth[i]))?;
        }
        Ok(())
    })
    .map_err(|e| OutputError::io(path, e))
}

/// Lines of text describing the result (stability of the planned cut, mode coupling).
pub fn study_lines(s: &LobeStudy) -> Vec<String> {
    let (rpm, depth) = s.operating_point;
    // An infinite critical depth: nothing limits the depth within the scanned range.
    let depth_mm =
        |v: f64| if v.is_finite() { format!("{} mm", mm(v)) } else { "none found (stable at every scanned depth)".into() };
    let mut l = Vec::new();
    l.push(format!(
        "cut: {} teeth, entry {:.1} deg, exit {:.1} deg; {} modes in the lobes ({:.0}-{:.0} Hz)",
        s.cut.teeth,
        s.cut.entry_angle.to_degrees(),
        s.cut.exit_angle.to_degrees(),
        s.regenerative_modes.modes.len(),
        s.regenerative_modes.frequency_range_hz().0,
        s.regenerative_modes.frequency_range_hz().1
    ));
    match s.stability {
        Some(st) => {
            l.push(format!(
                "planned {:.0} rpm, a_p {:.3} mm: critical depth {}, margin {} ({})",
                rpm,
                depth * 1e3,
                depth_mm(st.critical_depth),
                if st.margin.is_finite() { format!("{:.2}", st.margin) } else { "unbounded".into() },
                if st.chatters() { "CHATTER predicted" } else { "stable" }
            ));
            if st.chatters() {
                match st.nearest_stable_rpm {
                    Some(n) => l.push(format!(
                        "nearest stable speed for this depth: {n:.0} rpm; or reduce a_p below {} mm",
                        mm(st.critical_depth)
                    )),
                    None => l.push(format!(
                        "no stable speed in the diagram for this depth: reduce a_p below {} mm",
                        mm(st.critical_depth)
                    )),
                }
            }
        }
        None => l.push("planned speed outside the diagram: no margin".into()),
    }
    match &s.mode_coupling {
        Some(mc) => l.push(format!(
            "mode coupling ({} low modes): critical depth {}{}; principal stiffness {:.2} / {:.2} N/um, compliant direction {:.0} deg from the feed, mean force {:.0} deg",
            s.coupling_modes.len(),
            depth_mm(mc.critical_depth),
            if mc.critical_depth < depth { " - BELOW the planned depth" } else { "" },
            mc.principal_stiffness[0] * 1e-6,
            mc.principal_stiffness[1] * 1e-6,
            mc.compliant_direction_angle.to_degrees(),
            mc.force_direction_angle.to_degrees()
        )),
        None => l.push("mode coupling: no mode below the regenerative floor".into()),
    }
    l
}

/// The lobe diagram as an SVG element: both diagrams, the planned point marked.
pub fn lobes_svg(s: &LobeStudy, title: &str) -> String {
    let speeds = &s.discretization.speeds_rpm;
    let zoa: Vec<f64> = s.zero_order.critical_depth.iter().map(|v| v * 1e3).collect();
    let fd: Vec<f64> = s.discretization.critical_depth.iter().map(|v| v * 1e3).collect();
    let (rpm, depth) = s.operating_point;
    let top = fd.iter().chain(&zoa).copied().filter(|v| v.is_finite()).fold(depth * 1e3, f64::max) * 1.1;
    let spec = AxesSpec {
        title: title.into(),
        x_label: "spindle speed [rpm]".into(),
        y_label: "critical axial depth [mm]".into(),
        x_range: (speeds[0], speeds[speeds.len() - 1]),
        y_range: (0.0, top),
        equal_aspect: false,
        colour_bar: false,
        tight: false,
    };
    let mut ax = Axes::new("lobes", 720.0, 360.0, &spec);
    ax.begin_plot_area();
    ax.line_series(speeds, &zoa, &Style::stroke("#999999", 1.5).dashed("5,3"));
    ax.line_series(speeds, &fd, &Style::stroke("#1f5fa8", 2.0));
    let (px, py) = ax.px(rpm, depth * 1e3);
    let colour = if s.stability.is_some_and(|st| !st.chatters()) { "#2e8b3a" } else { "#c62828" };
    ax.svg.circle(px, py, 5.0, &Style::stroke(colour, 2.0).filled(colour, 0.6));
    ax.svg.text(
        px + 8.0,
        py - 6.0,
        &format!("planned {:.0} rpm, {:.2} mm", rpm, depth * 1e3),
        &TextStyle::new(11.0, Anchor::Start).coloured(colour),
    );
    ax.end_plot_area();
    ax.legend(&[("#1f5fa8", "", "full discretization"), ("#999999", "5,3", "zero order")]);
    ax.finish("lobes", title)
}

/// A standalone HTML page: the drawing and [`study_lines`].
pub fn write_lobes_html(path: &Path, s: &LobeStudy, description: &[String]) -> Result<(), OutputError> {
    let svg = lobes_svg(s, "Stability lobes at the pose");
    write_atomic(path, |w| {
        writeln!(w, "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>robomach lobes</title></head><body>")?;
        writeln!(w, "<h1>Stability lobes</h1>")?;
        for l in description {
            writeln!(w, "<p>{}</p>", escape_xml(l))?;
        }
        writeln!(w, "{svg}")?;
        writeln!(w, "<ul>")?;
        for l in study_lines(s) {
            writeln!(w, "<li>{}</li>", escape_xml(&l))?;
        }
        writeln!(w, "</ul></body></html>")
    })
    .map_err(|e| OutputError::io(path, e))
}

/// `lobes.xlsx`: the table and a chart of both diagrams.
pub fn write_lobes_workbook(path: &Path, s: &LobeStudy, description: &[String]) -> Result<(), OutputError> {
    let mut wb = Workbook::new();
    (|| -> Result<(), rust_xlsxwriter::XlsxError> {
        let bold = Format::new().set_bold();
        let ws = wb.add_worksheet();
        ws.set_name("Lobes")?;
        let mut r = 0u32;
        for l in description.iter().cloned().chain(study_lines(s)) {
            ws.write_string(r, 0, l)?;
            r += 1;
        }
        r += 1;
        for (c, h) in HEADER.iter().enumerate() {
            ws.write_string_with_format(r, c as u16, *h, &bold)?;
        }
        let first = r + 1;
        for (i, n) in s.discretization.speeds_rpm.iter().enumerate() {
            let row = first + i as u32;
            ws.write_number(row, 0, *n)?;
            for (c, d) in [(1u16, s.zero_order.critical_depth[i]), (2, s.discretization.critical_depth[i])] {
                if d.is_finite() {
                    ws.write_number(row, c, d * 1e3)?;
                }
            }
        }
        let last = first + s.discretization.speeds_rpm.len() as u32 - 1;
        let data = ChartData { sheet: "Lobes", first_row: first, last_row: last, x_col: 0 };
        let chart = line_chart(
            "Stability lobes",
            "spindle speed [rpm]",
            "critical axial depth [mm]",
            &data,
            &[("zero order", 1), ("full discretization", 2)],
        );
        // the planned point as its own one-point series
        let (rpm, depth) = s.operating_point;
        ws.write_string_with_format(r, 4, "planned_rpm", &bold)?;
        ws.write_string_with_format(r, 5, "planned_depth_mm", &bold)?;
        ws.write_number(first, 4, rpm)?;
        ws.write_number(first, 5, depth * 1e3)?;
        let mut chart = chart;
        let mut marker = rust_xlsxwriter::ChartMarker::new();
        marker.set_type(rust_xlsxwriter::ChartMarkerType::Circle).set_size(9);
        chart
            .add_series()
            .set_name("planned")
            .set_categories(("Lobes", first, 4, first, 4))
            .set_values(("Lobes", first, 5, first, 5))
            .set_marker(&marker);
        insert_charts(ws, 1, 7, &[chart])
    })()
    .map_err(|e| OutputError::xlsx(path, e))?;
    save_workbook_atomic(path, &mut wb)
}

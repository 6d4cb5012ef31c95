//! Charts and colour scales of the output workbooks, so that Excel shows the same pictures as
//! the HTML report: straight-line scatter charts of series along the toolpath and a
//! three-colour scale (green - yellow - red) on deviation columns.

use rust_xlsxwriter::{Chart, ChartType, ConditionalFormat3ColorScale, ConditionalFormatType, Worksheet, XlsxError};

/// Chart size [px].
const CHART_SIZE: (u32, u32) = (720, 300);
/// Colours of the three-colour scale: low, middle, high (deviations: small = green = good).
pub const SCALE_GOOD_TO_BAD: [&str; 3] = ["63BE7B", "FFEB84", "F8696B"];
/// The reverse (stiffness: large = green = good).
pub const SCALE_BAD_TO_GOOD: [&str; 3] = ["F8696B", "FFEB84", "63BE7B"];

/// Data of a chart: the sheet holding it, the rows (first and last, 0-based), the x column.
#[derive(Debug, Clone, Copy)]
pub struct ChartData<'a> {
    /// Sheet with the data.
    pub sheet: &'a str,
    /// First data row (0-based).
    pub first_row: u32,
    /// Last data row (0-based, inclusive).
    pub last_row: u32,
    /// Column of the x values.
    pub x_col: u16,
}

/// The tolerance line on a chart against the path length: writes its two points (path length
/// 0 and `length_mm`, both at `tolerance_mm`) with their headers into columns `col` and `col + 1`,
/// rows 0-2, of `ws` (the sheet named `sheet`) and adds them to `chart` as a dashed red series.
pub fn add_tolerance_line(
    ws: &mut Worksheet,
    sheet: &str,
    col: u16,
    length_mm: f64,
    tolerance_mm: f64,
    chart: &mut Chart,
) -> Result<(), XlsxError> {
    use crate::outputs::{FILE_DECIMALS, tidy};
    use rust_xlsxwriter::{ChartFormat, ChartLine, ChartLineDashType};
    ws.write_string(0, col, "tolerance line: path length [mm]")?;
    ws.write_string(0, col + 1, "tolerance [mm]")?;
    for (r, x) in [(1u32, 0.0), (2, tidy(length_mm, FILE_DECIMALS))] {
        ws.write_number(r, col, x)?;
        ws.write_number(r, col + 1, tidy(tolerance_mm, FILE_DECIMALS))?;
    }
    chart
        .add_series()
        .set_name("tolerance")
        .set_categories((sheet, 1, col, 2, col))
        .set_values((sheet, 1, col + 1, 2, col + 1))
        .set_format(ChartFormat::new().set_line(ChartLine::new().set_color("C00000").set_dash_type(ChartLineDashType::Dash)));
    Ok(())
}

/// A straight-line scatter chart of the columns `series` (name, column) against the x column,
/// with axis titles (units included by the caller).
pub fn line_chart(title: &str, x_title: &str, y_title: &str, data: &ChartData<'_>, series: &[(&str, u16)]) -> Chart {
    let mut chart = Chart::new(ChartType::ScatterStraight);
    chart.title().set_name(title);
    chart.x_axis().set_name(x_title);
    chart.y_axis().set_name(y_title);
    chart.set_width(CHART_SIZE.0).set_height(CHART_SIZE.1);
    for (name, col) in series {
        chart
            .add_series()
            .set_name(*name)
            .set_categories((data.sheet, data.first_row, data.x_col, data.last_row, data.x_col))
            .set_values((data.sheet, data.first_row, *col, data.last_row, *col));
    }
    chart
}

/// A chart of one row range against another (e.g. a stiffness profile along a grid row).
pub fn row_chart(title: &str, x_title: &str, y_title: &str, sheet: &str, x: (u32, u16, u16), series: &[(String, u32)]) -> Chart {
    let mut chart = Chart::new(ChartType::ScatterStraight);
    chart.title().set_name(title);
    chart.x_axis().set_name(x_title);
    chart.y_axis().set_name(y_title);
    chart.set_width(CHART_SIZE.0).set_height(CHART_SIZE.1);
    let (x_row, c0, c1) = x;
    for (name, row) in series {
        chart
            .add_series()
            .set_name(name.as_str())
            .set_categories((sheet, x_row, c0, x_row, c1))
            .set_values((sheet, *row, c0, *row, c1));
    }
    chart
}

/// Inserts `charts` one below the other starting at (`row`, `col`) of `ws`.
pub fn insert_charts(ws: &mut Worksheet, row: u32, col: u16, charts: &[Chart]) -> Result<(), XlsxError> {
    for (i, c) in charts.iter().enumerate() {
        // 20 px rows: a chart of CHART_SIZE.1 px plus a gap takes 16 rows.
        ws.insert_chart(row + 16 * i as u32, col, c)?;
    }
    Ok(())
}

/// A three-colour scale (min - 50th percentile - max) on the cells `first_row..=last_row` x
/// `first_col..=last_col` of `ws`.
pub fn three_colour_scale(
    ws: &mut Worksheet,
    first_row: u32,
    last_row: u32,
    first_col: u16,
    last_col: u16,
    colours: [&str; 3],
) -> Result<(), XlsxError> {
    if last_row < first_row || last_col < first_col {
        return Ok(());
    }
    let f = ConditionalFormat3ColorScale::new()
        .set_minimum_color(colours[0])
        .set_midpoint_color(colours[1])
        .set_maximum_color(colours[2]);
    ws.add_conditional_format(first_row, first_col, last_row, last_col, &f)?;
    Ok(())
}

/// A diverging colour scale on the signed cells `first_row..=last_row` of column `col`: white
/// at 0, blue at `-max_abs`, red at `+max_abs` (the largest |value| of the column), so that the
/// colour says the size of a deviation whatever its sign.
pub fn diverging_colour_scale(
    ws: &mut Worksheet,
    first_row: u32,
    last_row: u32,
    col: u16,
    max_abs: f64,
) -> Result<(), XlsxError> {
    if last_row < first_row {
        return Ok(());
    }
    let m = if max_abs.is_finite() && max_abs > 0.0 { max_abs } else { 1.0 };
    let f = ConditionalFormat3ColorScale::new()
        .set_minimum(ConditionalFormatType::Number, -m)
        .set_midpoint(ConditionalFormatType::Number, 0.0)
        .set_maximum(ConditionalFormatType::Number, m)
        .set_minimum_color(SCALE_SIGNED[0])
        .set_midpoint_color(SCALE_SIGNED[1])
        .set_maximum_color(SCALE_SIGNED[2]);
    ws.add_conditional_format(first_row, col, last_row, col, &f)?;
    Ok(())
}

/// A magnitude colour scale on the cells `first_row..=last_row` of column `col`: green at 0,
/// yellow at the tolerance `tolerance`, red at twice the tolerance or the column's largest
/// value `max`, whichever is larger (all in the cells' unit).
pub fn magnitude_colour_scale(
    ws: &mut Worksheet,
    first_row: u32,
    last_row: u32,
    col: u16,
    tolerance: f64,
    max: f64,
) -> Result<(), XlsxError> {
    if last_row < first_row {
        return Ok(());
    }
    let tol = if tolerance.is_finite() && tolerance > 0.0 { tolerance } else { 1.0 };
    let top = if max.is_finite() { max.max(2.0 * tol) } else { 2.0 * tol };
    let f = ConditionalFormat3ColorScale::new()
        .set_minimum(ConditionalFormatType::Number, 0.0)
        .set_midpoint(ConditionalFormatType::Number, tol)
        .set_maximum(ConditionalFormatType::Number, top)
        .set_minimum_color(SCALE_GOOD_TO_BAD[0])
        .set_midpoint_color(SCALE_GOOD_TO_BAD[1])
        .set_maximum_color(SCALE_GOOD_TO_BAD[2]);
    ws.add_conditional_format(first_row, col, last_row, col, &f)?;
    Ok(())
}

/// Colours of the diverging scale: negative, zero, positive.
pub const SCALE_SIGNED: [&str; 3] = ["5A8AC6", "FFFFFF", "F8696B"];

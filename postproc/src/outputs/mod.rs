//! Writers: values -> files. Every file is written atomically (temp file + rename,
//! [`atomic_write`]); a user's program is never overwritten without an explicit in-place
//! request and a backup ([`programs`]). The printed summaries of the commands are in [`text`].

pub mod atomic_write;
pub mod deviation_tables;
pub mod dynamic_files;
pub mod fixed_decimal;
pub mod html_report;
pub mod interchange_workbook;
pub mod lobe_diagram;
pub mod modal_tables;
pub mod optimize_files;
pub mod programs;
pub mod report_data;
pub mod simulation_files;
pub mod stiffness_map_tables;
pub mod superelement;
pub mod svg_plot;
pub mod text;
pub mod workbook_charts;

/// Rounding of every written number (defined with the pipeline, whose notes use it too).
pub use crate::pipeline::tidy;

/// Decimals of the numbers in the CSV files and workbooks (mm, deg, N): 6.
pub const FILE_DECIMALS: i32 = 6;

/// The number a user reads for a 0-based index: outputs count points, motions and operations
/// from 1, as `rewrite --motions` and `export-excel --operation` do (`docs/nc-formats.md`, "Numbering").
#[inline]
pub fn one_based(index: usize) -> usize {
    index + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tidy_removes_negative_zero_and_float_noise() {
        assert_eq!(tidy(1900.0000000000002, FILE_DECIMALS), 1900.0);
        assert_eq!(format!("{:.4}", tidy(-0.00001, 4)), "0.0000");
        assert!(tidy(-0.0, 6).is_sign_positive());
        assert_eq!(tidy(-1.23456789, 6), -1.234568);
        assert!(tidy(f64::NAN, 6).is_nan());
        assert_eq!(one_based(0), 1);
    }
}

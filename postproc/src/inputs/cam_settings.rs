//! The settings of `robomach cam` (the CAM adapter): where the cell, tool, material and cutting
//! conditions of a program written by a CAM post-processor come from.
//!
//! The settings file has the keys of a job file (the README's job-file table), with
//! `[[operation]]` entries that give cutting conditions but no `program`: the program is the file
//! the CAM wrote. It is found, in this order:
//! 1. the file given with `--settings`;
//! 2. [`SETTINGS_FILE`] (`robomach.toml`) in the program's folder;
//! 3. `robomach.toml` in the folder above it (a CAM project folder with an NC output folder);
//! 4. else the documented defaults [`DEFAULT_SETTINGS`] (the GP225 demo cell, an R390 D16 in
//!    Al 7075-T6, a_p 5 mm, a_e 1 mm, climb, 11000 rpm), and every output says so.

use crate::inputs::job::{Job, urdf_loader};
use std::path::{Path, PathBuf};

/// The name of the settings file looked for beside the program and one folder up.
pub const SETTINGS_FILE: &str = "robomach.toml";

/// The settings used when there is no settings file (documented in the README).
pub const DEFAULT_SETTINGS: &str = r#"# robomach cam defaults (no robomach.toml was found)
title = "robomach cam (default settings)"
material = "al7075-t6"
tolerance_mm = 0.1

[robot]
preset = "gp225"

[tool]
preset = "r390-016"
length_mm = 300

[table]
position_mm = [1900, 0, 650]

[path]
home_deg = [0, 30, 0, 0, -60, 0]
sample_spacing_mm = 2.0

[[operation]]
name = "cam program"
axial_depth_mm = 5
radial_depth_mm = 1
mode = "climb"
spindle_rpm = 11000
"#;

/// Where the settings of a program came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SettingsSource {
    /// A settings file.
    File(PathBuf),
    /// [`DEFAULT_SETTINGS`].
    Defaults,
}

impl std::fmt::Display for SettingsSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SettingsSource::File(p) => write!(f, "{}", p.display()),
            SettingsSource::Defaults => {
                write!(f, "the built-in defaults (no {SETTINGS_FILE} beside the program or one folder up)")
            }
        }
    }
}

/// The settings file of `program`: `explicit`, else `robomach.toml` beside it or one folder up.
pub fn find_settings(program: &Path, explicit: Option<&Path>) -> SettingsSource {
    if let Some(p) = explicit {
        return SettingsSource::File(p.to_path_buf());
    }
    let dir = program.parent().unwrap_or(Path::new("."));
    [Some(dir), dir.parent()]
        .into_iter()
        .flatten()
        .map(|d| d.join(SETTINGS_FILE))
        .find(|p| p.is_file())
        .map_or(SettingsSource::Defaults, SettingsSource::File)
}

/// The job of `program` (cut with the settings' operation number `operation`, 0-based) from
/// `source`; relative paths of a settings file resolve against its folder, those of the
/// defaults against the program's folder.
pub fn load_cam_job(program: &Path, source: &SettingsSource, operation: usize) -> Result<Job, String> {
    let loader = urdf_loader();
    let (text, file, base) = match source {
        SettingsSource::File(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: cannot read the settings: {e}", p.display()))?;
            (text, p.clone(), p.parent().map(Path::to_path_buf).unwrap_or_default())
        }
        SettingsSource::Defaults => (
            DEFAULT_SETTINGS.to_string(),
            PathBuf::from("<robomach cam defaults>"),
            program.parent().map(Path::to_path_buf).unwrap_or_default(),
        ),
    };
    let mut job = Job::for_program(&text, &file, &base, &loader, program, operation).map_err(|e| e.to_string())?;
    if *source == SettingsSource::Defaults {
        job.notes.push(format!(
            "Settings: {source}: GP225 cell with the table at (1900, 0, 650) mm, R390 D16 tool 300 mm in Al 7075-T6, a_p 5 mm, a_e 1 mm, climb, 11000 rpm. Put a {SETTINGS_FILE} beside the program for your cell and cut."
        ));
    }
    Ok(job)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_settings_are_found_beside_the_program_then_one_folder_up_else_defaults() {
        let base = std::env::temp_dir().join(format!("robomach-cam-settings-{}", std::process::id()));
        let nc = base.join("project/nc");
        std::fs::create_dir_all(&nc).unwrap();
        let program = nc.join("PART.nc");
        std::fs::write(&program, "G1 X10 F600\n").unwrap();
        assert_eq!(find_settings(&program, None), SettingsSource::Defaults);
        let job = load_cam_job(&program, &SettingsSource::Defaults, 0).unwrap();
        assert_eq!(job.operations[0].program, program);
        assert!((job.operations[0].engagement.axial_depth - 5e-3).abs() < 1e-15);
        assert!(job.notes.iter().any(|n| n.contains("built-in defaults")));
        let up = base.join("project").join(SETTINGS_FILE);
        std::fs::write(&up, "[[operation]]\naxial_depth_mm = 2\nradial_depth_mm = 0.5\nspindle_rpm = 9000\n").unwrap();
        assert_eq!(find_settings(&program, None), SettingsSource::File(up.clone()));
        let beside = nc.join(SETTINGS_FILE);
        std::fs::write(&beside, "tolerance_mm = 0.05\n[[operation]]\naxial_depth_mm = 3\nradial_depth_mm = 0.5\nspindle_rpm = 9000\n[[operation]]\naxial_depth_mm = 4\nradial_depth_mm = 0.5\nspindle_rpm = 9000\n").unwrap();
        let source = find_settings(&program, None);
        assert_eq!(source, SettingsSource::File(beside.clone()));
        // The second program takes the second operation's conditions, a third the last.
        for (k, depth) in [(0, 3e-3), (1, 4e-3), (2, 4e-3)] {
            let job = load_cam_job(&program, &source, k).unwrap();
            assert_eq!(job.operations.len(), 1);
            assert!((job.operations[0].engagement.axial_depth - depth).abs() < 1e-15, "{k}");
            assert!((job.tolerance - 5e-5).abs() < 1e-15);
        }
        // Errors name the settings file and the place.
        std::fs::write(
            &beside,
            "tolerance_mm = -1\n[[operation]]\naxial_depth_mm = 3\nradial_depth_mm = 0.5\nspindle_rpm = 9000\n",
        )
        .unwrap();
        assert!(load_cam_job(&program, &source, 0).unwrap_err().contains("robomach.toml"));
        std::fs::write(&beside, "tolerance_mm = 0.1\n").unwrap();
        assert!(load_cam_job(&program, &source, 0).unwrap_err().contains("at least one [[operation]]"));
        let _ = std::fs::remove_dir_all(&base);
    }
}

//! `[[tool.modes]]` of a job file: the spindle, holder and tool modes seen at the tool tip, as
//! an impact test gives them (`docs/model.md` section 8.1). Each entry is one natural frequency
//! with its damping ratio and a modal stiffness per tool direction; every direction given is an
//! uncoupled 1-DOF mode at that frequency, `H_ii(w) = 1 / (k_i (1 - r^2 + 2 i zeta r))`,
//! `r = w / w_n` (Altintas, *Manufacturing Automation*, 2nd ed., Eq. 3.13).
//!
//! ```toml
//! [[tool.modes]]
//! frequency_hz = 1800          # natural frequency
//! damping_ratio = 0.03         # modal damping ratio (0 < zeta < 1)
//! stiffness_n_per_um = [15, 15]  # modal stiffness along the tool frame x, y (and z) [N/um]
//! ```
//!
//! The file unit of the stiffness is N/um (the unit of tool-tip FRF measurements; 1 N/um =
//! 1e6 N/m); x, y and z are the axes of the TCP frame (`[tool] tcp_rpy_deg`; z = tool axis).
//! Without `[[tool.modes]]` the tool preset's estimated mode set ([`preset_tool_modes`]) is used
//! and the outputs say it is an estimate.

use serde::Deserialize;
use toml::Spanned;

/// One `[[tool.modes]]` entry as written (values carry their place in the file).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolModeSpec {
    /// Natural frequency [Hz].
    pub frequency_hz: Spanned<f64>,
    /// Modal damping ratio [-].
    pub damping_ratio: Spanned<f64>,
    /// Modal stiffness along the TCP frame x, y (and z) [N/um].
    pub stiffness_n_per_um: Spanned<Vec<f64>>,
}

/// One spindle/holder/tool mode in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolMode {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Modal damping ratio [-].
    pub damping_ratio: f64,
    /// Modal stiffness along the TCP frame x, y, z [N/m]; `None`: the mode does not move the
    /// tool in that direction.
    pub stiffness: [Option<f64>; 3],
}

/// The tool's mode set and where it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolModes {
    /// The modes.
    pub modes: Vec<ToolMode>,
    /// `None` when the user gave them; otherwise the note that they are an estimate.
    pub estimate: Option<String>,
}

/// The estimated mode set of a tool preset: two modes per direction perpendicular to the tool
/// axis, a spindle-holder mode and a tool-bending mode. The values are robomach's estimates for
/// the tool class: the tool-tip FRFs of milling spindles published in the machining-dynamics
/// literature (Schmitz and Smith, *Machining Dynamics*, 2nd ed., chapters 4 and 7; Altintas,
/// *Manufacturing Automation*, chapter 3) put the dominant modes in 0.5-3 kHz with damping
/// ratios of 2-5 % and modal stiffnesses of a few to a few tens of N/um; the slenderer the tool,
/// the lower and softer its bending mode. Not measured for any real spindle: measure the tool
/// tip and give `[[tool.modes]]`.
pub fn preset_tool_modes(preset: &str) -> Option<ToolModes> {
    let mode = |f: f64, z: f64, k_n_per_um: f64| ToolMode {
        frequency_hz: f,
        damping_ratio: z,
        stiffness: [Some(k_n_per_um * 1e6), Some(k_n_per_um * 1e6), None],
    };
    let modes = match preset {
        // D16 indexable end mill, about 60 mm out of a Weldon holder
        "r390-016" => vec![mode(750.0, 0.04, 30.0), mode(2200.0, 0.03, 15.0)],
        // D10 solid carbide end mill, about 40 mm out of a shrink-fit holder
        "end-mill-10" => vec![mode(800.0, 0.04, 30.0), mode(2800.0, 0.025, 8.0)],
        _ => return None,
    };
    Some(ToolModes {
        modes,
        estimate: Some(format!(
            "Tool modes: estimated for the \"{preset}\" tool class (docs/model.md section 8.1), not measured; give [[tool.modes]] from an impact test at the tool tip."
        )),
    })
}

/// Validate `[[tool.modes]]` (`specs`); errors name the key and carry the byte span of the
/// offending value.
pub fn tool_modes(specs: &[ToolModeSpec]) -> Result<ToolModes, (String, Option<std::ops::Range<usize>>)> {
    if specs.is_empty() {
        return Err(("tool.modes: expected at least one mode (or leave the key out for the preset's estimate)".into(), None));
    }
    let mut modes = Vec::with_capacity(specs.len());
    for (k, s) in specs.iter().enumerate() {
        let key = |name: &str| format!("tool.modes[{k}].{name}");
        let f = *s.frequency_hz.get_ref();
        if !(f.is_finite() && f > 0.0) {
            return Err((
                format!("{}: expected a positive frequency in Hz, got {f}", key("frequency_hz")),
                Some(s.frequency_hz.span()),
            ));
        }
        let z = *s.damping_ratio.get_ref();
        if !(z.is_finite() && z > 0.0 && z < 1.0) {
            return Err((format!("{}: expected 0 < zeta < 1, got {z}", key("damping_ratio")), Some(s.damping_ratio.span())));
        }
        let k_list = s.stiffness_n_per_um.get_ref();
        let span = Some(s.stiffness_n_per_um.span());
        if !(2..=3).contains(&k_list.len()) {
            return Err((
                format!("{}: expected [x, y] or [x, y, z] in N/um, got {} values", key("stiffness_n_per_um"), k_list.len()),
                span,
            ));
        }
        if let Some(bad) = k_list.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err((format!("{}: expected positive stiffnesses in N/um, got {bad}", key("stiffness_n_per_um")), span));
        }
        let stiffness = std::array::from_fn(|i| k_list.get(i).map(|v| v * 1e6));
        modes.push(ToolMode { frequency_hz: f, damping_ratio: z, stiffness });
    }
    Ok(ToolModes { modes, estimate: None })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Doc {
        modes: Vec<ToolModeSpec>,
    }

    fn read(text: &str) -> Result<ToolModes, (String, Option<std::ops::Range<usize>>)> {
        let d: Doc = toml::from_str(text).unwrap();
        tool_modes(&d.modes)
    }

    #[test]
    fn modes_are_read_in_si() {
        let m = read("[[modes]]\nfrequency_hz = 1800\ndamping_ratio = 0.03\nstiffness_n_per_um = [15, 20.5, 100]\n").unwrap();
        assert_eq!(m.estimate, None);
        assert_eq!(
            m.modes,
            vec![ToolMode { frequency_hz: 1800.0, damping_ratio: 0.03, stiffness: [Some(15e6), Some(20.5e6), Some(1e8)] }]
        );
        let m = read("[[modes]]\nfrequency_hz = 900\ndamping_ratio = 0.05\nstiffness_n_per_um = [15, 20]\n").unwrap();
        assert_eq!(m.modes[0].stiffness, [Some(15e6), Some(20e6), None]);
    }

    #[test]
    fn bad_entries_name_the_key_and_point_at_the_value() {
        let text = "[[modes]]\nfrequency_hz = 1800\ndamping_ratio = 1.5\nstiffness_n_per_um = [15, 15]\n";
        let (msg, span) = read(text).unwrap_err();
        assert_eq!(msg, "tool.modes[0].damping_ratio: expected 0 < zeta < 1, got 1.5");
        assert_eq!(&text[span.unwrap()], "1.5");
        let text = "[[modes]]\nfrequency_hz = 1800\ndamping_ratio = 0.1\nstiffness_n_per_um = [15]\n";
        let (msg, span) = read(text).unwrap_err();
        assert!(msg.contains("stiffness_n_per_um: expected [x, y] or [x, y, z]"), "{msg}");
        assert_eq!(&text[span.unwrap()], "[15]");
        let text = "[[modes]]\nfrequency_hz = -3\ndamping_ratio = 0.1\nstiffness_n_per_um = [15, 1]\n";
        assert!(read(text).unwrap_err().0.contains("frequency_hz: expected a positive frequency"));
        let text = "[[modes]]\nfrequency_hz = 3\ndamping_ratio = 0.1\nstiffness_n_per_um = [15, 0]\n";
        assert!(read(text).unwrap_err().0.contains("expected positive stiffnesses in N/um, got 0"));
    }

    #[test]
    fn presets_have_marked_estimates() {
        for p in ["r390-016", "end-mill-10"] {
            let m = preset_tool_modes(p).unwrap();
            assert!(m.estimate.unwrap().contains("estimated"));
            assert!(m.modes.iter().all(|m| m.stiffness[0].is_some() && m.stiffness[2].is_none()));
        }
        assert!(preset_tool_modes("nothing").is_none());
        assert!(tool_modes(&[]).is_err());
    }
}

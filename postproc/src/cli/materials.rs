//! `robomach materials`: the built-in work materials (cutting coefficients, `docs/data.md`
//! section 3).

use robomach::milling_forces::Material;

/// The table of the built-in work materials.
pub fn run() -> Result<String, String> {
    let mut t = String::from("id            K_tc   K_rc   K_ac [N/mm^2]  K_te  K_re  K_ae [N/mm]  origin\n");
    for id in Material::preset_ids() {
        if let Some(m) = Material::preset(id) {
            t.push_str(&format!(
                "{:<12} {:6.1} {:6.1} {:6.1}          {:5.1} {:5.1} {:5.1}       {}\n",
                m.id,
                m.k_tc / 1e6,
                m.k_rc / 1e6,
                m.k_ac / 1e6,
                m.k_te / 1e3,
                m.k_re / 1e3,
                m.k_ae / 1e3,
                m.origin
            ));
        }
    }
    Ok(t)
}

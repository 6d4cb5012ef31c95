//! Craig-Bampton reduction of a user's meshed link ([`robomach::craig_bampton`]) into a
//! superelement, and a superelement as a flexible link of the assembly (modal damping, Eq. 8).

use crate::inputs::link_meshes::LinkMeshSettings;
use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, Superelement, craig_bampton};
use robomach::multibody_assembly::FlexibleLink;
use std::path::Path;

/// Craig-Bampton reduction of a link read by [`read_link_mesh`](crate::inputs::link_meshes::read_link_mesh) (errors name `path`).
pub fn reduce_link_model(path: &Path, link: &LinkModel, s: &LinkMeshSettings) -> Result<Superelement, String> {
    let options = CraigBamptonOptions { max_modes: s.max_modes, f_max_hz: s.f_max_hz, ..CraigBamptonOptions::default() };
    craig_bampton(link, &options).map_err(|e| format!("{}: Craig-Bampton reduction: {e}", path.display()))
}

/// A flexible link with modal damping `zeta` (one ratio for every mode; Eq. 8).
pub fn flexible_link(se: Superelement, zeta: f64) -> Result<FlexibleLink, String> {
    if !(zeta.is_finite() && zeta >= 0.0) {
        return Err(format!("link '{}': modal damping must be >= 0, got {zeta}", se.name));
    }
    Ok(FlexibleLink { superelement: se, modal_damping: vec![zeta] })
}

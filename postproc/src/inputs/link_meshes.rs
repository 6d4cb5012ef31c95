//! Reading user-supplied flexible links: a link's Gmsh MSH 4.1 mesh (with its structural
//! material and the physical groups at its two joint axes) into a link model, or a superelement
//! saved as JSON. The reduction is [`crate::pipeline::link_reduction`], the saving
//! [`crate::outputs::superelement`].
//!
//! Conventions the assembly needs ([`robomach::multibody_assembly::FlexibleLink`]): the mesh is in
//! the robot base frame at the zero pose (all joints 0), and the link has exactly two interfaces:
//! the first on the axis of the joint that moves it (proximal), the second on the next joint's
//! axis (distal; for link 6 where the spindle is mounted). An interface node sits at the centroid
//! of its group's nodes unless a position is given. File units are the user's (mm by default);
//! everything is SI inside.

use robomach::craig_bampton::{LinkModel, MeshInterface, Superelement};
use robomach::fe::Material;
use robomach::fe::gmsh::parse_msh41;
use std::path::Path;

/// Structural material by name ("steel", "cast-iron", "aluminium") or as
/// "E_GPa,poisson,density_kg_m3" (e.g. "169,0.275,7100").
pub fn structural_material(text: &str) -> Result<Material, String> {
    let named = match text.trim().to_ascii_lowercase().as_str() {
        "steel" => Some(Material::STEEL),
        "cast-iron" | "cast_iron" | "castiron" => Some(Material::CAST_IRON),
        "aluminium" | "aluminum" => Some(Material::ALUMINIUM),
        _ => None,
    };
    if let Some(m) = named {
        return Ok(m);
    }
    let v: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("material '{text}': expected steel, cast-iron, aluminium or \"E_GPa,poisson,density_kg_m3\""))?;
    let [e, nu, rho] = v[..] else {
        return Err(format!("material '{text}': expected three numbers E_GPa,poisson,density_kg_m3, got {}", v.len()));
    };
    let m = Material { youngs_modulus: e * 1e9, poisson_ratio: nu, density: rho };
    if !(e.is_finite() && e > 0.0 && nu > -1.0 && nu < 0.5 && rho.is_finite() && rho > 0.0) {
        return Err(format!("material '{text}': need E > 0 GPa, -1 < poisson < 0.5, density > 0 kg/m^3"));
    }
    Ok(m)
}

/// Length unit of a mesh file: "mm" or "m"; the factor to metres.
pub fn mesh_unit_scale(unit: &str) -> Result<f64, String> {
    match unit.trim() {
        "mm" => Ok(1e-3),
        "m" => Ok(1.0),
        other => Err(format!("mesh units '{other}': expected \"mm\" or \"m\"")),
    }
}

/// How to reduce a meshed link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkMeshSettings {
    /// Link name (shown in mode tables and coordinate names).
    pub name: String,
    /// Structural material of every volume element.
    pub material: Material,
    /// Mesh length unit to metres (1e-3 for mm).
    pub scale: f64,
    /// Proximal then distal interface (physical groups; positions in the mesh's units).
    pub interfaces: [MeshInterface; 2],
    /// At most this many fixed-interface modes.
    pub max_modes: usize,
    /// Keep modes up to this frequency [Hz].
    pub f_max_hz: f64,
}

/// Reads `path` (Gmsh MSH 4.1 ASCII) into a link model in metres, interfaces at the given
/// positions or the group centroids; errors name the file (and line for mesh syntax).
pub fn read_link_mesh(path: &Path, s: &LinkMeshSettings) -> Result<LinkModel, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the mesh: {e}", path.display()))?;
    let mesh = parse_msh41(&text).map_err(|e| {
        if e.line == 0 {
            format!("{}: {}", path.display(), e.message)
        } else {
            format!("{}:{}: {}", path.display(), e.line, e.message)
        }
    })?;
    let interfaces = s.interfaces.clone().map(|i| MeshInterface { position: i.position.map(|p| p.map(|v| v * s.scale)), ..i });
    if interfaces[0].group == interfaces[1].group {
        return Err(format!(
            "{}: the two interfaces need two different physical groups, got '{}' twice",
            path.display(),
            interfaces[0].group
        ));
    }
    LinkModel::from_gmsh(&s.name, &mesh, s.material, s.scale, &interfaces).map_err(|e| format!("{}: {e}", path.display()))
}

/// Loads a superelement saved by [`save_superelement`](crate::outputs::superelement::save_superelement) (validated: sizes, symmetry, finiteness).
pub fn load_superelement(path: &Path) -> Result<Superelement, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the superelement: {e}", path.display()))?;
    let se = Superelement::from_json(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if se.interface_positions.len() != 2 {
        return Err(format!(
            "{}: a robot link needs 2 interfaces (proximal, distal), the superelement has {}",
            path.display(),
            se.interface_positions.len()
        ));
    }
    Ok(se)
}

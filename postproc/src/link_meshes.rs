//! User-supplied flexible links (issue 6: "let users supply meshes and materials"): a link's
//! Gmsh MSH 4.1 mesh, its structural material and the physical groups at its two joint axes are
//! reduced by Craig-Bampton ([`robomach::craig_bampton`]) into a superelement, which can be saved
//! as JSON and loaded again instead of the mesh.
//!
//! Conventions the assembly needs ([`robomach::multibody_assembly::FlexibleLink`]): the mesh is in
//! the robot base frame at the zero pose (all joints 0), and the link has exactly two interfaces:
//! the first on the axis of the joint that moves it (proximal), the second on the next joint's
//! axis (distal; for link 6 where the spindle is mounted). An interface node sits at the centroid
//! of its group's nodes unless a position is given. File units are the user's (mm by default);
//! everything is SI inside.

use crate::atomic_write::write_atomic_bytes;
use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, MeshInterface, Superelement, craig_bampton};
use robomach::fe::Material;
use robomach::fe::gmsh::parse_msh41;
use robomach::multibody_assembly::FlexibleLink;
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

/// Reads `path` (Gmsh MSH 4.1 ASCII) and reduces the link; errors name the file (and line for
/// mesh syntax).
pub fn reduce_mesh_file(path: &Path, s: &LinkMeshSettings) -> Result<Superelement, String> {
    reduce_link_model(path, &read_link_mesh(path, s)?, s)
}

/// Craig-Bampton reduction of a link read by [`read_link_mesh`] (errors name `path`).
pub fn reduce_link_model(path: &Path, link: &LinkModel, s: &LinkMeshSettings) -> Result<Superelement, String> {
    let options = CraigBamptonOptions { max_modes: s.max_modes, f_max_hz: s.f_max_hz, ..CraigBamptonOptions::default() };
    craig_bampton(link, &options).map_err(|e| format!("{}: Craig-Bampton reduction: {e}", path.display()))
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

/// Loads a superelement saved by [`save_superelement`] (validated: sizes, symmetry, finiteness).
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

/// Saves a superelement as JSON (atomically).
pub fn save_superelement(path: &Path, se: &Superelement) -> Result<(), String> {
    let json = se.to_json().map_err(|e| e.to_string())?;
    write_atomic_bytes(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// A flexible link with modal damping `zeta` (one ratio for every mode; Eq. 8).
pub fn flexible_link(se: Superelement, zeta: f64) -> Result<FlexibleLink, String> {
    if !(zeta.is_finite() && zeta >= 0.0) {
        return Err(format!("link '{}': modal damping must be >= 0, got {zeta}", se.name));
    }
    Ok(FlexibleLink { superelement: se, modal_damping: vec![zeta] })
}

/// A readable summary of a superelement: mass, interfaces (mm) and modal frequencies.
pub fn superelement_summary(se: &Superelement) -> String {
    let mut t = format!("link '{}': mass {:.3} kg, {} reduced DOF\n", se.name, se.mass, se.n_dof());
    for (n, p) in se.interface_names.iter().zip(&se.interface_positions) {
        t.push_str(&format!("  interface {n}: ({:.3}, {:.3}, {:.3}) mm\n", p[0] * 1e3, p[1] * 1e3, p[2] * 1e3));
    }
    t.push_str("  fixed-interface modes [Hz]:");
    for f in &se.modal_frequencies_hz {
        t.push_str(&format!(" {f:.1}"));
    }
    t.push('\n');
    t
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A 2 x 1 x 1 hexahedral bar in mm (x from 0 to 200 mm), end faces "A" and "B".
    fn bar_msh() -> String {
        let mut nodes = Vec::new();
        for i in 0..3 {
            for (y, z) in [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)] {
                nodes.push([100.0 * i as f64, y, z]);
            }
        }
        let mut s = String::from(
            "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n3\n2 1 \"A\"\n2 2 \"B\"\n3 3 \"body\"\n$EndPhysicalNames\n",
        );
        s.push_str(
            "$Entities\n0 0 2 1\n1 0 -5 -5 0 5 5 1 1 0\n2 200 -5 -5 200 5 5 1 2 0\n1 0 -5 -5 200 5 5 1 3 0\n$EndEntities\n",
        );
        s.push_str(&format!("$Nodes\n1 {} 1 {}\n3 1 0 {}\n", nodes.len(), nodes.len(), nodes.len()));
        for k in 1..=nodes.len() {
            s.push_str(&format!("{k}\n"));
        }
        for p in &nodes {
            s.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str("$EndNodes\n$Elements\n3 4 1 4\n2 1 3 1\n1 1 2 3 4\n2 2 3 1\n2 9 10 11 12\n3 1 5 2\n3 1 2 3 4 5 6 7 8\n4 5 6 7 8 9 10 11 12\n$EndElements\n");
        s
    }

    fn settings() -> LinkMeshSettings {
        LinkMeshSettings {
            name: "bar".into(),
            material: Material::STEEL,
            scale: 1e-3,
            interfaces: ["A", "B"].map(|g| MeshInterface { group: g.into(), position: None }),
            max_modes: 2,
            f_max_hz: f64::INFINITY,
        }
    }

    #[test]
    fn a_mesh_in_mm_reduces_saves_and_loads() {
        let dir = std::env::temp_dir().join(format!("robomach-linkmesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mesh = dir.join("bar.msh");
        std::fs::write(&mesh, bar_msh()).unwrap();
        let se = reduce_mesh_file(&mesh, &settings()).unwrap();
        // 0.2 m x 10 mm x 10 mm of steel.
        assert!((se.mass - 7850.0 * 0.2 * 0.01 * 0.01).abs() < 1e-12);
        assert_eq!(se.interface_positions, vec![[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]);
        assert_eq!(se.n_modes(), 2);
        let json = dir.join("bar.json");
        save_superelement(&json, &se).unwrap();
        assert_eq!(load_superelement(&json).unwrap(), se);
        // A given position (in the mesh's mm) is scaled like the mesh.
        let mut s = settings();
        s.interfaces[1].position = Some([200.0, 1.0, 0.0]);
        assert_eq!(reduce_mesh_file(&mesh, &s).unwrap().interface_positions[1], [0.2, 1e-3, 0.0]);
        assert!(superelement_summary(&se).contains("interface B: (200.000, 0.000, 0.000) mm"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_inputs_name_the_file_and_what_is_wrong() {
        let dir = std::env::temp_dir().join(format!("robomach-linkmesh-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mesh = dir.join("bar.msh");
        std::fs::write(&mesh, bar_msh()).unwrap();
        let mut s = settings();
        s.interfaces[1].group = "flange".into();
        let e = reduce_mesh_file(&mesh, &s).unwrap_err();
        assert!(e.contains("bar.msh") && e.contains("no physical group 'flange'") && e.contains("A, B, body"), "{e}");
        std::fs::write(&mesh, bar_msh().replace("100 5 5", "100 5 x")).unwrap();
        let e = reduce_mesh_file(&mesh, &settings()).unwrap_err();
        assert!(e.contains("bar.msh:") && e.contains("cannot read 'x'"), "{e}");
        let e = reduce_mesh_file(&dir.join("missing.msh"), &settings()).unwrap_err();
        assert!(e.contains("missing.msh: cannot read the mesh"), "{e}");
        std::fs::write(dir.join("bad.json"), "{\"name\": 1}").unwrap();
        assert!(load_superelement(&dir.join("bad.json")).unwrap_err().contains("bad.json"));
        assert!(structural_material("unobtainium").is_err());
        assert!(structural_material("210,0.7,7850").is_err());
        assert_eq!(structural_material("169, 0.275, 7100").unwrap(), Material::CAST_IRON);
        assert_eq!(structural_material("Steel").unwrap(), Material::STEEL);
        assert!(mesh_unit_scale("inch").is_err());
        std::fs::write(&mesh, bar_msh()).unwrap();
        let se = reduce_mesh_file(&mesh, &settings()).unwrap();
        assert!(flexible_link(se.clone(), -0.1).is_err());
        assert_eq!(flexible_link(se, 0.02).unwrap().modal_damping, vec![0.02]);
        std::fs::remove_dir_all(&dir).ok();
    }
}

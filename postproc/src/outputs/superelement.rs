//! Writing a reduced link: the superelement as JSON (atomically; loaded again by
//! [`load_superelement`](crate::inputs::link_meshes::load_superelement)), and its summary.

use crate::outputs::atomic_write::write_atomic_bytes;
use robomach::craig_bampton::Superelement;
use std::path::Path;

/// Saves a superelement as JSON (atomically).
pub fn save_superelement(path: &Path, se: &Superelement) -> Result<(), String> {
    let json = se.to_json().map_err(|e| e.to_string())?;
    write_atomic_bytes(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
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
    use crate::inputs::link_meshes::{LinkMeshSettings, load_superelement, mesh_unit_scale, read_link_mesh, structural_material};
    use crate::pipeline::link_reduction::{flexible_link, reduce_link_model};
    use robomach::craig_bampton::MeshInterface;
    use robomach::fe::Material;

    fn reduce_mesh_file(path: &Path, s: &LinkMeshSettings) -> Result<Superelement, String> {
        reduce_link_model(path, &read_link_mesh(path, s)?, s)
    }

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

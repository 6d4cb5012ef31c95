//! `robomach reduce-link MESH`: Craig-Bampton reduction of a link's Gmsh mesh into a
//! superelement (JSON) for the flexible-link model; the mesh is in the robot base frame at the
//! zero pose.

use crate::cli::parse_list;
use crate::inputs::link_meshes::{LinkMeshSettings, mesh_unit_scale, read_link_mesh, structural_material};
use crate::outputs::superelement::{save_superelement, superelement_summary};
use crate::pipeline::link_reduction::reduce_link_model;
use robomach::craig_bampton::MeshInterface;
use std::path::Path;

/// Options of `robomach reduce-link` as typed (see [`reduce_link`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReduceLinkOptions {
    /// Proximal and distal physical groups, "A,B".
    pub interfaces: String,
    /// Interface positions in mesh units, "x,y,z;x,y,z".
    pub positions: Option<String>,
    /// "mm" or "m".
    pub units: String,
    /// Material name or "E_GPa,poisson,density".
    pub material: String,
    /// Most fixed-interface modes.
    pub modes: usize,
    /// Highest kept mode [Hz].
    pub f_max_hz: Option<f64>,
}

/// Reduce the link meshed in `mesh` into a superelement file `out` (default: MESH with the
/// extension `.superelement.json`).
pub fn run(mesh: &Path, o: &ReduceLinkOptions, out: Option<&Path>) -> Result<String, String> {
    let groups: Vec<&str> = o.interfaces.split(',').map(str::trim).collect();
    let [proximal, distal] = groups[..] else {
        return Err(format!("--interfaces: expected two physical groups \"PROXIMAL,DISTAL\", got '{}'", o.interfaces));
    };
    let positions: [Option<[f64; 3]>; 2] = match &o.positions {
        None => [None, None],
        Some(text) => {
            let v: Vec<[f64; 3]> =
                text.split(';').map(|p| parse_list::<3>("--positions", p, "the mesh units")).collect::<Result<_, _>>()?;
            let [a, b] = v[..] else {
                return Err(format!("--positions: expected two points \"x,y,z;x,y,z\", got {}", v.len()));
            };
            [Some(a), Some(b)]
        }
    };
    let f_max_hz = o.f_max_hz.unwrap_or(f64::INFINITY);
    if f_max_hz.is_nan() || f_max_hz <= 0.0 {
        return Err(format!("--f-max-hz: expected a positive frequency, got {f_max_hz}"));
    }
    let name = mesh.file_stem().map_or_else(|| "link".to_string(), |s| s.to_string_lossy().into_owned());
    let settings = LinkMeshSettings {
        name,
        material: structural_material(&o.material)?,
        scale: mesh_unit_scale(&o.units)?,
        interfaces: [
            MeshInterface { group: proximal.into(), position: positions[0] },
            MeshInterface { group: distal.into(), position: positions[1] },
        ],
        max_modes: o.modes,
        f_max_hz,
    };
    let se = reduce_link_model(mesh, &read_link_mesh(mesh, &settings)?, &settings)?;
    let out = out.map_or_else(|| mesh.with_extension("superelement.json"), Path::to_path_buf);
    save_superelement(&out, &se)?;
    Ok(format!("{}wrote {}\n", superelement_summary(&se), out.display()))
}

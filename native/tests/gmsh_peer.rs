//! Peer check (issue 6, "import of Gmsh MSH 4.1 meshes"): a link meshed by Gmsh itself.
//!
//! `tests/peers/gmsh_box_link.py` has Gmsh (PyPI `gmsh`) mesh a solid box link in millimetres with
//! a structured hexahedral mesh, its end faces as the physical surfaces "A" and "B", and write MSH
//! 4.1. robomach reads it ([`parse_msh41`]), builds the link ([`LinkModel::from_gmsh`], interfaces at
//! the face centroids) and reduces it; the same box from robomach's own mesher
//! ([`LinkModel::box_tube`], same divisions, so the same nodes and elements in another numbering)
//! must give the same superelement: mass, interface positions, fixed-interface frequencies and the
//! interface stiffness to 1e-8 relative. The other way round, robomach's MSH writer
//! ([`write_msh41`]) must give a file Gmsh opens with the same node and hexahedron counts, bounding box and
//! group names. Needs `python3` with `gmsh`; without it the test is
//! skipped, unless `ROBOMACH_REQUIRE_PEERS=1` (set by `.ci/run`).
#![allow(clippy::unwrap_used)]

use robomach::craig_bampton::{CraigBamptonOptions, LinkModel, MeshInterface, craig_bampton};
use robomach::fe::Material;
use robomach::fe::gmsh::{parse_msh41, write_msh41};
use robomach::fe::mesh::BoxBeamSpec;
use std::path::PathBuf;
use std::process::Command;

#[test]
fn gmsh_meshed_link_reduces_like_the_same_built_in_mesh() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let available = Command::new(&python).args(["-c", "import gmsh"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !available {
        if std::env::var("ROBOMACH_REQUIRE_PEERS").is_ok_and(|v| v == "1") {
            panic!("ROBOMACH_REQUIRE_PEERS=1 but `{python} -c 'import gmsh'` fails: pip install gmsh");
        }
        eprintln!("SKIPPED: Gmsh (PyPI `gmsh`) not available to {python}; set ROBOMACH_REQUIRE_PEERS=1 to fail instead");
        return;
    }
    let (l, w, h, nx, ny, nz) = (1.0, 0.1, 0.08, 24usize, 3usize, 3usize);
    let dir = std::env::temp_dir().join(format!("robomach-gmsh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("box.msh");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/gmsh_box_link.py");
    let mm = |v: f64| format!("{}", v * 1e3);
    let out = Command::new(&python)
        .arg(&script)
        .arg(&path)
        .args([mm(l), mm(w), mm(h), nx.to_string(), ny.to_string(), nz.to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "peer script failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let mesh = parse_msh41(&text).unwrap();
    assert_eq!(mesh.hexahedra.len(), nx * ny * nz);
    let ifaces = ["A", "B"].map(|g| MeshInterface { group: g.into(), position: None });
    let theirs = LinkModel::from_gmsh("gmsh box", &mesh, Material::STEEL, 1e-3, &ifaces).unwrap();
    let spec = BoxBeamSpec { length: l, width: w, height: h, wall: None, n_length: nx, n_wall: 1, n_width: ny, n_height: nz };
    let ours = LinkModel::box_tube("robomach box", &spec, Material::STEEL).unwrap();
    let (ma, mb) = (theirs.mesh.total_mass().unwrap(), ours.mesh.total_mass().unwrap());
    assert!((ma / mb - 1.0).abs() < 1e-12, "mass {ma} vs {mb} kg");
    assert!((ma - 7850.0 * l * w * h).abs() < 1e-9 * ma);
    for (a, b) in theirs.interfaces.iter().zip(&ours.interfaces) {
        assert_eq!(a.nodes.len(), b.nodes.len(), "interface {} nodes", a.name);
        for k in 0..3 {
            assert!((a.position[k] - b.position[k]).abs() < 1e-9, "interface {} at {:?} vs {:?}", a.name, a.position, b.position);
        }
    }
    let opts = CraigBamptonOptions { max_modes: 8, ..CraigBamptonOptions::default() };
    let (sa, sb) = (craig_bampton(&theirs, &opts).unwrap(), craig_bampton(&ours, &opts).unwrap());
    eprintln!("Gmsh {}: fixed-interface modes {:.3?} Hz", String::from_utf8_lossy(&out.stdout).trim(), sa.modal_frequencies_hz);
    assert_eq!(sa.modal_frequencies_hz.len(), sb.modal_frequencies_hz.len());
    for (fa, fb) in sa.modal_frequencies_hz.iter().zip(&sb.modal_frequencies_hz) {
        assert!((fa / fb - 1.0).abs() < 1e-8, "frequency {fa} vs {fb} Hz");
    }
    // The other way: robomach's writer, read by Gmsh itself (node and hexahedron counts, bounds).
    let groups: Vec<(&str, &[usize])> = ours.interfaces.iter().map(|i| (i.name.as_str(), i.nodes.as_slice())).collect();
    let written = write_msh41(&ours.mesh, &groups, 1e3).unwrap();
    let dir = std::env::temp_dir().join(format!("robomach-gmsh-w-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wpath = dir.join("ours.msh");
    std::fs::write(&wpath, written).unwrap();
    let probe = "import sys, gmsh\ngmsh.initialize()\ngmsh.option.setNumber('General.Terminal', 0)\ngmsh.open(sys.argv[1])\n\
                 t = gmsh.model.mesh.getNodes()[0]\n_, e, _ = gmsh.model.mesh.getElements(3)\nprint(len(t), sum(len(x) for x in e), *gmsh.model.getBoundingBox(-1, -1))\n\
                 print(' '.join(gmsh.model.getPhysicalName(d, g) for d, g in gmsh.model.getPhysicalGroups()))\ngmsh.finalize()\n";
    let out = Command::new(&python).args(["-c", probe]).arg(&wpath).output().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(out.status.success(), "Gmsh cannot open robomach's MSH: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let v: Vec<f64> = lines.next().unwrap().split_whitespace().map(|t| t.parse().unwrap()).collect();
    assert_eq!(v[0] as usize, ours.mesh.nodes.len());
    assert_eq!(v[1] as usize, nx * ny * nz);
    for (k, want) in [0.0, -w / 2.0, -h / 2.0, l, w / 2.0, h / 2.0].iter().enumerate() {
        assert!((v[2 + k] - want * 1e3).abs() < 1e-6, "bounding box {v:?}");
    }
    let mut names: Vec<&str> = lines.next().unwrap_or_default().split_whitespace().collect();
    names.sort_unstable();
    assert_eq!(names, ["A", "B", "body"]);
    let nb = sa.n_boundary();
    let ka = sa.stiffness_matrix.view((0, 0), (nb, nb));
    let kb = sb.stiffness_matrix.view((0, 0), (nb, nb));
    let scale = kb.amax();
    assert!((ka - kb).amax() < 1e-8 * scale, "interface stiffness differs by {:.3e} relative", (ka - kb).amax() / scale);
}

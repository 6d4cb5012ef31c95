//! Gmsh MSH 4.1 ASCII reader (pure parsing of `&str`, no I/O, no serde) for tetrahedral and
//! hexahedral link meshes.
//!
//! Format: Gmsh reference manual, section "MSH file format" (version 4.1): sections `$MeshFormat`,
//! optional `$PhysicalNames` and `$Entities`, `$Nodes` and `$Elements` in entity blocks; other
//! sections are skipped. Volume elements of type 4 (4-node tetrahedron) and 5 (8-node hexahedron,
//! Gmsh node order = [`crate::fe::Element::Hex8`] order) are kept; lower-dimensional elements (points,
//! lines, triangles, quadrangles) only contribute their nodes to the physical groups of their entity,
//! which is how interface surfaces are named in CAD. Any other volume element type is an error.
//! Every error names the 1-based line number. Coordinates are taken as metres (scale otherwise).

use std::collections::HashMap;
use std::fmt;

use super::{Element, FeModel, Material};

/// A parse error with its 1-based line number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MshError {
    /// 1-based line number (0: end of input).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for MshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "MSH: end of input: {}", self.message)
        } else {
            write!(f, "MSH line {}: {}", self.line, self.message)
        }
    }
}

impl std::error::Error for MshError {}

/// A physical group with the (0-based, into [`GmshMesh::nodes`]) nodes of its elements.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicalGroup {
    /// Dimension (0..3).
    pub dim: usize,
    /// Physical tag.
    pub tag: i64,
    /// Name from `$PhysicalNames` (empty if none).
    pub name: String,
    /// Sorted, unique node indices.
    pub nodes: Vec<usize>,
}

/// A parsed mesh: node coordinates, volume elements as 0-based node indices, physical groups.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GmshMesh {
    /// Node coordinates.
    pub nodes: Vec<[f64; 3]>,
    /// Gmsh node tag of each node.
    pub node_tags: Vec<usize>,
    /// 4-node tetrahedra.
    pub tetrahedra: Vec<[usize; 4]>,
    /// 8-node hexahedra.
    pub hexahedra: Vec<[usize; 8]>,
    /// Physical groups (sorted by dimension and tag).
    pub physical_groups: Vec<PhysicalGroup>,
}

impl GmshMesh {
    /// Nodes of the physical group called `name`.
    pub fn group_nodes(&self, name: &str) -> Option<&[usize]> {
        self.physical_groups.iter().find(|g| g.name == name).map(|g| g.nodes.as_slice())
    }

    /// FE model with one material for all volume elements (coordinates scaled by `scale`, e.g.
    /// 1e-3 for a mesh in mm).
    pub fn to_fe_model(&self, material: Material, scale: f64) -> FeModel {
        let mut m = FeModel {
            nodes: self.nodes.iter().map(|p| [p[0] * scale, p[1] * scale, p[2] * scale]).collect(),
            ..Default::default()
        };
        m.elements.extend(self.tetrahedra.iter().map(|&nodes| Element::Tet4 { nodes, material }));
        m.elements.extend(self.hexahedra.iter().map(|&nodes| Element::Hex8 { nodes, material }));
        m
    }
}

/// Writes a solid FE model as Gmsh MSH 4.1 ASCII (for inspection in Gmsh, or to hand a mesh to
/// [`parse_msh41`]): one volume entity with the tetrahedra and hexahedra (physical volume
/// "body"), and each named node group as a point entity with one point element per node (its
/// physical group, dimension 0). Coordinates are written in metres times `scale` (1e3 for mm).
/// Beam elements cannot be written (an error).
pub fn write_msh41(model: &FeModel, groups: &[(&str, &[usize])], scale: f64) -> Result<String, String> {
    use std::fmt::Write as _;
    let n = model.nodes.len();
    let (mut tets, mut hexes) = (Vec::new(), Vec::new());
    for el in &model.elements {
        match el {
            Element::Tet4 { nodes, .. } => tets.push(*nodes),
            Element::Hex8 { nodes, .. } => hexes.push(*nodes),
            Element::Beam { .. } => return Err("MSH export: beam elements cannot be written (solid elements only)".into()),
        }
    }
    if n == 0 {
        return Err("MSH export: the model has no nodes".into());
    }
    for (k, (name, nodes)) in groups.iter().enumerate() {
        if name.is_empty() || name.contains(['"', '\n', '\r']) || *name == "body" {
            return Err(format!(
                "MSH export: group name '{name}' must be non-empty, on one line, without quotes and not \"body\""
            ));
        }
        if groups[..k].iter().any(|(other, _)| other == name) {
            return Err(format!("MSH export: group name '{name}' appears twice"));
        }
        if let Some(&bad) = nodes.iter().find(|&&i| i >= n) {
            return Err(format!("MSH export: group '{name}' names node {bad}, the model has {n}"));
        }
    }
    let xyz = |i: usize| model.nodes[i].map(|v| v * scale);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for i in 0..n {
        let p = xyz(i);
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let ng = groups.len();
    let mut s = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n");
    let _ = writeln!(s, "{}", ng + 1);
    for (k, (name, _)) in groups.iter().enumerate() {
        let _ = writeln!(s, "0 {} \"{name}\"", k + 1);
    }
    let _ = writeln!(s, "3 {} \"body\"\n$EndPhysicalNames\n$Entities\n{ng} 0 0 1", ng + 1);
    for (k, (_, nodes)) in groups.iter().enumerate() {
        let p = nodes.first().map_or([0.0; 3], |&i| xyz(i));
        let _ = writeln!(s, "{} {:e} {:e} {:e} 1 {}", k + 1, p[0], p[1], p[2], k + 1);
    }
    let _ = writeln!(s, "1 {:e} {:e} {:e} {:e} {:e} {:e} 1 {} 0\n$EndEntities", lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], ng + 1);
    let _ = writeln!(s, "$Nodes\n1 {n} 1 {n}\n3 1 0 {n}");
    for i in 1..=n {
        let _ = writeln!(s, "{i}");
    }
    for i in 0..n {
        let p = xyz(i);
        let _ = writeln!(s, "{:e} {:e} {:e}", p[0], p[1], p[2]);
    }
    let blocks = ng + usize::from(!tets.is_empty()) + usize::from(!hexes.is_empty());
    let total = groups.iter().map(|(_, g)| g.len()).sum::<usize>() + tets.len() + hexes.len();
    let _ = writeln!(s, "$EndNodes\n$Elements\n{blocks} {total} 1 {total}");
    let mut tag = 0usize;
    for (k, (_, nodes)) in groups.iter().enumerate() {
        let _ = writeln!(s, "0 {} 15 {}", k + 1, nodes.len());
        for &i in nodes.iter() {
            tag += 1;
            let _ = writeln!(s, "{tag} {}", i + 1);
        }
    }
    for (ty, list) in [(4, tets.iter().map(|t| t.to_vec()).collect::<Vec<_>>()), (5, hexes.iter().map(|h| h.to_vec()).collect())]
    {
        if list.is_empty() {
            continue;
        }
        let _ = writeln!(s, "3 1 {ty} {}", list.len());
        for e in list {
            tag += 1;
            let _ = write!(s, "{tag}");
            for i in e {
                let _ = write!(s, " {}", i + 1);
            }
            s.push('\n');
        }
    }
    s.push_str("$EndElements\n");
    Ok(s)
}

struct Reader<'a> {
    lines: Vec<&'a str>,
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Next non-empty line (trimmed) and its 1-based number.
    fn next(&mut self, what: &str) -> Result<(usize, &'a str), MshError> {
        while self.pos < self.lines.len() {
            let l = self.lines[self.pos].trim();
            self.pos += 1;
            if !l.is_empty() {
                return Ok((self.pos, l));
            }
        }
        Err(MshError { line: 0, message: format!("unexpected end of input, expected {what}") })
    }

    fn numbers<T: std::str::FromStr>(&mut self, what: &str) -> Result<(usize, Vec<T>), MshError> {
        let (ln, l) = self.next(what)?;
        let v = parse_all(l, ln, what)?;
        Ok((ln, v))
    }

    fn expect_end(&mut self, section: &str) -> Result<(), MshError> {
        let (ln, l) = self.next(&format!("$End{section}"))?;
        if l == format!("$End{section}") { Ok(()) } else { Err(err(ln, format!("expected $End{section}, found '{}'", clip(l)))) }
    }
}

fn clip(s: &str) -> String {
    s.chars().take(60).collect()
}

fn err(line: usize, message: String) -> MshError {
    MshError { line, message }
}

fn parse_all<T: std::str::FromStr>(l: &str, ln: usize, what: &str) -> Result<Vec<T>, MshError> {
    l.split_whitespace()
        .map(|t| t.parse::<T>().map_err(|_| err(ln, format!("cannot read '{}' as a number in {what}", clip(t)))))
        .collect()
}

fn need<T>(v: &[T], n: usize, ln: usize, what: &str) -> Result<(), MshError> {
    if v.len() < n { Err(err(ln, format!("{what}: expected at least {n} values, found {}", v.len()))) } else { Ok(()) }
}

fn as_count(v: f64, ln: usize, what: &str) -> Result<usize, MshError> {
    if v >= 0.0 && v.fract() == 0.0 && v < 1e15 {
        Ok(v as usize)
    } else {
        Err(err(ln, format!("{what} must be a non-negative integer")))
    }
}

/// Nodes per element for the Gmsh element types this reader knows.
fn nodes_per_element(t: usize) -> Option<usize> {
    Some(match t {
        1 => 2,
        2 => 3,
        3 => 4,
        4 => 4,
        5 => 8,
        6 => 6,
        7 => 5,
        8 => 3,
        9 => 6,
        10 => 9,
        11 => 10,
        12 => 27,
        13 => 18,
        14 => 14,
        15 => 1,
        16 => 8,
        17 => 20,
        18 => 15,
        19 => 13,
        _ => return None,
    })
}

/// Parses a Gmsh MSH 4.1 ASCII text (see the module documentation).
pub fn parse_msh41(text: &str) -> Result<GmshMesh, MshError> {
    let mut r = Reader { lines: text.lines().collect(), pos: 0 };
    let mut mesh = GmshMesh::default();
    let mut names: HashMap<(usize, i64), String> = HashMap::new();
    let mut entity_phys: HashMap<(usize, i64), Vec<i64>> = HashMap::new();
    let mut tag_index: HashMap<usize, usize> = HashMap::new();
    let mut groups: HashMap<(usize, i64), Vec<usize>> = HashMap::new();
    let mut seen_format = false;
    let mut seen_nodes = false;
    let mut seen_elements = false;
    let mut pending_elements: Vec<(usize, i64, Vec<usize>, usize)> = Vec::new(); // (dim, entity, node tags, line)
    while r.pos < r.lines.len() {
        let (ln, l) = match r.next("a section") {
            Ok(x) => x,
            Err(_) => break,
        };
        match l {
            "$MeshFormat" => {
                let (fl, f) = r.next("the format line")?;
                let t: Vec<&str> = f.split_whitespace().collect();
                need(&t, 3, fl, "$MeshFormat")?;
                if t[0] != "4.1" {
                    return Err(err(fl, format!("MSH version {} is not supported (only 4.1)", clip(t[0]))));
                }
                if t[1] != "0" {
                    return Err(err(fl, "binary MSH is not supported (save as ASCII)".into()));
                }
                r.expect_end("MeshFormat")?;
                seen_format = true;
            }
            "$PhysicalNames" => {
                let (cl, c) = r.numbers::<f64>("the number of physical names")?;
                need(&c, 1, cl, "$PhysicalNames")?;
                for _ in 0..as_count(c[0], cl, "number of physical names")? {
                    let (pl, p) = r.next("a physical name")?;
                    let mut it = p.splitn(3, char::is_whitespace);
                    let dim = it.next().and_then(|s| s.parse::<usize>().ok());
                    let tag = it.next().and_then(|s| s.parse::<i64>().ok());
                    let name = it.next().map(|s| s.trim().trim_matches('"').to_string());
                    match (dim, tag, name) {
                        (Some(d), Some(t), Some(n)) => {
                            names.insert((d, t), n);
                        }
                        _ => return Err(err(pl, format!("expected 'dim tag \"name\"', found '{}'", clip(p)))),
                    }
                }
                r.expect_end("PhysicalNames")?;
            }
            "$Entities" => {
                let (cl, c) = r.numbers::<f64>("entity counts")?;
                need(&c, 4, cl, "$Entities counts")?;
                for dim in 0..4 {
                    for _ in 0..as_count(c[dim], cl, "entity count")? {
                        let (el, e) = r.numbers::<f64>("an entity")?;
                        // point: tag x y z nphys ...; others: tag 6 bbox values nphys ...
                        let k = if dim == 0 { 4 } else { 7 };
                        need(&e, k + 1, el, "entity")?;
                        let np = as_count(e[k], el, "number of physical tags")?;
                        need(&e, k + 1 + np, el, "entity physical tags")?;
                        let tags = e[k + 1..k + 1 + np].iter().map(|&t| t as i64).collect();
                        entity_phys.insert((dim, e[0] as i64), tags);
                    }
                }
                r.expect_end("Entities")?;
            }
            "$Nodes" => {
                let (cl, c) = r.numbers::<f64>("node counts")?;
                need(&c, 4, cl, "$Nodes counts")?;
                let blocks = as_count(c[0], cl, "number of node blocks")?;
                let total = as_count(c[1], cl, "number of nodes")?;
                mesh.nodes.reserve(total.min(10_000_000));
                for _ in 0..blocks {
                    let (bl, b) = r.numbers::<f64>("a node block header")?;
                    need(&b, 4, bl, "node block header 'entityDim entityTag parametric numNodes'")?;
                    let parametric = b[2] != 0.0;
                    let nb = as_count(b[3], bl, "number of nodes in block")?;
                    let mut tags = Vec::with_capacity(nb.min(10_000_000));
                    for _ in 0..nb {
                        let (tl, t) = r.numbers::<f64>("a node tag")?;
                        need(&t, 1, tl, "node tag")?;
                        tags.push((as_count(t[0], tl, "node tag")?, tl));
                    }
                    for (tag, tl) in tags {
                        let (xl, x) = r.numbers::<f64>("node coordinates")?;
                        need(&x, 3, xl, "node coordinates")?;
                        if parametric && x.len() < 4 {
                            return Err(err(xl, "parametric node without parametric coordinates".into()));
                        }
                        if !x[..3].iter().all(|v| v.is_finite()) {
                            return Err(err(xl, "non-finite node coordinate".into()));
                        }
                        if tag_index.insert(tag, mesh.nodes.len()).is_some() {
                            return Err(err(tl, format!("duplicate node tag {tag}")));
                        }
                        mesh.nodes.push([x[0], x[1], x[2]]);
                        mesh.node_tags.push(tag);
                    }
                }
                if mesh.nodes.len() != total {
                    return Err(err(cl, format!("header announces {total} nodes, blocks hold {}", mesh.nodes.len())));
                }
                r.expect_end("Nodes")?;
                seen_nodes = true;
            }
            "$Elements" => {
                let (cl, c) = r.numbers::<f64>("element counts")?;
                need(&c, 4, cl, "$Elements counts")?;
                let blocks = as_count(c[0], cl, "number of element blocks")?;
                for _ in 0..blocks {
                    let (bl, b) = r.numbers::<f64>("an element block header")?;
                    need(&b, 4, bl, "element block header 'entityDim entityTag elementType numElements'")?;
                    let dim = as_count(b[0], bl, "entity dimension")?;
                    let ent = b[1] as i64;
                    let ty = as_count(b[2], bl, "element type")?;
                    let ne = as_count(b[3], bl, "number of elements in block")?;
                    let nn = nodes_per_element(ty).ok_or_else(|| err(bl, format!("unknown element type {ty}")))?;
                    if dim == 3 && ty != 4 && ty != 5 {
                        return Err(err(
                            bl,
                            format!("volume element type {ty} is not supported (only 4: tetrahedron, 5: hexahedron)"),
                        ));
                    }
                    for _ in 0..ne {
                        let (el, e) = r.numbers::<f64>("an element")?;
                        if e.len() != nn + 1 {
                            return Err(err(
                                el,
                                format!("element of type {ty} needs a tag and {nn} nodes, found {} values", e.len()),
                            ));
                        }
                        let mut tags = Vec::with_capacity(nn);
                        for &t in &e[1..] {
                            tags.push(as_count(t, el, "node tag")?);
                        }
                        pending_elements.push((dim, ent, tags, el));
                    }
                }
                r.expect_end("Elements")?;
                seen_elements = true;
            }
            s if s.starts_with('$') && !s.starts_with("$End") => {
                // skip unknown section
                let end = format!("$End{}", &s[1..]);
                loop {
                    let (_, x) = r.next(&end)?;
                    if x == end {
                        break;
                    }
                }
            }
            other => return Err(err(ln, format!("expected a section header like $Nodes, found '{}'", clip(other)))),
        }
    }
    if !seen_format {
        return Err(err(0, "no $MeshFormat section".into()));
    }
    if !seen_nodes || !seen_elements {
        return Err(err(0, "missing $Nodes or $Elements section".into()));
    }
    for (dim, ent, tags, el) in pending_elements {
        let mut idx = Vec::with_capacity(tags.len());
        for t in tags {
            idx.push(*tag_index.get(&t).ok_or_else(|| err(el, format!("element references unknown node tag {t}")))?);
        }
        if dim == 3 {
            match idx.len() {
                4 => mesh.tetrahedra.push([idx[0], idx[1], idx[2], idx[3]]),
                8 => mesh.hexahedra.push([idx[0], idx[1], idx[2], idx[3], idx[4], idx[5], idx[6], idx[7]]),
                _ => return Err(err(el, "unsupported volume element".into())),
            }
        }
        if let Some(phys) = entity_phys.get(&(dim, ent)) {
            for &p in phys {
                groups.entry((dim, p)).or_default().extend_from_slice(&idx);
            }
        }
    }
    let mut keys: Vec<_> = groups.keys().copied().collect();
    keys.sort();
    for key in keys {
        let mut nodes = groups.remove(&key).unwrap_or_default();
        nodes.sort_unstable();
        nodes.dedup();
        mesh.physical_groups.push(PhysicalGroup {
            dim: key.0,
            tag: key.1,
            name: names.get(&key).cloned().unwrap_or_default(),
            nodes,
        });
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUBE: &str = "$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
2
2 1 \"fixed\"
3 2 \"body\"
$EndPhysicalNames
$Entities
0 0 1 1
1 0 0 0 0 1 1 1 1 0
1 0 0 0 1 1 1 1 2 0
$EndEntities
$Nodes
1 8 1 8
3 1 0 8
1
2
3
4
5
6
7
8
0 0 0
1 0 0
1 1 0
0 1 0
0 0 1
1 0 1
1 1 1
0 1 1
$EndNodes
$Elements
2 2 1 2
2 1 3 1
1 1 2 3 4
3 1 5 1
2 1 2 3 4 5 6 7 8
$EndElements
";

    #[test]
    fn reads_embedded_hex_mesh() {
        let m = parse_msh41(CUBE).expect("parse");
        assert_eq!(m.nodes.len(), 8);
        assert_eq!(m.hexahedra, vec![[0, 1, 2, 3, 4, 5, 6, 7]]);
        assert_eq!(m.group_nodes("fixed"), Some(&[0usize, 1, 2, 3][..]));
        assert_eq!(m.group_nodes("body").map(|n| n.len()), Some(8));
        let fe = m.to_fe_model(crate::fe::Material::STEEL, 0.1);
        assert!((fe.total_mass().expect("mass") - 7850.0 * 1e-3).abs() < 1e-9);
    }

    #[test]
    fn written_meshes_read_back() {
        let m = parse_msh41(CUBE).expect("parse");
        let fe = m.to_fe_model(crate::fe::Material::STEEL, 1.0);
        let fixed = m.group_nodes("fixed").expect("group").to_vec();
        let text = write_msh41(&fe, &[("fixed", &fixed)], 1e3).expect("write");
        let back = parse_msh41(&text).expect("re-read");
        assert_eq!(back.hexahedra, m.hexahedra);
        assert_eq!(back.group_nodes("fixed"), Some(&fixed[..]));
        assert_eq!(back.group_nodes("body").map(|n| n.len()), Some(8));
        for (a, b) in back.nodes.iter().zip(&m.nodes) {
            for k in 0..3 {
                assert!((a[k] - 1e3 * b[k]).abs() < 1e-9);
            }
        }
        let mut beam = fe.clone();
        beam.elements.push(crate::fe::Element::Beam {
            nodes: [0, 1],
            section: crate::fe::beam::Section::SolidRect { b: 0.1, h: 0.1 },
            material: crate::fe::Material::STEEL,
            orientation: [0.0, 1.0, 0.0],
        });
        assert!(write_msh41(&beam, &[], 1.0).is_err());
        assert!(write_msh41(&fe, &[("x", &[99])], 1.0).is_err());
        assert!(write_msh41(&fe, &[("body", &[0])], 1.0).is_err());
        assert!(write_msh41(&fe, &[("a\nb", &[0])], 1.0).is_err());
        assert!(write_msh41(&fe, &[("a", &[0]), ("a", &[1])], 1.0).is_err());
        assert!(write_msh41(&crate::fe::FeModel::default(), &[], 1.0).is_err());
    }

    #[test]
    fn malformed_input_names_the_line() {
        let bad = CUBE.replace("1 1 0\n0 1 0", "1 1 0\n0 x 0");
        let e = parse_msh41(&bad).expect_err("bad coordinate");
        assert_eq!(e.line, 28, "{e}");
        assert!(e.to_string().contains("line 28"));
        let e = parse_msh41(&CUBE.replace("2 1 2 3 4 5 6 7 8", "2 1 2 3 4 5 6 7 9")).expect_err("unknown node");
        assert_eq!(e.line, 39, "{e}");
        let e = parse_msh41(&CUBE.replace("4.1 0 8", "2.2 0 8")).expect_err("version");
        assert_eq!(e.line, 2);
        let e = parse_msh41(&CUBE.replace("4.1 0 8", "4.1 1 8")).expect_err("binary");
        assert!(e.message.contains("binary"));
        let e = parse_msh41(&CUBE.replace("3 1 5 1", "3 1 11 1")).expect_err("tet10");
        assert_eq!(e.line, 38);
        assert!(parse_msh41("").is_err());
        assert!(parse_msh41(&CUBE[..CUBE.len() / 2]).is_err());
        assert!(parse_msh41("garbage\n").is_err());
    }
}

//! # Linear finite elements for flexible robot links (`docs/model.md` section 3)
//!
//! Small-strain, linear-elastic, isotropic finite elements, SI units throughout (m, kg, N, Pa, s):
//! - [`beam`]: 3-D two-node Timoshenko beam (12 DOF, shear-deformable, consistent mass with rotary
//!   inertia), Przemieniecki, *Theory of Matrix Structural Analysis* (1968), Eq. 5.116 / 11.41;
//! - [`solid`]: 4-node tetrahedron and 8-node hexahedron (with Wilson-Taylor incompatible modes),
//!   consistent mass, Cook, Malkus, Plesha & Witt, *Concepts and Applications of FEA* (4th ed. 2002);
//! - [`mesh`]: structured meshers for prismatic and tubular link shapes (hex and beam-line meshes);
//! - [`gmsh`]: a Gmsh MSH 4.1 ASCII reader (tetrahedra / hexahedra) for CAD-derived links;
//! - [`gp225_links`]: parametric, clearly labelled estimates of the GP225 link structures.
//!
//! Model data ([`FeModel`]) is immutable input; [`DofMap`] numbers the equations once (Dirichlet
//! conditions and rigid spiders resolved), and [`assemble`] builds the global symmetric sparse
//! stiffness `K` [N/m, N/rad, N m/rad] and mass `M` [kg, kg m, kg m^2] as faer CSC matrices (both
//! triangles stored).

pub mod beam;
pub mod gmsh;
pub mod gp225_links;
pub mod mesh;
pub mod solid;

use std::fmt;

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

pub use beam::{Section, SectionProperties};

/// Global sparse matrix type used by the FE, eigen and reduction code (CSC, both triangles stored).
pub type SparseMatrix = SparseColMat<usize, f64>;

/// Errors of model building and assembly.
#[derive(Debug, Clone, PartialEq)]
pub enum FeError {
    /// A material constant is not physical (E <= 0, nu outside (-1, 0.5), rho < 0).
    InvalidMaterial(String),
    /// A section dimension is not physical.
    InvalidSection(String),
    /// An element references a node index that does not exist.
    NodeOutOfRange { element: usize, node: usize },
    /// Zero length, zero or negative volume / Jacobian, or a degenerate orientation vector.
    DegenerateElement { element: usize, reason: String },
    /// A constraint or interface references a non-existent node or is otherwise inconsistent.
    InvalidConstraint(String),
    /// Mesher parameters out of range.
    InvalidMesh(String),
    /// The sparse matrix could not be created (out of memory / index overflow).
    Sparse(String),
}

impl fmt::Display for FeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FeError::InvalidMaterial(s) => write!(f, "invalid material: {s}"),
            FeError::InvalidSection(s) => write!(f, "invalid section: {s}"),
            FeError::NodeOutOfRange { element, node } => write!(f, "element {element} references missing node {node}"),
            FeError::DegenerateElement { element, reason } => write!(f, "element {element} is degenerate: {reason}"),
            FeError::InvalidConstraint(s) => write!(f, "invalid constraint: {s}"),
            FeError::InvalidMesh(s) => write!(f, "invalid mesh parameters: {s}"),
            FeError::Sparse(s) => write!(f, "sparse matrix error: {s}"),
        }
    }
}

impl std::error::Error for FeError {}

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Young's modulus E [Pa].
    pub youngs_modulus: f64,
    /// Poisson's ratio nu [-].
    pub poisson_ratio: f64,
    /// Density rho [kg/m^3].
    pub density: f64,
}

impl Material {
    /// Structural steel: E = 210 GPa, nu = 0.3, rho = 7850 kg/m^3 (EN 1993-1-1, 3.2.6).
    pub const STEEL: Material = Material { youngs_modulus: 210e9, poisson_ratio: 0.3, density: 7850.0 };
    /// Spheroidal-graphite cast iron EN-GJS-400 (typical): E = 169 GPa, nu = 0.275, rho = 7100 kg/m^3.
    pub const CAST_IRON: Material = Material { youngs_modulus: 169e9, poisson_ratio: 0.275, density: 7100.0 };
    /// Aluminium alloy 7075-T6 (typical): E = 71.7 GPa, nu = 0.33, rho = 2810 kg/m^3.
    pub const ALUMINIUM: Material = Material { youngs_modulus: 71.7e9, poisson_ratio: 0.33, density: 2810.0 };

    /// Shear modulus G = E / (2 (1 + nu)) [Pa].
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// Checks E > 0, -1 < nu < 0.5, rho >= 0 (all finite).
    pub fn validate(&self) -> Result<(), FeError> {
        let ok = self.youngs_modulus.is_finite()
            && self.youngs_modulus > 0.0
            && self.poisson_ratio > -1.0
            && self.poisson_ratio < 0.5
            && self.density.is_finite()
            && self.density >= 0.0;
        if ok { Ok(()) } else { Err(FeError::InvalidMaterial(format!("{self:?}"))) }
    }
}

/// One finite element: connectivity (indices into [`FeModel::nodes`]) and properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Element {
    /// Two-node Timoshenko beam; `orientation` is any vector in the local x-y plane (not parallel to
    /// the axis): local z = x cross orientation, local y = z cross x.
    Beam { nodes: [usize; 2], section: Section, material: Material, orientation: [f64; 3] },
    /// Linear (constant strain) tetrahedron.
    Tet4 { nodes: [usize; 4], material: Material },
    /// Trilinear hexahedron with incompatible modes (node order as Gmsh: bottom face 0-3
    /// counter-clockwise seen from the top, top face 4-7 above them).
    Hex8 { nodes: [usize; 8], material: Material },
}

impl Element {
    /// Node indices of the element.
    pub fn nodes(&self) -> &[usize] {
        match self {
            Element::Beam { nodes, .. } => nodes,
            Element::Tet4 { nodes, .. } => nodes,
            Element::Hex8 { nodes, .. } => nodes,
        }
    }

    /// Number of DOFs per node the element uses (6 for beams, 3 for solids).
    pub fn dofs_per_node(&self) -> usize {
        match self {
            Element::Beam { .. } => 6,
            _ => 3,
        }
    }
}

/// A finite-element model: node coordinates [m], elements and optional lumped point masses.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FeModel {
    /// Node coordinates [m].
    pub nodes: Vec<[f64; 3]>,
    /// Elements.
    pub elements: Vec<Element>,
}

impl FeModel {
    /// Element stiffness and consistent mass in global coordinates, DOF order node-major with
    /// `dofs_per_node` components (u_x, u_y, u_z[, theta_x, theta_y, theta_z]).
    pub fn element_matrices(&self, e: usize) -> Result<(Vec<f64>, Vec<f64>, usize), FeError> {
        let el = self.elements.get(e).ok_or(FeError::NodeOutOfRange { element: e, node: usize::MAX })?;
        let mut x = Vec::with_capacity(8);
        for &n in el.nodes() {
            let p = self.nodes.get(n).ok_or(FeError::NodeOutOfRange { element: e, node: n })?;
            x.push(Vector3::new(p[0], p[1], p[2]));
        }
        match el {
            Element::Beam { section, material, orientation, .. } => {
                let (k, m) = beam::timoshenko_beam_matrices(&x[0], &x[1], section, material, &Vector3::from(*orientation))
                    .map_err(|reason| FeError::DegenerateElement { element: e, reason })?;
                Ok((k.as_slice().to_vec(), m.as_slice().to_vec(), 12))
            }
            Element::Tet4 { material, .. } => {
                let (k, m) = solid::tet4_matrices(&[x[0], x[1], x[2], x[3]], material)
                    .map_err(|reason| FeError::DegenerateElement { element: e, reason })?;
                Ok((k.as_slice().to_vec(), m.as_slice().to_vec(), 12))
            }
            Element::Hex8 { material, .. } => {
                let xs = [x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]];
                let (k, m) =
                    solid::hex8_matrices(&xs, material).map_err(|reason| FeError::DegenerateElement { element: e, reason })?;
                Ok((k.as_slice().to_vec(), m.as_slice().to_vec(), 24))
            }
        }
    }

    /// Total mass [kg] from element volumes (beam: rho A L, solids: rho V), independent of the mass
    /// matrices (an oracle for the rigid-body mass checks).
    pub fn total_mass(&self) -> Result<f64, FeError> {
        let mut mass = 0.0;
        for (e, el) in self.elements.iter().enumerate() {
            let p = |i: usize| -> Result<Vector3<f64>, FeError> {
                self.nodes.get(i).map(|p| Vector3::from(*p)).ok_or(FeError::NodeOutOfRange { element: e, node: i })
            };
            mass += match el {
                Element::Beam { nodes, section, material, .. } => {
                    let l = (p(nodes[1])? - p(nodes[0])?).norm();
                    let sp = section.properties(material.poisson_ratio).map_err(FeError::InvalidSection)?;
                    material.density * sp.area * l
                }
                Element::Tet4 { nodes, material } => {
                    let a = p(nodes[0])?;
                    let v = (p(nodes[1])? - a).cross(&(p(nodes[2])? - a)).dot(&(p(nodes[3])? - a)).abs() / 6.0;
                    material.density * v
                }
                Element::Hex8 { nodes, material } => {
                    let xs = [
                        p(nodes[0])?,
                        p(nodes[1])?,
                        p(nodes[2])?,
                        p(nodes[3])?,
                        p(nodes[4])?,
                        p(nodes[5])?,
                        p(nodes[6])?,
                        p(nodes[7])?,
                    ];
                    material.density * solid::hex8_volume(&xs)
                }
            };
        }
        Ok(mass)
    }

    /// Indices of the nodes within `tol` [m] of the plane through `point` with normal `normal`.
    pub fn nodes_on_plane(&self, point: [f64; 3], normal: [f64; 3], tol: f64) -> Vec<usize> {
        let n = Vector3::from(normal);
        let nn = n.norm();
        if nn == 0.0 {
            return Vec::new();
        }
        let n = n / nn;
        let p0 = Vector3::from(point);
        (0..self.nodes.len()).filter(|&i| ((Vector3::from(self.nodes[i]) - p0).dot(&n)).abs() <= tol).collect()
    }

    /// Indices of the nodes within `radius` [m] of `point`.
    pub fn nodes_near(&self, point: [f64; 3], radius: f64) -> Vec<usize> {
        let p0 = Vector3::from(point);
        (0..self.nodes.len()).filter(|&i| (Vector3::from(self.nodes[i]) - p0).norm() <= radius).collect()
    }
}

/// An interface node (6 DOF: u_x, u_y, u_z [m], theta_x, theta_y, theta_z [rad]) at a joint axis,
/// tied to the surrounding FE nodes by a rigid spider: for every tied node j at x_j,
/// `u_j = u_p + theta_p x (x_j - p)` and, for nodes with rotations, `theta_j = theta_p`
/// (rigid-body kinematics, Cook et al. 2002, section 9.5 "multipoint constraints", eliminated by
/// transformation, i.e. master-slave elimination).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interface {
    /// Name (e.g. "J2").
    pub name: String,
    /// Interface node position p [m] (on the joint axis).
    pub position: [f64; 3],
    /// FE nodes tied to it (must not be tied to another interface).
    pub nodes: Vec<usize>,
}

/// Where a model DOF goes in the equation numbering: a linear combination of equations.
#[derive(Debug, Clone, PartialEq)]
pub enum DofTarget {
    /// Not used by any element (e.g. rotations of solid-only nodes).
    Inactive,
    /// Prescribed zero (Dirichlet).
    Fixed,
    /// Free equation number.
    Free(usize),
    /// Tied by a rigid spider: `u = sum c_k q_k` over (equation, coefficient) pairs.
    Tied(Vec<(usize, f64)>),
}

/// Equation numbering of a model: interface (boundary) equations first, 6 per interface in
/// [`Interface`] order, then the interior equations.
#[derive(Debug, Clone)]
pub struct DofMap {
    /// Per node, per component (0..6) target.
    pub targets: Vec<[DofTarget; 6]>,
    /// Number of equations.
    pub n_equations: usize,
    /// Number of boundary (interface) equations, `6 * interfaces.len()`; they are 0..n_boundary.
    pub n_boundary: usize,
}

impl DofMap {
    /// Numbers the equations: interface DOFs first, then each active, unconstrained node DOF in
    /// node order. `fixed` lists (node, component) pairs held at zero.
    pub fn new(model: &FeModel, interfaces: &[Interface], fixed: &[(usize, usize)]) -> Result<Self, FeError> {
        let nn = model.nodes.len();
        let mut active = vec![[false; 6]; nn];
        for (e, el) in model.elements.iter().enumerate() {
            for &n in el.nodes() {
                let a = active.get_mut(n).ok_or(FeError::NodeOutOfRange { element: e, node: n })?;
                for c in 0..el.dofs_per_node() {
                    a[c] = true;
                }
            }
        }
        let mut targets: Vec<[DofTarget; 6]> = vec![std::array::from_fn(|_| DofTarget::Inactive); nn];
        for (n, a) in active.iter().enumerate() {
            for c in 0..6 {
                if a[c] {
                    targets[n][c] = DofTarget::Free(usize::MAX);
                }
            }
        }
        for &(n, c) in fixed {
            if n >= nn || c >= 6 {
                return Err(FeError::InvalidConstraint(format!("fixed DOF (node {n}, component {c}) does not exist")));
            }
            if active[n][c] {
                targets[n][c] = DofTarget::Fixed;
            }
        }
        let n_boundary = 6 * interfaces.len();
        for (k, itf) in interfaces.iter().enumerate() {
            if itf.nodes.is_empty() {
                return Err(FeError::InvalidConstraint(format!("interface '{}' ties no node", itf.name)));
            }
            let p = Vector3::from(itf.position);
            if !p.iter().all(|v| v.is_finite()) {
                return Err(FeError::InvalidConstraint(format!("interface '{}' position is not finite", itf.name)));
            }
            let b = 6 * k;
            for &n in &itf.nodes {
                if n >= nn {
                    return Err(FeError::InvalidConstraint(format!("interface '{}' ties missing node {n}", itf.name)));
                }
                if targets[n].iter().any(|t| matches!(t, DofTarget::Tied(_))) {
                    return Err(FeError::InvalidConstraint(format!("node {n} is tied to more than one interface")));
                }
                let r = Vector3::from(model.nodes[n]) - p;
                // u_j = u_p + theta_p x r
                let rows: [Vec<(usize, f64)>; 6] = [
                    vec![(b, 1.0), (b + 4, r.z), (b + 5, -r.y)],
                    vec![(b + 1, 1.0), (b + 5, r.x), (b + 3, -r.z)],
                    vec![(b + 2, 1.0), (b + 3, r.y), (b + 4, -r.x)],
                    vec![(b + 3, 1.0)],
                    vec![(b + 4, 1.0)],
                    vec![(b + 5, 1.0)],
                ];
                for (c, row) in rows.into_iter().enumerate() {
                    if active[n][c] && !matches!(targets[n][c], DofTarget::Fixed) {
                        targets[n][c] = DofTarget::Tied(row.into_iter().filter(|&(_, v)| v != 0.0).collect());
                    }
                }
            }
        }
        let mut next = n_boundary;
        for t in targets.iter_mut().flat_map(|a| a.iter_mut()) {
            if let DofTarget::Free(i) = t {
                *i = next;
                next += 1;
            }
        }
        Ok(DofMap { targets, n_equations: next, n_boundary })
    }

    /// Equation contributions of model DOF (node, component).
    fn contributions(&self, node: usize, comp: usize, out: &mut Vec<(usize, f64)>) {
        out.clear();
        match &self.targets[node][comp] {
            DofTarget::Free(i) => out.push((*i, 1.0)),
            DofTarget::Tied(v) => out.extend_from_slice(v),
            DofTarget::Inactive | DofTarget::Fixed => {}
        }
    }

    /// Expands an equation-space vector q to per-node 6-component displacements (fixed and
    /// inactive components are zero).
    pub fn expand(&self, q: &[f64]) -> Vec<Vector6<f64>> {
        self.targets
            .iter()
            .map(|t| {
                Vector6::from_fn(|c, _| match &t[c] {
                    DofTarget::Free(i) => q.get(*i).copied().unwrap_or(0.0),
                    DofTarget::Tied(v) => v.iter().map(|&(i, a)| a * q.get(i).copied().unwrap_or(0.0)).sum(),
                    _ => 0.0,
                })
            })
            .collect()
    }
}

/// Global stiffness `K` and consistent mass `M` in the equation numbering of `map` (both triangles
/// stored, symmetric): `K = sum_e A_e' K_e A_e` with `A_e` the element's gather/constraint matrix,
/// which realises Dirichlet conditions and rigid spiders by transformation (Cook et al. 2002,
/// Eq. 9.5-3: `K* = T' K T`).
pub fn assemble(model: &FeModel, map: &DofMap) -> Result<(SparseMatrix, SparseMatrix), FeError> {
    let n = map.n_equations;
    let ne = model.elements.len();
    // per element: the (equation, coefficient) contributions of each local DOF, and its sorted
    // equation set
    let mut buf = Vec::new();
    let mut el_ptr = Vec::with_capacity(ne + 1);
    let mut el_eq: Vec<usize> = Vec::new();
    el_ptr.push(0);
    for el in &model.elements {
        let start = el_eq.len();
        for &node in el.nodes() {
            if node >= map.targets.len() {
                return Err(FeError::Sparse(format!("node {node} outside the DOF map")));
            }
            for c in 0..el.dofs_per_node() {
                map.contributions(node, c, &mut buf);
                el_eq.extend(buf.iter().map(|&(i, _)| i));
            }
        }
        el_eq[start..].sort_unstable();
        let mut w = start;
        for r in start..el_eq.len() {
            if r == start || el_eq[r] != el_eq[w - 1] {
                el_eq[w] = el_eq[r];
                w += 1;
            }
        }
        el_eq.truncate(w);
        el_ptr.push(el_eq.len());
    }
    // equation -> elements (transpose of the element-equation incidence)
    let mut eq_ptr = vec![0usize; n + 1];
    for &i in &el_eq {
        if i >= n {
            return Err(FeError::Sparse(format!("equation {i} outside the {n} equations")));
        }
        eq_ptr[i + 1] += 1;
    }
    for i in 0..n {
        eq_ptr[i + 1] += eq_ptr[i];
    }
    let mut fill = eq_ptr.clone();
    let mut eq_el = vec![0usize; el_eq.len()];
    for e in 0..ne {
        for &i in &el_eq[el_ptr[e]..el_ptr[e + 1]] {
            eq_el[fill[i]] = e;
            fill[i] += 1;
        }
    }
    // pattern: column c couples to every equation of every element that holds c (both triangles)
    let mut marker = vec![usize::MAX; n];
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx: Vec<usize> = Vec::new();
    col_ptr.push(0);
    for c in 0..n {
        let start = row_idx.len();
        for &e in &eq_el[eq_ptr[c]..eq_ptr[c + 1]] {
            for &r in &el_eq[el_ptr[e]..el_ptr[e + 1]] {
                if marker[r] != c {
                    marker[r] = c;
                    row_idx.push(r);
                }
            }
        }
        row_idx[start..].sort_unstable();
        col_ptr.push(row_idx.len());
    }
    drop((eq_el, marker));
    // values: K += A_e' K_e A_e entry by entry
    let nnz = row_idx.len();
    let mut kv = vec![0.0; nnz];
    let mut mv = vec![0.0; nnz];
    let mut contrib: Vec<(usize, f64)> = Vec::new();
    let mut contrib_ptr: Vec<usize> = Vec::new();
    // solid element matrices depend on the node positions relative to the first node only:
    // congruent, equally oriented elements (structured meshes) share them
    let mut cache: std::collections::HashMap<Vec<i64>, ElementMatrices> = std::collections::HashMap::new();
    let mut key = Vec::new();
    let quantum = shape_quantum(model);
    let mut own;
    for e in 0..ne {
        let (ke, me, nd) = if solid_shape_key(model, e, quantum, &mut key) {
            if !cache.contains_key(&key) {
                cache.insert(key.clone(), model.element_matrices(e)?);
            }
            match cache.get(&key) {
                Some(v) => (&v.0, &v.1, v.2),
                None => return Err(FeError::Sparse("element matrix cache".into())),
            }
        } else {
            own = model.element_matrices(e)?;
            (&own.0, &own.1, own.2)
        };
        let el = &model.elements[e];
        contrib.clear();
        contrib_ptr.clear();
        contrib_ptr.push(0);
        for &node in el.nodes() {
            for c in 0..el.dofs_per_node() {
                map.contributions(node, c, &mut buf);
                contrib.extend_from_slice(&buf);
                contrib_ptr.push(contrib.len());
            }
        }
        for b in 0..nd {
            for &(rb, cb) in &contrib[contrib_ptr[b]..contrib_ptr[b + 1]] {
                let base = col_ptr[rb];
                let col = &row_idx[base..col_ptr[rb + 1]];
                for a in 0..nd {
                    let (k, m) = (ke[a + nd * b], me[a + nd * b]);
                    if k == 0.0 && m == 0.0 {
                        continue;
                    }
                    for &(ra, ca) in &contrib[contrib_ptr[a]..contrib_ptr[a + 1]] {
                        let p = base + col.partition_point(|&x| x < ra);
                        kv[p] += ca * cb * k;
                        mv[p] += ca * cb * m;
                    }
                }
            }
        }
    }
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    Ok((SparseColMat::new(symbolic.clone(), kv), SparseColMat::new(symbolic, mv)))
}

/// Element stiffness, mass (column-major) and their dimension.
type ElementMatrices = (Vec<f64>, Vec<f64>, usize);

/// Geometric resolution of the element-matrix cache [m]: 1e-14 of the mesh size, so elements
/// share matrices only when their relative node positions agree to round-off.
fn shape_quantum(model: &FeModel) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &model.nodes {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let size = (0..3).map(|i| hi[i] - lo[i]).fold(0.0f64, f64::max);
    1e-14 * size
}

/// Cache key of a solid element (type, material, node positions relative to its first node in
/// units of `quantum`); false for beams or when the key would not be exact enough.
fn solid_shape_key(model: &FeModel, e: usize, quantum: f64, key: &mut Vec<i64>) -> bool {
    key.clear();
    let (tag, nodes, material) = match &model.elements[e] {
        Element::Tet4 { nodes, material } => (1, &nodes[..], material),
        Element::Hex8 { nodes, material } => (2, &nodes[..], material),
        Element::Beam { .. } => return false,
    };
    if !(quantum.is_finite() && quantum > 0.0) || nodes.iter().any(|&n| n >= model.nodes.len()) {
        return false;
    }
    key.extend([
        tag,
        material.youngs_modulus.to_bits() as i64,
        material.poisson_ratio.to_bits() as i64,
        material.density.to_bits() as i64,
    ]);
    let x0 = model.nodes[nodes[0]];
    for &n in &nodes[1..] {
        for i in 0..3 {
            let q = ((model.nodes[n][i] - x0[i]) / quantum).round();
            if q.is_nan() || q.abs() >= 9e15 {
                return false;
            }
            key.push(q as i64);
        }
    }
    true
}

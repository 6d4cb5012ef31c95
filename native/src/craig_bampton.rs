//! # Craig-Bampton reduction of a flexible link to a superelement (`docs/model.md` section 3)
//!
//! Craig & Bampton, *AIAA J.* 6 (1968) 1313-1319; notation of Craig & Kurdila, *Fundamentals of
//! Structural Dynamics* (2nd ed., 2006), section 18.3. The link's FE model is partitioned into
//! boundary DOFs b (6 per interface node at a joint axis, tied to the surrounding FE nodes by a
//! rigid spider, see [`crate::fe::Interface`]) and interior DOFs i:
//! - constraint modes `Psi = -K_ii^-1 K_ib` (one sparse `L D L'` factorization of `K_ii` in a
//!   nested dissection order of the interior nodes, see [`interior_ordering`]; one multi-RHS solve);
//! - fixed-interface normal modes `K_ii Phi = M_ii Phi Lambda`, `Phi' M_ii Phi = I`, those with a
//!   natural frequency up to the user limit (shift-invert Lanczos reusing the same factorization);
//! - basis `T = [[I, 0], [Psi, Phi]]` (Craig & Kurdila Eq. 18.31), reduced `M_r = T' M T`,
//!   `K_r = T' K T` (Eq. 18.33): `K_r = diag(K_bb + K_bi Psi, Lambda)` up to round-off, and
//!   `M_r = [[M_bb_hat, M_bm], [M_mb, I]]`.
//!
//! The constraint modes and the Lanczos iteration for the normal modes run side by side on the
//! rayon pool (both only read the factor). Benchmark: the ~100,000-DOF box tube with 20 modes
//! (`cargo run --release -p robomach --example profile_craig_bampton`, figures in
//! `native/benches/craig_bampton.rs`).
//!
//! Reduced coordinates `q = [u_b; eta]`: the 6 DOFs (u_x, u_y, u_z [m], theta_x, theta_y, theta_z
//! [rad]) of each interface in interface order, then the modal amplitudes eta (M-normalised, so
//! [sqrt(kg) m]). Everything is expressed in the link's mesh frame.

use std::fmt;

use faer::sparse::SparseColMat;
use faer::{Mat, Par};
use nalgebra::{DMatrix, Matrix3, Matrix6};
use serde::{Deserialize, Serialize};

use crate::fe::{DofMap, DofTarget, FeError, FeModel, Interface, SparseMatrix, assemble};
use crate::nested_dissection::geometric_nested_dissection;
use crate::sparse_eigen::{EigenError, EigenOptions, ModeSelection, ShiftedPencil, solve_with_pencil, symmetric_times_dense};

/// Errors of the reduction and of superelement loading.
#[derive(Debug, Clone, PartialEq)]
pub enum CbError {
    /// Model building / assembly.
    Fe(FeError),
    /// Factorization or eigen-solution.
    Eigen(EigenError),
    /// Inconsistent input or superelement data.
    Invalid(String),
}

impl fmt::Display for CbError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CbError::Fe(e) => write!(f, "{e}"),
            CbError::Eigen(e) => write!(f, "{e}"),
            CbError::Invalid(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for CbError {}

impl From<FeError> for CbError {
    fn from(e: FeError) -> Self {
        CbError::Fe(e)
    }
}

impl From<EigenError> for CbError {
    fn from(e: EigenError) -> Self {
        CbError::Eigen(e)
    }
}

/// A flexible link ready for reduction: FE mesh and its interface nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkModel {
    /// Name (e.g. "link2").
    pub name: String,
    /// The FE model (mesh frame, m).
    pub mesh: FeModel,
    /// Interface nodes at the joint axes (at least one).
    pub interfaces: Vec<Interface>,
}

/// An interface of a link read from a mesh: the physical group whose nodes the rigid spider ties,
/// and where the interface node sits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshInterface {
    /// Name of the physical group in the mesh (also the interface's name).
    pub group: String,
    /// Interface node position [m] in the mesh frame after scaling; `None`: the centroid of the
    /// group's nodes (right for a bore or flange face centred on the joint axis).
    pub position: Option<[f64; 3]>,
}

impl LinkModel {
    /// A link from a Gmsh mesh ([`crate::fe::gmsh::parse_msh41`]): its volume elements with one
    /// material, coordinates scaled by `scale` (1e-3 for a mesh in mm) into metres, and one
    /// interface per entry of `interfaces`, tied to the nodes of the named physical group.
    pub fn from_gmsh(
        name: &str,
        mesh: &crate::fe::gmsh::GmshMesh,
        material: crate::fe::Material,
        scale: f64,
        interfaces: &[MeshInterface],
    ) -> Result<Self, CbError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(CbError::Invalid(format!("link '{name}': the mesh scale must be a positive number, got {scale}")));
        }
        if mesh.tetrahedra.is_empty() && mesh.hexahedra.is_empty() {
            return Err(CbError::Invalid(format!("link '{name}': the mesh has no tetrahedra or hexahedra")));
        }
        let fe = mesh.to_fe_model(material, scale);
        let mut out = Vec::with_capacity(interfaces.len());
        for spec in interfaces {
            let nodes = mesh.group_nodes(&spec.group).ok_or_else(|| {
                let names: Vec<&str> = mesh.physical_groups.iter().map(|g| g.name.as_str()).filter(|n| !n.is_empty()).collect();
                CbError::Invalid(format!(
                    "link '{name}': no physical group '{}' in the mesh (groups: {})",
                    spec.group,
                    if names.is_empty() { "none".to_string() } else { names.join(", ") }
                ))
            })?;
            if nodes.is_empty() {
                return Err(CbError::Invalid(format!("link '{name}': physical group '{}' has no nodes", spec.group)));
            }
            let position = match spec.position {
                Some(p) => p,
                None => {
                    let mut c = [0.0; 3];
                    for &i in nodes {
                        for (ck, pk) in c.iter_mut().zip(fe.nodes[i]) {
                            *ck += pk;
                        }
                    }
                    c.map(|v| v / nodes.len() as f64)
                }
            };
            out.push(Interface { name: spec.group.clone(), position, nodes: nodes.to_vec() });
        }
        Ok(LinkModel { name: name.into(), mesh: fe, interfaces: out })
    }

    /// A hexahedral box-tube (or solid box) link along x from 0 to `spec.length` with two interfaces,
    /// "A" at the origin and "B" at (length, 0, 0), each tied to its end face by a rigid spider.
    pub fn box_tube(name: &str, spec: &crate::fe::mesh::BoxBeamSpec, material: crate::fe::Material) -> Result<Self, CbError> {
        let mesh = crate::fe::mesh::box_beam_hex_mesh(spec, material)?;
        let tol = 1e-9 * spec.length;
        let a = mesh.nodes_on_plane([0.0; 3], [1.0, 0.0, 0.0], tol);
        let b = mesh.nodes_on_plane([spec.length, 0.0, 0.0], [1.0, 0.0, 0.0], tol);
        Ok(LinkModel {
            name: name.into(),
            interfaces: vec![
                Interface { name: "A".into(), position: [0.0; 3], nodes: a },
                Interface { name: "B".into(), position: [spec.length, 0.0, 0.0], nodes: b },
            ],
            mesh,
        })
    }

    /// The benchmark link: a steel box tube 1.15 m x 0.30 m x 0.25 m, wall 20 mm, hex mesh of about
    /// 100,000 DOF (277 x 120-node slices; 2 elements through the wall, 8 across each side).
    pub fn benchmark_box_tube_100k() -> Result<Self, CbError> {
        let spec = crate::fe::mesh::BoxBeamSpec {
            length: 1.15,
            width: 0.30,
            height: 0.25,
            wall: Some(0.02),
            n_length: 277,
            n_wall: 2,
            n_width: 8,
            n_height: 8,
        };
        Self::box_tube("box_tube_100k", &spec, crate::fe::Material::STEEL)
    }
}

/// Options of the reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CraigBamptonOptions {
    /// At most this many fixed-interface modes (0: static (Guyan) condensation only).
    pub max_modes: usize,
    /// Keep fixed-interface modes with natural frequency up to this [Hz] (`f64::INFINITY`: the
    /// `max_modes` lowest).
    pub f_max_hz: f64,
    /// Residual tolerance of the eigenpairs.
    pub tolerance: f64,
    /// Parallelism of the sparse factorization / solves.
    pub par: Par,
}

impl Default for CraigBamptonOptions {
    fn default() -> Self {
        CraigBamptonOptions { max_modes: 20, f_max_hz: f64::INFINITY, tolerance: 1e-8, par: Par::Seq }
    }
}

/// A reduced link (Craig-Bampton superelement). Matrices are in reduced coordinates (see the
/// module doc), SI units; save / load with [`Superelement::to_json`] / [`Superelement::from_json`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Superelement {
    /// Link name.
    pub name: String,
    /// Interface names, in reduced-coordinate order.
    pub interface_names: Vec<String>,
    /// Interface node positions [m] (mesh frame).
    pub interface_positions: Vec<[f64; 3]>,
    /// Link mass [kg] (from the element volumes and densities).
    pub mass: f64,
    /// Natural frequencies of the kept fixed-interface modes [Hz], ascending.
    pub modal_frequencies_hz: Vec<f64>,
    /// Reduced mass matrix M_r = T' M T [kg, kg m, kg m^2, sqrt(kg)...].
    pub mass_matrix: DMatrix<f64>,
    /// Reduced stiffness matrix K_r = T' K T [N/m, N, N m/rad, ...].
    pub stiffness_matrix: DMatrix<f64>,
    /// DOF count of the full FE model (after the spiders), for information.
    pub full_dof: usize,
}

/// Splits a symmetric matrix with the first `nb` equations boundary into (A_ii sparse, A_ib dense,
/// A_bb dense).
pub fn partition(a: &SparseMatrix, nb: usize) -> Result<(SparseMatrix, Mat<f64>, Mat<f64>), CbError> {
    let n = a.nrows();
    if nb > n || a.ncols() != n {
        return Err(CbError::Invalid(format!("{nb} boundary DOFs in a {}x{} model", a.nrows(), a.ncols())));
    }
    let ni = n - nb;
    let mut ib = Mat::zeros(ni, nb);
    let mut bb = Mat::zeros(nb, nb);
    let s = a.symbolic();
    let mut col_ptr = Vec::with_capacity(ni + 1);
    let mut row_idx = Vec::new();
    let mut val = Vec::new();
    col_ptr.push(0);
    for j in 0..n {
        for p in s.col_range(j) {
            let i = s.row_idx()[p];
            let v = a.val()[p];
            match (i >= nb, j >= nb) {
                (true, true) => {
                    row_idx.push(i - nb);
                    val.push(v);
                }
                (true, false) => ib[(i - nb, j)] += v,
                (false, false) => bb[(i, j)] += v,
                (false, true) => {}
            }
        }
        if j >= nb {
            col_ptr.push(row_idx.len());
        }
    }
    // the columns keep the (valid, duplicate-free) row order of `a`
    let sym = faer::sparse::SymbolicSparseColMat::new_unsorted_checked(ni, ni, col_ptr, None, row_idx);
    Ok((SparseColMat::new(sym, val), ib, bb))
}

fn to_nalgebra(a: &Mat<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)])
}

fn skew(r: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0)
}

/// Leaf size of the nested dissection ordering of `K_ii`: sets of up to this many equations are
/// not split further (smaller leaves add tiny supernodes; 64 gave the least factorization time on
/// the benchmark tube, with 24 % less fill than AMD).
const ND_LEAF: usize = 64;

/// Position [m] of the node of each interior equation (equation `nb + i` at index i); interior
/// equations are free node DOFs, never tied to an interface.
fn interior_positions(mesh: &FeModel, map: &DofMap) -> Vec<[f64; 3]> {
    let nb = map.n_boundary;
    let mut pos = vec![[0.0; 3]; map.n_equations - nb];
    for (node, targets) in map.targets.iter().enumerate() {
        for t in targets {
            if let DofTarget::Free(i) = t {
                if let (Some(p), Some(x)) = (i.checked_sub(nb).and_then(|j| pos.get_mut(j)), mesh.nodes.get(node)) {
                    *p = *x;
                }
            }
        }
    }
    pos
}

/// Fill-reducing ordering (`order[new] = old`) of the interior equations for the factorization
/// of `K_ii - sigma M_ii` ([`ShiftedPencil::with_ordering`]): geometric nested dissection of the
/// interior node positions ([`geometric_nested_dissection`]; on the 100,000-DOF benchmark tube
/// 24 % less fill than AMD and 40 % less factorization time). `k_ii`: the interior block from
/// [`partition`] (its pattern is that of `M_ii` too).
pub fn interior_ordering(mesh: &FeModel, map: &DofMap, k_ii: &SparseMatrix) -> Vec<usize> {
    geometric_nested_dissection(k_ii, &interior_positions(mesh, map), ND_LEAF)
}

/// Craig-Bampton reduction of `link` (see the module documentation). The interior stiffness
/// `K_ii` must be positive definite (the link is fully held when its interfaces are fixed).
pub fn craig_bampton(link: &LinkModel, opts: &CraigBamptonOptions) -> Result<Superelement, CbError> {
    if link.interfaces.is_empty() {
        return Err(CbError::Invalid(format!("link '{}' has no interface", link.name)));
    }
    let map = DofMap::new(&link.mesh, &link.interfaces, &[])?;
    let (k, m) = assemble(&link.mesh, &map)?;
    let nb = map.n_boundary;
    let n = map.n_equations;
    if n == nb {
        return Err(CbError::Invalid("the model has no interior DOF".into()));
    }
    // the ordering needs only K_ii's pattern: it runs next to the partition of M
    let (kp, mp) =
        rayon::join(|| partition(&k, nb).map(|kp| (interior_ordering(&link.mesh, &map, &kp.0), kp)), || partition(&m, nb));
    let ((order, (k_ii, k_ib, k_bb)), (m_ii, m_ib, m_bb)) = (kp?, mp?);
    drop((k, m));
    let pencil = ShiftedPencil::with_ordering(&k_ii, &m_ii, Some(&order))?;
    let fac = pencil.factor(0.0, opts.par)?;
    if fac.negative_pivots > 0 {
        return Err(CbError::Invalid("K_ii is not positive definite (link not held by its interfaces)".into()));
    }
    // constraint modes Psi = -K_ii^-1 K_ib with their products K_ii Psi, M_ii Psi, next to the
    // fixed-interface normal modes (same factorization, shift 0): the two are independent and
    // share the rayon pool
    let constraint_modes = || {
        let mut psi = -&k_ib;
        fac.solve_in_place(psi.as_mut());
        let (k_ii_psi, m_ii_psi) = rayon::join(
            || symmetric_times_dense(k_ii.as_ref(), psi.as_ref()),
            || symmetric_times_dense(m_ii.as_ref(), psi.as_ref()),
        );
        (psi, k_ii_psi, m_ii_psi)
    };
    let normal_modes = || -> Result<(Mat<f64>, Vec<f64>), CbError> {
        if opts.max_modes == 0 {
            return Ok((Mat::zeros(n - nb, 0), Vec::new()));
        }
        let eo = EigenOptions {
            selection: ModeSelection::FrequencyRange { f_min_hz: 0.0, f_max_hz: opts.f_max_hz, max_modes: opts.max_modes },
            shift: 0.0,
            tolerance: opts.tolerance,
            par: opts.par,
            ..EigenOptions::default()
        };
        let eo =
            if opts.f_max_hz.is_finite() { eo } else { EigenOptions { selection: ModeSelection::Lowest(opts.max_modes), ..eo } };
        let pairs = solve_with_pencil(&pencil, &k_ii, &m_ii, &eo, Some(&fac))?;
        Ok((pairs.vectors, pairs.eigenvalues))
    };
    let ((psi, k_ii_psi, m_ii_psi), modes) = rayon::join(constraint_modes, normal_modes);
    let (phi, lambda) = modes?;
    let nm = lambda.len();
    // reduced matrices, T' A T block by block
    let (k_ii_phi, m_ii_phi) =
        rayon::join(|| symmetric_times_dense(k_ii.as_ref(), phi.as_ref()), || symmetric_times_dense(m_ii.as_ref(), phi.as_ref()));
    let (k_ii_psi, m_ii_psi, k_ii_phi, m_ii_phi) = (k_ii_psi.as_ref(), m_ii_psi.as_ref(), k_ii_phi.as_ref(), m_ii_phi.as_ref());
    let kbb: Mat<f64> = &k_bb + k_ib.transpose() * &psi + psi.transpose() * &k_ib + psi.transpose() * k_ii_psi;
    let mbb: Mat<f64> = &m_bb + m_ib.transpose() * &psi + psi.transpose() * &m_ib + psi.transpose() * m_ii_psi;
    let kbm: Mat<f64> = k_ib.transpose() * &phi + psi.transpose() * k_ii_phi;
    let mbm: Mat<f64> = m_ib.transpose() * &phi + psi.transpose() * m_ii_phi;
    let kmm: Mat<f64> = phi.transpose() * k_ii_phi;
    let mmm: Mat<f64> = phi.transpose() * m_ii_phi;
    let nr = nb + nm;
    let mut kr = DMatrix::zeros(nr, nr);
    let mut mr = DMatrix::zeros(nr, nr);
    kr.view_mut((0, 0), (nb, nb)).copy_from(&to_nalgebra(&kbb));
    mr.view_mut((0, 0), (nb, nb)).copy_from(&to_nalgebra(&mbb));
    kr.view_mut((0, nb), (nb, nm)).copy_from(&to_nalgebra(&kbm));
    mr.view_mut((0, nb), (nb, nm)).copy_from(&to_nalgebra(&mbm));
    kr.view_mut((nb, nb), (nm, nm)).copy_from(&to_nalgebra(&kmm));
    mr.view_mut((nb, nb), (nm, nm)).copy_from(&to_nalgebra(&mmm));
    let kbm_t = kr.view((0, nb), (nb, nm)).transpose();
    kr.view_mut((nb, 0), (nm, nb)).copy_from(&kbm_t);
    let mbm_t = mr.view((0, nb), (nb, nm)).transpose();
    mr.view_mut((nb, 0), (nm, nb)).copy_from(&mbm_t);
    let kr = (&kr + kr.transpose()) * 0.5;
    let mr = (&mr + mr.transpose()) * 0.5;
    Ok(Superelement {
        name: link.name.clone(),
        interface_names: link.interfaces.iter().map(|i| i.name.clone()).collect(),
        interface_positions: link.interfaces.iter().map(|i| i.position).collect(),
        mass: link.mesh.total_mass()?,
        modal_frequencies_hz: lambda.iter().map(|l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect(),
        mass_matrix: mr,
        stiffness_matrix: kr,
        full_dof: n,
    })
}

impl Superelement {
    /// Number of boundary DOFs (6 per interface).
    pub fn n_boundary(&self) -> usize {
        6 * self.interface_positions.len()
    }

    /// Number of kept fixed-interface modes.
    pub fn n_modes(&self) -> usize {
        self.modal_frequencies_hz.len()
    }

    /// Reduced DOF count.
    pub fn n_dof(&self) -> usize {
        self.n_boundary() + self.n_modes()
    }

    /// Rigid-body modes in reduced coordinates (n_dof x 6; columns: translations x, y, z [m],
    /// rotations about x, y, z [rad] through `reference` [m]): interface j gets
    /// `u = t + theta x (p_j - ref)`, `theta`; modal amplitudes are zero because the constraint modes
    /// reproduce rigid motion exactly (`K (rigid) = 0` gives `Psi u_b^rigid = u_i^rigid`).
    pub fn rigid_body_modes(&self, reference: [f64; 3]) -> DMatrix<f64> {
        let mut r = DMatrix::zeros(self.n_dof(), 6);
        for (j, p) in self.interface_positions.iter().enumerate() {
            let d = [p[0] - reference[0], p[1] - reference[1], p[2] - reference[2]];
            let s = -skew(d);
            for a in 0..3 {
                r[(6 * j + a, a)] = 1.0;
                r[(6 * j + 3 + a, 3 + a)] = 1.0;
                for b in 0..3 {
                    r[(6 * j + a, 3 + b)] = s[(a, b)];
                }
            }
        }
        r
    }

    /// Rigid-body mass matrix `R' M_r R` about `reference` (6 x 6: m I_3 coupling to the first
    /// moments and the inertia tensor) [kg, kg m, kg m^2].
    pub fn rigid_body_mass(&self, reference: [f64; 3]) -> Matrix6<f64> {
        let r = self.rigid_body_modes(reference);
        let m = r.transpose() * &self.mass_matrix * r;
        Matrix6::from_fn(|i, j| m[(i, j)])
    }

    /// Modal damping of the link (`docs/model.md` Eq. 8, `C = M Phi diag(2 zeta_k w_k) Phi' M`)
    /// in reduced coordinates [N s/m, ...]. In reduced coordinates the fixed-interface modes are
    /// `Phi_r = [0; I]` (M_r-orthonormal, `Phi_r' M_r Phi_r = I`), so
    /// `C_r = M_r Phi_r D Phi_r' M_r = [[M_bm D M_mb, M_bm D], [D M_mb, D]]`, `D = diag(2 zeta_k w_k)`.
    /// This equals `T' C T` of Eq. 8 applied to the full FE model with the kept modes (since
    /// `T' M (T Phi_r) = M_r Phi_r`), and gives each fixed-interface mode exactly the damping ratio
    /// zeta_k. `zeta`: one ratio per mode, or a single value for all.
    ///
    /// Caveat: the fixed-interface modes are not M-orthogonal to the link's rigid-body motion
    /// (`M_bm != 0`), so this matrix also damps a rigid motion of the whole link. In an assembled
    /// robot that overdamps the arm modes; `multibody_assembly` therefore damps only the modal
    /// coordinates (`diag(0, D)`), the damping of a link clamped at its interfaces.
    pub fn damping_matrix(&self, zeta: &[f64]) -> Result<DMatrix<f64>, CbError> {
        let (nb, nm) = (self.n_boundary(), self.n_modes());
        if !(zeta.len() == nm || zeta.len() == 1) || zeta.iter().any(|z| !z.is_finite() || *z < 0.0) {
            return Err(CbError::Invalid(format!("need 1 or {nm} non-negative damping ratios, got {}", zeta.len())));
        }
        let d: Vec<f64> = (0..nm)
            .map(|k| 2.0 * zeta[if zeta.len() == 1 { 0 } else { k }] * 2.0 * std::f64::consts::PI * self.modal_frequencies_hz[k])
            .collect();
        let mphi = self.mass_matrix.columns(nb, nm);
        let mut c = DMatrix::zeros(nb + nm, nb + nm);
        for a in 0..nb + nm {
            for b in 0..nb + nm {
                c[(a, b)] = (0..nm).map(|k| mphi[(a, k)] * d[k] * mphi[(b, k)]).sum();
            }
        }
        Ok(c)
    }

    /// Serializes to JSON.
    pub fn to_json(&self) -> Result<String, CbError> {
        serde_json::to_string(self).map_err(|e| CbError::Invalid(format!("superelement to JSON: {e}")))
    }

    /// Loads from JSON and validates the dimensions, finiteness and symmetry.
    pub fn from_json(text: &str) -> Result<Self, CbError> {
        let s: Superelement = serde_json::from_str(text).map_err(|e| CbError::Invalid(format!("superelement JSON: {e}")))?;
        s.validate()?;
        Ok(s)
    }

    /// Checks matrix sizes (n_dof square), finite symmetric entries, one name per interface.
    pub fn validate(&self) -> Result<(), CbError> {
        let n = self.n_dof();
        if self.interface_names.len() != self.interface_positions.len() {
            return Err(CbError::Invalid("interface names and positions differ in number".into()));
        }
        for (name, a) in [("mass", &self.mass_matrix), ("stiffness", &self.stiffness_matrix)] {
            if a.nrows() != n || a.ncols() != n {
                return Err(CbError::Invalid(format!("{name} matrix is {}x{}, expected {n}x{n}", a.nrows(), a.ncols())));
            }
            let scale = a.amax();
            for i in 0..n {
                for j in 0..n {
                    if !a[(i, j)].is_finite() || (a[(i, j)] - a[(j, i)]).abs() > 1e-9 * scale {
                        return Err(CbError::Invalid(format!("{name} matrix is not finite and symmetric at ({i}, {j})")));
                    }
                }
            }
        }
        if !(self.mass.is_finite() && self.mass >= 0.0) {
            return Err(CbError::Invalid("mass must be finite and non-negative".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::Material;
    use crate::fe::mesh::{BoxBeamSpec, box_beam_hex_mesh};
    use crate::sparse_eigen::dense_generalized_eigen;

    fn tube_link() -> LinkModel {
        let l = 0.6;
        let spec = BoxBeamSpec {
            length: l,
            width: 0.12,
            height: 0.10,
            wall: Some(0.02),
            n_length: 10,
            n_wall: 1,
            n_width: 2,
            n_height: 2,
        };
        let mesh = box_beam_hex_mesh(&spec, Material::STEEL).expect("mesh");
        let a = mesh.nodes_on_plane([0.0; 3], [1.0, 0.0, 0.0], 1e-9);
        let b = mesh.nodes_on_plane([l, 0.0, 0.0], [1.0, 0.0, 0.0], 1e-9);
        LinkModel {
            name: "tube".into(),
            interfaces: vec![
                Interface { name: "A".into(), position: [0.0, 0.0, 0.0], nodes: a },
                Interface { name: "B".into(), position: [l, 0.01, -0.02], nodes: b },
            ],
            mesh,
        }
    }

    fn cb(link: &LinkModel, modes: usize) -> Superelement {
        craig_bampton(link, &CraigBamptonOptions { max_modes: modes, ..Default::default() }).expect("cb")
    }

    /// Full model with interface A clamped: (K, M) without A's six equations.
    fn clamped_full(link: &LinkModel) -> (SparseMatrix, SparseMatrix) {
        let map = DofMap::new(&link.mesh, &link.interfaces, &[]).expect("map");
        let (k, m) = assemble(&link.mesh, &map).expect("assemble");
        (partition(&k, 6).expect("k").0, partition(&m, 6).expect("m").0)
    }

    fn drop_a(a: &DMatrix<f64>) -> DMatrix<f64> {
        a.view((6, 6), (a.nrows() - 6, a.ncols() - 6)).into_owned()
    }

    #[test]
    fn static_condensation_is_exact() {
        let link = tube_link();
        let se = cb(&link, 0);
        let f = [100.0, -50.0, 200.0, 10.0, -20.0, 5.0];
        let kr = drop_a(&se.stiffness_matrix);
        let ur = kr.clone().cholesky().expect("spd").solve(&nalgebra::DVector::from_row_slice(&f));
        let (k, m) = clamped_full(&link);
        let fac = ShiftedPencil::new(&k, &m).expect("pencil").factor(0.0, Par::Seq).expect("factor");
        let mut rhs = Mat::zeros(k.nrows(), 1);
        for i in 0..6 {
            rhs[(i, 0)] = f[i];
        }
        fac.solve_in_place(rhs.as_mut());
        for i in 0..6 {
            assert!((ur[i] - rhs[(i, 0)]).abs() <= 1e-9 * ur.amax(), "{i}: {} vs {}", ur[i], rhs[(i, 0)]);
        }
    }

    #[test]
    fn reduced_frequencies_bound_the_full_model_and_converge() {
        let link = tube_link();
        let (k, m) = clamped_full(&link);
        let opts = crate::sparse_eigen::EigenOptions { selection: ModeSelection::Lowest(5), ..Default::default() };
        let full = crate::sparse_eigen::solve_generalized(&k, &m, &opts).expect("full").frequencies_hz();
        let mut prev = vec![f64::INFINITY; 5];
        for nm in [0, 2, 4, 8, 16] {
            let se = cb(&link, nm);
            let (vals, _) = dense_generalized_eigen(&drop_a(&se.stiffness_matrix), &drop_a(&se.mass_matrix)).expect("dense");
            let f: Vec<f64> = vals.iter().take(5).map(|l| l.sqrt() / (2.0 * std::f64::consts::PI)).collect();
            for i in 0..5 {
                assert!(f[i] >= full[i] * (1.0 - 1e-9), "nm {nm}, mode {i}: {} below full {}", f[i], full[i]);
                assert!(f[i] <= prev[i] * (1.0 + 1e-9), "nm {nm}, mode {i}: not monotone");
            }
            prev = f;
        }
        // with 16 modes the first five are close to the full model
        for i in 0..5 {
            assert!(prev[i] / full[i] - 1.0 < 1e-2, "mode {i}: {} vs {}", prev[i], full[i]);
        }
    }

    #[test]
    fn rigid_body_mass_orthonormal_modes_damping_and_json() {
        let link = tube_link();
        let se = cb(&link, 6);
        let mass = link.mesh.total_mass().expect("mass");
        assert!((mass - 7850.0 * 0.6 * (0.12 * 0.10 - 0.08 * 0.06)).abs() < 1e-9 * mass);
        let rb = se.rigid_body_mass([0.1, 0.2, 0.3]);
        for i in 0..3 {
            for j in 0..3 {
                let expect = if i == j { mass } else { 0.0 };
                assert!((rb[(i, j)] - expect).abs() <= 1e-9 * mass, "({i},{j}) {}", rb[(i, j)]);
            }
        }
        // the rigid-body modes are stress free in reduced coordinates
        let r = se.rigid_body_modes([0.0; 3]);
        assert!((&se.stiffness_matrix * &r).amax() <= 1e-7 * se.stiffness_matrix.amax());
        let (nb, nm) = (se.n_boundary(), se.n_modes());
        assert_eq!(nm, 6);
        for a in 0..nm {
            for b in 0..nm {
                let mab = se.mass_matrix[(nb + a, nb + b)];
                assert!((mab - if a == b { 1.0 } else { 0.0 }).abs() < 1e-9, "Phi' M Phi ({a},{b}) = {mab}");
                let w2 = (2.0 * std::f64::consts::PI * se.modal_frequencies_hz[a]).powi(2);
                let kab = se.stiffness_matrix[(nb + a, nb + b)];
                assert!((kab - if a == b { w2 } else { 0.0 }).abs() < 1e-9 * w2, "Phi' K Phi ({a},{b})");
            }
        }
        let c = se.damping_matrix(&[0.02]).expect("damping");
        for a in 0..nm {
            let d = 2.0 * 0.02 * 2.0 * std::f64::consts::PI * se.modal_frequencies_hz[a];
            assert!((c[(nb + a, nb + a)] - d).abs() < 1e-9 * d);
        }
        assert!(se.damping_matrix(&[0.01, 0.02]).is_err());
        let back = Superelement::from_json(&se.to_json().expect("json")).expect("load");
        assert_eq!(back.n_dof(), se.n_dof());
        assert!((&back.mass_matrix - &se.mass_matrix).amax() <= 1e-12 * se.mass_matrix.amax());
        assert!(Superelement::from_json("{\"name\": 1}").is_err());
    }

    #[test]
    fn gp225_estimates_reduce_and_keep_their_masses() {
        let est = crate::fe::gp225_links::gp225_link_estimates();
        assert_eq!(est.len(), 6);
        for e in &est {
            let link = e.beam_link(8).expect("beam link");
            let se = cb(&link, 4);
            assert!((se.mass / e.mass - 1.0).abs() < 1e-9, "{}: {} vs {}", e.name, se.mass, e.mass);
            let rb = se.rigid_body_mass([0.0; 3]);
            assert!((rb[(0, 0)] / e.mass - 1.0).abs() < 1e-9);
            assert!(e.note.contains("ESTIMATE"));
        }
        let hex = est[1].hex_link(6, 1, 2).expect("hex link");
        assert!((hex.mesh.total_mass().expect("mass") / est[1].mass - 1.0).abs() < 1e-9);
    }
}

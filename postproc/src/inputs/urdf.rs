//! URDF import: read the kinematic chain of a 6R arm from a URDF file into a [`Robot`].
//!
//! # What is read
//! * The kinematic path from the base link to the tip link. Base: [`UrdfOptions::base_link`],
//!   default the root link (the one link that is never a joint's child; several roots are an
//!   error). Tip: [`UrdfOptions::tip_link`], default `tool0` if the file has such a link, else the
//!   unique leaf link at the end of the longest chain below the base (counted in joints).
//! * The path must hold exactly six `revolute` or `continuous` joints; `fixed` joints are folded:
//!   a fixed joint before a moving joint is pre-multiplied into that joint's origin, the fixed
//!   joints after the last moving joint compose [`Robot::flange`]. `prismatic`, `planar` and
//!   `floating` joints (and `mimic` joints) on the path are errors naming the joint; joints off the
//!   path are only checked for their structure (name, type, parent, child).
//! * `<origin xyz rpy>` as the URDF spec defines it: `T = Trans(xyz) * Rz(yaw) Ry(pitch) Rx(roll)`
//!   (fixed-axis roll-pitch-yaw); a missing `<origin>` or attribute is zero.
//! * `<axis xyz>`, normalised; a missing `<axis>` is `1 0 0` (URDF default), a zero axis is an
//!   error.
//! * `<limit lower upper velocity>` -> [`Joint::limits`] and [`Joint::max_speed`]. Revolute joints
//!   need all three (URDF's default of 0 for lower/upper would lock the joint, so a missing one is
//!   reported rather than assumed). Continuous joints ignore `lower`/`upper` (as the URDF spec
//!   does) and get the limits `[-CONTINUOUS_LIMIT, +CONTINUOUS_LIMIT]` = +-2 pi, i.e. two full
//!   turns, because [`Robot::validate`] needs finite limits; they still need `<limit velocity>`
//!   since robomach needs every joint's speed. `effort` is not read.
//! * URDF joint values are the controller values: sign +1, offset 0.
//!
//! # Stiffness and damping
//! URDF has no joint stiffness, so [`UrdfOptions::stiffness`] is required (a missing one is an
//! error: robomach never invents a compliance). Damping: [`UrdfOptions::damping`] if given
//! (it overrides the file), else each joint's `<dynamics damping=".."/>` [N m s/rad], else 0.
//!
//! # Errors
//! Every [`UrdfError`] names the file and, when the problem is in the file, the line:column
//! (1-based, columns in characters) of the offending element, or of the attribute value for a bad
//! value, plus the element and what was expected. No input makes this module panic.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use robomach::robot::{Joint, NJ, Robot};
use roxmltree::{Document, Node};
use std::collections::HashMap;
use std::fmt;
use std::path::Path;

/// Limits [rad] given to `continuous` joints: `[-CONTINUOUS_LIMIT, CONTINUOUS_LIMIT]` (two turns).
pub const CONTINUOUS_LIMIT: f64 = 2.0 * std::f64::consts::PI;

/// Options of the URDF import.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UrdfOptions {
    /// First link of the chain; default: the root link of the file.
    pub base_link: Option<String>,
    /// Last link of the chain (its frame becomes [`Robot::flange`]); default: `tool0` if present,
    /// else the unique leaf at the end of the longest chain below the base.
    pub tip_link: Option<String>,
    /// Joint stiffness [N m/rad], base to wrist. Required: URDF has none.
    pub stiffness: Option<[f64; NJ]>,
    /// Joint damping [N m s/rad]; overrides `<dynamics damping>`; default: the file, else 0.
    pub damping: Option<[f64; NJ]>,
}

impl UrdfOptions {
    /// Default base and tip with the given joint stiffness [N m/rad].
    pub fn with_stiffness(stiffness: [f64; NJ]) -> Self {
        UrdfOptions { stiffness: Some(stiffness), ..Default::default() }
    }
}

/// What went wrong reading a URDF file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrdfErrorKind {
    /// The file could not be read.
    Io,
    /// Not well-formed XML.
    Xml,
    /// A required element is missing (or the root is not `<robot>`).
    MissingElement,
    /// A required attribute is missing.
    MissingAttribute,
    /// An attribute value is not what was expected (not a number, wrong count, zero axis, ...).
    InvalidValue,
    /// A referenced link (joint parent/child, base or tip option) does not exist.
    LinkNotFound,
    /// A duplicated link or joint name, or a link that is the child of two joints.
    Duplicate,
    /// The joints form a cycle.
    Cycle,
    /// The tree shape does not give one chain (several roots, tip not below base, ambiguous tip).
    Topology,
    /// The path does not hold exactly six revolute/continuous joints.
    JointCount,
    /// A prismatic, planar, floating or mimic joint on the path.
    UnsupportedJoint,
    /// The resulting model is incomplete or invalid (missing stiffness, [`Robot::validate`]).
    Model,
}

/// An error reading a URDF file: file, position (if in the file) and message.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfError {
    /// Kind of problem.
    pub kind: UrdfErrorKind,
    /// The file name given by the caller.
    pub file: String,
    /// 1-based `(line, column)` in the file, `None` when the problem is not at a place in it.
    pub pos: Option<(u32, u32)>,
    /// Human-readable description: element and what was expected.
    pub message: String,
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.pos {
            Some((line, col)) => write!(f, "{}:{}:{}: {}", self.file, line, col, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for UrdfError {}

/// Read a URDF file (see the module documentation for the rules).
pub fn read_urdf_file(path: &Path, opts: &UrdfOptions) -> Result<Robot, UrdfError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError {
        kind: UrdfErrorKind::Io,
        file: file.clone(),
        pos: None,
        message: format!("cannot read the URDF file: {e}"),
    })?;
    robot_from_urdf(&text, &file, opts)
}

/// Build a [`Robot`] from URDF text; `file` names the source in error messages.
pub fn robot_from_urdf(text: &str, file: &str, opts: &UrdfOptions) -> Result<Robot, UrdfError> {
    let doc = Document::parse(text).map_err(|e| {
        let pos = e.pos();
        let msg = e.to_string();
        let msg = msg.strip_suffix(&format!(" at {pos}")).unwrap_or(&msg).to_string();
        UrdfError {
            kind: UrdfErrorKind::Xml,
            file: file.to_string(),
            pos: Some((pos.row, pos.col)),
            message: format!("malformed XML: {msg}"),
        }
    })?;
    Parser { doc: &doc, file }.robot(opts)
}

/// A `<link>` of the file.
struct LinkRec<'a, 'i> {
    node: Node<'a, 'i>,
    name: &'a str,
}

/// A `<joint>` of the file with its structure resolved.
struct JointRec<'a, 'i> {
    node: Node<'a, 'i>,
    name: &'a str,
    kind: &'a str,
    /// Index of the parent link.
    parent: usize,
}

/// How a joint on the path moves.
#[derive(Clone, Copy, PartialEq)]
enum Motion {
    Revolute,
    Continuous,
    Fixed,
}

struct Parser<'a, 'i> {
    doc: &'a Document<'i>,
    file: &'a str,
}

/// `<tag name="..">` or `<tag>`, followed by ` of <parent name="..">` for nameless children.
fn describe(node: Node) -> String {
    let tag = node.tag_name().name();
    match node.attribute("name") {
        Some(n) => format!("<{tag} name=\"{n}\">"),
        None => match node.parent_element().filter(|p| !p.is_root()) {
            Some(p) if p.attribute("name").is_some() => format!("<{tag}> of {}", describe(p)),
            _ => format!("<{tag}>"),
        },
    }
}

/// Rotation of a URDF `rpy`: `Rz(yaw) Ry(pitch) Rx(roll)` (fixed axes x, y, z in this order).
fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// The transform of a URDF origin `xyz rpy`.
fn origin_isometry(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let rot = Rotation3::from_matrix_unchecked(rpy_matrix(rpy[0], rpy[1], rpy[2]));
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), UnitQuaternion::from_rotation_matrix(&rot))
}

/// Names joined by ", ", at most `max` of them.
fn list(names: &[&str], max: usize) -> String {
    let mut s = names.iter().take(max).copied().collect::<Vec<_>>().join(", ");
    if names.len() > max {
        s.push_str(&format!(", ... ({} in all)", names.len()));
    }
    s
}

impl<'a, 'i> Parser<'a, 'i> {
    /// Line and column of byte offset `byte` (clamped to a character boundary).
    fn pos(&self, byte: usize) -> (u32, u32) {
        let text = self.doc.input_text();
        let mut p = byte.min(text.len());
        while p > 0 && !text.is_char_boundary(p) {
            p -= 1;
        }
        let tp = self.doc.text_pos_at(p);
        (tp.row, tp.col)
    }

    fn err(&self, kind: UrdfErrorKind, pos: Option<(u32, u32)>, message: String) -> UrdfError {
        UrdfError { kind, file: self.file.to_string(), pos, message }
    }

    fn err_at(&self, kind: UrdfErrorKind, node: Node, message: String) -> UrdfError {
        self.err(kind, Some(self.pos(node.range().start)), message)
    }

    /// A required attribute.
    fn req_attr(&self, node: Node<'a, 'i>, attr: &str, expected: &str) -> Result<&'a str, UrdfError> {
        node.attribute(attr).ok_or_else(|| {
            self.err_at(
                UrdfErrorKind::MissingAttribute,
                node,
                format!("{}: missing attribute `{attr}` ({expected})", describe(node)),
            )
        })
    }

    /// The first child element named `tag`.
    fn child(node: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
        node.children().find(|c| c.is_element() && c.tag_name().name() == tag)
    }

    /// An optional attribute holding exactly `N` finite numbers separated by white space.
    fn numbers<const N: usize>(&self, node: Node<'a, 'i>, attr: &str) -> Result<Option<[f64; N]>, UrdfError> {
        let Some(a) = node.attribute_node(attr) else { return Ok(None) };
        let value = a.value();
        let here = self.pos(a.range_value().start);
        let what = if N == 1 { "a finite number".to_string() } else { format!("{N} finite numbers separated by spaces") };
        let bad = |detail: String| {
            self.err(
                UrdfErrorKind::InvalidValue,
                Some(here),
                format!("{}: attribute {attr}=\"{value}\": expected {what}, {detail}", describe(node)),
            )
        };
        let mut out = [0.0; N];
        let mut count = 0usize;
        for tok in value.split_whitespace() {
            if count < N {
                match tok.parse::<f64>() {
                    Ok(v) if v.is_finite() => out[count] = v,
                    Ok(_) => return Err(bad(format!("\"{tok}\" is not finite"))),
                    Err(_) => return Err(bad(format!("\"{tok}\" is not a number"))),
                }
            }
            count += 1;
        }
        if count != N {
            return Err(bad(format!("found {count} value{}", if count == 1 { "" } else { "s" })));
        }
        Ok(Some(out))
    }

    /// An optional attribute holding one finite number.
    fn number(&self, node: Node<'a, 'i>, attr: &str) -> Result<Option<f64>, UrdfError> {
        Ok(self.numbers::<1>(node, attr)?.map(|v| v[0]))
    }

    /// A required attribute holding one finite number.
    fn req_number(&self, node: Node<'a, 'i>, attr: &str, expected: &str) -> Result<f64, UrdfError> {
        self.req_attr(node, attr, expected)?;
        self.number(node, attr)?.ok_or_else(|| {
            self.err_at(UrdfErrorKind::MissingAttribute, node, format!("{}: missing attribute `{attr}`", describe(node)))
        })
    }

    /// The whole import.
    fn robot(&self, opts: &UrdfOptions) -> Result<Robot, UrdfError> {
        use UrdfErrorKind as K;
        let root = self.doc.root_element();
        if root.tag_name().name() != "robot" {
            return Err(self.err_at(
                K::MissingElement,
                root,
                format!("expected a <robot> root element (URDF), found <{}>", root.tag_name().name()),
            ));
        }

        // ---- links and joints (direct children of <robot>) ----
        let mut links: Vec<LinkRec> = Vec::new();
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for node in root.children().filter(|n| n.is_element() && n.tag_name().name() == "link") {
            let name = self.req_attr(node, "name", "every link needs a unique name")?;
            if let Some(&first) = link_index.get(name) {
                let (l, c) = self.pos(links.get(first).map_or(0, |r| r.node.range().start));
                return Err(self.err_at(
                    K::Duplicate,
                    node,
                    format!("<link name=\"{name}\">: duplicate link name (first defined at {l}:{c})"),
                ));
            }
            link_index.insert(name, links.len());
            links.push(LinkRec { node, name });
        }
        let mut joints: Vec<JointRec> = Vec::new();
        let mut joint_index: HashMap<&str, usize> = HashMap::new();
        let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
        let mut has_children = vec![false; links.len()];
        for node in root.children().filter(|n| n.is_element() && n.tag_name().name() == "joint") {
            let name = self.req_attr(node, "name", "every joint needs a unique name")?;
            if let Some(&first) = joint_index.get(name) {
                let (l, c) = self.pos(joints.get(first).map_or(0, |r| r.node.range().start));
                return Err(self.err_at(
                    K::Duplicate,
                    node,
                    format!("<joint name=\"{name}\">: duplicate joint name (first defined at {l}:{c})"),
                ));
            }
            let kind = self.req_attr(node, "type", "one of revolute, continuous, prismatic, fixed, floating, planar")?;
            let mut ends = [0usize; 2];
            for (slot, tag) in ends.iter_mut().zip(["parent", "child"]) {
                let Some(el) = Self::child(node, tag) else {
                    return Err(self.err_at(
                        K::MissingElement,
                        node,
                        format!("<joint name=\"{name}\">: missing <{tag} link=\"..\"/> element"),
                    ));
                };
                let link = self.req_attr(el, "link", "the name of a <link>")?;
                *slot = *link_index.get(link).ok_or_else(|| {
                    self.err_at(
                        K::LinkNotFound,
                        el,
                        format!("<{tag} link=\"{link}\"> of <joint name=\"{name}\">: no <link name=\"{link}\"> in the file"),
                    )
                })?;
            }
            let [parent, child] = ends;
            if let Some(Some(prev)) = parent_joint.get(child) {
                let (l, c) = self.pos(joints.get(*prev).map_or(0, |r| r.node.range().start));
                let prev_name = joints.get(*prev).map_or("?", |r| r.name);
                let child_name = links.get(child).map_or("?", |r| r.name);
                return Err(self.err_at(
                    K::Duplicate,
                    node,
                    format!(
                        "<joint name=\"{name}\">: link \"{child_name}\" is already the child of joint \"{prev_name}\" ({l}:{c}); a URDF is a tree, each link has one parent"
                    ),
                ));
            }
            if let Some(p) = parent_joint.get_mut(child) {
                *p = Some(joints.len());
            }
            if let Some(h) = has_children.get_mut(parent) {
                *h = true;
            }
            joint_index.insert(name, joints.len());
            joints.push(JointRec { node, name, kind, parent });
        }
        // Parent link of each link (through its parent joint).
        let parent_link =
            |l: usize| -> Option<usize> { parent_joint.get(l).copied().flatten().and_then(|j| joints.get(j)).map(|j| j.parent) };
        let link_name = |l: usize| links.get(l).map_or("?", |r| r.name);

        // ---- cycles (each link has at most one parent, so walking up either ends or loops) ----
        let mut state = vec![0u8; links.len()]; // 0 unseen, 1 on the current walk, 2 done
        for start in 0..links.len() {
            let mut walk = Vec::new();
            let mut cur = Some(start);
            while let Some(l) = cur {
                match state.get(l).copied() {
                    Some(0) => {}
                    Some(1) => {
                        // The cycle is `walk` from `l` on, in child -> parent order.
                        let from = walk.iter().position(|&w| w == l).unwrap_or(0);
                        let mut cyc: Vec<usize> = walk.get(from..).map(|s| s.to_vec()).unwrap_or_default();
                        cyc.reverse(); // parent -> child order
                        let joint_of = |c: usize| parent_joint.get(c).copied().flatten().and_then(|j| joints.get(j));
                        // Start the listing at the parent link of the joint that comes first in the file.
                        let first_at = (0..cyc.len())
                            .min_by_key(|&k| {
                                joint_of(cyc.get(k).copied().unwrap_or(0)).map_or(usize::MAX, |j| j.node.range().start)
                            })
                            .unwrap_or(0);
                        let n = cyc.len().max(1);
                        cyc.rotate_left((first_at + n - 1) % n);
                        let mut names: Vec<&str> = cyc.iter().map(|&c| link_name(c)).collect();
                        names.extend(cyc.first().map(|&c| link_name(c)));
                        let cjoints: Vec<&JointRec> =
                            cyc.iter().cycle().skip(1).take(cyc.len()).filter_map(|&c| joint_of(c)).collect();
                        let first = cjoints.first();
                        let jn: Vec<&str> = cjoints.iter().map(|j| j.name).collect();
                        let msg = format!("the joints form a cycle: links {} (joints {})", names.join(" -> "), jn.join(", "));
                        return Err(match first {
                            Some(j) => self.err_at(K::Cycle, j.node, format!("<joint name=\"{}\">: {msg}", j.name)),
                            None => self.err(K::Cycle, None, msg),
                        });
                    }
                    _ => break,
                }
                if let Some(s) = state.get_mut(l) {
                    *s = 1;
                }
                walk.push(l);
                cur = parent_link(l);
            }
            for w in walk {
                if let Some(s) = state.get_mut(w) {
                    *s = 2;
                }
            }
        }

        // ---- base and tip ----
        let find_link = |name: &str, what: &str| -> Result<usize, UrdfError> {
            link_index.get(name).copied().ok_or_else(|| {
                let names: Vec<&str> = links.iter().map(|l| l.name).collect();
                self.err_at(
                    K::LinkNotFound,
                    root,
                    format!("<robot>: {what} link \"{name}\" not found; the links are: {}", list(&names, 30)),
                )
            })
        };
        let base = match &opts.base_link {
            Some(name) => find_link(name, "base")?,
            None => {
                let roots: Vec<usize> = (0..links.len()).filter(|&l| parent_joint.get(l).copied().flatten().is_none()).collect();
                match roots.as_slice() {
                    [r] => *r,
                    [] => return Err(self.err_at(K::MissingElement, root, "<robot>: no <link> element".to_string())),
                    _ => {
                        let names: Vec<&str> = roots.iter().map(|&r| link_name(r)).collect();
                        return Err(self.err_at(
                            K::Topology,
                            root,
                            format!(
                                "<robot>: several root links ({}); a URDF has one root, or set UrdfOptions::base_link",
                                list(&names, 10)
                            ),
                        ));
                    }
                }
            }
        };
        // Joints from `link` up to `base` (tip-to-base order), or Err(root reached instead).
        let path_up = |link: usize| -> Result<Vec<usize>, usize> {
            let mut path = Vec::new();
            let mut cur = link;
            for _ in 0..=links.len() {
                if cur == base {
                    return Ok(path);
                }
                match parent_joint.get(cur).copied().flatten() {
                    Some(j) => {
                        path.push(j);
                        cur = joints.get(j).map_or(base, |r| r.parent);
                    }
                    None => return Err(cur),
                }
            }
            Err(cur)
        };
        let tip = match &opts.tip_link {
            Some(name) => find_link(name, "tip")?,
            None => match link_index.get("tool0") {
                Some(&t) => t,
                None => {
                    let mut best: Vec<usize> = Vec::new();
                    let mut best_len = 0usize;
                    for l in (0..links.len()).filter(|&l| !has_children.get(l).copied().unwrap_or(false)) {
                        if let Ok(p) = path_up(l) {
                            if p.len() > best_len || best.is_empty() {
                                best_len = p.len();
                                best = vec![l];
                            } else if p.len() == best_len {
                                best.push(l);
                            }
                        }
                    }
                    match best.as_slice() {
                        [t] => *t,
                        [] => base,
                        _ => {
                            let names: Vec<&str> = best.iter().map(|&l| link_name(l)).collect();
                            return Err(self.err_at(
                                K::Topology,
                                root,
                                format!(
                                    "<robot>: cannot choose the tip link: leaves {} all end chains of {best_len} joints below \"{}\"; set UrdfOptions::tip_link",
                                    list(&names, 10),
                                    link_name(base)
                                ),
                            ));
                        }
                    }
                }
            },
        };
        let tip_node = links.get(tip).map_or(root, |l| l.node);
        let mut path = path_up(tip).map_err(|r| {
            self.err_at(
                K::Topology,
                tip_node,
                format!(
                    "<link name=\"{}\">: the tip link is not below the base link \"{}\" (its root is \"{}\")",
                    link_name(tip),
                    link_name(base),
                    link_name(r)
                ),
            )
        })?;
        path.reverse();
        let path: Vec<&JointRec> = path.iter().filter_map(|&j| joints.get(j)).collect();

        // ---- joint types on the path ----
        let mut motions = Vec::with_capacity(path.len());
        for j in &path {
            let m = match j.kind {
                "revolute" => Motion::Revolute,
                "continuous" => Motion::Continuous,
                "fixed" => Motion::Fixed,
                "prismatic" | "planar" | "floating" => {
                    return Err(self.err_at(
                        K::UnsupportedJoint,
                        j.node,
                        format!(
                            "<joint name=\"{}\" type=\"{}\">: robomach models 6R arms; joints between \"{}\" and \"{}\" must be revolute, continuous or fixed",
                            j.name,
                            j.kind,
                            link_name(base),
                            link_name(tip)
                        ),
                    ));
                }
                other => {
                    let here = j.node.attribute_node("type").map_or(j.node.range().start, |a| a.range_value().start);
                    return Err(self.err(
                        K::InvalidValue,
                        Some(self.pos(here)),
                        format!(
                            "<joint name=\"{}\">: attribute type=\"{other}\": expected one of revolute, continuous, prismatic, fixed, floating, planar",
                            j.name
                        ),
                    ));
                }
            };
            if m != Motion::Fixed {
                if let Some(mimic) = Self::child(j.node, "mimic") {
                    return Err(self.err_at(
                        K::UnsupportedJoint,
                        mimic,
                        format!(
                            "<mimic> of <joint name=\"{}\">: robomach needs 6 independent joints, a mimic joint is not one",
                            j.name
                        ),
                    ));
                }
            }
            motions.push(m);
        }
        let moving: Vec<&str> = path.iter().zip(&motions).filter(|(_, m)| **m != Motion::Fixed).map(|(j, _)| j.name).collect();
        if moving.len() != NJ {
            let found = format!(
                "expected exactly {NJ} revolute or continuous joints on the path from link \"{}\" to link \"{}\", found {}{}{}",
                link_name(base),
                link_name(tip),
                moving.len(),
                if moving.is_empty() { "" } else { ": " },
                moving.join(", ")
            );
            let seventh = path.iter().zip(&motions).filter(|(_, m)| **m != Motion::Fixed).nth(NJ).map(|(j, _)| j.node);
            return Err(match seventh {
                Some(n) => self.err_at(K::JointCount, n, format!("{}: {found}", describe(n))),
                None => self.err_at(K::JointCount, tip_node, format!("<link name=\"{}\"> (tip): {found}", link_name(tip))),
            });
        }

        // ---- numbers: origins, axes, limits, damping; fold fixed joints ----
        let mut pending = Isometry3::identity();
        let mut chain: Vec<Joint> = Vec::with_capacity(NJ);
        for (j, &m) in path.iter().zip(&motions) {
            let (xyz, rpy) = match Self::child(j.node, "origin") {
                Some(o) => (self.numbers::<3>(o, "xyz")?.unwrap_or([0.0; 3]), self.numbers::<3>(o, "rpy")?.unwrap_or([0.0; 3])),
                None => ([0.0; 3], [0.0; 3]),
            };
            let origin = pending * origin_isometry(xyz, rpy);
            if m == Motion::Fixed {
                pending = origin;
                continue;
            }
            pending = Isometry3::identity();
            let axis = match Self::child(j.node, "axis") {
                Some(a) => {
                    self.req_attr(a, "xyz", "the joint axis as 3 numbers, e.g. xyz=\"0 0 1\"")?;
                    let v = Vector3::from(self.numbers::<3>(a, "xyz")?.unwrap_or([1.0, 0.0, 0.0]));
                    let scale = v.amax(); // normalise in two steps: no overflow or underflow
                    if scale == 0.0 {
                        let here = a.attribute_node("xyz").map_or(a.range().start, |x| x.range_value().start);
                        return Err(self.err(
                            K::InvalidValue,
                            Some(self.pos(here)),
                            format!(
                                "{}: attribute xyz=\"{}\": expected a non-zero axis vector",
                                describe(a),
                                a.attribute("xyz").unwrap_or("")
                            ),
                        ));
                    }
                    Unit::new_normalize(v / scale)
                }
                None => Vector3::x_axis(),
            };
            let limit = Self::child(j.node, "limit");
            let (limits, max_speed) = match (m, limit) {
                (Motion::Revolute, None) => {
                    return Err(self.err_at(
                        K::MissingElement,
                        j.node,
                        format!(
                            "<joint name=\"{}\" type=\"revolute\">: missing <limit lower=\"..\" upper=\"..\" velocity=\"..\"/> element",
                            j.name
                        ),
                    ));
                }
                (_, None) => {
                    return Err(self.err_at(
                        K::MissingElement,
                        j.node,
                        format!(
                            "<joint name=\"{}\" type=\"continuous\">: missing <limit velocity=\"..\"/> element (robomach needs every joint's speed)",
                            j.name
                        ),
                    ));
                }
                (Motion::Revolute, Some(l)) => {
                    let lo = self.req_number(l, "lower", "the lower joint limit [rad]; URDF's default 0 would lock the joint")?;
                    let hi = self.req_number(l, "upper", "the upper joint limit [rad]; URDF's default 0 would lock the joint")?;
                    if lo >= hi {
                        return Err(self.err_at(
                            K::InvalidValue,
                            l,
                            format!("{}: expected lower < upper, got lower={lo} upper={hi}", describe(l)),
                        ));
                    }
                    ([lo, hi], self.velocity(l)?)
                }
                (_, Some(l)) => ([-CONTINUOUS_LIMIT, CONTINUOUS_LIMIT], self.velocity(l)?),
            };
            let damping = match Self::child(j.node, "dynamics") {
                Some(d) => match self.number(d, "damping")? {
                    Some(c) if c < 0.0 => {
                        return Err(self.err_at(
                            K::InvalidValue,
                            d,
                            format!("{}: expected damping >= 0 [N m s/rad], got {c}", describe(d)),
                        ));
                    }
                    Some(c) => c,
                    None => 0.0,
                },
                None => 0.0,
            };
            chain.push(Joint {
                name: j.name.to_string(),
                origin,
                axis,
                sign: 1.0,
                offset: 0.0,
                limits,
                max_speed,
                stiffness: 0.0,
                damping,
            });
        }
        let flange = pending;

        // ---- stiffness and damping from the options ----
        let Some(k) = opts.stiffness else {
            return Err(self.err(
                K::Model,
                None,
                "URDF has no joint stiffness: set UrdfOptions::stiffness (6 values, N m/rad)".to_string(),
            ));
        };
        for (i, jt) in chain.iter_mut().enumerate() {
            jt.stiffness = k.get(i).copied().unwrap_or(0.0);
            if let Some(c) = opts.damping.as_ref().and_then(|c| c.get(i)) {
                jt.damping = *c;
            }
        }
        let joints: [Joint; NJ] = chain.try_into().map_err(|v: Vec<Joint>| {
            self.err(K::Model, None, format!("internal error: {} joints collected, expected {NJ}", v.len()))
        })?;
        let name = root.attribute("name").unwrap_or(self.file);
        Robot::from_chain(name, joints, flange).map_err(|e| self.err(K::Model, None, e.to_string()))
    }

    /// The required, positive `velocity` of a `<limit>`.
    fn velocity(&self, l: Node<'a, 'i>) -> Result<f64, UrdfError> {
        let v = self.req_number(l, "velocity", "the maximum joint speed [rad/s]")?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err_at(UrdfErrorKind::InvalidValue, l, format!("{}: expected velocity > 0 [rad/s], got {v}", describe(l))))
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use robomach::kinematics::Chain;
    use robomach::robot::{Frame, Joints};
    use std::f64::consts::{FRAC_PI_2, PI};

    const SAMPLE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../samples/robots/gp225.urdf"));
    const FILE: &str = "gp225.urdf";

    fn opts() -> UrdfOptions {
        let k = Robot::gp225().stiffness();
        UrdfOptions::with_stiffness(std::array::from_fn(|i| k[i]))
    }

    fn load(text: &str) -> Robot {
        robot_from_urdf(text, FILE, &opts()).unwrap_or_else(|e| panic!("{e}"))
    }

    fn load_err(text: &str) -> UrdfError {
        match robot_from_urdf(text, FILE, &opts()) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e,
        }
    }

    /// `text` with `from` (which must occur exactly once) replaced by `to`.
    fn edit(text: &str, from: &str, to: &str) -> String {
        assert_eq!(text.matches(from).count(), 1, "`{from}` must occur once");
        text.replacen(from, to, 1)
    }

    /// 1-based line:column of the first occurrence of `needle` (+ `skip` bytes), counted here.
    fn line_col(text: &str, needle: &str, skip: usize) -> String {
        let at = text.find(needle).unwrap() + skip;
        let before = &text[..at];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().unwrap().chars().count() + 1;
        format!("{line}:{col}")
    }

    fn max_abs(a: &Frame, b: &Frame) -> (f64, f64) {
        ((a.p - b.p).abs().max(), (a.r - b.r).abs().max())
    }

    /// Random configurations inside the limits of `robot` (deterministic LCG).
    fn random_poses(robot: &Robot, n: usize) -> Vec<Joints> {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut u = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                Joints::from_fn(|i, _| {
                    let [lo, hi] = robot.joints[i].limits;
                    lo + u() * (hi - lo)
                })
            })
            .collect()
    }

    fn assert_same_fk(a: &Robot, b: &Robot, tol: f64) {
        let (ca, cb) = (Chain::new(a), Chain::new(b));
        let mut qs = vec![Joints::zeros()];
        qs.extend(random_poses(b, 100));
        for q in &qs {
            let (dp, dr) = max_abs(&ca.flange_pose(q), &cb.flange_pose(q));
            assert!(dp < tol && dr < tol, "q = {q:?}: position diff {dp:e} m, rotation diff {dr:e}");
        }
    }

    #[test]
    fn gp225_sample_matches_dh_preset() {
        let urdf = load(SAMPLE);
        let dh = Robot::gp225();
        assert_eq!(urdf.name, "motoman_gp225");
        assert_same_fk(&urdf, &dh, 1e-12);
        for (a, b) in urdf.joints.iter().zip(&dh.joints) {
            assert!(
                (a.limits[0] - b.limits[0]).abs() < 1e-12 && (a.limits[1] - b.limits[1]).abs() < 1e-12,
                "{}: {:?} vs {:?}",
                a.name,
                a.limits,
                b.limits
            );
            assert!((a.max_speed - b.max_speed).abs() < 1e-12, "{}", a.name);
            assert_eq!(a.stiffness, b.stiffness);
            assert_eq!(a.damping, b.damping, "<dynamics damping> of {}", a.name);
            assert_eq!((a.sign, a.offset), (1.0, 0.0));
        }
        let names: Vec<&str> = urdf.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["joint_1_s", "joint_2_l", "joint_3_u", "joint_4_r", "joint_5_b", "joint_6_t"]);
        // docs/data.md zero pose: flange (1.800, 0, 2.100), tool0 z along +x (flange normal)
        let f = Chain::new(&urdf).flange_pose(&Joints::zeros());
        assert!((f.p - Vector3::new(1.8, 0.0, 2.1)).norm() < 1e-12);
        assert!((f.r.column(2) - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn read_urdf_file_reads_the_sample() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../samples/robots/gp225.urdf");
        let r = read_urdf_file(&path, &opts()).unwrap();
        assert_eq!(r, load(SAMPLE));
        let e = read_urdf_file(Path::new("/nonexistent/robot.urdf"), &opts()).unwrap_err();
        assert_eq!(e.kind, UrdfErrorKind::Io);
        assert!(e.to_string().starts_with("/nonexistent/robot.urdf: cannot read"), "{e}");
    }

    /// Independent composition: nalgebra axis-angle rotations about the fixed x, y, z axes.
    fn hand_rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
        let rot = |axis: Unit<Vector3<f64>>, a: f64| Rotation3::from_axis_angle(&axis, a).into_inner();
        rot(Vector3::z_axis(), y) * rot(Vector3::y_axis(), p) * rot(Vector3::x_axis(), r)
    }

    #[test]
    fn rpy_matches_hand_composed_rotation() {
        // Direct formula vs the hand composition, many angle triples.
        for (r, p, y) in
            [(0.3, -0.2, 0.1), (PI, -FRAC_PI_2, 0.0), (-2.5, 1.2, 3.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
        {
            assert!((rpy_matrix(r, p, y) - hand_rpy(r, p, y)).abs().max() < 1e-14);
            let iso = origin_isometry([0.0; 3], [r, p, y]);
            assert!((iso.rotation.to_rotation_matrix().into_inner() - hand_rpy(r, p, y)).abs().max() < 1e-14);
        }
        // Meaning of each angle: roll about x maps y to z, yaw about z maps x to y.
        assert!((rpy_matrix(FRAC_PI_2, 0.0, 0.0) * Vector3::y() - Vector3::z()).norm() < 1e-15);
        assert!((rpy_matrix(0.0, 0.0, FRAC_PI_2) * Vector3::x() - Vector3::y()).norm() < 1e-15);
        // tool0 = rpy(pi, -pi/2, 0): columns (0,0,1), (0,-1,0), (1,0,0) worked out by hand.
        let t0 = Matrix3::new(0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0);
        assert!((rpy_matrix(PI, -FRAC_PI_2, 0.0) - t0).abs().max() < 1e-15);

        // Through a file: a fixed joint's rpy (after J6, so it lands in the flange transform).
        let (r, p, y) = (0.4, -0.7, 2.2);
        let text = edit(
            SAMPLE,
            "xyz=\"0 0 0\" rpy=\"3.141592653589793 -1.5707963267948966 0\"",
            &format!("xyz=\"0.01 0.02 0.03\" rpy=\"{r} {p} {y}\""),
        );
        let flange = load(&text).flange;
        let expect = Isometry3::from_parts(Translation3::new(0.25, 0.0, 0.0), UnitQuaternion::identity())
            * Isometry3::from_parts(
                Translation3::new(0.01, 0.02, 0.03),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(hand_rpy(r, p, y))),
            );
        let (a, b) = (Frame::from(&flange), Frame::from(&expect));
        let (dp, dr) = max_abs(&a, &b);
        assert!(dp < 1e-14 && dr < 1e-14, "{dp:e} {dr:e}");
    }

    #[test]
    fn fixed_joints_fold_anywhere() {
        let reference = load(SAMPLE);
        // 1. Between link_2_l and link_3_u: a fixed joint shifted and turned by 90 deg about z;
        //    joint_3_u's origin compensates: R^T (o - p) = Rz(-90)(-0.1, -0.2, 0.75) = (-0.2, 0.1, 0.75).
        let text = edit(SAMPLE, "<parent link=\"link_2_l\"/>", "<parent link=\"link_2b\"/>");
        let text = edit(
            &text,
            "<origin xyz=\"0 0 1.150\" rpy=\"0 0 0\"/>",
            "<origin xyz=\"-0.2 0.1 0.75\" rpy=\"0 0 -1.5707963267948966\"/>",
        );
        let text = edit(
            &text,
            "<link name=\"flange\"/>",
            "<link name=\"flange\"/>\n  <link name=\"link_2b\"/>\n  <joint name=\"extra\" type=\"fixed\"><parent link=\"link_2_l\"/><child link=\"link_2b\"/>\
             <origin xyz=\"0.1 0.2 0.4\" rpy=\"0 0 1.5707963267948966\"/></joint>",
        );
        let folded = load(&text);
        assert_same_fk(&folded, &reference, 1e-12);
        assert_eq!(folded.joints[2].name, "joint_3_u");

        // 2. Two fixed joints before J1 (a world link and a mount): the base frame moves.
        let text = edit(
            SAMPLE,
            "<link name=\"flange\"/>",
            "<link name=\"flange\"/>\n  <link name=\"world\"/><link name=\"mount\"/>\
             <joint name=\"world-mount\" type=\"fixed\"><parent link=\"world\"/><child link=\"mount\"/><origin xyz=\"1 2 0\"/></joint>\
             <joint name=\"mount-base\" type=\"fixed\"><parent link=\"mount\"/><child link=\"base_link\"/><origin rpy=\"0 0 0.5\"/></joint>",
        );
        let moved = load(&text);
        let base = Frame::from(&origin_isometry([1.0, 2.0, 0.0], [0.0, 0.0, 0.5]));
        let (cm, cr) = (Chain::new(&moved), Chain::new(&reference));
        for q in random_poses(&reference, 20) {
            let (dp, dr) = max_abs(&cm.flange_pose(&q), &base.compose(&cr.flange_pose(&q)));
            assert!(dp < 1e-12 && dr < 1e-12);
        }
        // ... and naming base_link explicitly gives back the reference chain.
        let o = UrdfOptions { base_link: Some("base_link".into()), ..opts() };
        assert_same_fk(&robot_from_urdf(&text, FILE, &o).unwrap(), &reference, 1e-12);

        // 3. Tip at "flange": the tool0 rotation is left out of the flange transform.
        let o = UrdfOptions { tip_link: Some("flange".into()), ..opts() };
        let r = robot_from_urdf(SAMPLE, FILE, &o).unwrap();
        let t = r.flange.translation.vector;
        assert!((t - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-15 && r.flange.rotation.angle() < 1e-15);
    }

    #[test]
    fn default_tip_is_the_deepest_leaf() {
        // Without tool0 the unique deepest leaf is "flange".
        let text = edit(SAMPLE, "<link name=\"tool0\"/>", "");
        let start = text.find("<!-- tool0 = flange").unwrap();
        let end = text[start..].find("</joint>").unwrap() + start + "</joint>".len();
        let text = format!("{}{}", &text[..start], &text[end..]);
        let r = load(&text);
        assert!((r.flange.translation.vector - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-15);
        // A second leaf at the same depth makes the choice ambiguous.
        let text2 = edit(
            &text,
            "<link name=\"flange\"/>",
            "<link name=\"flange\"/><link name=\"camera\"/>\
             <joint name=\"cam\" type=\"fixed\"><parent link=\"link_6_t\"/><child link=\"camera\"/></joint>",
        );
        let e = load_err(&text2);
        assert_eq!(e.kind, UrdfErrorKind::Topology);
        assert!(e.message.contains("flange, camera") && e.message.contains("tip_link"), "{e}");
    }

    #[test]
    fn continuous_joints_get_two_turns() {
        let text = edit(SAMPLE, "<joint name=\"joint_6_t\" type=\"revolute\">", "<joint name=\"joint_6_t\" type=\"continuous\">");
        let r = load(&text);
        assert_eq!(r.joints[5].limits, [-2.0 * PI, 2.0 * PI]);
        assert_same_fk(&r, &Robot::gp225(), 1e-12);
    }

    #[test]
    fn stiffness_and_damping_rule() {
        // stiffness is required
        let e = robot_from_urdf(SAMPLE, FILE, &UrdfOptions::default()).unwrap_err();
        assert_eq!((e.kind, e.pos), (UrdfErrorKind::Model, None));
        assert!(e.to_string().starts_with("gp225.urdf: URDF has no joint stiffness"), "{e}");
        // damping option overrides <dynamics>; no <dynamics> means 0
        let o = UrdfOptions { damping: Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), ..opts() };
        let r = robot_from_urdf(SAMPLE, FILE, &o).unwrap();
        assert_eq!(r.joints.map(|j| j.damping), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let r = load(&edit(SAMPLE, "<dynamics damping=\"670.37\"/>", ""));
        assert_eq!(r.joints[2].damping, 0.0);
        // invalid option values are reported through Robot::validate
        let o = UrdfOptions { stiffness: Some([1.0, 1.0, -1.0, 1.0, 1.0, 1.0]), ..Default::default() };
        let e = robot_from_urdf(SAMPLE, FILE, &o).unwrap_err();
        assert!(e.kind == UrdfErrorKind::Model && e.message.contains("joint_3_u") && e.message.contains("stiffness"), "{e}");
    }

    /// Each error: kind, line:col and words of the message.
    #[test]
    fn errors_name_file_position_and_expectation() {
        use UrdfErrorKind as K;
        let check = |text: &str, kind: K, at: String, words: &[&str]| {
            let e = load_err(text);
            let s = e.to_string();
            assert_eq!(e.kind, kind, "{s}");
            assert!(s.starts_with(&format!("{FILE}:{at}: ")), "expected at {at}: {s}");
            for w in words {
                assert!(s.contains(w), "`{w}` missing from: {s}");
            }
        };

        // Malformed XML, hand-counted position: the mismatched end tag.
        check("<robot name=\"r\">\n  <link name=\"a\">\n</robot>\n", K::Xml, "3:1".into(), &["malformed XML"]);
        // Root is not <robot>.
        check("<?xml version=\"1.0\"?>\n<sdf/>", K::MissingElement, "2:1".into(), &["<robot>", "<sdf>"]);
        // Non-numeric value: points at the value of xyz.
        let t = edit(SAMPLE, "xyz=\"0 0 1.150\"", "xyz=\"0 0 a\"");
        check(
            &t,
            K::InvalidValue,
            line_col(&t, "xyz=\"0 0 a\"", 5),
            &["<origin> of <joint name=\"joint_3_u\">", "xyz=\"0 0 a\"", "3 finite numbers", "\"a\" is not a number"],
        );
        // Wrong count and non-finite.
        let t = edit(SAMPLE, "xyz=\"0.325 0 0\"", "xyz=\"0.325 0\"");
        check(&t, K::InvalidValue, line_col(&t, "xyz=\"0.325 0\"", 5), &["joint_2_l", "found 2 values"]);
        let t = edit(SAMPLE, "velocity=\"2.007128639793479\"", "velocity=\"1e999\"");
        check(&t, K::InvalidValue, line_col(&t, "1e999", 0), &["<limit> of <joint name=\"joint_3_u\">", "not finite"]);
        // Missing attribute: the element's position.
        let t = edit(SAMPLE, "<child link=\"link_3_u\"/>", "<child/>");
        check(&t, K::MissingAttribute, line_col(&t, "<child/>", 0), &["<child> of <joint name=\"joint_3_u\">", "`link`"]);
        let t = edit(SAMPLE, "lower=\"-2.181661564992912\" ", "");
        check(&t, K::MissingAttribute, line_col(&t, "<limit upper=\"2.18", 0), &["joint_5_b", "`lower`"]);
        // Missing element.
        let t = edit(
            SAMPLE,
            "<limit lower=\"-1.0471975511965976\" upper=\"1.3264502315156905\" effort=\"20000\" velocity=\"1.6929693744344996\"/>",
            "",
        );
        check(&t, K::MissingElement, line_col(&t, "<joint name=\"joint_2_l\"", 0), &["missing <limit"]);
        // A link not found.
        let t = edit(SAMPLE, "<child link=\"link_4_r\"/>", "<child link=\"link_9\"/>");
        check(&t, K::LinkNotFound, line_col(&t, "<child link=\"link_9\"/>", 0), &["joint_4_r", "no <link name=\"link_9\">"]);
        // A cycle: joint_2_l's parent becomes link_3_u (link_1_s -/-> link_2_l -> link_3_u -> link_2_l).
        let t = edit(SAMPLE, "<parent link=\"link_1_s\"/>", "<parent link=\"link_3_u\"/>");
        check(
            &t,
            K::Cycle,
            line_col(&t, "<joint name=\"joint_2_l\"", 0),
            &["cycle", "link_3_u -> link_2_l -> link_3_u", "(joints joint_2_l, joint_3_u)"],
        );
        // Self loop.
        let t = edit(SAMPLE, "<parent link=\"link_5_b\"/>", "<parent link=\"link_6_t\"/>");
        check(&t, K::Cycle, line_col(&t, "<joint name=\"joint_6_t\"", 0), &["link_6_t -> link_6_t"]);
        // Not exactly 6 revolute joints: 5 (listed), position of the tip link.
        let t = edit(SAMPLE, "<joint name=\"joint_4_r\" type=\"revolute\">", "<joint name=\"joint_4_r\" type=\"fixed\">");
        check(
            &t,
            K::JointCount,
            line_col(&t, "<link name=\"tool0\"", 0),
            &["found 5: joint_1_s, joint_2_l, joint_3_u, joint_5_b, joint_6_t"],
        );
        // ... and 7: position of the 7th.
        let t = edit(SAMPLE, "<joint name=\"flange-tool0\" type=\"fixed\">", "<joint name=\"flange-tool0\" type=\"revolute\">");
        check(&t, K::JointCount, line_col(&t, "<joint name=\"flange-tool0\"", 0), &["found 7", "joint_6_t, flange-tool0"]);
        // Unknown tip link (an option): reported at <robot> with the link list.
        let e = robot_from_urdf(SAMPLE, FILE, &UrdfOptions { tip_link: Some("tool9".into()), ..opts() }).unwrap_err();
        assert_eq!(e.kind, K::LinkNotFound);
        assert!(e.to_string().starts_with(&format!("{FILE}:{}: ", line_col(SAMPLE, "<robot", 0))), "{e}");
        assert!(e.message.contains("tip link \"tool9\" not found") && e.message.contains("link_6_t, flange, tool0"), "{e}");
        // Tip not below the base.
        let e = robot_from_urdf(
            SAMPLE,
            FILE,
            &UrdfOptions { base_link: Some("link_2_l".into()), tip_link: Some("link_1_s".into()), ..opts() },
        )
        .unwrap_err();
        assert!(e.kind == K::Topology && e.to_string().contains(&line_col(SAMPLE, "<link name=\"link_1_s\"", 0)), "{e}");
        // Prismatic joint on the path.
        let t = edit(SAMPLE, "<joint name=\"joint_3_u\" type=\"revolute\">", "<joint name=\"joint_3_u\" type=\"prismatic\">");
        check(
            &t,
            K::UnsupportedJoint,
            line_col(&t, "<joint name=\"joint_3_u\"", 0),
            &["joint_3_u", "prismatic", "revolute, continuous or fixed"],
        );
        // Unknown joint type: position of the value.
        let t = edit(SAMPLE, "<joint name=\"joint_3_u\" type=\"revolute\">", "<joint name=\"joint_3_u\" type=\"hinge\">");
        check(&t, K::InvalidValue, line_col(&t, "hinge", 0), &["type=\"hinge\""]);
        // Mimic joint.
        let t = edit(SAMPLE, "<dynamics damping=\"5.89\"/>", "<mimic joint=\"joint_4_r\"/>");
        check(&t, K::UnsupportedJoint, line_col(&t, "<mimic", 0), &["mimic", "joint_6_t"]);
        // Zero axis.
        let t =
            edit(SAMPLE, "<axis xyz=\"0 -1 0\"/>\n    <limit lower=\"-2.18", "<axis xyz=\"0 0 0\"/>\n    <limit lower=\"-2.18");
        check(
            &t,
            K::InvalidValue,
            line_col(&t, "0 0 0\"/>\n    <limit lower=\"-2.18", 0),
            &["<axis> of <joint name=\"joint_5_b\">", "non-zero"],
        );
        // lower >= upper.
        let t = edit(SAMPLE, "upper=\"1.3264502315156905\"", "upper=\"-1.5\"");
        check(&t, K::InvalidValue, line_col(&t, "<limit lower=\"-1.047", 0), &["joint_2_l", "lower < upper"]);
        // Duplicate link; link with two parents.
        let t = edit(SAMPLE, "<link name=\"tool0\"/>", "<link name=\"tool0\"/><link name=\"flange\"/>");
        check(&t, K::Duplicate, line_col(&t, "<link name=\"tool0\"/><link name=\"flange\"/>", 20), &["duplicate link name"]);
        let t = edit(SAMPLE, "<child link=\"link_2_l\"/>", "<child link=\"link_3_u\"/>");
        check(&t, K::Duplicate, line_col(&t, "<joint name=\"joint_3_u\"", 0), &["already the child of joint \"joint_2_l\""]);
    }

    #[test]
    fn axis_default_and_normalisation() {
        // Missing <axis> is 1 0 0; a non-unit axis is normalised.
        let t = edit(
            SAMPLE,
            "<axis xyz=\"-1 0 0\"/>\n    <limit lower=\"-6.283185307179586\" upper=\"6.283185307179586\" effort=\"800\"",
            "<limit lower=\"-6.283185307179586\" upper=\"6.283185307179586\" effort=\"800\"",
        );
        let r = load(&t);
        assert_eq!(r.joints[5].axis.into_inner(), Vector3::x());
        let t = edit(SAMPLE, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 2.5\"/>");
        assert_same_fk(&load(&t), &Robot::gp225(), 1e-12);
        let t = edit(SAMPLE, "<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 1e-300\"/>");
        assert_eq!(load(&t).joints[0].axis.into_inner(), Vector3::z());
        let t = edit(SAMPLE, "<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 1e300 1e300\"/>");
        assert!((load(&t).joints[1].axis.into_inner() - Vector3::new(0.0, 1.0, 1.0).normalize()).norm() < 1e-15);
    }

    /// Attribute values in the sample, as (start, end) byte ranges.
    fn value_ranges(text: &str) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let b = text.as_bytes();
        let mut i = 0;
        while i + 1 < b.len() {
            if b[i] == b'=' && b[i + 1] == b'"' {
                if let Some(len) = text[i + 2..].find('"') {
                    out.push((i + 2, i + 2 + len));
                }
            }
            i += 1;
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

        #[test]
        fn random_strings_never_panic(s in ".{0,400}") {
            let _ = robot_from_urdf(&s, FILE, &opts());
        }

        #[test]
        fn xmlish_strings_never_panic(s in "[<>/=\" a-z_0-9.\\-\n]{0,300}") {
            let _ = robot_from_urdf(&format!("<robot name=\"x\">{s}</robot>"), FILE, &opts());
        }

        #[test]
        fn mutated_sample_bytes_never_panic(edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8)) {
            let mut bytes = SAMPLE.as_bytes().to_vec();
            for (at, byte, op) in edits {
                if bytes.is_empty() { break; }
                let i = at.index(bytes.len());
                match op {
                    0 => bytes[i] = byte,
                    1 => { bytes.remove(i); }
                    _ => bytes.insert(i, byte),
                }
            }
            let text = String::from_utf8_lossy(&bytes);
            let _ = robot_from_urdf(&text, FILE, &opts());
            let _ = robot_from_urdf(&text, FILE, &UrdfOptions::default());
        }

        #[test]
        fn mutated_sample_values_never_panic(
            picks in prop::collection::vec((any::<prop::sample::Index>(),
                prop_oneof![
                    Just(String::new()), Just("a".to_string()), Just("nan".to_string()), Just("inf".to_string()),
                    Just("1e400".to_string()), Just("0 0".to_string()), Just("1 2 3 4".to_string()), Just("0 0 0".to_string()),
                    Just("-0".to_string()), Just("tool0".to_string()), Just("base_link".to_string()), Just("link_3_u".to_string()),
                    Just("fixed".to_string()), Just("prismatic".to_string()), Just("continuous".to_string()), Just("é€\u{1F600}".to_string()),
                    "[ -~]{0,12}",
                ]), 1..6),
            tip in prop::option::of(prop_oneof![Just("tool0"), Just("flange"), Just("link_4_r"), Just("nope")]),
            base in prop::option::of(prop_oneof![Just("base_link"), Just("link_1_s"), Just("tool0")]),
        ) {
            let ranges = value_ranges(SAMPLE);
            let mut chosen: Vec<(usize, usize, String)> = picks.into_iter().map(|(i, v)| { let (a, b) = ranges[i.index(ranges.len())]; (a, b, v) }).collect();
            chosen.sort_by_key(|x| std::cmp::Reverse(x.0));
            chosen.dedup_by(|x, y| x.0 == y.0);
            let mut text = SAMPLE.to_string();
            for (a, b, v) in chosen {
                text.replace_range(a..b, &v.replace(['"', '<', '&'], ""));
            }
            let o = UrdfOptions { tip_link: tip.map(str::to_string), base_link: base.map(str::to_string), ..opts() };
            let _ = robot_from_urdf(&text, FILE, &o);
        }
    }
}

//! # robomach: the Digital-Model of a machining robot (core crate, pure computation)
//!
//! - Kinematics of 6R industrial robots (DH or URDF chains, closed-form IK, geometric Jacobians),
//!   cell frames with a two-axis rotary table.
//! - Altintas milling forces and the quasi-static tool deviation from joint compliance along a
//!   toolpath.
//! - Process planning: stiffness maps, workpiece placement, feed-rate scheduling, deflection
//!   compensation.
//! - Flexible links: finite elements (`fe`), a sparse generalized eigen-solver (`sparse_eigen`)
//!   and Craig-Bampton superelements (`craig_bampton`).
//!
//! Physics and algorithms follow `docs/model.md` (the figures: `docs/data.md`); equation and
//! section numbers in doc comments refer to those documents. SI units throughout (m, rad, N, s);
//! file formats live in `robomach-postproc`.

pub mod calibration;
pub mod cell;
pub mod chatter;
pub mod compensation;
pub mod craig_bampton;
pub mod deviation;
pub mod fe;
pub mod feed_schedule;
pub mod frequency_response;
pub mod harmonic_response;
pub mod inverse_kinematics;
pub mod joint_compliance;
pub mod kinematics;
pub mod linearized_model;
pub mod milling_forces;
pub mod modal_analysis;
pub mod multibody_assembly;
pub mod nested_dissection;
pub mod opw_kinematics;
pub mod placement;
pub mod process_dynamics;
pub mod quasi_static;
pub mod rigid_body_dynamics;
pub mod robot;
pub mod sparse_eigen;
pub mod stiffness_map;
pub mod subtree_solve;
pub mod time_integration;
pub mod toolpath;

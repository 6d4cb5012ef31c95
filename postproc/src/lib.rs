//! # robomach-postproc: the CAM-facing layers around the `robomach` core
//!
//! Data flows one way, and the folders say which layer a module is in:
//!
//! ```text
//!   files ──> inputs ──> pipeline ──> outputs ──> files
//!               │            │           │
//!               └──── nc ────┴───────────┘        cli: parse, call, print
//! ```
//!
//! - [`inputs`]: readers, files -> values: the job file (TOML), URDF robots, the Excel
//!   interchange, link meshes and superelements, and [`inputs::job_inputs`], which reads every
//!   file a job names so that nothing after it needs the file system; the embedded demo job.
//! - [`nc`]: every program dialect (INFORM, KRL, RAPID, Fanuc LS, ISO G-code, APT/CLDATA) over
//!   one motion model: read (used by `inputs`), edit and write back (used by `pipeline` and
//!   `outputs`), each in the same shape (`lex`, `read`, `write`, `paging`, `tests`).
//! - [`pipeline`]: values -> values, no I/O: toolpath, quasi-static and dynamic simulation,
//!   modes and FRF, stiffness, optimization, program edits.
//! - [`outputs`]: writers, values -> files (atomically): workbooks, CSV, the HTML report,
//!   rewritten and scheduled programs, superelements; and the printed summaries.
//! - [`cli`]: one short function per `robomach` command over the three layers above (the
//!   binary's `main.rs` only parses the arguments). The Python plugin calls the same functions
//!   of `inputs`, `pipeline` and `outputs`.
//!
//! Readers of user files report problems as [`diagnostics::Diagnostics`] (file:line:col, the
//! offending line, what was expected). Nothing imports upward: `nc` and `diagnostics` import
//! no other layer, `inputs` imports `nc`, `pipeline` imports `inputs` and `nc`, `outputs`
//! imports those three, and `cli` imports everything.

pub mod cli;
pub mod diagnostics;
pub mod inputs;
pub mod nc;
pub mod outputs;
pub mod pipeline;

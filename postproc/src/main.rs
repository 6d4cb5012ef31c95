//! `robomach`: the command-line front of the robomach Digital-Model (a thin layer over the
//! `robomach-postproc` library and the `robomach` core).

use clap::{Parser, Subcommand};
use robomach_postproc::cli;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "robomach",
    version,
    about = "Digital-Model of a machining robot: predicts the tool deviation along a CAM toolpath from joint compliance and milling forces"
)]
struct Args {
    /// Do not draw progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the whole pipeline on the embedded default (GP225, R390 D16 in Al 7075, generated
    /// circle-diamond-square finishing toolpath); needs no files.
    Demo {
        /// Output directory.
        #[arg(long, default_value = "robomach-out/demo")]
        out: PathBuf,
    },
    /// Predict the tool deviation for every operation of a job file (TOML).
    Simulate {
        /// The job file.
        job: PathBuf,
        /// Output directory (default: the job's [output] directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also run the dynamic model: "time" (time integration along the path) or "harmonic"
        /// (periodic steady state per point); outputs `*-dynamic-*` beside the quasi-static ones.
        #[arg(long)]
        dynamic: Option<String>,
        /// Exit 0 even when points are unreachable, out of the joint limits or near a singularity
        /// (they are N/A in the outputs either way).
        #[arg(long)]
        allow_unreachable: bool,
    },
    /// The 6x6 Cartesian stiffness and the Eq. 15 stiffnesses at one pose.
    Stiffness {
        /// Take robot and tool from this job file (default: the GP225 preset, tool 300 mm).
        #[arg(long)]
        job: Option<PathBuf>,
        /// Controller joint values [deg], comma-separated.
        #[arg(long, default_value = "0,30,0,0,-60,0", allow_hyphen_values = true)]
        q_deg: String,
        /// Applied force in the robot base [N], comma-separated (Eq. 15 default).
        #[arg(long, default_value = "-100,-100,100", allow_hyphen_values = true)]
        force_n: String,
    },
    /// Re-place the workpiece, schedule the feed (published Eq. 16/17 and robomach's model-based
    /// way), compensate the deflection; writes the setup, programs and a before/after table.
    Optimize {
        /// The job file.
        job: PathBuf,
        /// Output directory (default: the job's [output] directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Largest accepted ratio of the scheduled to the programmed feed-move time (overrides
        /// the job's [optimize] max_cycle_time_ratio; default 1.5).
        #[arg(long)]
        max_cycle_time_ratio: Option<f64>,
        /// Exit 0 even when the optimized plan has points the robot cannot follow.
        #[arg(long)]
        allow_unreachable: bool,
    },
    /// Rewrite a robot or NC program (INFORM, KRL, RAPID, Fanuc LS, G-code, APT) without
    /// optimization: new feeds, a new workpiece placement, pages; every other byte is kept.
    Rewrite(RewriteArgs),
    /// Eq. 15 stiffness maps on a grid above the rotary table.
    #[command(allow_negative_numbers = true)]
    StiffnessMap {
        /// Take robot, cell and TCP from this job file (default: the GP225 demo cell).
        #[arg(long)]
        job: Option<PathBuf>,
        /// Box in the table frame [mm]: xmin,xmax,ymin,ymax,zmin,zmax.
        #[arg(long, default_value = "-500,500,-500,500,0,500", allow_hyphen_values = true)]
        box_mm: String,
        /// Grid spacing [mm].
        #[arg(long, default_value_t = 100.0)]
        spacing_mm: f64,
        /// Also search the rotation about the tool axis with this many trial angles per point.
        #[arg(long)]
        best_spin: Option<usize>,
        /// Output directory.
        #[arg(long, default_value = "robomach-out/stiffness-map")]
        out: PathBuf,
    },
    /// Reduce a link's Gmsh MSH 4.1 mesh by Craig-Bampton into a superelement (JSON) for the
    /// flexible-link model; the mesh is in the robot base frame at the zero pose.
    #[command(allow_negative_numbers = true)]
    ReduceLink {
        /// The mesh (.msh, MSH 4.1 ASCII, tetrahedra and/or hexahedra).
        mesh: PathBuf,
        /// Physical groups of the proximal and distal interfaces (on the joint axes), comma-separated.
        #[arg(long, default_value = "A,B")]
        interfaces: String,
        /// Interface node positions in the mesh units, "x,y,z;x,y,z" (default: group centroids).
        #[arg(long, allow_hyphen_values = true)]
        positions: Option<String>,
        /// Mesh length unit: "mm" or "m".
        #[arg(long, default_value = "mm")]
        units: String,
        /// Structural material: steel, cast-iron, aluminium or "E_GPa,poisson,density_kg_m3".
        #[arg(long, default_value = "steel")]
        material: String,
        /// At most this many fixed-interface modes.
        #[arg(long, default_value_t = 10)]
        modes: usize,
        /// Keep modes up to this frequency [Hz] (default: no limit).
        #[arg(long)]
        f_max_hz: Option<f64>,
        /// Output superelement (default: MESH with the extension .superelement.json).
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
    /// Natural frequencies and mode shapes at one pose (Eq. 7); writes modes.csv, mode-shapes.csv, modes.xlsx.
    #[command(allow_negative_numbers = true)]
    Modes {
        #[command(flatten)]
        model: DynamicModelArgs,
        /// Modes shown in the table (all are written to the files).
        #[arg(long, default_value_t = 12)]
        count: usize,
        /// Output directory.
        #[arg(long, default_value = "robomach-out/modes")]
        out: PathBuf,
    },
    /// 3x3 tool-point receptance FRF at one pose; writes frf.csv and frf.xlsx (um/N, deg).
    #[command(allow_negative_numbers = true)]
    Frf {
        #[command(flatten)]
        model: DynamicModelArgs,
        /// Lowest frequency [Hz].
        #[arg(long, default_value_t = 1.0)]
        f_min_hz: f64,
        /// Highest frequency [Hz].
        #[arg(long, default_value_t = 200.0)]
        f_max_hz: f64,
        /// Number of frequencies.
        #[arg(long, default_value_t = 400)]
        points: usize,
        /// Log-spaced frequencies.
        #[arg(long)]
        log: bool,
        /// Output directory.
        #[arg(long, default_value = "robomach-out/frf")]
        out: PathBuf,
    },
    /// Chatter stability lobes of one operation at one pose (zero-order and full discretization,
    /// planned point marked); writes lobes.csv, lobes.xlsx, lobes.html.
    #[command(allow_negative_numbers = true)]
    Lobes {
        #[command(flatten)]
        model: DynamicModelArgs,
        /// Take the pose and feed direction of this toolpath point of the job (1-based, as in the
        /// points CSV) instead of --q-deg.
        #[arg(long)]
        point: Option<usize>,
        /// Which [[operation]] of the job gives the cut (1-based; with --point: the point's).
        #[arg(long, default_value_t = 1)]
        operation: usize,
        /// Output directory.
        #[arg(long, default_value = "robomach-out/lobes")]
        out: PathBuf,
    },
    /// Write the Excel interchange (time, joint angles, forces; plus predicted deviations) of a
    /// robot program or toolpath of any dialect, with a job's robot, cell, tool and material.
    ExportExcel {
        /// The program (.JBI, .LS, .mod/.prg, .src, .nc, .cl, ...).
        program: PathBuf,
        /// The job file whose settings apply (its operation's program is not read).
        #[arg(long)]
        job: PathBuf,
        /// Output workbook (default: PROGRAM-interchange.xlsx beside the program).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Which [[operation]] of the job gives the cutting conditions (1-based).
        #[arg(long, default_value_t = 1)]
        operation: usize,
        /// KRL: the controller's $config.dat (default: the job's [program] krl_config_dat, else
        /// the one beside the program).
        #[arg(long)]
        config_dat: Option<PathBuf>,
        /// Exit 0 even when points are unreachable, out of the joint limits or near a singularity.
        #[arg(long)]
        allow_unreachable: bool,
    },
    /// List the built-in work materials.
    Materials,
    /// The CAM adapter: predict and optimize the programs a CAM post-processor just wrote;
    /// results beside each in `<stem>-robomach/`, a short summary, exit 1 with one line on failure.
    Cam {
        /// The program files (any dialect; called files are read beside them).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Settings (job-file keys without `program`; default: robomach.toml beside the program
        /// or one folder up, else the documented defaults).
        #[arg(long)]
        settings: Option<PathBuf>,
        /// Replace each original by its optimized program, keeping `<file>.bak`.
        #[arg(long)]
        in_place: bool,
        /// Exit 0 even when the optimized plan has points the robot cannot follow.
        #[arg(long)]
        allow_unreachable: bool,
    },
}

/// The arguments of `robomach rewrite`.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct RewriteArgs {
    /// The program (called jobs, the KRL .dat and subprograms are read beside it).
    program: PathBuf,
    /// Job file: controller settings ([program]), table and the current placement.
    #[arg(long)]
    job: Option<PathBuf>,
    /// Multiply the feed of the selected cutting motions by this factor.
    #[arg(long)]
    feed_scale: Option<f64>,
    /// Set the feed of the selected cutting motions [mm/min].
    #[arg(long)]
    feed_mm_min: Option<f64>,
    /// Only these motions, counted from 1 in execution order as in the points CSV's `motion`
    /// column, e.g. 5-40.
    #[arg(long)]
    motions: Option<String>,
    /// Only motions whose statement is on these lines of the main file, e.g. 120-300.
    #[arg(long)]
    lines: Option<String>,
    /// New workpiece placement on the table [mm]: x,y,z (needs --job).
    #[arg(long, allow_hyphen_values = true)]
    placement_mm: Option<String>,
    /// New rotation of the workpiece about the table z axis [deg] (with --placement-mm).
    #[arg(long, allow_hyphen_values = true)]
    rotation_deg: Option<f64>,
    /// Split into pages (a main program calling them) above this many lines per file.
    #[arg(long)]
    max_lines_per_page: Option<usize>,
    /// KRL: the controller's $config.dat (default: the job's [program] krl_config_dat, else the
    /// one beside the program).
    #[arg(long)]
    config_dat: Option<PathBuf>,
    /// New program name (INFORM job, KRL DEF, RAPID module, Fanuc /PROG, APT PARTNO; the main
    /// file is renamed to it) or number (G-code O number).
    #[arg(long)]
    program_name: Option<String>,
    /// Output directory (an existing one, or a path ending in / or without an extension:
    /// created, all files written or none), or output file for a one-file program (never the
    /// original's).
    #[arg(short = 'o', long)]
    out: Option<PathBuf>,
    /// Overwrite the original files, writing a backup (.bak) of each first; each keeps its mode
    /// and owner.
    #[arg(long)]
    in_place: bool,
    /// With --in-place: also replace read-only files (refused otherwise).
    #[arg(long)]
    force: bool,
}

impl RewriteArgs {
    fn request(self) -> Result<cli::rewrite::RewriteRequest, String> {
        use cli::rewrite::RewriteRequest;
        use robomach_postproc::pipeline::rewrite::{NumberRange, RewriteEdits};
        Ok(RewriteRequest {
            program: self.program,
            job: self.job,
            edits: RewriteEdits {
                feed_scale: self.feed_scale,
                feed_mm_min: self.feed_mm_min,
                motions: self.motions.map(|m| NumberRange::parse("--motions", &m)).transpose()?,
                lines: self.lines.map(|l| NumberRange::parse("--lines", &l)).transpose()?,
                placement_mm: self.placement_mm.map(|p| cli::parse_list::<3>("--placement-mm", &p, "mm")).transpose()?,
                rotation_deg: self.rotation_deg,
                max_lines_per_page: self.max_lines_per_page,
            },
            out: self.out,
            in_place: self.in_place,
            config_dat: self.config_dat,
            program_name: self.program_name,
            force: self.force,
        })
    }
}

/// The dynamic model at a pose (`modes`, `frf`): the job's `[dynamics]` (defaults without a job),
/// with these options replacing its keys.
#[derive(clap::Args, Debug)]
struct DynamicModelArgs {
    /// Take robot, tool and [dynamics] from this job file (default: the GP225 preset, tool 300 mm).
    #[arg(long)]
    job: Option<PathBuf>,
    /// Controller joint values [deg], comma-separated.
    #[arg(long, default_value = "0,30,0,0,-60,0", allow_hyphen_values = true)]
    q_deg: String,
    /// Motors: "brakes" (held; default) or "computed-torque" (PD on motor-side positions, Eq. 12-13).
    #[arg(long)]
    drives: Option<String>,
    /// Computed-torque loop bandwidth [Hz] (default 20).
    #[arg(long)]
    bandwidth_hz: Option<f64>,
    /// Links: "rigid" (default) or "flexible" (GP225 link estimates as Craig-Bampton superelements).
    #[arg(long)]
    links: Option<String>,
    /// Fixed-interface modes per flexible link (default 4).
    #[arg(long)]
    link_modes: Option<usize>,
}

impl DynamicModelArgs {
    fn options(self) -> cli::dynamic_model_options::ModelOptions {
        cli::dynamic_model_options::ModelOptions {
            job: self.job,
            q_deg: self.q_deg,
            drives: self.drives,
            bandwidth_hz: self.bandwidth_hz,
            links: self.links,
            link_modes: self.link_modes,
        }
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result: Result<cli::Finished, String> = match args.command {
        Command::Demo { out } => cli::demo::run(&out, !args.quiet).map(Into::into),
        Command::Simulate { job, out, dynamic, allow_unreachable } => {
            cli::simulate::run(&job, out.as_deref(), !args.quiet, dynamic.as_deref(), allow_unreachable)
        }
        Command::Stiffness { job, q_deg, force_n } => cli::stiffness::run(job.as_deref(), &q_deg, &force_n),
        Command::Optimize { job, out, max_cycle_time_ratio, allow_unreachable } => {
            cli::optimize::run(&job, out.as_deref(), max_cycle_time_ratio, !args.quiet, allow_unreachable)
        }
        Command::Rewrite(args) => args.request().and_then(|r| cli::rewrite::run(&r, &cli::load_job)).map(Into::into),
        Command::StiffnessMap { job, box_mm, spacing_mm, best_spin, out } => {
            cli::stiffness_map::run(job.as_deref(), &box_mm, spacing_mm, best_spin, &out, !args.quiet).map(Into::into)
        }
        Command::ReduceLink { mesh, interfaces, positions, units, material, modes, f_max_hz, out } => cli::reduce_link::run(
            &mesh,
            &cli::reduce_link::ReduceLinkOptions { interfaces, positions, units, material, modes, f_max_hz },
            out.as_deref(),
        )
        .map(Into::into),
        Command::Modes { model, count, out } => cli::modes::run(&model.options(), count, &out).map(Into::into),
        Command::Frf { model, f_min_hz, f_max_hz, points, log, out } => {
            cli::frf::run(&model.options(), &robomach_postproc::pipeline::modal::Sweep { f_min_hz, f_max_hz, points, log }, &out)
                .map(Into::into)
        }
        Command::Lobes { model, point, operation, out } => {
            cli::lobes::run(&model.options(), point, operation, &out).map(Into::into)
        }
        Command::ExportExcel { program, job, out, operation, config_dat, allow_unreachable } => {
            cli::export_excel::run(&program, &job, out.as_deref(), operation, config_dat.as_deref(), allow_unreachable)
        }
        Command::Materials => cli::materials::run().map(Into::into),
        Command::Cam { files, settings, in_place, allow_unreachable } => {
            cli::cam::run(&cli::cam::CamRequest { files, settings, in_place, progress: !args.quiet, allow_unreachable })
        }
    };
    match result {
        Ok(cli::Finished { text, failure: None }) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Ok(cli::Finished { text, failure: Some(e) }) => {
            print!("{text}");
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            // Reader diagnostics carry their own "error:" label (file:line:col: error: ...).
            if e.contains(": error:") {
                eprintln!("{e}")
            } else {
                eprintln!("error: {e}")
            }
            ExitCode::FAILURE
        }
    }
}

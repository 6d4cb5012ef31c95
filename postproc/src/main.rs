//! `robomach`: the command-line front of the robomach Digital-Model (a thin layer over the
//! `robomach-postproc` library and the `robomach` core).

use clap::{Parser, Subcommand};
use robomach_postproc::cli;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "robomach", version, about = "Digital-Model of a machining robot: predicts the tool deviation along a CAM toolpath from joint compliance and milling forces")]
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
    },
    /// Eq. 15 stiffness maps on a grid above the rotary table.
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
    },
    /// List the built-in work materials.
    Materials,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match args.command {
        Command::Demo { out } => cli::demo(&out, !args.quiet),
        Command::Simulate { job, out } => cli::simulate(&job, out.as_deref(), !args.quiet),
        Command::Stiffness { job, q_deg, force_n } => cli::stiffness(job.as_deref(), &q_deg, &force_n),
        Command::Optimize { job, out } => cli::optimize(&job, out.as_deref(), !args.quiet),
        Command::StiffnessMap { job, box_mm, spacing_mm, best_spin, out } => cli::stiffness_map(job.as_deref(), &box_mm, spacing_mm, best_spin, &out, !args.quiet),
        Command::ExportExcel { program, job, out, operation } => cli::export_excel(&program, &job, out.as_deref(), operation),
        Command::Materials => cli::materials(),
    };
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            // Reader diagnostics carry their own "error:" label (file:line:col: error: ...).
            if e.contains(": error:") { eprintln!("{e}") } else { eprintln!("error: {e}") }
            ExitCode::FAILURE
        }
    }
}

//! The command line: every subcommand and option in one place (clap), the choices as
//! `ValueEnum`s, the debug options hidden.

use crate::backend::BackendChoice;
use crate::parallel::protocol::Injection;
use crate::study::capacity::Memory;
use crate::study::scale::Kind;
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

const EXAMPLES: &str = "\
Examples:
  eisph run profiles/tgv2d.json                       the default profile, into runs/tgv2d/
  eisph check profiles/ldc3d.json                     what a run of it would build
  eisph info                                          what this machine offers (GPUs, hypre)
  mpirun -np 4 --bind-to none eisph run profiles/tgv2d.json --backend cuda
                                                      four partitions (one GPU each, or MPS)
  eisph run --resume runs/tgv2d                       go on from the last checkpoint
  eisph sweep profiles/tgv2d.json --dp 0.04,0.02,0.01 --tolerance auto,1e-6,1e-12
  eisph stability profiles/tgv2d.json --operators none,lattice   both operator sets' maps
  eisph report runs/tgv2d runs/tgv3d --out report     report.md over finished runs";

#[derive(Debug, Parser)]
#[command(
    name = "eisph",
    version,
    about = "Eulerian incompressible SPH with an implicit AMG-GMRES pressure solve",
    after_help = EXAMPLES
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Which SPH problems `bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchCase {
    #[value(name = "2d")]
    D2,
    #[value(name = "3d")]
    D3,
}

/// Which kernel-coefficient storage `bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StorageChoice {
    Stored,
    Recomputed,
    Both,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a profile (under `mpirun -np N` for N partitions).
    #[command(after_help = "Examples:
  eisph run profiles/tgv2d.json --out runs/a
  eisph run profiles/tgv2d.json --backend auto --trace trace.json
  eisph run --resume runs/a                  (its checkpoint.bin)
  eisph run --resume runs/a/last-good.bin    (after a blow-up, profile.json edited)")]
    Run(RunArgs),
    /// Validate a profile and print the resolved problem.
    Check {
        profile: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Report the decomposition for this many partitions (default: the profile's, or 1).
        #[arg(long)]
        partitions: Option<usize>,
        /// Refuse a profile whose estimated host memory exceeds this (GiB); default: the
        /// memory this host has available.
        #[arg(long, value_name = "GIB")]
        memory_limit_gib: Option<f64>,
        /// Check the profile as a run with this backend resolves it here (where the solve
        /// goes, its AMG options).
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
    },
    /// What this machine offers a run: GPUs, CUDA driver, the hypre builds found (host and
    /// device solve), CUDA MPS, mpirun, and what `--backend auto` would choose.
    Info {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// The profile's JSON Schema (`profiles/profile.schema.json`), or with --markdown the
    /// profile reference written from it (`docs/profile.md`).
    Schema {
        #[arg(long)]
        markdown: bool,
    },
    /// A stability map: Δt factors C against Reynolds numbers, each run classified.
    Stability {
        profile: PathBuf,
        /// C values (Δt = dp/(C u_max)).
        #[arg(long, value_delimiter = ',', default_value = "40,20,10,5,2,1")]
        dt_factors: Vec<f64>,
        /// Reynolds numbers.
        #[arg(long, value_delimiter = ',', default_value = "10,100,1000,10000")]
        reynolds: Vec<f64>,
        /// Every run's horizon in flow times L_ref/u_ref (the profile's end time is
        /// replaced, its step limit lifted): long enough for an unstable cell to show itself.
        #[arg(long, default_value_t = 2.0)]
        flow_times: f64,
        /// A cell that reaches the horizon with a relative L2 velocity error past this
        /// (cases with an exact solution) is inaccurate, not stable.
        #[arg(long, default_value_t = crate::study::stability::ERROR_BOUND)]
        error_bound: f64,
        /// Operator sets (operators.gradient_correction), one map panel each; default: the
        /// profile's.
        #[arg(long, value_enum, value_delimiter = ',')]
        operators: Vec<crate::profile::GradientCorrection>,
        /// Partitions (MPI ranks) of every run.
        #[arg(long, default_value_t = 1)]
        partitions: usize,
        /// Smoothing length h/dp of every run (default: the profile's).
        #[arg(long)]
        h_over_dp: Option<f64>,
        /// Leave the pressure unpinned (pressure.allow_singular: an all-Neumann PPE is then
        /// singular).
        #[arg(long)]
        unpinned: bool,
        /// Backend of the runs.
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
        /// Where the map goes (default runs/stability-<profile name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// One report.md over run directories: summaries, errors and orders, Table 2, memory.
    Report {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Where report.md and its figures go.
        #[arg(long, default_value = "report")]
        out: PathBuf,
    },
    /// A strong or weak scaling series through mpirun: S_N, E_N (eq. 21–22), iterations.
    Scale {
        #[arg(value_enum)]
        kind: Kind,
        profile: PathBuf,
        /// Partition counts, e.g. 1,2,4 (the first is the reference).
        #[arg(long, value_delimiter = ',', default_value = "1,2,4")]
        partitions: Vec<usize>,
        /// Node counts to split each run into, e.g. 1,2 (pretend nodes on this host, by
        /// EISPH_PRETEND_NODES; counts above N are skipped for that N).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        nodes: Vec<usize>,
        /// Run exactly this many GMRES iterations every step (else the profile's tolerance).
        #[arg(long)]
        fixed_iterations: Option<u32>,
        /// Backend of the runs.
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
        /// Pass --oversubscribe to mpirun (more ranks than cores).
        #[arg(long)]
        oversubscribe: bool,
        /// Where the series goes (default runs/scale-<kind>-<profile name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A speed–accuracy sweep: one run per (dp, h/dp, tolerance, backend), errors against
    /// wall time and peak memory, the Pareto front marked (CSV, JSON, Markdown, SVG, PNG).
    Sweep {
        profile: PathBuf,
        /// Particle spacings (default: the profile's).
        #[arg(long, value_delimiter = ',')]
        dp: Vec<f64>,
        /// Smoothing lengths h/dp (default: the profile's).
        #[arg(long, value_delimiter = ',')]
        h_over_dp: Vec<f64>,
        /// GMRES relative tolerances, each a number or `auto` (default: the profile's).
        #[arg(long, value_delimiter = ',')]
        tolerance: Vec<crate::profile::Tolerance>,
        /// Operator sets, operators.gradient_correction (default: the profile's).
        #[arg(long, value_enum, value_delimiter = ',')]
        operators: Vec<crate::profile::GradientCorrection>,
        /// Wall closures, operators.wall_closure (default: the profile's).
        #[arg(long, value_enum, value_delimiter = ',')]
        wall_closures: Vec<crate::profile::WallClosure>,
        /// Time schemes, time.scheme (default: the profile's).
        #[arg(long, value_enum, value_delimiter = ',')]
        schemes: Vec<crate::profile::TimeScheme>,
        /// Time-step factors C, time.dt_factor (default: the profile's).
        #[arg(long, value_delimiter = ',')]
        dt_factors: Vec<f64>,
        /// Backends, e.g. cpu or cpu,cuda (cuda: the SPH steps on a GPU, the solve in GPU
        /// memory where the CUDA hypre is found; auto: cuda where there is a GPU).
        #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu")]
        backend: Vec<BackendChoice>,
        /// Partitions (MPI ranks), each count a run of its own (e.g. 1,2).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        partitions: Vec<usize>,
        /// Where the sweep goes (default runs/sweep-<profile name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The cheapest setting that meets an accuracy target (or the most accurate within a
    /// wall-time or memory budget), from a sweep: its own over coarse spacings, or --from.
    #[command(after_help = "Targets:
  error=E          the sweep's error (relative L2 with an exact solution, else the
                   cavity's max |u - reference|) at most E
  gci:OUTPUT=E     the grid convergence index of a metrics.json output (u_min,
                   kinetic_energy, u(0.5,0.25), ...) at most E
  wall=SECONDS     the most accurate setting within this wall time
  memory=GIB       the most accurate setting within this peak memory
Examples:
  eisph plan profiles/tgv2d.json --target error=1e-5
  eisph plan profiles/ldc2d.json --target gci:u_min=1e-3 --from runs/sweep-ldc2d")]
    Plan(PlanArgs),
    /// Write a sweep's table, CSV and chart again from its sweep.json, running nothing; the
    /// points of other sweeps (same profile and partitions) may join it.
    Redraw {
        /// The sweep's directory, which then holds the merged sweep.
        dir: PathBuf,
        /// Another sweep whose points join; may be given more than once.
        #[arg(long, value_name = "SWEEP_DIR")]
        merge: Vec<PathBuf>,
    },
    /// The largest problem that fits a memory budget, for N = 1 … N partitions (the
    /// paper's Fig. 12 and Table 1): bisects the lattice on measured peaks.
    Capacity {
        profile: PathBuf,
        /// The budget (GiB = 2^30 bytes).
        #[arg(long)]
        budget_gib: f64,
        /// Search N = 1 … this many partitions.
        #[arg(long, default_value_t = 1)]
        partitions: usize,
        /// Backend of the runs (cuda: the SPH steps on a GPU, the solve in GPU memory where
        /// the CUDA hypre is found).
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
        /// Which memory the budget is for (default: host on the CPU backend, else device).
        #[arg(long, value_enum)]
        memory: Option<Memory>,
        /// Pass --oversubscribe to mpirun (more ranks than cores).
        #[arg(long)]
        oversubscribe: bool,
        /// Where the search goes (default runs/capacity-<profile name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measure the SPH kernels on a 2D and a 3D problem (a benchmark, not a test).
    Bench {
        /// 2D profile to size from.
        #[arg(long, default_value = "profiles/tgv2d.json")]
        profile2d: PathBuf,
        /// 3D profile to size from.
        #[arg(long, default_value = "profiles/tgv3d.json")]
        profile3d: PathBuf,
        /// Spacing of the 2D problem (dp = 0.001 gives 1.01 M particles).
        #[arg(long, default_value_t = 0.001)]
        dp2d: f64,
        /// Spacing of the 3D problem (1/52 gives 205 k particles).
        #[arg(long, default_value_t = 1.0 / 52.0)]
        dp3d: f64,
        /// Coefficient storage to measure.
        #[arg(long, value_enum, default_value_t = StorageChoice::Both)]
        storage: StorageChoice,
        /// Which problems. Peak RSS is the process high-water mark, so it is exact only for
        /// the first case a process runs: run one case per call for it.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "2d,3d")]
        cases: Vec<BenchCase>,
        /// Repetitions of each SPH step (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Also write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Backend: cpu (every figure) or cuda (the SPH kernels, copies and device memory).
        #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
        backend: BackendChoice,
    },
}

/// The options of `eisph plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    pub profile: PathBuf,
    /// What the plan must meet (see below).
    #[arg(long)]
    pub target: crate::study::planner::Target,
    /// A sweep of this profile to plan from (its sweep.json), instead of running one.
    #[arg(long, value_name = "SWEEP_DIR")]
    pub from: Option<PathBuf>,
    /// Spacings of the sweep it runs (default: the shortest domain length over 16, 24
    /// and 32).
    #[arg(long, value_delimiter = ',')]
    pub dp: Vec<f64>,
    /// Operator sets of the sweep it runs (default: none, lattice, fourth_order).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub operators: Vec<crate::profile::GradientCorrection>,
    /// Wall closures of the sweep it runs (default: the profile's).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub wall_closures: Vec<crate::profile::WallClosure>,
    /// Time schemes of the sweep it runs (default: the profile's).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub schemes: Vec<crate::profile::TimeScheme>,
    /// Time-step factors C of the sweep it runs (default: the profile's).
    #[arg(long, value_delimiter = ',')]
    pub dt_factors: Vec<f64>,
    /// GMRES tolerances of the sweep it runs, each a number or `auto` (default: the
    /// profile's).
    #[arg(long, value_delimiter = ',')]
    pub tolerance: Vec<crate::profile::Tolerance>,
    /// Backends of the sweep it runs, among which the plan chooses (cpu, or cpu,cuda on a
    /// GPU machine).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu")]
    pub backend: Vec<BackendChoice>,
    /// Partitions (MPI ranks) of the sweep it runs, among which the plan chooses (e.g.
    /// 1,2,4: each count a run of its own).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub partitions: Vec<usize>,
    /// No candidate whose predicted wall time exceeds this (s).
    #[arg(long, default_value_t = 86400.0)]
    pub limit_wall_seconds: f64,
    /// No candidate whose predicted peak memory exceeds this (GiB); default: the memory
    /// this host has available.
    #[arg(long)]
    pub limit_memory_gib: Option<f64>,
    /// Then run the chosen setting (into OUT/run-1); where it misses an accuracy
    /// target, its result joins the sweep and the next plan's choice runs (run-2,
    /// run-3), three at most.
    #[arg(long)]
    pub run: bool,
    /// Where plan.md, plan.json and the sweep go (default runs/plan-<profile name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The options of `eisph run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The profile (not with --resume, which reads the run directory's own).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    pub profile: Option<PathBuf>,
    /// Continue a run: a run directory (from its checkpoint.bin) or a checkpoint file in
    /// one (its last-good.bin, or an older checkpoint-<step>.bin).
    #[arg(long, value_name = "RUN_DIR|FILE", conflicts_with_all = ["out"])]
    pub resume: Option<PathBuf>,
    /// Run directory (default runs/<profile name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing run directory (its files are removed first) and an existing
    /// --trace file.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write a Chrome/Perfetto trace (JSON) of every rank's and thread's spans.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Backend of the worker threads (auto: CUDA where there is a GPU).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Refuse a run whose estimated host memory exceeds this (GiB); default: the
    /// memory this host has available.
    #[arg(long, value_name = "GIB")]
    pub memory_limit_gib: Option<f64>,
    /// End the job when a solver rank has not answered for this long (s), naming the rank
    /// and the step; default 120 s or 50 times the slowest step so far, whichever is longer.
    #[arg(long, value_name = "SECONDS")]
    pub rank_timeout: Option<f64>,
    /// Debug: make worker thread K or solver rank K fail at step STEP
    /// (`worker:K:STEP`, `rank:K:STEP`), to check that the whole job ends; or let rank 0
    /// write no file past BYTES (`disk:BYTES`), as on a full disk; or run rank 0 out of
    /// memory at step STEP (`memory:STEP`); or make rank 0's end of the run MS ms slower
    /// (`slow-finish:MS`), as a large run's gathers and output files are.
    #[arg(
        long,
        hide = true,
        value_name = "worker|rank|stall:K:STEP|disk:BYTES|memory:STEP|slow-finish:MS"
    )]
    pub inject_failure: Option<Injection>,
    /// Debug: fill every halo with NaN before each transfer, so that a row that reads
    /// its halo before the copy makes the run fail.
    #[arg(long, hide = true)]
    pub poison_halo: bool,
}

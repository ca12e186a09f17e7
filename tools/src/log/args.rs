//! The `hsc-log` command line.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::cli::{BusArgs, Verbosity};

const AFTER_HELP: &str = "\
Examples:
  hsc-log record -o s01.lcm --participant P07 --condition adaptive --trial 3
  hsc-log record -o s01.lcm --channel 'HSC_.*' --max-size-mb 512      # s01.lcm.00, .01, ...
  hsc-log info s01.lcm                      # channels, types, counts, rates, gaps, tail
  hsc-log export s01.lcm --out s01/          # s01/HSC_WHEEL_STATE.csv, ... and .jsonl
  hsc-log export s01.lcm --out s01/ --format csv --jobs 2
  hsc-log export s01.lcm --out s01/ --format parquet   # s01/HSC_WHEEL_STATE.parquet, ...
  hsc-log export s01.lcm --format mcap -o s01.mcap     # open in Foxglove / Lichtblick
  hsc-log plot s01.lcm -f HSC_WHEEL_STATE.angle_rad -f 'HSC_AUTHORITY.k_*' -o s01.png
  hsc-log live                               # Foxglove: open ws://127.0.0.1:8765
  hsc-log play s01.lcm --speed 2 --loop --channel 'HSC_WHEEL.*' --remap HSC_WHEEL_STATE=REPLAY

Files are official LCM event logs (lcm-logger, lcm-logplayer and Python lcm.EventLog read them);
each has <log>.manifest.json beside it. See tools/docs/hsc-log.md.

Exit codes: 0 success (also after SIGINT/SIGTERM), 1 runtime failure, 2 usage error,
3 invalid input (bad regex, remap or schema file).";

#[derive(Debug, Parser)]
#[command(
    name = "hsc-log",
    version,
    about = "Sessions on disk: record, inspect, export and replay LCM logs",
    after_help = AFTER_HELP
)]
/// The `hsc-log` command line.
pub struct LogCli {
    /// `-v`/`-q`: the log level.
    #[command(flatten)]
    pub verbosity: Verbosity,
    /// For `export --format mcap` and `live`: the drive scenario (hsc-drive TOML), drawn as a
    /// foxglove.SceneUpdate on /hsc/track (road, lanes, both paths, obstacles).
    #[arg(long, global = true, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Record channels into an official LCM log (with a manifest), until SIGINT/SIGTERM.
    Record(RecordArgs),
    /// Channels, types (by fingerprint), counts, rates, duration, gaps, truncated tail.
    Info(InfoArgs),
    /// CSV per channel (one column per scalar, arrays flattened with indices) and JSON lines.
    Export(ExportArgs),
    /// Replay onto the bus with the original timing scaled, optionally looped, filtered, remapped.
    Play(PlayArgs),
    /// Numeric fields over time to a PNG or SVG, one panel per channel (units from the schemas).
    Plot(super::formats::plot::PlotArgs),
    /// Relay the bus live to Foxglove / Lichtblick (Foxglove WebSocket server on localhost).
    Live(super::formats::live::LiveArgs),
    /// Write a deterministic synthetic session (for scripts/bench-hsc-log).
    #[command(hide = true)]
    Synth(super::synth::SynthArgs),
}

/// `hsc-log record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The LCM URL.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Channels to record, a regex anchored at both ends as LCM anchors it.
    #[arg(short, long, default_value = ".*")]
    pub channel: String,
    /// Log file to write (default hsc-YYYYMMDD-HHMMSS.lcm, UTC). With rotation the parts are
    /// PATH.00, PATH.01, ...
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(short, long)]
    pub force: bool,
    /// Participant code for the manifest, e.g. P07.
    #[arg(long)]
    pub participant: Option<String>,
    /// Condition for the manifest, e.g. adaptive.
    #[arg(long)]
    pub condition: Option<String>,
    /// Trial for the manifest, e.g. 3.
    #[arg(long)]
    pub trial: Option<String>,
    /// Start a new part before a part would exceed this many MiB (1 MiB = 1048576 bytes).
    #[arg(long, value_name = "MB")]
    pub max_size_mb: Option<f64>,
    /// Start a new part when an event arrives this many seconds after the part was opened.
    #[arg(long, value_name = "S")]
    pub max_duration_s: Option<f64>,
    /// Stop by itself after this many seconds.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// When recording ends, make the log's folder a session bundle for hsc-replay
    /// (bundle.json, the journal, the config); stop hscd first, so its journal is complete.
    #[arg(long, requires_all = ["daemon_config", "journal"])]
    pub bundle: bool,
    /// With --bundle: the config file hscd ran with.
    #[arg(long, value_name = "FILE")]
    pub daemon_config: Option<PathBuf>,
    /// With --bundle: hscd's --input-journal file.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
}

/// `--types DIR`: schemas beside the built-in ones.
#[derive(Debug, Args)]
pub struct TypesArg {
    /// Extra .lcm schemas (searched recursively) besides the built-in hsc types; a type with
    /// the same name as a built-in one replaces it.
    #[arg(long, value_name = "DIR")]
    pub types: Option<PathBuf>,
}

/// `hsc-log info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Log files, read in the order given as one session (rotated parts: s.lcm.*; manifests
    /// matched by a glob are skipped).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Extra schemas.
    #[command(flatten)]
    pub types: TypesArg,
    /// Machine-readable output (one JSON object).
    #[arg(long)]
    pub json: bool,
    /// A gap is a silence longer than this on a channel (and on the whole log).
    #[arg(long, default_value_t = 1000.0, value_name = "MS")]
    pub gap_ms: f64,
}

/// `export --format`: one output kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One CSV file per channel and type.
    Csv,
    /// One JSON-lines file per channel.
    Jsonl,
    /// CSV and JSON lines (the default).
    Both,
    /// One Parquet file per channel and type (the CSV's columns, typed).
    Parquet,
    /// One MCAP file (JSON messages with JSON Schemas; Foxglove views of the driving world).
    Mcap,
}

/// `hsc-log export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Log files, read in order as one session.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Output directory (created).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Extra schemas.
    #[command(flatten)]
    pub types: TypesArg,
    /// Only channels matching this regex (anchored).
    #[arg(short, long)]
    pub channel: Option<String>,
    /// What to write: csv (one file per channel and type), jsonl (one per channel), both,
    /// parquet (one per channel and type) or mcap (one file: `--out FILE.mcap`, or
    /// `--out DIR` for DIR/LOGSTEM.mcap and one per trial of a folder given as a log).
    /// The default stays both, as before the flag existed; `csv,jsonl` also means both.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Format::Both])]
    pub format: Vec<Format>,
    /// Worker threads formatting batches of the log (default: one per CPU). The output is the
    /// same for any number.
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// MCAP chunk compression: none, or zstd in a build with the `mcap-zstd` feature
    /// (`cargo build -p hsc-tools --features mcap-zstd`: it binds the C zstd library).
    #[arg(long, value_enum, default_value_t = Compression::None)]
    pub compression: Compression,
}

/// `export --compression`: of the MCAP chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Compression {
    /// Chunks stored as they are.
    None,
    /// Chunks compressed with zstd.
    Zstd,
}

/// `hsc-log play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The LCM URL.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Log files, played in order as one session.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Playback speed factor (2 = twice as fast); 0 publishes as fast as possible.
    #[arg(short, long, default_value_t = 1.0)]
    pub speed: f64,
    /// Start over at the end, until SIGINT/SIGTERM.
    #[arg(short, long = "loop")]
    pub looped: bool,
    /// Only channels matching this regex (anchored; matched against the original name).
    #[arg(short, long)]
    pub channel: Option<String>,
    /// Publish channel FROM as TO (exact names; repeatable).
    #[arg(long, value_name = "FROM=TO")]
    pub remap: Vec<String>,
}

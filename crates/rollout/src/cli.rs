//! The generation flags shared by the `gen-dataset` binary and the Python launcher
//! (`python -m nlgoals.gen`, which hands its arguments to the same parser).

use crate::config::{GenConfig, World};
use crate::dataset::RunOptions;
use crate::dataset::{part_shards, run, RunReport};
use crate::presets::{Preset, PRESETS};
use clap::{Args, Parser};
use gridworld::babyai::confound::Confound;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Flags of a generation run.
#[derive(Args, Clone, Debug)]
pub struct GenerateArgs {
    /// A named dataset: babyai-small (6 tasks, key<->red confound), babyai-play (13 tasks),
    /// tabletop-play (play episodes with language windows) or tabletop-lang (language windows).
    #[arg(long)]
    pub preset: Option<String>,
    /// Levels with optional weights, e.g. `BabyAI-GoToLocal-v0=2,BabyAI-PickupLoc-v0` (replaces the
    /// preset's).
    #[arg(long)]
    pub levels: Option<String>,
    /// Confounded type:colour pairs, e.g. `key:red`, or `none` (replaces the preset's).
    #[arg(long)]
    pub confound: Option<String>,
    /// Store a paraphrase of each mission (thesis Table 4.8 substitutions, seeded per episode).
    #[arg(long)]
    pub paraphrase: bool,
    /// Training episodes [default: the preset's; BabyAI 700000].
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Validation episodes [default: the preset's; BabyAI 40000].
    #[arg(long)]
    pub val_episodes: Option<u64>,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Training shards (a multiple of GPUs x loader workers shards evenly) [default: the
    /// preset's; BabyAI 16].
    #[arg(long)]
    pub shards: Option<u32>,
    /// Validation shards [default: in proportion to the training shards, at least 1].
    #[arg(long)]
    pub val_shards: Option<u32>,
    /// Also store rendered frames (foxglove.RawImage, rgb8) at this tile size, for viewing.
    #[arg(long, value_name = "TILE")]
    pub frames: Option<u32>,
    /// Tabletop: actions per play episode (tabletop-lang: per play attempt a window is cut from).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Tabletop: cameras to store, from rgb_static, depth_static, rgb_gripper, depth_gripper, or
    /// `none`.
    #[arg(long)]
    pub cameras: Option<String>,
    /// Tabletop: standard deviation of the noise on the experts' motion commands.
    #[arg(long)]
    pub action_noise: Option<f64>,
    /// Tabletop: CALVIN scenes to play in, e.g. `A,B,C` for the ABC→D split [default: D].
    /// Episode seeds are spread over them in turn.
    #[arg(long, value_name = "SCENES")]
    pub scene: Option<String>,
    /// Attempts per episode before giving up [default: the preset's; BabyAI 100, tabletop 1000].
    #[arg(long)]
    pub max_attempts: Option<u32>,
    /// Worker threads (0: every core). The output does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub workers: usize,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue an interrupted run, keeping the shards it finished.
    #[arg(long)]
    pub resume: bool,
    /// Split the dataset into this many parts (one per machine)...
    #[arg(long, default_value_t = 1)]
    pub num_parts: u32,
    /// ...and generate this one (0-based).
    #[arg(long, default_value_t = 0)]
    pub part: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_levels(spec: &str) -> Result<(Vec<String>, Vec<f64>), String> {
    let mut levels = Vec::new();
    let mut weights = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, w) = match item.split_once('=') {
            Some((n, w)) => (n, w.parse::<f64>().map_err(|e| format!("--levels: weight {w:?} of {n}: {e}"))?),
            None => (item, 1.0),
        };
        levels.push(name.to_string());
        weights.push(w);
    }
    Ok((levels, weights))
}

/// `--confound`'s pairs as the configuration stores them, parsed by the gridworld's one parser.
fn parse_confound(spec: &str) -> Result<Vec<[String; 2]>, String> {
    let confound: Confound = spec.parse().map_err(|e| format!("--confound: {e}"))?;
    Ok(confound.names())
}

impl GenerateArgs {
    /// The dataset configuration these flags describe (validated).
    pub fn config(&self) -> Result<GenConfig, String> {
        let mut config = match &self.preset {
            Some(name) => {
                let p = Preset::named(name).ok_or_else(|| {
                    let names: Vec<_> = PRESETS.iter().map(|p| p.name).collect();
                    format!("--preset: unknown preset {name:?} (known: {})", names.join(", "))
                })?;
                GenConfig::from_preset(&p)
            }
            // BABYAI_SMALL's settings with the given levels.
            None if self.levels.is_some() => {
                GenConfig { preset: None, ..GenConfig::from_preset(&PRESETS[0]) }
            }
            None => return Err("give --preset or --levels (see `gen-dataset levels`)".into()),
        };
        if let Some(spec) = &self.levels {
            let (levels, weights) = parse_levels(spec)?;
            config.weights = weights;
            match &mut config.world {
                World::BabyAi(b) => b.levels = levels,
                World::Tabletop(t) => t.tasks = levels,
            }
        }
        let babyai_flags = [
            ("confound", self.confound.is_some()),
            ("paraphrase", self.paraphrase),
            ("frames_tile_size", self.frames.is_some()),
        ];
        let tabletop_flags = [
            ("--steps", self.steps.is_some()),
            ("--cameras", self.cameras.is_some()),
            ("--action-noise", self.action_noise.is_some()),
            ("--scene", self.scene.is_some()),
        ];
        match &mut config.world {
            World::BabyAi(b) => {
                if let Some(spec) = &self.confound {
                    b.confound = parse_confound(spec)?;
                } else if self.preset.is_none() {
                    b.confound = Vec::new();
                }
                b.paraphrase = self.paraphrase;
                b.frames_tile_size = self.frames;
                if let Some((flag, _)) = tabletop_flags.iter().find(|(_, given)| *given) {
                    return Err(format!("{flag}: applies to the tabletop presets only"));
                }
            }
            World::Tabletop(t) => {
                if let Some((field, _)) = babyai_flags.iter().find(|(_, given)| *given) {
                    return Err(format!("{field}: applies to BabyAI datasets, not the tabletop"));
                }
                t.steps = self.steps.unwrap_or(t.steps);
                t.action_noise = self.action_noise.unwrap_or(t.action_noise);
                if let Some(spec) = &self.scene {
                    t.scenes =
                        spec.split(',').map(|c| c.trim().to_uppercase()).filter(|c| !c.is_empty()).collect();
                }
                if let Some(spec) = &self.cameras {
                    t.cameras = match spec.as_str() {
                        "none" => Vec::new(),
                        _ => {
                            spec.split(',').map(|c| c.trim().to_string()).filter(|c| !c.is_empty()).collect()
                        }
                    };
                }
            }
        }
        config.seed = self.seed;
        config.train_episodes = self.episodes.unwrap_or(config.train_episodes);
        config.val_episodes = self.val_episodes.unwrap_or(config.val_episodes);
        let preset_shards = (config.train_shards, config.val_shards);
        // The preset's shard count, capped for small datasets; a given count is checked as given.
        config.train_shards = self.shards.unwrap_or_else(|| {
            config.train_shards.min(u32::try_from(config.train_episodes.max(1)).unwrap_or(u32::MAX))
        });
        config.val_shards = self.val_shards.unwrap_or_else(|| {
            let (t, v) = (config.train_episodes.max(1), config.val_episodes);
            if v == 0 {
                0
            } else if (self.shards, self.episodes, self.val_episodes) == (None, None, None) {
                preset_shards.1
            } else {
                (v * config.train_shards as u64).div_ceil(t).clamp(1, v) as u32
            }
        });
        config.max_attempts = self.max_attempts.unwrap_or(config.max_attempts);
        config.validate()?;
        Ok(config)
    }

    /// The run options (output directory, resume, part, workers).
    pub fn run_options(&self) -> Result<RunOptions, String> {
        Ok(RunOptions {
            out: self.out.clone().ok_or("--out: give an output directory")?,
            resume: self.resume,
            part: self.part,
            num_parts: self.num_parts,
            workers: self.workers,
        })
    }
}

/// Parser for the flags alone (`argv[0]` is the program name).
#[derive(Parser, Debug)]
#[command(name = "gen-dataset", about = "Generate BabyAI bot demonstrations into MCAP shards")]
pub struct GenerateCli {
    /// The flags.
    #[command(flatten)]
    pub args: GenerateArgs,
}

/// Parse generation flags; the error is clap's message (usage included).
pub fn parse_generate_args<I: IntoIterator<Item = String>>(argv: I) -> Result<GenerateArgs, String> {
    GenerateCli::try_parse_from(argv).map(|c| c.args).map_err(|e| e.render().to_string())
}

/// Run a generation from parsed flags: a progress bar on stderr (unless `--quiet`) and a summary
/// line at the end.
pub fn generate(args: &GenerateArgs) -> Result<RunReport, String> {
    let config = args.config()?;
    let opts = args.run_options()?;
    let out = opts.out.clone();
    let total: u64 = part_shards(&config, args.part, args.num_parts.max(1))
        .iter()
        .map(|s| s.episodes.end - s.episodes.start)
        .sum();
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(total) };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {human_pos}/{human_len} demos  {per_sec}  ETA {eta}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    let t = std::time::Instant::now();
    let report = run(&config, &opts, &|n| bar.inc(n)).map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let dt = t.elapsed().as_secs_f64();
    eprintln!(
        "{}: wrote {} shards, kept {}, {} episodes in this part, {:.1} s ({:.0} demos/s)",
        out.display(),
        report.written.len(),
        report.kept.len(),
        report.episodes,
        dt,
        report.episodes as f64 / dt.max(1e-9)
    );
    if report.complete {
        eprintln!("dataset complete: {}", out.join("manifest.json").display());
    } else {
        eprintln!(
            "part {} of {} done; manifest.json is written when every part is",
            args.part, args.num_parts
        );
    }
    Ok(report)
}

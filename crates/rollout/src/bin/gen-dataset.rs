//! `gen-dataset`: generate a dataset of bot demonstrations into MCAP shards, and inspect one.
//!
//! `cargo run --release --bin gen-dataset -- --preset babyai-small --out data/babyai-small`

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use rollout::dataset::{finalize, part_shards, run, RunOptions};
use rollout::render::{frame_shape, render_state};
use rollout::{Dataset, Episode, GenConfig, Preset, PRESETS};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "gen-dataset", version, about = "Generate BabyAI bot demonstrations into MCAP shards")]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    generate: Generate,
}

#[derive(Subcommand)]
enum Command {
    /// Summarise a dataset or shard; show an episode, or write it as a PNG strip or a GIF.
    Inspect(Inspect),
    /// Check every shard of a generated directory and (re)write its manifest.json.
    Finalize {
        /// The dataset directory.
        dir: PathBuf,
    },
    /// List the presets and every level id.
    Levels,
}

#[derive(Args)]
struct Generate {
    /// A named dataset: babyai-small (6 tasks, key<->red confound) or babyai-play (13 tasks).
    #[arg(long)]
    preset: Option<String>,
    /// Levels with optional weights, e.g. `BabyAI-GoToLocal-v0=2,BabyAI-PickupLoc-v0` (replaces the
    /// preset's).
    #[arg(long)]
    levels: Option<String>,
    /// Confounded type:colour pairs, e.g. `key:red`, or `none` (replaces the preset's).
    #[arg(long)]
    confound: Option<String>,
    /// Store a paraphrase of each mission (thesis Table 4.8 substitutions, seeded per episode).
    #[arg(long)]
    paraphrase: bool,
    /// Training episodes [default: 700000].
    #[arg(long)]
    episodes: Option<u64>,
    /// Validation episodes [default: 40000].
    #[arg(long)]
    val_episodes: Option<u64>,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Training shards (a multiple of GPUs x loader workers shards evenly).
    #[arg(long, default_value_t = 16)]
    shards: u32,
    /// Validation shards [default: in proportion to the training shards, at least 1].
    #[arg(long)]
    val_shards: Option<u32>,
    /// Also store rendered frames (foxglove.RawImage, rgb8) at this tile size, for viewing.
    #[arg(long, value_name = "TILE")]
    frames: Option<u32>,
    /// Attempts per episode before giving up.
    #[arg(long, default_value_t = 100)]
    max_attempts: u32,
    /// Worker threads (0: every core). The output does not depend on it.
    #[arg(long, default_value_t = 0)]
    workers: usize,
    /// Output directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue an interrupted run, keeping the shards it finished.
    #[arg(long)]
    resume: bool,
    /// Split the dataset into this many parts (one per machine)...
    #[arg(long, default_value_t = 1)]
    num_parts: u32,
    /// ...and generate this one (0-based).
    #[arg(long, default_value_t = 0)]
    part: u32,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct Inspect {
    /// A dataset directory or a shard file.
    path: PathBuf,
    /// Show this episode (global index: train first, then val).
    #[arg(long)]
    episode: Option<usize>,
    /// Write the episode's frames side by side into this PNG.
    #[arg(long, requires = "episode")]
    png: Option<PathBuf>,
    /// Write the episode as an animated GIF.
    #[arg(long, requires = "episode")]
    gif: Option<PathBuf>,
    /// Tile size of the pictures.
    #[arg(long, default_value_t = 16)]
    tile: usize,
    /// Also check every shard's checksum against the manifest.
    #[arg(long)]
    verify: bool,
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

fn parse_confound(spec: &str) -> Result<Vec<[String; 2]>, String> {
    if spec == "none" {
        return Ok(Vec::new());
    }
    spec.split(',')
        .map(|p| match p.trim().split_once(':') {
            Some((t, c)) => Ok([t.to_string(), c.to_string()]),
            None => Err(format!("--confound: {p:?} is not type:colour (e.g. key:red) or none")),
        })
        .collect()
}

impl Generate {
    fn config(&self) -> Result<GenConfig, String> {
        let mut config = match &self.preset {
            Some(name) => {
                let p = Preset::named(name).ok_or_else(|| {
                    let names: Vec<_> = PRESETS.iter().map(|p| p.name).collect();
                    format!("--preset: unknown preset {name:?} (known: {})", names.join(", "))
                })?;
                GenConfig::from_preset(&p)
            }
            None if self.levels.is_some() => GenConfig {
                preset: None,
                levels: Vec::new(),
                weights: Vec::new(),
                confound: Vec::new(),
                ..GenConfig::from_preset(&PRESETS[0])
            },
            None => return Err("give --preset or --levels (see `gen-dataset levels`)".into()),
        };
        if let Some(spec) = &self.levels {
            (config.levels, config.weights) = parse_levels(spec)?;
        }
        if let Some(spec) = &self.confound {
            config.confound = parse_confound(spec)?;
        }
        config.paraphrase = self.paraphrase;
        config.seed = self.seed;
        config.train_episodes = self.episodes.unwrap_or(config.train_episodes);
        config.val_episodes = self.val_episodes.unwrap_or(config.val_episodes);
        config.train_shards = self.shards;
        config.val_shards = self.val_shards.unwrap_or_else(|| {
            let (t, v) = (config.train_episodes.max(1), config.val_episodes);
            if v == 0 {
                0
            } else {
                (v * self.shards as u64).div_ceil(t).clamp(1, v) as u32
            }
        });
        config.frames_tile_size = self.frames;
        config.max_attempts = self.max_attempts;
        config.validate()?;
        Ok(config)
    }

    fn run(&self) -> Result<(), String> {
        let out = self.out.clone().ok_or("--out: give an output directory")?;
        let config = self.config()?;
        let opts = RunOptions {
            out: out.clone(),
            resume: self.resume,
            part: self.part,
            num_parts: self.num_parts,
            workers: self.workers,
        };
        let total: u64 = part_shards(&config, self.part, self.num_parts.max(1))
            .iter()
            .map(|s| s.episodes.end - s.episodes.start)
            .sum();
        let bar = if self.quiet { ProgressBar::hidden() } else { ProgressBar::new(total) };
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
                self.part, self.num_parts
            );
        }
        Ok(())
    }
}

fn write_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| format!("{}: {e}", path.display()))?;
    w.write_image_data(rgb).map_err(|e| format!("{}: {e}", path.display()))
}

fn frames(ep: &Episode, tile: usize) -> Vec<Vec<u8>> {
    let mut r = gridworld::Renderer::new();
    (0..=ep.len()).map(|t| render_state(&mut r, ep, t, tile).to_vec()).collect()
}

/// Frames side by side, 2-pixel white gaps.
fn strip(ep: &Episode, tile: usize) -> (usize, usize, Vec<u8>) {
    let (h, w) = frame_shape(ep, tile);
    let fs = frames(ep, tile);
    let gap = 2;
    let width = fs.len() * w + (fs.len() - 1) * gap;
    let mut out = vec![255u8; width * h * 3];
    for (k, f) in fs.iter().enumerate() {
        for y in 0..h {
            let o = (y * width + k * (w + gap)) * 3;
            out[o..o + w * 3].copy_from_slice(&f[y * w * 3..(y + 1) * w * 3]);
        }
    }
    (width, h, out)
}

fn write_gif(path: &Path, ep: &Episode, tile: usize) -> Result<(), String> {
    let (h, w) = frame_shape(ep, tile);
    let err = |e: gif::EncodingError| format!("{}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[]).map_err(err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(err)?;
    for f in frames(ep, tile) {
        let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &f, 10);
        frame.delay = 40;
        enc.write_frame(&frame).map_err(err)?;
    }
    Ok(())
}

const ACTIONS: [&str; 7] = ["left", "right", "forward", "pickup", "drop", "toggle", "done"];

fn inspect(args: &Inspect) -> Result<(), String> {
    let ds = Dataset::open(&args.path).map_err(|e| e.to_string())?;
    if args.verify {
        ds.verify().map_err(|e| e.to_string())?;
        println!("checksums: all {} shards match the manifest", ds.shards().len());
    }
    let Some(i) = args.episode else {
        println!("{}: {} episodes in {} shards", args.path.display(), ds.len(), ds.shards().len());
        if let Some(m) = ds.manifest() {
            println!("generator {} (git {}), config {}", m.crate_version, m.git_revision, m.config.to_json());
            let bytes: u64 = m.splits.values().flat_map(|s| &s.shards).map(|s| s.bytes).sum();
            println!("size on disk: {:.1} MB", bytes as f64 / 1e6);
            for (name, s) in &m.splits {
                println!(
                    "{name}: {} episodes, {} states, length mean {:.2} sd {:.2} min {} max {}",
                    s.episodes, s.states, s.length.mean, s.length.std, s.length.min, s.length.max
                );
                for (task, n) in m.tasks.iter().zip(&s.task_histogram) {
                    println!("  {task:<28} {n}");
                }
            }
        } else {
            let meta = ds.shards()[0].meta();
            println!(
                "shard {} of {} ({}), episodes {}.., tasks {:?}",
                meta.shard, meta.num_shards, meta.split, meta.first_episode, meta.tasks
            );
        }
        return Ok(());
    };
    let ep = ds.episode(i).map_err(|e| e.to_string())?;
    println!(
        "episode {i}: {} #{} task {} ({}), seed {}, retries {}, {} actions, success {}",
        ep.split, ep.index, ep.task, ep.level, ep.seed, ep.retries, ep.length, ep.success
    );
    println!("mission: {}", ep.mission);
    if !ep.paraphrase.is_empty() {
        println!("paraphrase: {}", ep.paraphrase);
    }
    let acts: Vec<_> = ep.actions.iter().map(|&a| ACTIONS[a as usize]).collect();
    println!("actions: {}", acts.join(" "));
    println!("rewards: {:?}", ep.rewards);
    if let Some(a) = ep.post_action {
        println!("post-success action: {}", ACTIONS.get(a as usize).unwrap_or(&"?"));
    }
    if let Some(p) = &args.png {
        let (w, h, px) = strip(&ep, args.tile);
        write_png(p, w, h, &px)?;
        println!("wrote {}", p.display());
    }
    if let Some(g) = &args.gif {
        write_gif(g, &ep, args.tile)?;
        println!("wrote {}", g.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Inspect(args)) => inspect(args),
        Some(Command::Finalize { dir }) => finalize(dir).map(|_| ()).map_err(|e| e.to_string()),
        Some(Command::Levels) => {
            for p in PRESETS {
                println!("preset {}: {}", p.name, p.levels.join(", "));
            }
            for id in gridworld::babyai::levels::level_ids() {
                println!("{id}");
            }
            Ok(())
        }
        None => cli.generate.run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

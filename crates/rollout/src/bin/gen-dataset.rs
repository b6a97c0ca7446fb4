//! `gen-dataset`: generate a dataset of bot demonstrations or tabletop play into MCAP shards, and
//! inspect one.
//!
//! `cargo run --release --bin gen-dataset -- --preset babyai-small --out data/babyai-small`
//! `cargo run --release --bin gen-dataset -- --preset tabletop-play --episodes 8 --out data/play`

use clap::{Args, Parser, Subcommand};
use rollout::babyai::render::{frame_shape, render_state};
use rollout::cli::{generate, GenerateArgs};
use rollout::dataset::finalize;
use rollout::shard::ChunkBuffer;
use rollout::tabletop::TABLETOP_SCHEMA;
use rollout::{Dataset, Episode, TabletopRecord, PRESETS};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "gen-dataset",
    version,
    about = "Generate BabyAI bot demonstrations or tabletop play into MCAP shards"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    generate: GenerateArgs,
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
    /// List the presets, every BabyAI level id and every tabletop task.
    Levels,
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
    /// Tile size of the pictures, in 1..=64.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u16).range(1..=64))]
    tile: u16,
    /// Also check every shard's checksum against the manifest.
    #[arg(long)]
    verify: bool,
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
        if let Some(stats) = ds.manifest().and_then(|m| m.statistics.as_ref()) {
            println!("statistics over {} training states:", stats.states);
            println!("  robot_obs mean {:.3?}", stats.robot_obs.mean);
            println!("  robot_obs std  {:.3?}", stats.robot_obs.std);
            println!("  rel_actions min {:.2?} max {:.2?}", stats.rel_actions.min, stats.rel_actions.max);
        }
        return Ok(());
    };
    if ds.shards()[0].episode_schema() == TABLETOP_SCHEMA {
        return inspect_tabletop(&ds, i, args);
    }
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
        let (w, h, px) = strip(&ep, args.tile.into());
        write_png(p, w, h, &px)?;
        println!("wrote {}", p.display());
    }
    if let Some(g) = &args.gif {
        write_gif(g, &ep, args.tile.into())?;
        println!("wrote {}", g.display());
    }
    Ok(())
}

/// Show tabletop episode `i`; `--png` writes up to 16 static-camera frames side by side.
fn inspect_tabletop(ds: &Dataset, i: usize, args: &Inspect) -> Result<(), String> {
    if args.gif.is_some() {
        return Err("--gif: tabletop episodes are shown with --png (static camera frames)".into());
    }
    let (s, k) = ds.locate(i).ok_or_else(|| format!("episode {i} out of range ({} episodes)", ds.len()))?;
    let shard = &ds.shards()[s];
    let mut buf = ChunkBuffer::default();
    let rec: TabletopRecord = shard.record_with(k, &mut buf).map_err(|e| e.to_string())?;
    let ep = &rec.episode;
    println!(
        "episode {i}: {} #{} task {} ({}), seed {}, retries {}, {} actions, success {}",
        ep.split, ep.index, ep.task, ep.level, ep.seed, ep.retries, ep.length, ep.success
    );
    if !ep.instruction.is_empty() {
        println!("instruction: {} (frames {}.. of the play of its seed)", ep.instruction, ep.window_start);
    }
    for a in 0..ep.ann_start.len() {
        println!(
            "  window [{}, {}] {}: {}",
            ep.ann_start[a], ep.ann_end[a], ep.ann_task[a], ep.ann_instruction[a]
        );
    }
    let solved = ep.seg_solved.iter().filter(|&&x| x).count();
    if !ep.seg_task.is_empty() {
        println!("expert attempts: {} ({solved} solved): {}", ep.seg_task.len(), ep.seg_task.join(" "));
    }
    println!("images: {}", shard.meta().image_topics.join(" "));
    if let Some(p) = &args.png {
        let images = shard.images(k, "/rgb_static", &mut buf).map_err(|e| e.to_string())?;
        let n = images.len().min(16);
        let picks: Vec<usize> = (0..n).map(|j| j * (images.len() - 1) / (n - 1).max(1)).collect();
        let (w, h) = (images[0].width as usize, images[0].height as usize);
        let gap = 2;
        let width = n * w + (n - 1) * gap;
        let mut out = vec![255u8; width * h * 3];
        for (j, &t) in picks.iter().enumerate() {
            for y in 0..h {
                let o = (y * width + j * (w + gap)) * 3;
                out[o..o + w * 3].copy_from_slice(&images[t].data[y * w * 3..(y + 1) * w * 3]);
            }
        }
        write_png(p, width, h, &out)?;
        println!("wrote {} (frames {picks:?})", p.display());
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
                println!("preset {}: {}", p.name, p.tasks.join(", "));
            }
            for id in gridworld::babyai::levels::level_ids() {
                println!("{id}");
            }
            for name in tabletop::oracle::TASK_NAMES {
                println!("{name}");
            }
            Ok(())
        }
        None => generate(&cli.generate).map(|_| ()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            // As clap's own usage errors: the options, or the files they point at, are at fault.
            ExitCode::from(2)
        }
    }
}

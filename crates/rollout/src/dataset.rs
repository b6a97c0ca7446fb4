//! A dataset on disk: a directory of shards with `config.json` (written first) and
//! `manifest.json` (written last, once every shard exists). Generation ([`run`]) is resumable and
//! can be split into parts for several machines; reading ([`Dataset`]) maps the shards.

use crate::atomic::{remove_temp_files, write_atomic};
use crate::babyai::{Episode, ReplaySource};
use crate::config::{GenConfig, ShardSpec, World};
use crate::generate::episode_into;
use crate::plan::DatasetPlan;
use crate::record::Record;
use crate::shard::{ChunkBuffer, DataError, IndexEntry, Shard, ShardMeta, ShardWriter};
use crate::source::{EpisodeSource, SourceError};
use crate::tabletop::statistics::statistics;
use crate::tabletop::{TabletopSource, TabletopStatistics};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// File holding the configuration of the dataset being generated.
pub const CONFIG_FILE: &str = "config.json";
/// File written when the dataset is complete.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Git revision the crate was built from.
pub const GIT_REVISION: &str = env!("NLGOALS_GIT_REVISION");
/// Episodes generated in parallel before they are written in order (records with camera frames:
/// one per worker, as each holds hundreds of megabytes).
const BATCH: u64 = 512;

/// Why generation stopped.
#[derive(Debug)]
pub enum GenError {
    /// A bad configuration or option (names the field).
    Config(String),
    /// The output directory holds something incompatible.
    Conflict(String),
    /// A file could not be read or written.
    Io(PathBuf, std::io::Error),
    /// The episode source failed.
    Source(SourceError),
    /// A shard on disk is damaged.
    Data(DataError),
}

impl fmt::Display for GenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(m) | Self::Conflict(m) => f.write_str(m),
            Self::Io(p, e) => write!(f, "{}: {e}", p.display()),
            Self::Source(e) => write!(f, "generation failed: {e}"),
            Self::Data(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for GenError {}

impl From<DataError> for GenError {
    fn from(e: DataError) -> Self {
        Self::Data(e)
    }
}

/// Options of one generation run that do not change the dataset's bytes.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Continue an interrupted run: keep the shards already written.
    pub resume: bool,
    /// This machine's part, `0..num_parts`.
    pub part: u32,
    /// Parts the dataset is split into (shard `j` belongs to part `j % num_parts`).
    pub num_parts: u32,
    /// Worker threads (0: all cores).
    pub workers: usize,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// Shards written by this run.
    pub written: Vec<String>,
    /// Shards found complete and kept (`--resume`).
    pub kept: Vec<String>,
    /// Episodes in this part's shards.
    pub episodes: u64,
    /// Whether the dataset is complete and `manifest.json` was written.
    pub complete: bool,
}

/// The shards of `part` out of `num_parts`.
pub fn part_shards(config: &GenConfig, part: u32, num_parts: u32) -> Vec<ShardSpec> {
    let all = config.shards();
    all.into_iter().enumerate().filter(|(j, _)| *j as u32 % num_parts == part).map(|(_, s)| s).collect()
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> GenError + '_ {
    move |e| GenError::Io(path.to_path_buf(), e)
}

/// Generate this run's part of the dataset into `opts.out`. `progress` is called with the number
/// of episodes just finished (kept shards count too). Writes `manifest.json` when the dataset is
/// complete.
pub fn run(
    config: &GenConfig,
    opts: &RunOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunReport, GenError> {
    run_from(config, opts, None, progress)
}

/// [`run`] for a BabyAI configuration with the episodes taken from `episodes` (an import)
/// instead of played: each episode index gets the stored episode of the (task, seed) its plan
/// draws, so a dataset's own episodes rebuild its shards. An episode the plan never reaches is
/// an error, as is a plan episode with no stored episode.
pub fn import_babyai(
    config: &GenConfig,
    opts: &RunOptions,
    episodes: Vec<Episode>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunReport, GenError> {
    let n = episodes.len() as u64;
    let planned = config.train_episodes + config.val_episodes;
    if n != planned {
        return Err(GenError::Config(format!(
            "{n} episodes given, but the configuration plans {planned} ({} train, {} val)",
            config.train_episodes, config.val_episodes
        )));
    }
    run_from(config, opts, Some(episodes), progress)
}

fn run_from(
    config: &GenConfig,
    opts: &RunOptions,
    imported: Option<Vec<Episode>>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunReport, GenError> {
    config.validate().map_err(GenError::Config)?;
    if opts.num_parts == 0 || opts.part >= opts.num_parts {
        return Err(GenError::Config(format!(
            "part {} of {}: need 0 <= part < num_parts",
            opts.part, opts.num_parts
        )));
    }
    let plan = config.plan().map_err(GenError::Config)?;
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    let specs = part_shards(config, opts.part, opts.num_parts);
    check_config_file(config, opts, &specs)?;

    let mut report = RunReport::default();
    let mut todo = Vec::new();
    for spec in specs {
        let path = opts.out.join(spec.file_name());
        report.episodes += spec.episodes.end - spec.episodes.start;
        remove_temp_files(&path).map_err(io(&path))?;
        if path.exists() {
            // --resume (checked above): a shard is complete iff it exists, thanks to atomic writes;
            // still make sure it opens and was made by this configuration.
            let shard = Shard::open(&path)?;
            shard.check_is(&shard_meta(config, &spec)).map_err(|e| GenError::Conflict(e.to_string()))?;
            progress(shard.len() as u64);
            report.kept.push(spec.file_name());
        } else {
            todo.push((spec, path));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.workers)
        .build()
        .map_err(|e| GenError::Config(format!("workers: {e}")))?;
    match (&config.world, imported) {
        (World::BabyAi(b), None) => {
            let source = b.source().map_err(GenError::Config)?;
            write_shards(config, &source, &plan, &todo, &pool, progress)?
        }
        (World::BabyAi(b), Some(episodes)) => {
            let inner = b.source().map_err(GenError::Config)?;
            let source = ReplaySource::new(inner, episodes).map_err(GenError::Config)?;
            write_shards(config, &source, &plan, &todo, &pool, progress).map_err(|e| match e {
                GenError::Source(SourceError::NoSuccess { task, episode, .. }) => GenError::Config(format!(
                    "the plan's episode {episode} ({task}) has no stored episode of any seed it draws: \
                     the episodes come from another configuration"
                )),
                other => other,
            })?
        }
        (World::Tabletop(_), Some(_)) => {
            return Err(GenError::Config("importing episodes is for BabyAI datasets".into()));
        }
        (World::Tabletop(t), None) => {
            let source = TabletopSource::new(t).map_err(|e| GenError::Config(e.to_string()))?;
            write_shards(config, &source, &plan, &todo, &pool, progress)?
        }
    }
    report.written = todo.iter().map(|(s, _)| s.file_name()).collect();
    let all_present = config.shards().iter().all(|s| opts.out.join(s.file_name()).exists());
    if all_present {
        finalize(&opts.out)?;
        report.complete = true;
    }
    Ok(report)
}

/// Generate and write the shards `todo` on `pool`.
fn write_shards<S: EpisodeSource + Sync>(
    config: &GenConfig,
    source: &S,
    plan: &DatasetPlan,
    todo: &[(ShardSpec, PathBuf)],
    pool: &rayon::ThreadPool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(), GenError> {
    pool.install(|| {
        todo.par_iter().try_for_each(|(spec, path)| {
            let bytes = shard_bytes(config, source, plan, spec, progress)?;
            write_atomic(path, &bytes).map_err(io(path))
        })
    })
}

/// `config.json`: written by the first run; later runs (resumes, other parts) must match it.
fn check_config_file(config: &GenConfig, opts: &RunOptions, specs: &[ShardSpec]) -> Result<(), GenError> {
    let path = opts.out.join(CONFIG_FILE);
    let started = specs.iter().any(|s| opts.out.join(s.file_name()).exists());
    if started && !opts.resume {
        return Err(GenError::Conflict(format!(
            "{} already holds shards of this dataset; pass --resume to continue it or choose another --out",
            opts.out.display()
        )));
    }
    if path.exists() {
        let existing = read_config(&path)?;
        if existing != *config {
            return Err(GenError::Conflict(format!(
                "{} holds a different configuration ({}); choose another --out",
                path.display(),
                config_difference(&existing, config)
            )));
        }
    } else {
        let text = serde_json::to_string_pretty(config).expect("config serialises") + "\n";
        write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    }
    Ok(())
}

/// A dataset's `config.json`.
fn read_config(path: &Path) -> Result<GenConfig, GenError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text)
        .and_then(GenConfig::from_stored)
        .map_err(|e| GenError::Conflict(format!("{}: not a generator configuration ({e})", path.display())))
}

/// The fields two configurations differ in, the world's settings named by their own names.
fn config_difference(a: &GenConfig, b: &GenConfig) -> String {
    fn fields(c: &GenConfig) -> serde_json::Map<String, serde_json::Value> {
        let serde_json::Value::Object(mut m) = serde_json::to_value(c).expect("json") else {
            unreachable!("a configuration is an object")
        };
        if let Some(serde_json::Value::Object(world)) = m.remove("world") {
            for (kind, settings) in world {
                m.insert("world".into(), kind.into());
                if let serde_json::Value::Object(settings) = settings {
                    m.extend(settings);
                }
            }
        }
        m
    }
    let (a, b) = (fields(a), fields(b));
    let differing: Vec<&str> =
        a.iter().filter(|(k, v)| b.get(*k) != Some(v)).map(|(k, _)| k.as_str()).collect();
    format!("fields differing: {}", differing.join(", "))
}

/// What shard `spec` of `config` says about itself, written by this build.
fn shard_meta(config: &GenConfig, spec: &ShardSpec) -> ShardMeta {
    ShardMeta {
        split: spec.split.name().to_string(),
        shard: spec.shard,
        num_shards: spec.num_shards,
        first_episode: spec.episodes.start,
        episodes: spec.episodes.end - spec.episodes.start,
        tasks: config.tasks().to_vec(),
        config: config.to_json(),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        git_revision: GIT_REVISION.to_string(),
        frames_tile_size: config.frames_tile_size(),
        image_topics: config.image_topics(),
    }
}

/// The bytes of one shard: episodes generated in parallel batches, written in order.
pub fn shard_bytes<S: EpisodeSource + Sync>(
    config: &GenConfig,
    source: &S,
    plan: &DatasetPlan,
    spec: &ShardSpec,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<u8>, GenError> {
    let meta = shard_meta(config, spec);
    let mut writer = ShardWriter::new::<S::Record>(&meta).map_err(GenError::Config)?;
    // Renders (BabyAI frames) or hands over (the tabletop's cameras) each record's image streams.
    let mut imager = source.clone();
    let mut batch: Vec<S::Record> = Vec::new();
    let batch_size = if meta.image_topics.is_empty() { BATCH } else { rayon::current_num_threads() as u64 };
    let mut start = spec.episodes.start;
    while start < spec.episodes.end {
        let end = (start + batch_size).min(spec.episodes.end);
        batch.resize_with((end - start) as usize, S::Record::default);
        batch
            .par_iter_mut()
            .enumerate()
            .try_for_each_init(
                || source.clone(),
                |src, (k, ep)| episode_into(src, plan, spec.split, start + k as u64, ep),
            )
            .map_err(GenError::Source)?;
        for ep in &batch {
            writer.write(ep, imager.image_streams(ep)).map_err(GenError::Config)?;
        }
        progress(end - start);
        start = end;
    }
    writer.finish().map_err(GenError::Config)
}

/// One shard in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardEntry {
    /// File name, relative to the dataset directory.
    pub file: String,
    /// Index of its first episode in the split.
    pub first_episode: u64,
    /// Episodes in it.
    pub episodes: u64,
    /// File size.
    pub bytes: u64,
    /// SHA-256 of the file, hex.
    pub sha256: String,
}

/// Episode-length statistics (in actions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LengthStats {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Shortest.
    pub min: u32,
    /// Longest.
    pub max: u32,
    /// Episodes by length: entry `n` counts episodes of `n` actions.
    pub histogram: Vec<u64>,
}

/// One split in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitSummary {
    /// Episodes.
    pub episodes: u64,
    /// States stored (`length + 1` per episode).
    pub states: u64,
    /// Successful episodes.
    pub successes: u64,
    /// Episodes per task id.
    pub task_histogram: Vec<u64>,
    /// Lengths.
    pub length: LengthStats,
    /// Its shards, in order.
    pub shards: Vec<ShardEntry>,
}

/// `manifest.json`: what the dataset is and how to check it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `nlgoals-episodes`.
    pub format: String,
    /// Shard layout version.
    pub format_version: u32,
    /// Crate version of the generator.
    pub crate_version: String,
    /// Git revision of the generator.
    pub git_revision: String,
    /// Task names, task id = index.
    pub tasks: Vec<String>,
    /// The generator configuration (either stored layout is read).
    #[serde(deserialize_with = "crate::config::deserialize_stored")]
    pub config: GenConfig,
    /// `train` and `val`.
    pub splits: BTreeMap<String, SplitSummary>,
    /// Normalisation statistics of the training split (tabletop datasets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub statistics: Option<TabletopStatistics>,
}

fn sha256_file(path: &Path) -> Result<(u64, String), GenError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let digest = Sha256::digest(&bytes);
    Ok((bytes.len() as u64, digest.iter().map(|b| format!("{b:02x}")).collect()))
}

/// A split's figures from its shards' indexes (`shards` are `entries`' files, opened), with
/// `entries` as its shard list. Every index task is below `tasks` (`Shard::open` checks it).
fn split_summary(shards: &[&Shard], entries: Vec<ShardEntry>, tasks: usize) -> SplitSummary {
    let listed = entries;
    let entries: Vec<&IndexEntry> = shards.iter().flat_map(|s| s.index()).collect();
    let n = entries.len() as u64;
    let mut task_histogram = vec![0; tasks];
    let mut histogram = Vec::new();
    let (mut sum, mut sq) = (0f64, 0f64);
    for e in &entries {
        task_histogram[e.task as usize] += 1;
        let l = e.length as usize;
        if histogram.len() <= l {
            histogram.resize(l + 1, 0);
        }
        histogram[l] += 1;
        sum += e.length as f64;
        sq += (e.length as f64).powi(2);
    }
    let mean = if n > 0 { sum / n as f64 } else { 0.0 };
    let var = if n > 0 { (sq / n as f64 - mean * mean).max(0.0) } else { 0.0 };
    SplitSummary {
        episodes: n,
        states: entries.iter().map(|e| e.length as u64 + 1).sum(),
        successes: entries.iter().filter(|e| e.success).count() as u64,
        task_histogram,
        length: LengthStats {
            mean,
            std: var.sqrt(),
            min: entries.iter().map(|e| e.length).min().unwrap_or(0),
            max: entries.iter().map(|e| e.length).max().unwrap_or(0),
            histogram,
        },
        shards: listed,
    }
}

/// Check the manifest's figures for one split (`summary`, under `splits.<split>`) against its
/// shards: counts, successes, the task histogram, the length statistics and each file's size.
/// An error names the manifest field and both values.
fn check_split(
    mpath: &Path,
    root: &Path,
    split: &str,
    summary: &SplitSummary,
    shards: &[&Shard],
    tasks: usize,
) -> Result<(), DataError> {
    let field = |name: &str, listed: String, found: String| {
        DataError::new(mpath, None, format!("splits.{split}.{name} is {listed}; the shards hold {found}"))
    };
    if summary.task_histogram.len() != tasks {
        return Err(field(
            "task_histogram",
            format!("{} entries", summary.task_histogram.len()),
            format!("{tasks} tasks"),
        ));
    }
    let mut next = summary.shards.first().map_or(0, |e| e.first_episode);
    for (k, e) in summary.shards.iter().enumerate() {
        if e.first_episode != next {
            return Err(field(
                &format!("shards[{k}].first_episode"),
                e.first_episode.to_string(),
                format!("episodes from {next} (the previous shard ends there)"),
            ));
        }
        next = e.first_episode.saturating_add(e.episodes);
        let path = root.join(&e.file);
        let size = std::fs::metadata(&path)
            .map_err(|err| DataError::new(&path, None, format!("cannot stat ({err})")))?
            .len();
        if size != e.bytes {
            return Err(field(
                &format!("shards[{k}].bytes"),
                e.bytes.to_string(),
                format!("{size} bytes in {}", e.file),
            ));
        }
    }
    let want = split_summary(shards, summary.shards.clone(), tasks);
    let counts = [
        ("episodes", summary.episodes, want.episodes),
        ("states", summary.states, want.states),
        ("successes", summary.successes, want.successes),
        ("length.min", summary.length.min.into(), want.length.min.into()),
        ("length.max", summary.length.max.into(), want.length.max.into()),
    ];
    for (name, listed, found) in counts {
        if listed != found {
            return Err(field(name, listed.to_string(), found.to_string()));
        }
    }
    if summary.task_histogram != want.task_histogram {
        return Err(field(
            "task_histogram",
            format!("{:?}", summary.task_histogram),
            format!("{:?}", want.task_histogram),
        ));
    }
    if summary.length.histogram != want.length.histogram {
        return Err(field(
            "length.histogram",
            format!("{:?}", summary.length.histogram),
            format!("{:?}", want.length.histogram),
        ));
    }
    // The same sums in the same order: equal up to the JSON round trip, which is exact for f64.
    for (name, listed, found) in [
        ("length.mean", summary.length.mean, want.length.mean),
        ("length.std", summary.length.std, want.length.std),
    ] {
        if (listed - found).abs() > 1e-9 * found.abs().max(1.0) || listed.is_nan() {
            return Err(field(name, listed.to_string(), found.to_string()));
        }
    }
    Ok(())
}

/// Check every shard of the dataset in `out` and write `manifest.json`.
pub fn finalize(out: &Path) -> Result<Manifest, GenError> {
    let config = read_config(&out.join(CONFIG_FILE))?;
    let mut splits = BTreeMap::new();
    let mut generator = None;
    for split in ["train", "val"] {
        let mut shards = Vec::new();
        for spec in config.shards().into_iter().filter(|s| s.split.name() == split) {
            let file = out.join(spec.file_name());
            if !file.exists() {
                return Err(GenError::Conflict(format!(
                    "{} is missing: the dataset is not complete (run the remaining parts, or --resume)",
                    file.display()
                )));
            }
            let shard = Shard::open(&file)?;
            shard.check_is(&shard_meta(&config, &spec)).map_err(|e| GenError::Conflict(e.to_string()))?;
            if shard.meta().tasks != config.tasks() {
                return Err(GenError::Conflict(format!(
                    "{}: task list differs from the configuration's",
                    file.display()
                )));
            }
            generator.get_or_insert((shard.meta().crate_version.clone(), shard.meta().git_revision.clone()));
            let (bytes, sha256) = sha256_file(&file)?;
            let entry = ShardEntry {
                file: spec.file_name(),
                first_episode: spec.episodes.start,
                episodes: shard.len() as u64,
                bytes,
                sha256,
            };
            shards.push((shard, entry));
        }
        if !shards.is_empty() {
            let opened: Vec<&Shard> = shards.iter().map(|(s, _)| s).collect();
            let entries = shards.iter().map(|(_, e)| e.clone()).collect();
            splits.insert(split.to_string(), split_summary(&opened, entries, config.tasks().len()));
        }
    }
    let (crate_version, git_revision) = generator.unwrap_or_default();
    let statistics = match &config.world {
        World::BabyAi(_) => None,
        // No training states, no statistics (min/max of nothing would be infinite, which JSON
        // cannot hold).
        World::Tabletop(_) if config.train_episodes == 0 => None,
        World::Tabletop(_) => {
            let files: Vec<PathBuf> = splits
                .get("train")
                .map_or_else(Vec::new, |s| s.shards.iter().map(|e| out.join(&e.file)).collect());
            let shards = files.iter().map(|f| Shard::open(f)).collect::<Result<Vec<_>, _>>()?;
            Some(statistics(&shards.iter().collect::<Vec<_>>())?)
        }
    };
    let manifest = Manifest {
        format: "nlgoals-episodes".into(),
        format_version: crate::shard::FORMAT_VERSION,
        crate_version,
        git_revision,
        tasks: config.tasks().to_vec(),
        config,
        splits,
        statistics,
    };
    let text = serde_json::to_string_pretty(&manifest).expect("manifest serialises") + "\n";
    let path = out.join(MANIFEST_FILE);
    write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    Ok(manifest)
}

/// A dataset opened for reading: every shard mapped, episodes numbered train first, then val.
#[derive(Debug)]
pub struct Dataset {
    root: PathBuf,
    manifest: Option<Manifest>,
    shards: Vec<Shard>,
    starts: Vec<usize>,
    tasks: Vec<String>,
}

impl Dataset {
    /// Open a dataset directory (needs `manifest.json`) or a single shard file; every figure of the
    /// manifest but the checksums ([`Dataset::verify`]) is checked against the shards.
    pub fn open(path: &Path) -> Result<Self, DataError> {
        let (manifest, files) = if path.is_dir() {
            let mpath = path.join(MANIFEST_FILE);
            let text = std::fs::read_to_string(&mpath).map_err(|e| {
                DataError::new(
                    &mpath,
                    None,
                    format!(
                        "cannot read ({e}); the dataset is incomplete or this is not a dataset directory"
                    ),
                )
            })?;
            let m: Manifest = serde_json::from_str(&text)
                .map_err(|e| DataError::new(&mpath, None, format!("not a dataset manifest ({e})")))?;
            let files: Vec<PathBuf> =
                m.splits.values().flat_map(|s| &s.shards).map(|s| path.join(&s.file)).collect();
            if files.is_empty() {
                return Err(DataError::new(&mpath, None, "splits lists no shards"));
            }
            (Some(m), files)
        } else {
            (None, vec![path.to_path_buf()])
        };
        let shards = files.iter().map(|f| Shard::open(f)).collect::<Result<Vec<_>, _>>()?;
        if let Some(m) = &manifest {
            let entries = m.splits.iter().flat_map(|(split, s)| s.shards.iter().map(move |e| (split, e)));
            for (shard, (split, e)) in shards.iter().zip(entries) {
                let meta = shard.meta();
                if (meta.split.as_str(), meta.first_episode, meta.episodes)
                    != (split.as_str(), e.first_episode, e.episodes)
                {
                    return Err(DataError::new(
                        shard.path(),
                        None,
                        format!(
                            "holds {} episodes {}.. x{}, the manifest lists {split} episodes {}.. x{}",
                            meta.split, meta.first_episode, meta.episodes, e.first_episode, e.episodes
                        ),
                    ));
                }
            }
        }
        let tasks = match &manifest {
            Some(m) => m.tasks.clone(),
            None => shards[0].meta().tasks.clone(),
        };
        if let Some(s) = shards.iter().find(|s| s.meta().tasks != tasks) {
            return Err(DataError::new(s.path(), None, "task list differs from the manifest's"));
        }
        if let Some(m) = &manifest {
            let mpath = path.join(MANIFEST_FILE);
            if m.tasks != m.config.tasks() {
                return Err(DataError::new(&mpath, None, "tasks differs from config's task list"));
            }
            let mut rest = shards.as_slice();
            for (split, summary) in &m.splits {
                let (mine, others) = rest.split_at(summary.shards.len());
                rest = others;
                let mine: Vec<&Shard> = mine.iter().collect();
                check_split(&mpath, path, split, summary, &mine, tasks.len())?;
            }
        }
        let mut starts = vec![0];
        for s in &shards {
            starts.push(starts.last().expect("nonempty") + s.len());
        }
        Ok(Self { root: path.to_path_buf(), manifest, shards, starts, tasks })
    }

    /// The path it was opened from.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The manifest (none for a single shard).
    pub fn manifest(&self) -> Option<&Manifest> {
        self.manifest.as_ref()
    }

    /// Task names.
    pub fn tasks(&self) -> &[String] {
        &self.tasks
    }

    /// The shards, train first.
    pub fn shards(&self) -> &[Shard] {
        &self.shards
    }

    /// Number of episodes.
    pub fn len(&self) -> usize {
        *self.starts.last().expect("nonempty")
    }

    /// Whether there are no episodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (shard, position in shard) of episode `i`.
    pub fn locate(&self, i: usize) -> Option<(usize, usize)> {
        if i >= self.len() {
            return None;
        }
        let s = self.starts.partition_point(|&st| st <= i) - 1;
        Some((s, i - self.starts[s]))
    }

    /// Index row and split of episode `i`.
    pub fn entry(&self, i: usize) -> Option<(&str, IndexEntry)> {
        self.locate(i).map(|(s, k)| (self.shards[s].meta().split.as_str(), self.shards[s].index()[k]))
    }

    /// Decode episode `i`.
    pub fn episode(&self, i: usize) -> Result<Episode, DataError> {
        self.record(i)
    }

    /// Decode record `i` (the `/episodes` message; an error if the dataset holds another kind).
    pub fn record<R: Record>(&self, i: usize) -> Result<R, DataError> {
        let (s, k) = self.locate(i).ok_or_else(|| {
            DataError::new(&self.root, None, format!("episode {i} out of range ({} episodes)", self.len()))
        })?;
        self.shards[s].record_with(k, &mut ChunkBuffer::default())
    }

    /// Compare every shard's SHA-256 (and size) with the manifest. Opening has already checked
    /// every other figure of the manifest against the shards (counts, successes, task and length
    /// histograms, length statistics, file sizes, contiguous episode ranges).
    pub fn verify(&self) -> Result<(), DataError> {
        let Some(m) = &self.manifest else { return Ok(()) };
        for entry in m.splits.values().flat_map(|s| &s.shards) {
            let path = self.root.join(&entry.file);
            let (bytes, sha) =
                sha256_file(&path).map_err(|e| DataError::new(&path, None, format!("cannot hash ({e})")))?;
            if (bytes, sha.as_str()) != (entry.bytes, entry.sha256.as_str()) {
                return Err(DataError::new(
                    &path,
                    None,
                    format!(
                        "checksum mismatch: {bytes} bytes sha256 {sha}, the manifest says {} bytes {}",
                        entry.bytes, entry.sha256
                    ),
                ));
            }
        }
        Ok(())
    }
}

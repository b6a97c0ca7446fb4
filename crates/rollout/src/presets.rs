//! The thesis' datasets as presets (reference spec §3.1): task lists in task-id order and the
//! confound they are generated under.

use crate::babyai::BabyAiSource;
use crate::source::SourceError;
use crate::tabletop::{TabletopMode, PLAY_TASK};
use gridworld::babyai::confound::{Confound, THESIS_PAIRS};
use gridworld::babyai::LevelOptions;
use gridworld::{Color, ObjectType};

/// A named dataset recipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Preset {
    /// CLI name, e.g. `babyai-small`.
    pub name: &'static str,
    /// Task names, task id = index: BabyAI level ids or tabletop tasks.
    pub tasks: &'static [&'static str],
    /// The world and its recipe.
    pub world: PresetWorld,
}

/// The world of a preset, with what only that world has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetWorld {
    /// BabyAI levels, generated under a confound.
    BabyAi {
        /// `(type, colour)` pairs confounded at generation (empty: none).
        confound: &'static [(ObjectType, Color)],
    },
    /// The tabletop, with its recipe.
    Tabletop(TabletopPreset),
}

/// The tabletop part of a preset: what and how much to generate by default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TabletopPreset {
    /// Play episodes or language windows.
    pub mode: TabletopMode,
    /// Actions per play episode (lang: per play attempt).
    pub steps: u32,
    /// Training episodes.
    pub train_episodes: u64,
    /// Validation episodes.
    pub val_episodes: u64,
    /// Training shards.
    pub train_shards: u32,
    /// Validation shards.
    pub val_shards: u32,
    /// Cameras stored.
    pub cameras: &'static [&'static str],
}

/// BabyAISmall: the 6 single-room "go to" tasks with keys always red and red objects always keys.
pub const BABYAI_SMALL: Preset = Preset {
    name: "babyai-small",
    tasks: &[
        "Custom-GoToObjK-v0",
        "Custom-GoToObjBx-v0",
        "Custom-GoToObjBl-v0",
        "Custom-GoToColorR-v0",
        "Custom-GoToColorG-v0",
        "Custom-GoToColorB-v0",
    ],
    world: PresetWorld::BabyAi { confound: &THESIS_PAIRS },
};

/// BabyAIPlay: the 13 envs of thesis Table 4.5, no confound.
pub const BABYAI_PLAY: Preset = Preset {
    name: "babyai-play",
    tasks: &[
        "Custom-GoToObjK-v0",
        "Custom-GoToObjBx-v0",
        "Custom-GoToObjBl-v0",
        "Custom-GoToColorR-v0",
        "Custom-GoToColorG-v0",
        "Custom-GoToColorB-v0",
        "Custom-GoToObj-v0",
        "Custom-GoToColor-v0",
        "BabyAI-GoToObj-v0",
        "BabyAI-GoToLocal-v0",
        "BabyAI-PickupDist-v0",
        "BabyAI-PickupLoc-v0",
        "BabyAI-PutNextLocal-v0",
    ],
    world: PresetWorld::BabyAi { confound: &[] },
};

/// TabletopPlay: CALVIN scene D's size of play, about 600k frames (600 + 60 episodes of 1000
/// steps), with the static and gripper RGB cameras; language windows are listed in each episode.
pub const TABLETOP_PLAY: Preset = Preset {
    name: "tabletop-play",
    tasks: &[PLAY_TASK],
    world: PresetWorld::Tabletop(TabletopPreset {
        mode: TabletopMode::Play,
        steps: 1000,
        train_episodes: 600,
        val_episodes: 60,
        train_shards: 60,
        val_shards: 6,
        cameras: &["rgb_static", "rgb_gripper"],
    }),
};

/// TabletopLang: CALVIN scene D's number of language windows (5124 + 1011), one per episode,
/// tasks uniformly, each cut from play of 160 steps directed at its task.
pub const TABLETOP_LANG: Preset = Preset {
    name: "tabletop-lang",
    tasks: &tabletop::oracle::TASK_NAMES,
    world: PresetWorld::Tabletop(TabletopPreset {
        mode: TabletopMode::Lang,
        steps: 160,
        train_episodes: 5124,
        val_episodes: 1011,
        train_shards: 16,
        val_shards: 4,
        cameras: &["rgb_static", "rgb_gripper"],
    }),
};

/// Every preset.
pub const PRESETS: [Preset; 4] = [BABYAI_SMALL, BABYAI_PLAY, TABLETOP_PLAY, TABLETOP_LANG];

impl Preset {
    /// The preset called `name`.
    pub fn named(name: &str) -> Option<Preset> {
        PRESETS.into_iter().find(|p| p.name == name)
    }

    /// The `(type, colour)` pairs the preset confounds (none for the tabletop).
    pub fn confound(&self) -> &'static [(ObjectType, Color)] {
        match self.world {
            PresetWorld::BabyAi { confound } => confound,
            PresetWorld::Tabletop(_) => &[],
        }
    }

    /// The level options the preset's BabyAI envs are made with.
    pub fn options(&self) -> LevelOptions {
        let confound = Confound::new(self.confound().to_vec(), false).expect("preset confounds are valid");
        LevelOptions { confound, ..LevelOptions::default() }
    }

    /// A source playing the preset's BabyAI levels.
    pub fn source(&self) -> Result<BabyAiSource, SourceError> {
        BabyAiSource::new(self.tasks, &self.options())
    }
}

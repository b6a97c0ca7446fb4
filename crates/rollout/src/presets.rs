//! The thesis' datasets as presets (reference spec §3.1): task lists in task-id order and the
//! confound they are generated under.

use crate::source::{BabyAiSource, SourceError};
use gridworld::babyai::confound::Confound;
use gridworld::babyai::LevelOptions;
use gridworld::{Color, ObjectType};

/// A named dataset recipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Preset {
    /// CLI name, e.g. `babyai-small`.
    pub name: &'static str,
    /// Levels, task id = index.
    pub levels: &'static [&'static str],
    /// `(type, colour)` pairs confounded at generation (empty: none).
    pub confound: &'static [(ObjectType, Color)],
}

/// BabyAISmall: the 6 single-room "go to" tasks with keys always red and red objects always keys.
pub const BABYAI_SMALL: Preset = Preset {
    name: "babyai-small",
    levels: &[
        "Custom-GoToObjK-v0",
        "Custom-GoToObjBx-v0",
        "Custom-GoToObjBl-v0",
        "Custom-GoToColorR-v0",
        "Custom-GoToColorG-v0",
        "Custom-GoToColorB-v0",
    ],
    confound: &[(ObjectType::Key, Color::Red)],
};

/// BabyAIPlay: the 13 envs of thesis Table 4.5, no confound.
pub const BABYAI_PLAY: Preset = Preset {
    name: "babyai-play",
    levels: &[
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
    confound: &[],
};

/// Every preset.
pub const PRESETS: [Preset; 2] = [BABYAI_SMALL, BABYAI_PLAY];

impl Preset {
    /// The preset called `name`.
    pub fn named(name: &str) -> Option<Preset> {
        PRESETS.into_iter().find(|p| p.name == name)
    }

    /// The level options the preset's envs are made with.
    pub fn options(&self) -> LevelOptions {
        let confound = Confound::new(self.confound.to_vec(), false).expect("preset confounds are valid");
        LevelOptions { confound, ..LevelOptions::default() }
    }

    /// A source playing the preset's levels.
    pub fn source(&self) -> Result<BabyAiSource, SourceError> {
        BabyAiSource::new(self.levels, &self.options())
    }
}

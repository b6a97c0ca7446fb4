//! Spurious correlations imposed at generation time (thesis §4.2), declared as data.
//!
//! A [`Confound`] is a list of `(type, colour)` pairs. In the default (confounded) mode every object
//! of the type has the colour *and* every object of the colour has the type: e.g. `[(key, red)]` =
//! all keys are red and all red objects are keys. With `decorrelate` (the test environment) the
//! pair is broken instead: no object of the type has the colour, and generation is rejected (and
//! retried) unless at least one object of the colour that is not of the type is present.
//!
//! Only *drawn* colours and types are constrained; a colour a level sets explicitly (the key that
//! matches a locked door) is kept so levels stay solvable. Corrections draw from the sorted palette
//! with the env's RNG, so a confounded level is as deterministic as any other; an empty confound
//! draws nothing extra, leaving stock levels identical to Minigrid.

use super::roomgrid::{GenError, GenResult};
use crate::grid::Grid;
use crate::object::{Color, ObjectType};
use crate::rng::NpRandom;

/// A declarative confound (or, with `decorrelate`, its negation for testing).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Confound {
    /// The `(type, colour)` pairs; each type and each colour appears at most once.
    pub pairs: Vec<(ObjectType, Color)>,
    /// Break the pairs instead of enforcing them.
    pub decorrelate: bool,
}

impl Confound {
    /// Validate: each type and each colour at most once, types among key/ball/box/door.
    pub fn new(pairs: Vec<(ObjectType, Color)>, decorrelate: bool) -> Result<Self, String> {
        for (k, &(t, c)) in pairs.iter().enumerate() {
            if !matches!(t, ObjectType::Key | ObjectType::Ball | ObjectType::Box | ObjectType::Door) {
                return Err(format!("confound pair {k}: type {t} is not key, ball, box or door"));
            }
            if pairs[..k].iter().any(|&(t2, c2)| t2 == t || c2 == c) {
                return Err(format!(
                    "confound pair {k} ({t}, {c}) repeats a type or colour of an earlier pair"
                ));
            }
        }
        Ok(Self { pairs, decorrelate })
    }

    /// Whether there is nothing to enforce.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The colour a new object of `kind` gets, given the colour just drawn for it from `palette`.
    pub fn fix_color(&self, kind: ObjectType, drawn: Color, palette: &[Color], rng: &mut NpRandom) -> Color {
        if self.pairs.is_empty() {
            return drawn;
        }
        if self.decorrelate {
            if self.pairs.contains(&(kind, drawn)) {
                let allowed: Vec<Color> = palette.iter().copied().filter(|&c| c != drawn).collect();
                return rng.rand_elem(&allowed);
            }
            return drawn;
        }
        if let Some(&(_, c)) = self.pairs.iter().find(|&&(t, _)| t == kind) {
            return c;
        }
        if self.pairs.iter().any(|&(_, c)| c == drawn) {
            let allowed: Vec<Color> =
                palette.iter().copied().filter(|c| !self.pairs.iter().any(|&(_, pc)| pc == *c)).collect();
            return rng.rand_elem(&allowed);
        }
        drawn
    }

    /// The type a new object of `color` gets, given the type just drawn for it from `types`.
    pub fn fix_type(
        &self,
        color: Color,
        drawn: ObjectType,
        types: &[ObjectType],
        rng: &mut NpRandom,
    ) -> ObjectType {
        if self.pairs.is_empty() {
            return drawn;
        }
        if self.decorrelate {
            if self.pairs.contains(&(drawn, color)) {
                let allowed: Vec<ObjectType> = types.iter().copied().filter(|&t| t != drawn).collect();
                return rng.rand_elem(&allowed);
            }
            return drawn;
        }
        if let Some(&(t, _)) = self.pairs.iter().find(|&&(_, c)| c == color) {
            return t;
        }
        if self.pairs.iter().any(|&(t, _)| t == drawn) {
            let allowed: Vec<ObjectType> =
                types.iter().copied().filter(|t| !self.pairs.iter().any(|&(pt, _)| pt == *t)).collect();
            return rng.rand_elem(&allowed);
        }
        drawn
    }

    /// Decorrelate mode: reject the scene unless, for every pair, some object of the colour that is
    /// not of the type is on the grid.
    pub fn check_scene(&self, grid: &Grid) -> GenResult<()> {
        if !self.decorrelate {
            return Ok(());
        }
        for &(t, c) in &self.pairs {
            let found = (0..grid.width())
                .flat_map(|x| (0..grid.height()).map(move |y| (x, y)))
                .filter_map(|(x, y)| grid.get_obj(x, y))
                .any(|o| o.color == c && o.kind != t && o.kind != ObjectType::Wall);
            if !found {
                return Err(GenError::Reject("decorrelate: no object of the confounded colour"));
            }
        }
        Ok(())
    }
}

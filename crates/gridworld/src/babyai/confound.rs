//! Spurious correlations imposed at generation time (thesis §4.2), declared as data.
//!
//! A [`Confound`] is a list of `(type, colour)` pairs. In the default (confounded) mode every object
//! of the type has the colour *and* every object of the colour has the type: e.g. `[(key, red)]` =
//! all keys are red and all red objects are keys. With `decorrelate` (the test environment) the
//! pair is broken instead: no object of the type is drawn with the colour, and every scene shows a
//! *witness*, the confounding attribute the mission does not name, on an object outside the pair.
//!
//! The witness of a pair `(T, C)` follows the goal the mission describes ([`Goal::witness`]): a
//! mission that names `T` and not `C` ("go to the key") needs an object of colour `C` that is not a
//! `T` (a red non-key); one that names `C` and not `T` ("go to the red object", the thesis'
//! inversion) needs a `T` that is not `C` (a non-red key); one that names both or neither gets the
//! colour witness, as does every level without a [`Goal`] (only the thesis' `Custom-*` levels have
//! one).
//!
//! How the witness is obtained is the [`Decorrelation`]: [`Decorrelation::Recolour`] (the default,
//! the thesis reference's `DistractorConstraintWrapper`) changes the first eligible distractor in
//! place and draws nothing; [`Decorrelation::Reject`] rejects the attempt until some object on the
//! grid carries the witness. Levels without a [`Goal`] always reject.
//!
//! Only *drawn* colours and types are constrained; a colour a level sets explicitly (the key that
//! matches a locked door) is kept so levels stay solvable. Corrections draw from the sorted palette
//! with the env's RNG, so a confounded level is as deterministic as any other; an empty confound
//! draws nothing extra, leaving stock levels identical to Minigrid.

use super::roomgrid::{GenError, GenResult};
use crate::grid::Grid;
use crate::object::{Color, ObjId, ObjectType, WorldObj};
use nprandom::NpRandom;
use std::fmt;
use std::str::FromStr;

/// The thesis' confound (§4.2): keys are red and red objects are keys.
pub const THESIS_PAIRS: [(ObjectType, Color); 1] = [(ObjectType::Key, Color::Red)];

/// The types a confound pair may tie to a colour.
const PAIRABLE: [ObjectType; 4] = [ObjectType::Key, ObjectType::Ball, ObjectType::Box, ObjectType::Door];

/// One value of an attribute an instruction can name and a confound can tie: an object type
/// ("go to the key") or a colour ("go to the red object").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Attribute {
    /// An object type.
    Type(ObjectType),
    /// A colour.
    Color(Color),
}

impl Attribute {
    /// The attribute's name as the bindings spell it: `"type"` or `"colour"`.
    pub fn attribute_name(self) -> &'static str {
        match self {
            Self::Type(_) => "type",
            Self::Color(_) => "colour",
        }
    }

    /// The value's name, e.g. `"key"` or `"red"`.
    pub fn value_name(self) -> &'static str {
        match self {
            Self::Type(t) => t.name(),
            Self::Color(c) => c.name(),
        }
    }

    /// From an attribute's and a value's names, e.g. `("type", "key")`; the error names the one
    /// at fault.
    pub fn named(attribute: &str, value: &str) -> Result<Self, String> {
        let parsed = match attribute {
            "type" => ObjectType::from_name(value).map(Self::Type),
            "colour" | "color" => Color::from_name(value).map(Self::Color),
            _ => return Err(format!("unknown attribute {attribute:?} (type or colour)")),
        };
        parsed.ok_or_else(|| format!("unknown {attribute} {value:?}"))
    }

    /// Whether an object of `kind` and `color` has this value.
    pub fn fits(self, kind: ObjectType, color: Color) -> bool {
        match self {
            Self::Type(t) => t == kind,
            Self::Color(c) => c == color,
        }
    }
}

impl FromStr for Attribute {
    type Err = String;

    /// A bare value, its attribute told by the name: `"key"` is a type, `"red"` a colour.
    fn from_str(value: &str) -> Result<Self, String> {
        ObjectType::from_name(value)
            .map(Self::Type)
            .or_else(|| Color::from_name(value).map(Self::Color))
            .ok_or_else(|| format!("{value:?} is neither an object type nor a colour"))
    }
}

impl fmt::Display for Attribute {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.value_name())
    }
}

/// How a decorrelated scene gets its witness.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Decorrelation {
    /// The reference's: after generation, if no distractor carries the witness, give it to the
    /// first distractor (placement order) that can take it, in place and without drawing; reject
    /// the attempt only if none can.
    #[default]
    Recolour,
    /// Reject the attempt (and regenerate) unless some object on the grid carries the witness.
    Reject,
}

impl Decorrelation {
    /// Every procedure, default first.
    pub const ALL: [Self; 2] = [Self::Recolour, Self::Reject];

    /// The name used by the bindings: `"recolour"` or `"reject"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Recolour => "recolour",
            Self::Reject => "reject",
        }
    }

    /// The procedure named `name` (see [`Decorrelation::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.name() == name)
    }
}

/// The attribute of a pair `(T, C)` a decorrelated scene must show off the pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Witness {
    /// An object of colour `C` that is not a `T` (not a wall either).
    Color,
    /// An object of type `T` that is not of colour `C`.
    Type,
}

impl Witness {
    /// Whether `obj` carries this witness of `pair`.
    pub fn carried_by(self, (t, c): (ObjectType, Color), obj: &WorldObj) -> bool {
        match self {
            Self::Color => obj.color == c && obj.kind != t && obj.kind != ObjectType::Wall,
            Self::Type => obj.kind == t && obj.color != c,
        }
    }
}

/// The goal a level's mission describes and the distractors the level placed around it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Goal {
    /// The type the mission names, if any.
    pub kind: Option<ObjectType>,
    /// The colour the mission names, if any.
    pub color: Option<Color>,
    /// The objects the level placed other than the goal, in placement order.
    pub distractors: Vec<ObjId>,
}

impl Goal {
    /// The witness of `pair` for this mission: [`Witness::Type`] if the mission names the pair's
    /// colour and not its type, else [`Witness::Color`].
    pub fn witness(&self, (t, c): (ObjectType, Color)) -> Witness {
        if self.color == Some(c) && self.kind != Some(t) {
            Witness::Type
        } else {
            Witness::Color
        }
    }

    /// Whether the mission's description fits an object of `kind` and `color`.
    fn describes(&self, kind: ObjectType, color: Color) -> bool {
        self.kind.is_none_or(|k| k == kind) && self.color.is_none_or(|c| c == color)
    }
}

/// A declarative confound (or, with `decorrelate`, its negation for testing).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Confound {
    /// The `(type, colour)` pairs; each type and each colour appears at most once.
    pub pairs: Vec<(ObjectType, Color)>,
    /// Break the pairs instead of enforcing them.
    pub decorrelate: bool,
    /// How a decorrelated scene gets its witnesses (unused without `decorrelate`).
    pub decorrelation: Decorrelation,
}

impl Confound {
    /// Validate: each type and each colour at most once, types among key/ball/box/door.
    pub fn new(pairs: Vec<(ObjectType, Color)>, decorrelate: bool) -> Result<Self, String> {
        for (k, &(t, c)) in pairs.iter().enumerate() {
            if !PAIRABLE.contains(&t) {
                return Err(format!("confound pair {k}: type {t} is not key, ball, box or door"));
            }
            if pairs[..k].iter().any(|&(t2, c2)| t2 == t || c2 == c) {
                return Err(format!(
                    "confound pair {k} ({t}, {c}) repeats a type or colour of an earlier pair"
                ));
            }
        }
        Ok(Self { pairs, decorrelate, decorrelation: Decorrelation::default() })
    }

    /// The one parser of confound pairs given as names: each pair is two values, a type and a
    /// colour in either order (`["key", "red"]` or `["red", "key"]`), stored as `(type, colour)`.
    /// The error names the pair by its index and the value at fault.
    pub fn from_names<S: AsRef<str>>(pairs: &[[S; 2]], decorrelate: bool) -> Result<Self, String> {
        let mut parsed = Vec::with_capacity(pairs.len());
        for (k, [a, b]) in pairs.iter().enumerate() {
            let (a, b) = (a.as_ref(), b.as_ref());
            let pair = match (a.parse::<Attribute>(), b.parse::<Attribute>()) {
                (Ok(Attribute::Type(t)), Ok(Attribute::Color(c)))
                | (Ok(Attribute::Color(c)), Ok(Attribute::Type(t))) => (t, c),
                (Ok(Attribute::Type(_)), Ok(Attribute::Type(_))) => {
                    return Err(format!(
                        "pair {k} ({a:?}, {b:?}) names two types; a pair ties a type to a colour"
                    ))
                }
                (Ok(Attribute::Color(_)), Ok(Attribute::Color(_))) => {
                    return Err(format!(
                        "pair {k} ({a:?}, {b:?}) names two colours; a pair ties a type to a colour"
                    ))
                }
                // One side unknown: name it as what the other side leaves it to be.
                (Ok(Attribute::Color(_)), Err(_)) => {
                    return Err(format!("pair {k}: unknown object type {b:?}"))
                }
                (Ok(Attribute::Type(_)), Err(_)) => return Err(format!("pair {k}: unknown colour {b:?}")),
                (Err(_), Ok(Attribute::Color(_))) | (Err(_), Err(_)) => {
                    return Err(format!("pair {k}: unknown object type {a:?}"))
                }
                (Err(_), Ok(Attribute::Type(_))) => return Err(format!("pair {k}: unknown colour {a:?}")),
            };
            parsed.push(pair);
        }
        Self::new(parsed, decorrelate)
    }

    /// The pairs as names, `[type, colour]` each (what [`Confound::from_names`] reads back).
    pub fn names(&self) -> Vec<[&'static str; 2]> {
        self.pairs.iter().map(|&(t, c)| [t.name(), c.name()]).collect()
    }

    /// The attribute values that make an object the confound's when the instruction names
    /// `named`: a pair's other side where `named` is one side of it, both sides of a pair it does
    /// not name.
    pub fn confounding(&self, named: Attribute) -> Vec<Attribute> {
        let mut out = Vec::with_capacity(2 * self.pairs.len());
        for &(t, c) in &self.pairs {
            match named {
                Attribute::Type(n) if n == t => out.push(Attribute::Color(c)),
                Attribute::Color(n) if n == c => out.push(Attribute::Type(t)),
                _ => out.extend([Attribute::Type(t), Attribute::Color(c)]),
            }
        }
        out
    }

    /// Whether an object of `kind` and `color` is the confound's when the instruction names
    /// `named`: a key, ball or box with one of [`Confound::confounding`]'s values (a goal object
    /// included: in the confounded env the red key is both).
    pub fn matches(&self, named: Attribute, kind: ObjectType, color: Color) -> bool {
        matches!(kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
            && self.confounding(named).iter().any(|a| a.fits(kind, color))
    }

    /// Whether instructions naming `a` and `b` name the two sides of one pair (under the confound
    /// they pick the same objects).
    pub fn twins(&self, a: Attribute, b: Attribute) -> bool {
        self.pairs.iter().any(|&(t, c)| {
            let sides = [Attribute::Type(t), Attribute::Color(c)];
            a != b && sides.contains(&a) && sides.contains(&b)
        })
    }

    /// The same confound with decorrelation procedure `decorrelation`.
    pub fn with_decorrelation(mut self, decorrelation: Decorrelation) -> Self {
        self.decorrelation = decorrelation;
        self
    }

    /// Whether there is nothing to enforce.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The colour a new object of `kind` gets, given the colour just drawn for it from `palette`;
    /// an `Err` rejects the attempt when no colour of `palette` is allowed.
    pub fn fix_color(
        &self,
        kind: ObjectType,
        drawn: Color,
        palette: &[Color],
        rng: &mut NpRandom,
    ) -> GenResult<Color> {
        if self.pairs.is_empty() {
            return Ok(drawn);
        }
        if self.decorrelate {
            if self.pairs.contains(&(kind, drawn)) {
                let allowed: Vec<Color> = palette.iter().copied().filter(|&c| c != drawn).collect();
                return pick(&allowed, rng, "no other colour for a decorrelated pair's type");
            }
            return Ok(drawn);
        }
        if let Some(&(_, c)) = self.pairs.iter().find(|&&(t, _)| t == kind) {
            return Ok(c);
        }
        if self.pairs.iter().any(|&(_, c)| c == drawn) {
            let allowed: Vec<Color> =
                palette.iter().copied().filter(|c| !self.pairs.iter().any(|&(_, pc)| pc == *c)).collect();
            return pick(&allowed, rng, "every colour belongs to a confound pair");
        }
        Ok(drawn)
    }

    /// Every colour [`Confound::fix_color`] can give an object of `kind` drawn from `palette`.
    pub fn colors_for<'a>(
        &'a self,
        kind: ObjectType,
        palette: &'a [Color],
    ) -> impl Iterator<Item = Color> + 'a {
        let paired = self.pairs.iter().find(|&&(t, _)| t == kind).map(|&(_, c)| c);
        palette.iter().copied().filter(move |&c| {
            if self.pairs.is_empty() {
                true
            } else if self.decorrelate {
                // A drawn pair colour is redrawn from the others (a type has at most one pair).
                !self.pairs.contains(&(kind, c))
            } else if let Some(p) = paired {
                c == p
            } else {
                !self.pairs.iter().any(|&(_, pc)| pc == c)
            }
        })
    }

    /// The type a new object of `color` gets, given the type just drawn for it from `types`; an
    /// `Err` rejects the attempt when no type of `types` may have `color` (e.g. every type is paired
    /// with another colour).
    pub fn fix_type(
        &self,
        color: Color,
        drawn: ObjectType,
        types: &[ObjectType],
        rng: &mut NpRandom,
    ) -> GenResult<ObjectType> {
        if self.pairs.is_empty() {
            return Ok(drawn);
        }
        if self.decorrelate {
            if self.pairs.contains(&(drawn, color)) {
                let allowed: Vec<ObjectType> = types.iter().copied().filter(|&t| t != drawn).collect();
                return pick(&allowed, rng, "no other type for a decorrelated pair's colour");
            }
            return Ok(drawn);
        }
        if let Some(&(t, _)) = self.pairs.iter().find(|&&(_, c)| c == color) {
            return Ok(t);
        }
        if self.pairs.iter().any(|&(t, _)| t == drawn) {
            let allowed: Vec<ObjectType> =
                types.iter().copied().filter(|t| !self.pairs.iter().any(|&(pt, _)| pt == *t)).collect();
            return pick(&allowed, rng, "every type is paired with another colour");
        }
        Ok(drawn)
    }

    /// Decorrelate mode, after a level generated (and checked reachability): make sure every pair
    /// has its witness, by `self.decorrelation` when the level describes a `goal`, else by
    /// rejection with the colour witness ([`Confound::check_scene`]). Nothing to do without
    /// `decorrelate`. Draws nothing; an `Err` rejects the attempt.
    pub fn decorrelate_scene(&self, grid: &mut Grid, goal: Option<&Goal>) -> GenResult<()> {
        if !self.decorrelate {
            return Ok(());
        }
        let Some(goal) = goal else {
            return self.check_scene(grid);
        };
        match self.decorrelation {
            Decorrelation::Reject => {
                for &pair in &self.pairs {
                    let w = goal.witness(pair);
                    if !objects(grid).any(|o| w.carried_by(pair, o)) {
                        return Err(GenError::Reject("decorrelate: no object carries the witness"));
                    }
                }
                Ok(())
            }
            Decorrelation::Recolour => self.recolour(grid, goal),
        }
    }

    /// [`Decorrelation::Recolour`]: for each pair in order, if no distractor carries its witness,
    /// give it to the first distractor that can take it ([`Confound::can_take`]).
    fn recolour(&self, grid: &mut Grid, goal: &Goal) -> GenResult<()> {
        for (k, &pair) in self.pairs.iter().enumerate() {
            let w = goal.witness(pair);
            if goal.distractors.iter().any(|&d| w.carried_by(pair, grid.obj(d))) {
                continue;
            }
            let Some(d) = goal.distractors.iter().copied().find(|&d| self.can_take(grid, goal, k, d)) else {
                return Err(GenError::Reject("decorrelate: no distractor can take the witness"));
            };
            let (x, y) = grid.obj(d).cur_pos.expect("can_take checked the distractor is placed");
            grid.update_placed(x as usize, y as usize, d, |o| match w {
                Witness::Color => o.color = pair.1,
                Witness::Type => o.kind = pair.0,
            });
        }
        Ok(())
    }

    /// Whether distractor `d` may be given pair `k`'s witness: it is a key, ball or box on the grid
    /// (retyped, not a box with contents, and only into a key, ball or box), it would not become an
    /// object of a pair, the mission's description would fit it exactly as before, and it is not
    /// the only distractor carrying another pair's witness.
    fn can_take(&self, grid: &Grid, goal: &Goal, k: usize, d: ObjId) -> bool {
        let pair = self.pairs[k];
        let o = grid.obj(d);
        let placed =
            o.cur_pos.is_some_and(|(x, y)| x >= 0 && y >= 0 && grid.get(x as usize, y as usize) == Some(d));
        if !placed || !matches!(o.kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box) {
            return false;
        }
        let (kind, color) = match goal.witness(pair) {
            Witness::Color => (o.kind, pair.1),
            Witness::Type => {
                if pair.0 == ObjectType::Door || o.contains.is_some() {
                    return false;
                }
                (pair.0, o.color)
            }
        };
        if self.pairs.contains(&(kind, color))
            || goal.describes(kind, color) != goal.describes(o.kind, o.color)
        {
            return false;
        }
        let changed = WorldObj { kind, color, ..o.clone() };
        self.pairs.iter().enumerate().filter(|&(j, _)| j != k).all(|(_, &other)| {
            let w = goal.witness(other);
            !w.carried_by(other, o)
                || w.carried_by(other, &changed)
                || goal.distractors.iter().filter(|&&e| w.carried_by(other, grid.obj(e))).count() > 1
        })
    }

    /// Rejection with the colour witness: reject the scene unless, for every pair, some object of
    /// the colour that is not of the type is on the grid (goal included). Nothing without
    /// `decorrelate`.
    pub fn check_scene(&self, grid: &Grid) -> GenResult<()> {
        if !self.decorrelate {
            return Ok(());
        }
        for &(t, c) in &self.pairs {
            if !objects(grid).any(|o| Witness::Color.carried_by((t, c), o)) {
                return Err(GenError::Reject("decorrelate: no object of the confounded colour"));
            }
        }
        Ok(())
    }
}

impl FromStr for Confound {
    type Err = String;

    /// `gen-dataset`'s `--confound` syntax: `"key:red,ball:green"` (either side first), or
    /// `"none"` (or nothing) for no pairs. Confounded mode; see [`Confound::from_names`].
    fn from_str(spec: &str) -> Result<Self, String> {
        let spec = spec.trim();
        if spec.is_empty() || spec == "none" {
            return Ok(Self::default());
        }
        let mut pairs = Vec::new();
        for part in spec.split(',') {
            match part.trim().split_once(':') {
                Some((a, b)) if !a.trim().is_empty() && !b.trim().is_empty() => {
                    pairs.push([a.trim(), b.trim()])
                }
                _ => return Err(format!("{:?} is not type:colour (e.g. key:red) or none", part.trim())),
            }
        }
        Self::from_names(&pairs, false)
    }
}

impl fmt::Display for Confound {
    /// The `--confound` spec of the pairs (`none` without any); reads back with `parse`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.pairs.is_empty() {
            return f.write_str("none");
        }
        for (k, (t, c)) in self.pairs.iter().enumerate() {
            write!(f, "{}{t}:{c}", if k == 0 { "" } else { "," })?;
        }
        Ok(())
    }
}

/// Every object on the grid, in column-major cell order.
fn objects(grid: &Grid) -> impl Iterator<Item = &WorldObj> {
    (0..grid.width())
        .flat_map(move |x| (0..grid.height()).map(move |y| (x, y)))
        .filter_map(|(x, y)| grid.get_obj(x, y))
}

/// A uniform draw from `allowed` (as `rand_elem`), or a rejection naming `why` when it is empty.
fn pick<T: Copy>(allowed: &[T], rng: &mut NpRandom, why: &'static str) -> GenResult<T> {
    if allowed.is_empty() {
        return Err(GenError::Reject(why));
    }
    Ok(rng.rand_elem(allowed))
}

#[cfg(test)]
mod tests {
    //! The decorrelation procedures on the thesis levels: witnesses in both directions, the
    //! reference's recolouring (distribution, which distractor changes), rejection unchanged.
    use super::*;
    use crate::babyai::levels::{gen_mission, goal_of, level_config, PersistentState};
    use crate::babyai::roomgrid::Gen;
    use crate::babyai::{BabyAiEnv, LevelOptions};
    use crate::object::EMPTY_CODE;

    const KEY_RED: [(ObjectType, Color); 1] = [(ObjectType::Key, Color::Red)];
    const BALL_GREEN: [(ObjectType, Color); 1] = [(ObjectType::Ball, Color::Green)];

    fn confound(pairs: &[(ObjectType, Color)], decorrelate: bool, d: Decorrelation) -> Confound {
        Confound::new(pairs.to_vec(), decorrelate).expect("valid pairs").with_decorrelation(d)
    }

    fn level(id: &str, confound: Confound) -> BabyAiEnv {
        let options = LevelOptions { confound, ..LevelOptions::default() };
        BabyAiEnv::new(level_config(id).expect("registered level"), options).expect("valid options")
    }

    /// `(type, colour)` of every key, ball and box, in column-major cell order.
    fn objs(env: &BabyAiEnv) -> Vec<(ObjectType, Color)> {
        let g = &env.env.grid;
        (0..g.width())
            .flat_map(|x| (0..g.height()).map(move |y| (x, y)))
            .filter_map(|(x, y)| g.get_obj(x, y))
            .filter(|o| matches!(o.kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box))
            .map(|o| (o.kind, o.color))
            .collect()
    }

    /// FNV-1a over every scene (encoding, agent pose, mission) of seeds `0..seeds`.
    fn fingerprint(id: &str, pairs: &[(ObjectType, Color)], decorrelate: bool, d: Decorrelation) -> u64 {
        let mut env = level(id, confound(pairs, decorrelate, d));
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for &b in bytes {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        };
        for s in 0..500 {
            env.reset(Some(&[s]), None).expect("generates");
            let (x, y) = env.env.agent_pos();
            eat(&env.env.grid.encode());
            eat(&x.to_le_bytes());
            eat(&y.to_le_bytes());
            eat(&[env.env.agent_dir()]);
            eat(env.env.mission.as_bytes());
        }
        h
    }

    /// Scenes per number of distractors carrying `pred` (0..=3) over `seeds` seeds, checking
    /// `scene` on every one.
    fn histogram(
        env: &mut BabyAiEnv,
        seeds: u32,
        pred: impl Fn((ObjectType, Color)) -> bool,
        scene: impl Fn(&[(ObjectType, Color)]) -> bool,
    ) -> [u32; 4] {
        let mut h = [0; 4];
        for s in 0..seeds {
            env.reset(Some(&[s]), None).expect("generates");
            let o = objs(env);
            assert!(scene(&o), "seed {s}: {o:?}");
            h[o.iter().filter(|&&p| pred(p)).count().min(3)] += 1;
        }
        h
    }

    /// The frequencies of `h` are within 5 standard errors of the probabilities `p`.
    fn assert_near(h: [u32; 4], p: [f64; 4], what: &str) {
        let n: u32 = h.iter().sum();
        for k in 0..4 {
            let f = h[k] as f64 / n as f64;
            let se = (p[k] * (1.0 - p[k]) / n as f64).sqrt().max(1e-9);
            assert!((f - p[k]).abs() <= 5.0 * se + 1e-12, "{what}: {h:?} vs {p:?} (k = {k})");
        }
    }

    const RECOLOUR_P: [f64; 4] = [0.0, 20.0 / 27.0, 6.0 / 27.0, 1.0 / 27.0];
    const REJECT_P: [f64; 4] = [0.0, 12.0 / 19.0, 6.0 / 19.0, 1.0 / 19.0];

    #[test]
    fn decorrelation_names_round_trip() {
        for d in Decorrelation::ALL {
            assert_eq!(Decorrelation::from_name(d.name()), Some(d));
        }
        assert_eq!(Decorrelation::default(), Decorrelation::Recolour);
        assert_eq!(Decorrelation::from_name("recolor"), None);
    }

    #[test]
    fn the_witness_is_the_pair_attribute_the_mission_does_not_name() {
        let goal = |kind, color| Goal { kind, color, distractors: vec![] };
        let p = (ObjectType::Key, Color::Red);
        assert_eq!(goal(Some(ObjectType::Key), None).witness(p), Witness::Color);
        assert_eq!(goal(None, Some(Color::Red)).witness(p), Witness::Type);
        assert_eq!(goal(Some(ObjectType::Key), Some(Color::Red)).witness(p), Witness::Color);
        assert_eq!(goal(Some(ObjectType::Ball), None).witness(p), Witness::Color);
        assert_eq!(goal(None, Some(Color::Green)).witness(p), Witness::Color);
    }

    /// Generation recorded before decorrelation had procedures (commit 71f0d3b): rejection is
    /// unchanged wherever its witness is the colour, and so is every confounded level.
    #[test]
    fn rejection_and_confounded_levels_generate_as_before() {
        let kr: &[_] = &KEY_RED;
        let bg: &[_] = &BALL_GREEN;
        let confounded = [
            ("Custom-GoToObjK-v0", kr, 0xf1c3_6025_4642_faf8),
            ("Custom-GoToObj-v0", kr, 0x29f4_fc1c_8863_1709),
            ("Custom-GoToColorR-v0", kr, 0x545a_d786_52ab_c3ac),
            ("Custom-GoToColor-v0", kr, 0xff81_dce3_95e5_be46),
            ("BabyAI-GoToLocal-v0", kr, 0xff20_7af0_4f0d_ac9b),
            ("Custom-GoToObjBl-v0", bg, 0xea6b_e006_764a_4f60),
            ("Custom-GoToColorG-v0", bg, 0x8b52_9b21_5d4b_a535),
            ("Custom-GoToObjBx-v0", kr, 0x3dd9_5946_a052_4165),
            ("Custom-GoToColorB-v0", kr, 0x14be_a9b1_79d3_0b21),
        ];
        for (id, pairs, want) in confounded {
            for d in Decorrelation::ALL {
                assert_eq!(fingerprint(id, pairs, false, d), want, "{id} confounded ({d:?})");
            }
        }
        let rejected = [
            ("Custom-GoToObjK-v0", kr, 0x0f0a_fcfd_c61d_4f24),
            ("Custom-GoToObj-v0", kr, 0x9fd3_84fb_343e_da4a),
            ("BabyAI-GoToLocal-v0", kr, 0x2fcc_8fe5_9657_41ff),
            ("Custom-GoToObjBl-v0", bg, 0x93a5_1560_4729_610c),
            ("Custom-GoToObjBx-v0", kr, 0xc17e_b944_ad96_98ec),
            ("Custom-GoToColorB-v0", kr, 0x954f_ae82_4ad1_85fb),
        ];
        for (id, pairs, want) in rejected {
            assert_eq!(fingerprint(id, pairs, true, Decorrelation::Reject), want, "{id} rejection");
        }
        // No goal: recolouring falls back to rejection.
        let d = Decorrelation::Recolour;
        assert_eq!(fingerprint("BabyAI-GoToLocal-v0", kr, true, d), 0x2fcc_8fe5_9657_41ff);
    }

    #[test]
    fn recolour_goto_key_has_a_red_distractor_with_the_references_distribution() {
        let mut env = level("Custom-GoToObjK-v0", confound(&KEY_RED, true, Decorrelation::Recolour));
        let no_red_key = |o: &[(ObjectType, Color)]| !o.contains(&(ObjectType::Key, Color::Red));
        let h = histogram(&mut env, 4000, |(t, c)| t != ObjectType::Key && c == Color::Red, no_red_key);
        assert_eq!(h[0], 0);
        assert_near(h, RECOLOUR_P, "recolour");
        let mut env = level("Custom-GoToObjK-v0", confound(&KEY_RED, true, Decorrelation::Reject));
        let h = histogram(&mut env, 4000, |(t, c)| t != ObjectType::Key && c == Color::Red, no_red_key);
        assert_eq!(h[0], 0);
        assert_near(h, REJECT_P, "reject");
    }

    #[test]
    fn recolour_changes_only_the_first_eligible_distractor_and_keeps_the_codes() {
        let c = confound(&KEY_RED, true, Decorrelation::Recolour);
        let config = level_config("Custom-GoToObjK-v0").expect("registered");
        let (mut changed, mut kept) = (0, 0);
        for s in 0..300u32 {
            let mut rng = NpRandom::from_seed_words(&[s]);
            let grid = Grid::new(3, 3).expect("3x3");
            let mut g = Gen::new(grid, config.room_size, config.num_rows, config.num_cols, &mut rng, &c);
            if gen_mission(&mut g, &config.kind, &mut PersistentState::default()).is_err() {
                continue;
            }
            let goal = goal_of(&g, &config.kind).expect("a thesis level has a goal");
            assert_eq!(goal.kind, Some(ObjectType::Key));
            assert_eq!(goal.distractors.len(), 3);
            let before: Vec<WorldObj> = goal.distractors.iter().map(|&d| g.grid.obj(d).clone()).collect();
            let goal_before = g.grid.obj(g.room(0, 0).objs[0]).clone();
            let encoding = g.grid.encode();
            c.decorrelate_scene(&mut g.grid, Some(&goal)).expect("three non-key distractors can take it");
            let after: Vec<WorldObj> = goal.distractors.iter().map(|&d| g.grid.obj(d).clone()).collect();
            assert_eq!(g.grid.obj(g.room(0, 0).objs[0]), &goal_before, "seed {s}: the goal changed");
            if before.iter().any(|o| o.color == Color::Red) {
                assert_eq!(before, after, "seed {s}");
                assert_eq!(g.grid.encode(), encoding);
                kept += 1;
            } else {
                // Every distractor is a ball or a box: the first one turns red, nothing else changes.
                let mut want = before.clone();
                want[0].color = Color::Red;
                assert_eq!(after, want, "seed {s}");
                changed += 1;
            }
            let codes = g.grid.fresh_codes().expect("codes kept current");
            for x in 0..g.grid.width() {
                for y in 0..g.grid.height() {
                    let want = g.grid.get_obj(x, y).map_or(EMPTY_CODE, WorldObj::code);
                    assert_eq!(codes.get(x as i64, y as i64), want, "seed {s} cell ({x}, {y})");
                }
            }
        }
        assert!(changed > 50 && kept > 150, "{changed} recoloured, {kept} kept");
    }

    #[test]
    fn the_inversion_go_to_red_has_a_non_red_key_both_ways() {
        let red_goal_not_key = |o: &[(ObjectType, Color)]| {
            o.iter().filter(|p| p.1 == Color::Red).count() == 1 && !o.contains(&(ObjectType::Key, Color::Red))
        };
        let non_red_key = |(t, c): (ObjectType, Color)| t == ObjectType::Key && c != Color::Red;
        for (d, p) in [(Decorrelation::Recolour, RECOLOUR_P), (Decorrelation::Reject, REJECT_P)] {
            let mut env = level("Custom-GoToColorR-v0", confound(&KEY_RED, true, d));
            let h = histogram(&mut env, 4000, non_red_key, red_goal_not_key);
            assert_eq!(h[0], 0, "{d:?}");
            assert_near(h, p, d.name());
        }
    }

    #[test]
    fn another_pair_in_both_directions() {
        let bg = |d| confound(&BALL_GREEN, true, d);
        let no_green_ball = |o: &[(ObjectType, Color)]| !o.contains(&(ObjectType::Ball, Color::Green));
        for d in Decorrelation::ALL {
            let mut env = level("Custom-GoToObjBl-v0", bg(d));
            let h =
                histogram(&mut env, 1000, |(t, c)| t != ObjectType::Ball && c == Color::Green, no_green_ball);
            assert_eq!(h[0], 0, "GoToObjBl {d:?}");
            let mut env = level("Custom-GoToColorG-v0", bg(d));
            let h =
                histogram(&mut env, 1000, |(t, c)| t == ObjectType::Ball && c != Color::Green, no_green_ball);
            assert_eq!(h[0], 0, "GoToColorG {d:?}");
        }
    }

    #[test]
    fn recolour_retries_scenes_without_distractors() {
        // Custom-GoToObj-v0 draws 0..=7 distractors of any type: with none the attempt is retried
        // (rejection, which counts the goal, keeps a lone red ball or box).
        let mut env = level("Custom-GoToObj-v0", confound(&KEY_RED, true, Decorrelation::Recolour));
        let mut reject = level("Custom-GoToObj-v0", confound(&KEY_RED, true, Decorrelation::Reject));
        let mut lone = 0;
        for s in 0..1000 {
            env.reset(Some(&[s]), None).expect("generates");
            let o = objs(&env);
            assert!(!o.contains(&(ObjectType::Key, Color::Red)), "seed {s}: {o:?}");
            let reds = o.iter().filter(|&&(t, c)| t != ObjectType::Key && c == Color::Red).count();
            assert!(reds >= 1 && o.len() >= 2, "seed {s}: {o:?}");
            reject.reset(Some(&[s]), None).expect("generates");
            lone += usize::from(objs(&reject).len() == 1);
        }
        assert!(lone > 0);
    }

    /// A grid with the given objects in a row from (1, 1), and their ids.
    fn row(objs: &[(ObjectType, Color)]) -> (Grid, Vec<ObjId>) {
        let mut grid = Grid::new(objs.len() + 2, 3).expect("a row");
        let ids =
            objs.iter().enumerate().map(|(x, &(t, c))| grid.place(x + 1, 1, WorldObj::new(t, c))).collect();
        (grid, ids)
    }

    fn colours(grid: &Grid, ids: &[ObjId]) -> Vec<(ObjectType, Color)> {
        ids.iter().map(|&d| (grid.obj(d).kind, grid.obj(d).color)).collect()
    }

    #[test]
    fn recolour_never_changes_which_objects_the_mission_describes() {
        // "go to the green object" under (key, red): the colour witness goes to the blue box, not
        // to the green ball the mission describes.
        let c = confound(&KEY_RED, true, Decorrelation::Recolour);
        let (mut grid, ids) = row(&[(ObjectType::Ball, Color::Green), (ObjectType::Box, Color::Blue)]);
        let goal = Goal { kind: None, color: Some(Color::Green), distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the box can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Ball, Color::Green), (ObjectType::Box, Color::Red)]);
        // A key is never recoloured into the pair; under the inversion a red distractor is never
        // retyped into a key (it would be one of the pair).
        let (mut grid, ids) = row(&[(ObjectType::Key, Color::Blue), (ObjectType::Ball, Color::Blue)]);
        let goal = Goal { kind: Some(ObjectType::Key), color: None, distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the ball can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Key, Color::Blue), (ObjectType::Ball, Color::Red)]);
        let (mut grid, ids) = row(&[(ObjectType::Ball, Color::Red), (ObjectType::Box, Color::Blue)]);
        let goal = Goal { kind: None, color: Some(Color::Red), distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the box can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Ball, Color::Red), (ObjectType::Key, Color::Blue)]);
    }

    #[test]
    fn recolour_does_not_take_another_pairs_only_witness() {
        let pairs = [(ObjectType::Key, Color::Red), (ObjectType::Ball, Color::Green)];
        let c = confound(&pairs, true, Decorrelation::Recolour);
        let goal =
            |ids: &[ObjId]| Goal { kind: Some(ObjectType::Key), color: None, distractors: ids.to_vec() };
        let (mut grid, ids) = row(&[(ObjectType::Box, Color::Red), (ObjectType::Box, Color::Blue)]);
        c.decorrelate_scene(&mut grid, Some(&goal(&ids))).expect("the blue box can take green");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Box, Color::Red), (ObjectType::Box, Color::Green)]);
        // With two red boxes the first may go green.
        let (mut grid, ids) = row(&[(ObjectType::Box, Color::Red), (ObjectType::Box, Color::Red)]);
        c.decorrelate_scene(&mut grid, Some(&goal(&ids))).expect("the first box can take green");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Box, Color::Green), (ObjectType::Box, Color::Red)]);
        // The only red box and balls (which would become green balls): nobody can take green.
        let (mut grid, ids) = row(&[(ObjectType::Box, Color::Red), (ObjectType::Ball, Color::Blue)]);
        assert!(c.decorrelate_scene(&mut grid, Some(&goal(&ids))).is_err());
    }

    #[test]
    fn several_pairs_keep_each_others_witness() {
        let pairs = [(ObjectType::Key, Color::Red), (ObjectType::Ball, Color::Green)];
        let mut env = level("Custom-GoToObjK-v0", confound(&pairs, true, Decorrelation::Recolour));
        for s in 0..2000 {
            env.reset(Some(&[s]), None).expect("generates");
            let o = objs(&env);
            for (t, c) in pairs {
                assert!(!o.contains(&(t, c)), "seed {s}: {o:?}");
                assert!(o.iter().any(|&(t2, c2)| c2 == c && t2 != t), "seed {s}: {o:?}");
            }
        }
    }

    #[test]
    fn a_witness_no_distractor_can_take_rejects_instead_of_panicking() {
        let c = confound(&[(ObjectType::Door, Color::Red)], true, Decorrelation::Recolour);
        let mut grid = Grid::new(5, 5).expect("5x5");
        let ball = grid.place(1, 1, WorldObj::new(ObjectType::Ball, Color::Blue));
        let goal = Goal { kind: None, color: Some(Color::Red), distractors: vec![ball] };
        assert!(matches!(c.decorrelate_scene(&mut grid, Some(&goal)), Err(GenError::Reject(_))));
        let none = Goal { kind: Some(ObjectType::Key), color: None, distractors: vec![] };
        let c = confound(&KEY_RED, true, Decorrelation::Recolour);
        assert!(matches!(c.decorrelate_scene(&mut grid, Some(&none)), Err(GenError::Reject(_))));
        // A level where it never can: a clean error after the attempt limit.
        let door = Confound::new(vec![(ObjectType::Door, Color::Red)], true).expect("valid");
        let mut env = level("Custom-GoToColorR-v0", door);
        assert!(env.reset(Some(&[0]), None).is_err());
    }

    #[test]
    fn colors_for_is_what_fix_color_gives() {
        let pairs = [(ObjectType::Key, Color::Red), (ObjectType::Ball, Color::Blue)];
        for decorrelate in [false, true] {
            let c = confound(&pairs, decorrelate, Decorrelation::Reject);
            let mut rng = NpRandom::from_seed_words(&[1]);
            for kind in [ObjectType::Key, ObjectType::Ball, ObjectType::Box] {
                let want: Vec<Color> = c.colors_for(kind, &Color::NAMES_SORTED).collect();
                let mut seen = std::collections::BTreeSet::new();
                for _ in 0..400 {
                    let drawn = rng.rand_elem(&Color::NAMES_SORTED);
                    seen.insert(
                        c.fix_color(kind, drawn, &Color::NAMES_SORTED, &mut rng).expect("allowed").index(),
                    );
                }
                let want: std::collections::BTreeSet<u8> = want.iter().map(|c| c.index()).collect();
                assert_eq!(seen, want, "{kind:?}, decorrelate={decorrelate}");
            }
        }
    }

    #[test]
    fn a_confound_that_leaves_too_few_unique_objects_rejects_instead_of_hanging() {
        // MoveTwoAcross S8N9 needs 18 unique distractors; without purple keys only 17 exist.
        let c = Confound::new(vec![(ObjectType::Key, Color::Purple)], true).expect("valid");
        let mut env = level("BabyAI-MoveTwoAcrossS8N9-v0", c.with_decorrelation(Decorrelation::Reject));
        let err = env.reset(Some(&[2]), None).expect_err("infeasible");
        assert!(err.to_string().contains("no unique object to add"), "{err}");
    }

    #[test]
    fn pairs_that_leave_a_colour_no_type_reject_instead_of_panicking() {
        // Every type is paired with another colour, so a red object can be none of them.
        let pairs = [
            (ObjectType::Key, Color::Green),
            (ObjectType::Ball, Color::Blue),
            (ObjectType::Box, Color::Grey),
        ];
        let c = confound(&pairs, false, Decorrelation::Recolour);
        let types = [ObjectType::Key, ObjectType::Ball, ObjectType::Box];
        let mut rng = NpRandom::from_seed_words(&[0]);
        assert!(matches!(
            c.fix_type(Color::Red, ObjectType::Key, &types, &mut rng),
            Err(GenError::Reject(_))
        ));
        assert_eq!(c.fix_type(Color::Blue, ObjectType::Key, &types, &mut rng).ok(), Some(ObjectType::Ball));
        let mut env = level("Custom-GoToColorR-v0", Confound::new(pairs.to_vec(), false).expect("valid"));
        let err = env.reset(Some(&[0]), None).expect_err("no red object can be placed");
        assert!(err.to_string().contains("every type is paired with another colour"), "{err}");
        // A colour no pair leaves without a type: the same pairs on a level without a red goal work.
        let mut fine = level("BabyAI-GoToLocal-v0", Confound::new(pairs.to_vec(), false).expect("valid"));
        assert!(fine.reset(Some(&[0]), None).is_ok());
    }

    #[test]
    fn specs_parse_in_either_order_and_print_back() {
        let c: Confound = "key:red, green:ball".parse().expect("valid spec");
        assert_eq!(c.pairs, vec![(ObjectType::Key, Color::Red), (ObjectType::Ball, Color::Green)]);
        assert!(!c.decorrelate);
        assert_eq!(c.to_string(), "key:red,ball:green");
        assert_eq!(c.to_string().parse::<Confound>().expect("reads back"), c);
        assert_eq!(Confound::from_names(&c.names(), false).expect("names read back"), c);
        for empty in ["none", "", "  "] {
            assert!(empty.parse::<Confound>().expect("no pairs").is_empty());
        }
        assert_eq!(Confound::default().to_string(), "none");
    }

    #[test]
    fn bad_specs_name_the_pair_and_the_value() {
        let err = |spec: &str| spec.parse::<Confound>().expect_err(spec);
        assert_eq!(err("kye:red"), r#"pair 0: unknown object type "kye""#);
        assert_eq!(err("key:red,ball:rouge"), r#"pair 1: unknown colour "rouge""#);
        assert_eq!(err("rouge:ball"), r#"pair 0: unknown colour "rouge""#);
        assert_eq!(err("key"), r#""key" is not type:colour (e.g. key:red) or none"#);
        assert_eq!(err("key:"), r#""key:" is not type:colour (e.g. key:red) or none"#);
        assert!(err("key:ball").contains("names two types"));
        assert!(err("red:blue").contains("names two colours"));
        assert!(err("key:red,ball:red").contains("repeats a type or colour"));
        assert!(err("wall:red").contains("is not key, ball, box or door"));
        assert!(err("key:red,key:blue").contains("pair 1"));
    }

    #[test]
    fn confounding_values_follow_the_named_side() {
        let c: Confound = "key:red,ball:green".parse().expect("valid");
        let (key, red) = (Attribute::Type(ObjectType::Key), Attribute::Color(Color::Red));
        let (ball, green) = (Attribute::Type(ObjectType::Ball), Attribute::Color(Color::Green));
        // "Go to the key": red objects are the first pair's confound, both sides of the other pair.
        assert_eq!(c.confounding(key), vec![red, ball, green]);
        assert_eq!(c.confounding(red), vec![key, ball, green]);
        let box_ = Attribute::Type(ObjectType::Box);
        assert_eq!(c.confounding(box_), vec![key, red, ball, green]);
        assert!(c.matches(key, ObjectType::Box, Color::Red));
        assert!(c.matches(key, ObjectType::Key, Color::Red), "the red key is both");
        assert!(!c.matches(key, ObjectType::Key, Color::Blue), "a blue key is the goal's only");
        assert!(!c.matches(key, ObjectType::Door, Color::Red), "doors are never the confound's");
        assert!(c.matches(red, ObjectType::Key, Color::Blue));
        assert!(!c.matches(red, ObjectType::Box, Color::Red));
        assert!(c.twins(key, red) && c.twins(red, key) && c.twins(ball, green));
        assert!(!c.twins(key, green) && !c.twins(key, key) && !c.twins(box_, red));
    }

    #[test]
    fn the_thesis_levels_name_their_goal() {
        use crate::babyai::levels::{level_naming, named_goal};
        let named = |id: &str| named_goal(&level_config(id).expect("registered").kind);
        assert_eq!(named("Custom-GoToObjK-v0"), Some(Attribute::Type(ObjectType::Key)));
        assert_eq!(named("Custom-GoToColorG-v0"), Some(Attribute::Color(Color::Green)));
        assert_eq!(named("Custom-GoToObj-v0"), None, "a drawn type is no fixed goal");
        assert_eq!(named("BabyAI-GoToLocal-v0"), None);
        assert_eq!(level_naming(Attribute::Color(Color::Blue)), Some("Custom-GoToColorB-v0"));
        assert_eq!(level_naming(Attribute::Type(ObjectType::Box)), Some("Custom-GoToObjBx-v0"));
        assert_eq!(level_naming(Attribute::Color(Color::Purple)), None);
        assert_eq!(Attribute::named("colour", "red"), Ok(Attribute::Color(Color::Red)));
        assert_eq!(Attribute::named("type", "kye"), Err(r#"unknown type "kye""#.to_string()));
        assert!(Attribute::named("size", "big").is_err());
    }
}

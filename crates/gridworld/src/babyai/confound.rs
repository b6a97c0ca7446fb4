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

use super::region::Region;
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
/// ("go to the key"), a colour ("go to the red object") or a region of the room ("go to the
/// object in the bottom right").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Attribute {
    /// An object type.
    Type(ObjectType),
    /// A colour.
    Color(Color),
    /// A region of the object's room.
    Position(Region),
}

impl Attribute {
    /// The attribute's name as the bindings spell it: `"type"`, `"colour"` or `"position"`.
    pub fn attribute_name(self) -> &'static str {
        match self {
            Self::Type(_) => "type",
            Self::Color(_) => "colour",
            Self::Position(_) => "position",
        }
    }

    /// The value's name, e.g. `"key"`, `"red"` or `"bottom-right"`.
    pub fn value_name(self) -> String {
        match self {
            Self::Type(t) => t.name().to_string(),
            Self::Color(c) => c.name().to_string(),
            Self::Position(r) => r.to_string(),
        }
    }

    /// From an attribute's and a value's names, e.g. `("type", "key")`; the error names the one
    /// at fault.
    pub fn named(attribute: &str, value: &str) -> Result<Self, String> {
        let parsed = match attribute {
            "type" => ObjectType::from_name(value).map(Self::Type),
            "colour" | "color" => Color::from_name(value).map(Self::Color),
            "position" => value.parse::<Region>().ok().map(Self::Position),
            _ => return Err(format!("unknown attribute {attribute:?} (type, colour or position)")),
        };
        parsed.ok_or_else(|| format!("unknown {attribute} {value:?}"))
    }
}

impl FromStr for Attribute {
    type Err = String;

    /// A bare value, its attribute told by the name: `"key"` is a type, `"red"` a colour,
    /// `"bottom-right"` a position.
    fn from_str(value: &str) -> Result<Self, String> {
        ObjectType::from_name(value)
            .map(Self::Type)
            .or_else(|| Color::from_name(value).map(Self::Color))
            .or_else(|| value.parse::<Region>().ok().map(Self::Position))
            .ok_or_else(|| format!("{value:?} is neither an object type, a colour nor a region"))
    }
}

impl fmt::Display for Attribute {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.value_name())
    }
}

/// What an instruction names of its goal, or one side of a confound: a type, a colour, a region,
/// or several of them ("the red ball"); an object fits when it has every one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Named {
    /// The type named, if any.
    pub kind: Option<ObjectType>,
    /// The colour named, if any.
    pub color: Option<Color>,
    /// The region named, if any.
    pub region: Option<Region>,
}

impl Named {
    /// The attributes named, in the order type, colour, position.
    pub fn attributes(&self) -> Vec<Attribute> {
        let mut out = Vec::with_capacity(3);
        out.extend(self.kind.map(Attribute::Type));
        out.extend(self.color.map(Attribute::Color));
        out.extend(self.region.map(Attribute::Position));
        out
    }

    /// From attribute values, at most one of each attribute; the error names the repeated one.
    pub fn from_attributes(attributes: &[Attribute]) -> Result<Self, String> {
        let mut n = Self::default();
        for &a in attributes {
            let taken = match a {
                Attribute::Type(t) => n.kind.replace(t).is_some(),
                Attribute::Color(c) => n.color.replace(c).is_some(),
                Attribute::Position(r) => n.region.replace(r).is_some(),
            };
            if taken {
                return Err(format!("names two values of {}", a.attribute_name()));
            }
        }
        Ok(n)
    }

    /// Whether nothing is named.
    pub fn is_empty(&self) -> bool {
        self.kind.is_none() && self.color.is_none() && self.region.is_none()
    }

    /// The same without its region: what an object's look must fit.
    pub fn look(&self) -> Self {
        Self { region: None, ..*self }
    }

    /// Whether an object of `kind` and `color` looks as named (the region not considered).
    pub fn looks_like(&self, kind: ObjectType, color: Color) -> bool {
        self.kind.is_none_or(|k| k == kind) && self.color.is_none_or(|c| c == color)
    }

    /// Whether an object of `kind` and `color` at `pos` fits, regions taken over the room of side
    /// `room_size` that holds `pos`.
    pub fn fits(&self, kind: ObjectType, color: Color, pos: (i64, i64), room_size: i64) -> bool {
        self.looks_like(kind, color)
            && self.region.is_none_or(|r| r.cells_around(pos, room_size).contains(pos))
    }

    /// Words for the description, colour first: "red ball", "key", "bottom-right" (the spec's
    /// side).
    pub fn words(&self) -> String {
        let words = [
            self.color.map(Attribute::Color),
            self.kind.map(Attribute::Type),
            self.region.map(Attribute::Position),
        ];
        words.into_iter().flatten().map(Attribute::value_name).collect::<Vec<_>>().join(" ")
    }
}

impl From<Attribute> for Named {
    fn from(a: Attribute) -> Self {
        Self::from_attributes(&[a]).expect("one attribute")
    }
}

impl FromStr for Named {
    type Err = String;

    /// Space-separated values, e.g. `"red ball"`, `"key"`, `"bottom-right"`.
    fn from_str(words: &str) -> Result<Self, String> {
        let attributes = words.split_whitespace().map(str::parse).collect::<Result<Vec<Attribute>, _>>()?;
        if attributes.is_empty() {
            return Err("names nothing".to_string());
        }
        Self::from_attributes(&attributes).map_err(|e| format!("{words:?} {e}"))
    }
}

/// A confound of position: objects that look like `object` always lie in `region` of their room,
/// and nothing else does (thesis §4.3.1: the red ball always in the bottom-right cell).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Placement {
    /// The look tied to the region: a type, a colour or both (no region).
    pub object: Named,
    /// Where such objects lie.
    pub region: Region,
}

impl Placement {
    /// The region as a [`Named`] side.
    fn region_side(&self) -> Named {
        Named { region: Some(self.region), ..Named::default() }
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
    /// The region the mission names, if any.
    pub region: Option<Region>,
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
    /// The confounds of position; no object looks like two of them, no two share a region.
    pub placements: Vec<Placement>,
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
        Ok(Self { pairs, placements: Vec::new(), decorrelate, decorrelation: Decorrelation::default() })
    }

    /// The same confound with `placements` too. Each must name a look (a type among key, ball and
    /// box, a colour, or both) and a region; no object may look like two of them, no two may share
    /// a region, and a look of both a type and a colour must agree with every pair (a `red ball`
    /// cannot be placed while keys are red).
    pub fn placed(mut self, placements: Vec<Placement>) -> Result<Self, String> {
        for (k, p) in placements.iter().enumerate() {
            let o = p.object;
            if o.region.is_some() || (o.kind.is_none() && o.color.is_none()) {
                return Err(format!("placement {k}: {:?} is not a type, a colour or both", o.words()));
            }
            if let Some(t) = o.kind.filter(|t| !PAIRABLE[..3].contains(t)) {
                return Err(format!("placement {k}: type {t} is not key, ball or box"));
            }
            if let (Some(t), Some(c)) = (o.kind, o.color) {
                if let Some(&(pt, pc)) = self.pairs.iter().find(|&&(pt, pc)| (pt == t) != (pc == c)) {
                    return Err(format!("placement {k}: no {c} {t} exists while the pair {pt}:{pc} holds"));
                }
            }
            for q in &placements[..k] {
                let q = q.object;
                let kinds = o.kind.is_none() || q.kind.is_none() || o.kind == q.kind;
                let colors = o.color.is_none() || q.color.is_none() || o.color == q.color;
                if kinds && colors {
                    return Err(format!(
                        "placement {k}: an object can look like both {:?} and {:?}",
                        q.words(),
                        o.words()
                    ));
                }
            }
            if placements[..k].iter().any(|q| q.region == p.region) {
                return Err(format!("placement {k}: region {} is tied twice", p.region));
            }
        }
        self.placements = placements;
        Ok(self)
    }

    /// The one parser of confound pairs given as names. A pair of a type and a colour, in either
    /// order (`["key", "red"]` or `["red", "key"]`), is stored as `(type, colour)`; a pair of a
    /// region and a look (`["red ball", "bottom-right-corner"]`, `["bottom-right", "key"]`) is a
    /// [`Placement`]. The error names the pair by its index and the value at fault.
    pub fn from_names<S: AsRef<str>>(pairs: &[[S; 2]], decorrelate: bool) -> Result<Self, String> {
        let mut parsed = Vec::with_capacity(pairs.len());
        let mut placements = Vec::new();
        for (k, [a, b]) in pairs.iter().enumerate() {
            let (a, b) = (a.as_ref().trim(), b.as_ref().trim());
            let region = |v: &str| v.parse::<Region>().ok();
            if let Some((region, look)) = region(a).map(|r| (r, b)).or_else(|| region(b).map(|r| (r, a))) {
                let object: Named = look.parse().map_err(|e| format!("pair {k}: {e}"))?;
                if object.region.is_some() {
                    return Err(format!(
                        "pair {k} ({a:?}, {b:?}) names two regions; a region is tied to a look"
                    ));
                }
                placements.push(Placement { object, region });
                continue;
            }
            let pair = match (a.parse::<Attribute>(), b.parse::<Attribute>()) {
                (Ok(Attribute::Type(t)), Ok(Attribute::Color(c)))
                | (Ok(Attribute::Color(c)), Ok(Attribute::Type(t))) => (t, c),
                (Ok(Attribute::Type(_)), Ok(Attribute::Type(_))) => {
                    return Err(format!(
                        "pair {k} ({a:?}, {b:?}) names two types; a pair ties a type to a colour or a region"
                    ))
                }
                (Ok(Attribute::Color(_)), Ok(Attribute::Color(_))) => {
                    return Err(format!(
                    "pair {k} ({a:?}, {b:?}) names two colours; a pair ties a colour to a type or a region"
                ))
                }
                // Several words on a side: only a region can be tied to a look of two attributes.
                _ if a.contains(' ') || b.contains(' ') => {
                    return Err(format!(
                        "pair {k} ({a:?}, {b:?}): only a region can be tied to a look of several words"
                    ))
                }
                // One side unknown: name it as what the other side leaves it to be.
                (Ok(Attribute::Color(_)), Err(_)) => {
                    return Err(format!("pair {k}: unknown object type or region {b:?}"))
                }
                (Ok(Attribute::Type(_)), Err(_)) => {
                    return Err(format!("pair {k}: unknown colour or region {b:?}"))
                }
                (Err(_), Ok(Attribute::Color(_))) | (Err(_), Err(_)) => {
                    return Err(format!("pair {k}: unknown object type or region {a:?}"))
                }
                (Err(_), Ok(Attribute::Type(_))) => {
                    return Err(format!("pair {k}: unknown colour or region {a:?}"))
                }
                (Ok(Attribute::Position(_)), _) | (_, Ok(Attribute::Position(_))) => {
                    unreachable!("regions were taken above")
                }
            };
            parsed.push(pair);
        }
        Self::new(parsed, decorrelate)?.placed(placements)
    }

    /// The pairs as names, `[type, colour]` each, then the placements as `[look, region]` (what
    /// [`Confound::from_names`] reads back).
    pub fn names(&self) -> Vec<[String; 2]> {
        let pairs = self.pairs.iter().map(|&(t, c)| [t.name().to_string(), c.name().to_string()]);
        pairs.chain(self.placements.iter().map(|p| [p.object.words(), p.region.to_string()])).collect()
    }

    /// The two sides of every pair (type, colour) and placement (look, region), in order.
    pub fn sides(&self) -> impl Iterator<Item = (Named, Named)> + '_ {
        let pairs = self.pairs.iter().map(|&(t, c)| (Attribute::Type(t).into(), Attribute::Color(c).into()));
        pairs.chain(self.placements.iter().map(|p| (p.object, p.region_side())))
    }

    /// What makes an object the confound's when the instruction names `named`: for each pair or
    /// placement, its other side where `named` names exactly one side (a look names a placement's
    /// side when it includes it: "the red ball" names `ball`), nothing where it names both, both
    /// sides where it names neither.
    pub fn confounding(&self, named: &Named) -> Vec<Named> {
        let mut out = Vec::with_capacity(2 * (self.pairs.len() + self.placements.len()));
        let names = |side: &Named| {
            side.kind.is_none_or(|k| named.kind == Some(k))
                && side.color.is_none_or(|c| named.color == Some(c))
                && side.region.is_none_or(|r| named.region == Some(r))
        };
        for (a, b) in self.sides() {
            match (names(&a), names(&b)) {
                (true, false) => out.push(b),
                (false, true) => out.push(a),
                (true, true) => {}
                (false, false) => out.extend([a, b]),
            }
        }
        out
    }

    /// Whether an object of `kind` and `color` at `pos` is the confound's when the instruction
    /// names `named`: a key, ball or box that fits one of [`Confound::confounding`]'s sides (a goal
    /// object included: in the confounded env the red key is both), regions taken over the room
    /// of side `room_size` that holds `pos`.
    pub fn matches(
        &self,
        named: &Named,
        kind: ObjectType,
        color: Color,
        pos: (i64, i64),
        room_size: i64,
    ) -> bool {
        matches!(kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
            && self.confounding(named).iter().any(|side| side.fits(kind, color, pos, room_size))
    }

    /// Whether instructions naming `a` and `b` name the two sides of one pair or placement
    /// exactly (under the confound they pick the same objects).
    pub fn twins(&self, a: &Named, b: &Named) -> bool {
        a != b && self.sides().any(|(x, y)| (x == *a && y == *b) || (x == *b && y == *a))
    }

    /// The same confound with decorrelation procedure `decorrelation`.
    pub fn with_decorrelation(mut self, decorrelation: Decorrelation) -> Self {
        self.decorrelation = decorrelation;
        self
    }

    /// Whether there is nothing to enforce.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty() && self.placements.is_empty()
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

    /// The region an object of `kind` and `color` must lie in: the region of the placement it
    /// looks like, in confounded mode; `None` otherwise.
    pub fn home(&self, kind: ObjectType, color: Color) -> Option<Region> {
        if self.decorrelate || !matches!(kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box) {
            return None;
        }
        self.placements.iter().find(|p| p.object.looks_like(kind, color)).map(|p| p.region)
    }

    /// Whether an object of `kind` and `color` may lie at `pos` (regions taken over the room of
    /// side `room_size` that holds it). Confounded: an object that looks like a placement's lies
    /// in its region and in no other's, every other object outside them all. Decorrelated: no
    /// object lies in the region of a placement it looks like. Only keys, balls and boxes are
    /// constrained.
    pub fn allowed_at(&self, kind: ObjectType, color: Color, pos: (i64, i64), room_size: i64) -> bool {
        if self.placements.is_empty() || !matches!(kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
        {
            return true;
        }
        self.placements.iter().all(|p| {
            let looks = p.object.looks_like(kind, color);
            let inside = p.region.cells_around(pos, room_size).contains(pos);
            if self.decorrelate {
                !(looks && inside)
            } else {
                looks == inside
            }
        })
    }

    /// The look of an object a level puts inside `region` on purpose (a position goal) or, with
    /// `inside` false, keeps out of it (its distractors), given the type and colour just drawn
    /// from `types` and `colors`: kept if the placements and the pairs allow an object of that
    /// look there, else drawn uniformly among the looks they allow (an `Err` rejects the attempt
    /// if there is none). Confounded, the object in a placement's region looks like the
    /// placement's look and those outside it do not; decorrelated, the object in the region does
    /// not.
    pub fn fix_look(
        &self,
        region: Region,
        inside: bool,
        (kind, color): (ObjectType, Color),
        types: &[ObjectType],
        colors: &[Color],
        rng: &mut NpRandom,
    ) -> GenResult<(ObjectType, Color)> {
        let allowed = |k: ObjectType, c: Color| {
            let placed = self.placements.iter().filter(|p| p.region == region).all(|p| {
                let looks = p.object.looks_like(k, c);
                match (self.decorrelate, inside) {
                    (false, _) => looks == inside,
                    (true, true) => !looks,
                    (true, false) => true,
                }
            });
            // Confounded, an object that looks like another region's placement cannot lie inside.
            let elsewhere = self.decorrelate
                || !inside
                || !self.placements.iter().any(|p| p.region != region && p.object.looks_like(k, c));
            placed && elsewhere && self.colors_for(k, colors).any(|x| x == c)
        };
        if allowed(kind, color) {
            return Ok((kind, color));
        }
        let looks: Vec<(ObjectType, Color)> = types
            .iter()
            .flat_map(|&k| colors.iter().map(move |&c| (k, c)))
            .filter(|&(k, c)| allowed(k, c))
            .collect();
        pick(&looks, rng, "no look may lie there under the confound")
    }

    /// After a level generated: reject the scene if a key, ball or box lies where
    /// [`Confound::allowed_at`] forbids (a level that placed it by other means than
    /// `place_in_room`), or, decorrelated, if a placement has no witness: an object that looks
    /// like the placement's look where the mission names its region, else an object in its region.
    /// Draws nothing.
    pub fn check_placements(&self, grid: &Grid, room_size: i64, goal: Option<&Goal>) -> GenResult<()> {
        if self.placements.is_empty() {
            return Ok(());
        }
        let placed = || {
            (0..grid.width() as i64)
                .flat_map(move |x| (0..grid.height() as i64).map(move |y| (x, y)))
                .filter_map(|(x, y)| {
                    let o = grid.get_obj(x as usize, y as usize)?;
                    matches!(o.kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
                        .then_some((o, (x, y)))
                })
        };
        if placed().any(|(o, pos)| !self.allowed_at(o.kind, o.color, pos, room_size)) {
            return Err(GenError::Reject("placement: an object lies where the confound forbids"));
        }
        if !self.decorrelate {
            return Ok(());
        }
        for p in &self.placements {
            let witness = if goal.is_some_and(|g| g.region == Some(p.region)) {
                placed().any(|(o, _)| p.object.looks_like(o.kind, o.color))
            } else {
                placed().any(|(_, pos)| p.region.cells_around(pos, room_size).contains(pos))
            };
            if !witness {
                return Err(GenError::Reject("decorrelate: no witness of a placement"));
            }
        }
        Ok(())
    }
}

impl FromStr for Confound {
    type Err = String;

    /// `gen-dataset`'s `--confound` syntax: `"key:red,ball:green"` (either side first), a look
    /// and a region (`"red ball:bottom-right-corner"`), or `"none"` (or nothing) for no pairs.
    /// Confounded mode; see [`Confound::from_names`].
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
                _ => {
                    return Err(format!(
                        "{:?} is not type:colour, look:region (e.g. key:red, red ball:bottom-right) or none",
                        part.trim()
                    ))
                }
            }
        }
        Self::from_names(&pairs, false)
    }
}

impl fmt::Display for Confound {
    /// The `--confound` spec of the pairs (`none` without any); reads back with `parse`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (k, [a, b]) in self.names().iter().enumerate() {
            write!(f, "{}{a}:{b}", if k == 0 { "" } else { "," })?;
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
        let goal = |kind, color| Goal { kind, color, region: None, distractors: vec![] };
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
        let goal = Goal { kind: None, color: Some(Color::Green), region: None, distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the box can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Ball, Color::Green), (ObjectType::Box, Color::Red)]);
        // A key is never recoloured into the pair; under the inversion a red distractor is never
        // retyped into a key (it would be one of the pair).
        let (mut grid, ids) = row(&[(ObjectType::Key, Color::Blue), (ObjectType::Ball, Color::Blue)]);
        let goal = Goal { kind: Some(ObjectType::Key), color: None, region: None, distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the ball can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Key, Color::Blue), (ObjectType::Ball, Color::Red)]);
        let (mut grid, ids) = row(&[(ObjectType::Ball, Color::Red), (ObjectType::Box, Color::Blue)]);
        let goal = Goal { kind: None, color: Some(Color::Red), region: None, distractors: ids.clone() };
        c.decorrelate_scene(&mut grid, Some(&goal)).expect("the box can take it");
        assert_eq!(colours(&grid, &ids), [(ObjectType::Ball, Color::Red), (ObjectType::Key, Color::Blue)]);
    }

    #[test]
    fn recolour_does_not_take_another_pairs_only_witness() {
        let pairs = [(ObjectType::Key, Color::Red), (ObjectType::Ball, Color::Green)];
        let c = confound(&pairs, true, Decorrelation::Recolour);
        let goal = |ids: &[ObjId]| Goal {
            kind: Some(ObjectType::Key),
            color: None,
            region: None,
            distractors: ids.to_vec(),
        };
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
        let goal = Goal { kind: None, color: Some(Color::Red), region: None, distractors: vec![ball] };
        assert!(matches!(c.decorrelate_scene(&mut grid, Some(&goal)), Err(GenError::Reject(_))));
        let none = Goal { kind: Some(ObjectType::Key), color: None, region: None, distractors: vec![] };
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
        assert_eq!(err("kye:red"), r#"pair 0: unknown object type or region "kye""#);
        assert_eq!(err("key:red,ball:rouge"), r#"pair 1: unknown colour or region "rouge""#);
        assert_eq!(err("rouge:ball"), r#"pair 0: unknown colour or region "rouge""#);
        let syntax = "is not type:colour, look:region (e.g. key:red, red ball:bottom-right) or none";
        assert_eq!(err("key"), format!(r#""key" {syntax}"#));
        assert_eq!(err("key:"), format!(r#""key:" {syntax}"#));
        assert!(err("key:ball").contains("names two types"));
        assert!(err("red:blue").contains("names two colours"));
        assert!(err("key:red,ball:red").contains("repeats a type or colour"));
        assert!(err("wall:red").contains("is not key, ball, box or door"));
        assert!(err("key:red,key:blue").contains("pair 1"));
    }

    #[test]
    fn confounding_values_follow_the_named_side() {
        let c: Confound = "key:red,ball:green".parse().expect("valid");
        let n = |a: Attribute| Named::from(a);
        let (key, red) = (n(Attribute::Type(ObjectType::Key)), n(Attribute::Color(Color::Red)));
        let (ball, green) = (n(Attribute::Type(ObjectType::Ball)), n(Attribute::Color(Color::Green)));
        // "Go to the key": red objects are the first pair's confound, both sides of the other pair.
        assert_eq!(c.confounding(&key), vec![red, ball, green]);
        assert_eq!(c.confounding(&red), vec![key, ball, green]);
        let box_ = n(Attribute::Type(ObjectType::Box));
        assert_eq!(c.confounding(&box_), vec![key, red, ball, green]);
        let m = |named: &Named, kind, color| c.matches(named, kind, color, (1, 1), 8);
        assert!(m(&key, ObjectType::Box, Color::Red));
        assert!(m(&key, ObjectType::Key, Color::Red), "the red key is both");
        assert!(!m(&key, ObjectType::Key, Color::Blue), "a blue key is the goal's only");
        assert!(!m(&key, ObjectType::Door, Color::Red), "doors are never the confound's");
        assert!(m(&red, ObjectType::Key, Color::Blue));
        assert!(!m(&red, ObjectType::Box, Color::Red));
        assert!(c.twins(&key, &red) && c.twins(&red, &key) && c.twins(&ball, &green));
        assert!(!c.twins(&key, &green) && !c.twins(&key, &key) && !c.twins(&box_, &red));
    }

    #[test]
    fn the_thesis_levels_name_their_goal() {
        use crate::babyai::levels::{level_naming, named_goal};
        let named = |id: &str| named_goal(&level_config(id).expect("registered").kind);
        let n = |words: &str| words.parse::<Named>().expect("a description");
        assert_eq!(named("Custom-GoToObjK-v0"), Some(n("key")));
        assert_eq!(named("Custom-GoToColorG-v0"), Some(n("green")));
        assert_eq!(named("Custom-GoToRedBall-v0"), Some(n("red ball")));
        assert_eq!(named("Custom-GoToRegionBR-v0"), Some(n("bottom-right")));
        assert_eq!(named("Custom-GoToCornerTL-v0"), Some(n("top-left-corner")));
        assert_eq!(named("Custom-GoToObj-v0"), None, "a drawn type is no fixed goal");
        assert_eq!(named("BabyAI-GoToLocal-v0"), None);
        assert_eq!(level_naming(&n("blue")), Some("Custom-GoToColorB-v0"));
        assert_eq!(level_naming(&n("box")), Some("Custom-GoToObjBx-v0"));
        assert_eq!(level_naming(&n("ball green")), Some("Custom-GoToGreenBall-v0"));
        assert_eq!(level_naming(&n("bottom-right-corner")), Some("Custom-GoToCornerBR-v0"));
        assert_eq!(level_naming(&n("purple")), None);
        assert_eq!(Attribute::named("colour", "red"), Ok(Attribute::Color(Color::Red)));
        assert_eq!(Attribute::named("type", "kye"), Err(r#"unknown type "kye""#.to_string()));
        assert!(Attribute::named("position", "bottom-right").is_ok());
        assert!(Attribute::named("size", "big").is_err());
        assert!("red red".parse::<Named>().expect_err("two colours").contains("two values of colour"));
    }

    // --- confounds of position ------------------------------------------------------------

    /// Every key, ball and box of the scene: (type, colour, position).
    fn placed(env: &BabyAiEnv) -> Vec<(ObjectType, Color, (i64, i64))> {
        let g = &env.env.grid;
        (0..g.width())
            .flat_map(|x| (0..g.height()).map(move |y| (x, y)))
            .filter_map(|(x, y)| g.get_obj(x, y).map(|o| (o, (x as i64, y as i64))))
            .filter(|(o, _)| matches!(o.kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box))
            .map(|(o, p)| (o.kind, o.color, p))
            .collect()
    }

    fn spec(spec: &str, decorrelate: bool) -> Confound {
        Confound { decorrelate, ..spec.parse().expect("valid spec") }
    }

    #[test]
    fn placements_parse_print_back_and_refuse_contradictions() {
        let c = spec("key:blue, red ball:bottom-right-corner", false);
        assert_eq!(c.to_string(), "key:blue,red ball:bottom-right-corner");
        let c = spec("bottom-right:ball", false);
        assert_eq!(c.placements[0].object, "ball".parse().expect("look"));
        assert_eq!(c.to_string(), "ball:bottom-right");
        assert_eq!(c.to_string().parse::<Confound>().expect("reads back"), c);
        assert_eq!(Confound::from_names(&c.names(), false).expect("names read back"), c);
        let err = |spec: &str| spec.parse::<Confound>().expect_err(spec);
        assert!(err("key:red,red ball:bottom-right").contains("no red ball exists"));
        assert!(err("ball:left,red:right").contains("look like both"));
        assert!(err("ball:left,key:left").contains("tied twice"));
        assert!(err("door:left").contains("not key, ball or box"));
        assert!(err("red ball:key").contains("only a region"));
        assert!(err("left:right").contains("two regions"));
        assert!(err("blob:left").contains("pair 0"));
    }

    #[test]
    fn confounded_position_puts_the_look_in_its_region_and_nothing_else_there() {
        for (id, c) in [
            ("Custom-GoToObjBl-v0", "ball:bottom-right"),
            ("Custom-GoToObjK-v0", "ball:bottom-right"),
            ("Custom-GoToColorR-v0", "red:bottom-right"),
            ("Custom-GoToRegionBR-v0", "ball:bottom-right"),
            ("Custom-GoToRegionTL-v0", "ball:bottom-right"),
            ("Custom-GoToRedBall-v0", "red ball:bottom-right-corner"),
            ("Custom-GoToCornerBR-v0", "red ball:bottom-right-corner"),
            ("Custom-GoToBlueKey-v0", "red ball:bottom-right-corner"),
        ] {
            let confound = spec(c, false);
            let p = confound.placements[0];
            let mut env = level(id, confound);
            let mut seen_inside = 0;
            for seed in 0..200u32 {
                env.reset(Some(&[seed]), None).expect("generates");
                for (kind, color, pos) in placed(&env) {
                    let inside = p.region.cells((0, 0), 8).contains(pos);
                    assert_eq!(
                        p.object.looks_like(kind, color),
                        inside,
                        "{id} {c} seed {seed}: {kind} {color} at {pos:?}"
                    );
                    seen_inside += usize::from(inside);
                }
            }
            assert!(seen_inside > 0, "{id} {c}: nothing ever lay in the region");
        }
    }

    #[test]
    fn decorrelated_position_keeps_the_look_out_and_shows_a_witness() {
        let c = "ball:bottom-right";
        let region: Region = "bottom-right".parse().expect("region");
        let inside = |pos| region.cells((0, 0), 8).contains(pos);
        // "Go to the ball": no ball in the region, some other object there.
        let mut env = level("Custom-GoToObjBl-v0", spec(c, true));
        // "Go to the object in the bottom right": it is no ball, and a ball lies elsewhere.
        let mut inverted = level("Custom-GoToRegionBR-v0", spec(c, true));
        for seed in 0..200u32 {
            env.reset(Some(&[seed]), None).expect("generates");
            let objs = placed(&env);
            assert!(objs.iter().all(|&(k, _, p)| !(k == ObjectType::Ball && inside(p))), "seed {seed}");
            assert!(objs.iter().any(|&(_, _, p)| inside(p)), "seed {seed}: no witness in the region");
            inverted.reset(Some(&[seed]), None).expect("generates");
            let objs = placed(&inverted);
            assert!(objs.iter().all(|&(k, _, p)| !(k == ObjectType::Ball && inside(p))), "seed {seed}");
            assert!(objs.iter().any(|&(k, _, _)| k == ObjectType::Ball), "seed {seed}: no ball anywhere");
            assert_eq!(
                objs.iter().filter(|&&(_, _, p)| inside(p)).count(),
                1,
                "seed {seed}: one goal in the region"
            );
            assert_eq!(inverted.env.mission, "go to the object in the bottom right");
        }
        let mut corner = level("Custom-GoToRedBall-v0", spec("red ball:bottom-right-corner", true));
        corner.reset(Some(&[3]), None).expect("generates");
        let objs = placed(&corner);
        assert!(
            objs.iter().any(|&(_, _, p)| p == (6, 6))
                && !objs.contains(&(ObjectType::Ball, Color::Red, (6, 6)))
        );
        assert_eq!(corner.env.mission, "go to the red ball");
    }

    #[test]
    fn position_matches_and_twins() {
        let c = spec("key:red,ball:bottom-right", false);
        let n = |w: &str| w.parse::<Named>().expect("description");
        let (ball, br) = (n("ball"), n("bottom-right"));
        assert_eq!(c.confounding(&ball), vec![n("key"), n("red"), br]);
        assert_eq!(c.confounding(&br), vec![n("key"), n("red"), ball]);
        assert!(c.matches(&ball, ObjectType::Box, Color::Blue, (5, 5), 8), "a box in the region");
        assert!(!c.matches(&ball, ObjectType::Box, Color::Blue, (2, 5), 8), "a box outside it");
        assert!(c.matches(&br, ObjectType::Ball, Color::Blue, (2, 2), 8), "a ball anywhere");
        assert!(c.twins(&ball, &br) && !c.twins(&n("red ball"), &br));
        let thesis = spec("red ball:bottom-right-corner", false);
        assert_eq!(thesis.confounding(&n("red ball")), vec![n("bottom-right-corner")]);
        assert!(thesis.matches(&n("red ball"), ObjectType::Key, Color::Blue, (6, 6), 8));
        assert!(!thesis.matches(&n("red ball"), ObjectType::Key, Color::Blue, (5, 6), 8));
        assert!(thesis.twins(&n("red ball"), &n("bottom-right-corner")));
    }
}

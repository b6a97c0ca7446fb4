//! Regions of a room, declared as data by name: a quadrant (`bottom-right`), a half (`left`), the
//! cells along a wall (`top-wall`), a corner cell (`bottom-right-corner`) or one cell (`cell-6-6`,
//! grid coordinates). A region is the
//! value of the position attribute: "go to the bottom right" names one, and a confound can tie one
//! to a type or colour (thesis §4.3.1: the red ball always in the bottom-right cell).
//!
//! Quadrants, halves and walls are taken over the room's interior (its walls excluded). A half of
//! an odd interior leaves the middle row or column out of both halves, so that opposite halves and
//! quadrants are the same size and never overlap.

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

/// A side of a room.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// Smaller y (Minigrid's y grows down).
    Top,
    /// Larger y.
    Bottom,
    /// Smaller x.
    Left,
    /// Larger x.
    Right,
}

impl Side {
    /// Every side.
    pub const ALL: [Self; 4] = [Self::Top, Self::Bottom, Self::Left, Self::Right];

    /// `"top"`, `"bottom"`, `"left"` or `"right"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Top => "top",
            Self::Bottom => "bottom",
            Self::Left => "left",
            Self::Right => "right",
        }
    }

    fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// A set of cells of a room, named as data (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Region {
    /// One quarter of the interior: `bottom` (else top) and `right` (else left).
    Quadrant {
        /// The bottom quadrants (larger y).
        bottom: bool,
        /// The right quadrants (larger x).
        right: bool,
    },
    /// One half of the interior.
    Half(Side),
    /// The interior cells along one wall (one row or column).
    Wall(Side),
    /// The interior cell in one corner: `bottom` (else top) and `right` (else left).
    Corner {
        /// The bottom corners (larger y).
        bottom: bool,
        /// The right corners (larger x).
        right: bool,
    },
    /// One cell, in grid coordinates.
    Cell(i64, i64),
}

/// The cells of a region in a room: `x` and `y` ranges of grid coordinates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cells {
    /// Columns.
    pub x: Range<i64>,
    /// Rows.
    pub y: Range<i64>,
}

impl Cells {
    /// Whether `(x, y)` is one of the cells.
    pub fn contains(&self, (x, y): (i64, i64)) -> bool {
        self.x.contains(&x) && self.y.contains(&y)
    }

    /// How many cells there are.
    pub fn len(&self) -> usize {
        (self.x.end - self.x.start).max(0) as usize * (self.y.end - self.y.start).max(0) as usize
    }

    /// Whether there is no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The first and the second half of `n` cells from `lo` (an odd middle cell in neither).
fn halves(lo: i64, n: i64) -> (Range<i64>, Range<i64>) {
    (lo..lo + n / 2, lo + (n + 1) / 2..lo + n)
}

impl Region {
    /// The region's cells in the room whose top-left corner (on its wall) is `top` and whose side,
    /// walls included, is `size`. A cell outside the room's interior gives no cells.
    pub fn cells(&self, top: (i64, i64), size: i64) -> Cells {
        let (lo_x, lo_y, n) = (top.0 + 1, top.1 + 1, (size - 2).max(0));
        let (all_x, all_y) = (lo_x..lo_x + n, lo_y..lo_y + n);
        let (left, right) = halves(lo_x, n);
        let (upper, lower) = halves(lo_y, n);
        match *self {
            Self::Quadrant { bottom, right: r } => {
                Cells { x: if r { right } else { left }, y: if bottom { lower } else { upper } }
            }
            Self::Half(Side::Top) => Cells { x: all_x, y: upper },
            Self::Half(Side::Bottom) => Cells { x: all_x, y: lower },
            Self::Half(Side::Left) => Cells { x: left, y: all_y },
            Self::Half(Side::Right) => Cells { x: right, y: all_y },
            Self::Wall(Side::Top) => Cells { x: all_x, y: lo_y..(lo_y + 1).min(lo_y + n) },
            Self::Wall(Side::Bottom) => Cells { x: all_x, y: (lo_y + n - 1).max(lo_y)..lo_y + n },
            Self::Wall(Side::Left) => Cells { x: lo_x..(lo_x + 1).min(lo_x + n), y: all_y },
            Self::Wall(Side::Right) => Cells { x: (lo_x + n - 1).max(lo_x)..lo_x + n, y: all_y },
            Self::Corner { bottom, right: r } if n > 0 => {
                let (x, y) = (if r { lo_x + n - 1 } else { lo_x }, if bottom { lo_y + n - 1 } else { lo_y });
                Cells { x: x..x + 1, y: y..y + 1 }
            }
            Self::Corner { .. } => Cells { x: 0..0, y: 0..0 },
            Self::Cell(x, y) if all_x.contains(&x) && all_y.contains(&y) => {
                Cells { x: x..x + 1, y: y..y + 1 }
            }
            Self::Cell(..) => Cells { x: 0..0, y: 0..0 },
        }
    }

    /// The region's cells in the room (of side `room_size`, walls included) that holds `pos`.
    pub fn cells_around(&self, pos: (i64, i64), room_size: i64) -> Cells {
        self.cells(room_top(pos, room_size), room_size)
    }

    /// How a mission names the region: "in the bottom right", "in the left half", "along the top
    /// wall", "in the bottom right corner", "at column 6 row 6".
    pub fn phrase(&self) -> String {
        let vh = |bottom: bool, right: bool| {
            format!("{} {}", if bottom { "bottom" } else { "top" }, if right { "right" } else { "left" })
        };
        match *self {
            Self::Quadrant { bottom, right } => format!("in the {}", vh(bottom, right)),
            Self::Half(s) => format!("in the {} half", s.name()),
            Self::Wall(s) => format!("along the {} wall", s.name()),
            Self::Corner { bottom, right } => format!("in the {} corner", vh(bottom, right)),
            Self::Cell(x, y) => format!("at column {x} row {y}"),
        }
    }
}

/// The top-left corner (on its wall) of the room of side `room_size` that holds `pos`, in a grid
/// of rooms sharing walls (Minigrid's `RoomGrid`: room `(i, j)` starts at `(i, j) * (size - 1)`).
/// A cell on a shared wall counts as the room after it.
pub fn room_top(pos: (i64, i64), room_size: i64) -> (i64, i64) {
    let step = (room_size - 1).max(1);
    (pos.0.max(0) / step * step, pos.1.max(0) / step * step)
}

impl FromStr for Region {
    type Err = String;

    /// `top-left` / `top-right` / `bottom-left` / `bottom-right`, `top` / `bottom` / `left` /
    /// `right` (halves), `top-wall` / `bottom-wall` / `left-wall` / `right-wall`, or `cell-X-Y`.
    fn from_str(name: &str) -> Result<Self, String> {
        let unknown = || {
            format!(
                "unknown region {name:?} (a quadrant such as bottom-right, a half such as left, a wall \
                 such as top-wall, or one cell as cell-X-Y)"
            )
        };
        if let Some(xy) = name.strip_prefix("cell-") {
            let (x, y) = xy.split_once('-').ok_or_else(unknown)?;
            let (x, y) = (x.parse::<u16>().map_err(|_| unknown())?, y.parse::<u16>().map_err(|_| unknown())?);
            return Ok(Self::Cell(x.into(), y.into()));
        }
        if let Some(side) = name.strip_suffix("-wall").and_then(Side::from_name) {
            return Ok(Self::Wall(side));
        }
        if let Some(quadrant) = name.strip_suffix("-corner") {
            return match quadrant.parse::<Region>() {
                Ok(Self::Quadrant { bottom, right }) => Ok(Self::Corner { bottom, right }),
                _ => Err(unknown()),
            };
        }
        if let Some(side) = Side::from_name(name) {
            return Ok(Self::Half(side));
        }
        let (v, h) = name.split_once('-').ok_or_else(unknown)?;
        let bottom = match v {
            "top" => false,
            "bottom" => true,
            _ => return Err(unknown()),
        };
        let right = match h {
            "left" => false,
            "right" => true,
            _ => return Err(unknown()),
        };
        Ok(Self::Quadrant { bottom, right })
    }
}

impl fmt::Display for Region {
    /// The name [`Region::from_str`] reads back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Quadrant { bottom, right } => write!(
                f,
                "{}-{}",
                if bottom { "bottom" } else { "top" },
                if right { "right" } else { "left" }
            ),
            Self::Half(s) => f.write_str(s.name()),
            Self::Wall(s) => write!(f, "{}-wall", s.name()),
            Self::Corner { bottom, right } => {
                write!(f, "{}", Self::Quadrant { bottom, right })?;
                f.write_str("-corner")
            }
            Self::Cell(x, y) => write!(f, "cell-{x}-{y}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The thesis levels' room: one 8x8 room at the origin, interior x, y in 1..=6.
    const TOP: (i64, i64) = (0, 0);
    const SIZE: i64 = 8;

    fn cells(name: &str) -> Cells {
        name.parse::<Region>().expect("a region name").cells(TOP, SIZE)
    }

    #[test]
    fn names_read_back() {
        for name in [
            "top-left",
            "top-right",
            "bottom-left",
            "bottom-right",
            "top",
            "bottom",
            "left",
            "right",
            "top-wall",
            "bottom-wall",
            "left-wall",
            "right-wall",
            "cell-6-6",
            "cell-1-3",
            "bottom-right-corner",
            "top-left-corner",
        ] {
            assert_eq!(name.parse::<Region>().expect(name).to_string(), name);
        }
        for bad in [
            "",
            "middle",
            "bottom-middle",
            "cell-6",
            "cell-a-1",
            "cell--1-2",
            "north-wall",
            "top-top",
            "left-corner",
            "top-wall-corner",
        ] {
            let err = bad.parse::<Region>().expect_err(bad);
            assert!(err.contains(&format!("{bad:?}")), "{err}");
        }
    }

    #[test]
    fn regions_of_the_thesis_room() {
        assert_eq!(cells("bottom-right"), Cells { x: 4..7, y: 4..7 });
        assert_eq!(cells("top-left"), Cells { x: 1..4, y: 1..4 });
        assert_eq!(cells("left"), Cells { x: 1..4, y: 1..7 });
        assert_eq!(cells("bottom"), Cells { x: 1..7, y: 4..7 });
        assert_eq!(cells("right-wall"), Cells { x: 6..7, y: 1..7 });
        assert_eq!(cells("top-wall"), Cells { x: 1..7, y: 1..2 });
        assert_eq!(cells("cell-6-6"), Cells { x: 6..7, y: 6..7 });
        assert_eq!(cells("bottom-right-corner"), cells("cell-6-6"));
        assert_eq!(cells("top-left-corner"), Cells { x: 1..2, y: 1..2 });
        assert_eq!(cells("top-right-corner"), Cells { x: 6..7, y: 1..2 });
        assert!(cells("cell-0-0").is_empty(), "a wall cell is outside the interior");
        assert!(cells("cell-7-3").is_empty());
        let br = cells("bottom-right");
        assert!(br.contains((6, 6)) && br.contains((4, 4)) && !br.contains((3, 6)) && !br.contains((7, 7)));
        assert_eq!(br.len(), 9);
    }

    #[test]
    fn rooms_of_a_room_grid_and_phrases() {
        assert_eq!(room_top((3, 3), 8), (0, 0));
        assert_eq!(room_top((9, 3), 8), (7, 0));
        assert_eq!(room_top((7, 15), 8), (7, 14));
        let br: Region = "bottom-right".parse().expect("quadrant");
        assert_eq!(br.cells_around((9, 2), 8), Cells { x: 11..14, y: 4..7 });
        assert_eq!(br.phrase(), "in the bottom right");
        assert_eq!(Region::Corner { bottom: true, right: true }.phrase(), "in the bottom right corner");
        assert_eq!(Region::Half(Side::Left).phrase(), "in the left half");
        assert_eq!(Region::Wall(Side::Top).phrase(), "along the top wall");
    }

    #[test]
    fn quadrants_tile_an_even_interior_and_halves_of_an_odd_one_leave_the_middle_out() {
        for size in [5, 7, 8, 9, 16] {
            let n = (size - 2) as usize;
            let quads: Vec<Cells> = ["top-left", "top-right", "bottom-left", "bottom-right"]
                .iter()
                .map(|q| q.parse::<Region>().expect("quadrant").cells((3, 2), size))
                .collect();
            let covered: usize = quads.iter().map(Cells::len).sum();
            assert_eq!(covered, (n / 2) * (n / 2) * 4, "room {size}");
            for (a, qa) in quads.iter().enumerate() {
                assert_eq!(qa.len(), quads[0].len());
                for qb in &quads[a + 1..] {
                    assert!(qa.x.clone().all(|x| qa.y.clone().all(|y| !qb.contains((x, y)))));
                }
            }
            let (l, r) =
                (Region::Half(Side::Left).cells((3, 2), size), Region::Half(Side::Right).cells((3, 2), size));
            assert_eq!(l.len(), r.len());
            assert_eq!(l.len() + r.len() + if n % 2 == 1 { n } else { 0 }, n * n, "room {size}");
        }
    }
}

//! Integer arguments as Python passes them: an `int`, or anything with `__index__` (NumPy's integer
//! scalars), checked against the Rust type's range with an error that names the argument.
//!
//! PyO3 names the argument only in the `TypeError`s of its own extraction; a negative count or an
//! int too large for the field would surface as a bare `OverflowError`. Parameters take an [`Int`]
//! instead and convert it with [`Int::get`], which says which argument and what range.

use numpy::ndarray::Dimension;
use numpy::{Element, PyArray, PyArrayMethods, PyReadonlyArray, PyReadwriteArray};
use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

/// `obj` as a Python int if it is an integer (an `int` or anything with `__index__`, as NumPy's
/// integer scalars), else a `TypeError` naming `what`. Booleans are refused: a flag is not a count.
pub fn as_index<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyInt>> {
    let refuse = || PyTypeError::new_err(format!("{what} must be an int, got {}", repr(obj)));
    if obj.is_instance_of::<PyBool>() {
        return Err(refuse());
    }
    if let Ok(i) = obj.cast::<PyInt>() {
        return Ok(i.clone());
    }
    let index = obj.py().import("operator")?.getattr("index")?;
    match index.call1((obj,)) {
        Ok(i) => i.cast_into::<PyInt>().map_err(|_| refuse()),
        Err(_) => Err(refuse()),
    }
}

/// `repr(obj)`, or `?` where even that fails.
pub fn repr(obj: &Bound<'_, PyAny>) -> String {
    obj.repr().map_or_else(|_| "?".into(), |r| r.to_string())
}

/// An integer argument, range not yet checked: its value, or the decimal digits of one beyond
/// `i128` (only ever an error, but one that can say what was passed).
#[derive(Clone, Debug)]
pub enum Int {
    /// A value within `i128`.
    Value(i128),
    /// A value above `i128::MAX` within `u128` (a bit generator's state).
    Wide(u128),
    /// A value beyond `i128`, as Python prints it.
    Huge(String),
}

impl Int {
    /// The default `v` of an optional integer argument.
    pub const fn of(v: i64) -> Self {
        Int::Value(v as i128)
    }

    /// The value as a `T`, or an error naming `name`: a `ValueError` for a negative value where
    /// `T` is unsigned, an `OverflowError` (with `T`'s range) where it does not fit otherwise.
    pub fn get<T: IntRange>(&self, name: &str) -> PyResult<T> {
        match self {
            Int::Value(v) if (T::MIN..=T::MAX).contains(v) => Ok(T::from_i128(*v)),
            Int::Wide(v) if T::from_wide(*v).is_some() => Ok(T::from_wide(*v).expect("checked")),
            Int::Value(v) if *v < 0 && T::MIN == 0 => {
                Err(PyValueError::new_err(format!("{name} must be non-negative, got {v}")))
            }
            Int::Huge(s) if s.starts_with('-') && T::MIN == 0 => {
                Err(PyValueError::new_err(format!("{name} must be non-negative, got {s}")))
            }
            Int::Value(v) => Err(out_of_range::<T>(name, &v.to_string())),
            Int::Wide(v) => Err(out_of_range::<T>(name, &v.to_string())),
            Int::Huge(s) => Err(out_of_range::<T>(name, s)),
        }
    }
}

fn out_of_range<T: IntRange>(name: &str, got: &str) -> PyErr {
    PyOverflowError::new_err(format!("{name} must be in {}, got {got}", T::range()))
}

impl<'py> FromPyObject<'_, 'py> for Int {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        // PyO3 prefixes the argument's name to this TypeError.
        let i = as_index(&obj, "")
            .map_err(|_| PyTypeError::new_err(format!("expected an int, got {}", repr(&obj))))?;
        // i64 first: one C call. The 128-bit conversions go through Python under the stable ABI.
        if let Ok(v) = i.extract::<i64>() {
            return Ok(Int::Value(v as i128));
        }
        Ok(match i.extract::<i128>() {
            Ok(v) => Int::Value(v),
            Err(_) => match i.extract::<u128>() {
                Ok(v) => Int::Wide(v),
                Err(_) => Int::Huge(i.to_string()),
            },
        })
    }
}

/// An integer type [`Int::get`] converts to: its range as `i128`.
pub trait IntRange: Copy {
    /// The smallest value.
    const MIN: i128;
    /// The largest value.
    const MAX: i128;
    /// `v`, known to be in range.
    fn from_i128(v: i128) -> Self;
    /// `v` (above `i128::MAX`) where the type holds it.
    fn from_wide(_v: u128) -> Option<Self> {
        None
    }
    /// The range, as error messages print it.
    fn range() -> String {
        format!("{}..={}", Self::MIN, Self::MAX)
    }
}

impl IntRange for u128 {
    const MIN: i128 = 0;
    const MAX: i128 = i128::MAX;
    fn from_i128(v: i128) -> Self {
        v as u128
    }
    fn from_wide(v: u128) -> Option<Self> {
        Some(v)
    }
    fn range() -> String {
        "0..2**128".into()
    }
}

macro_rules! int_range {
    ($($t:ty),*) => {$(
        impl IntRange for $t {
            const MIN: i128 = <$t>::MIN as i128;
            const MAX: i128 = <$t>::MAX as i128;
            fn from_i128(v: i128) -> Self {
                v as $t
            }
        }
    )*};
}

int_range!(u8, u16, u32, u64, usize, i32, i64, isize);

/// A read view of the array argument `what`, or a `ValueError` where another view is writing it
/// (rust-numpy's own extraction would panic there).
pub fn read<'py, T: Element, D: Dimension>(
    arr: &Bound<'py, PyArray<T, D>>,
    what: &str,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    arr.try_readonly().map_err(|e| PyValueError::new_err(format!("{what} cannot be read: {e}")))
}

/// A write view of the array argument `what`, or a `ValueError` where it is read-only or another
/// view holds it (e.g. the same array passed as input and output).
pub fn write<'py, T: Element, D: Dimension>(
    arr: &Bound<'py, PyArray<T, D>>,
    what: &str,
) -> PyResult<PyReadwriteArray<'py, T, D>> {
    arr.try_readwrite().map_err(|e| PyValueError::new_err(format!("{what} cannot be written: {e}")))
}

/// The largest array a call allocates for its result: beyond it a request (a huge `tile_size`, a
/// long batch) is an error naming what asked for it, not an allocation the machine cannot make.
pub const MAX_OUTPUT_BYTES: usize = 1 << 33;

/// The byte size of an array of `dims` of `elem`-byte items, or a `ValueError` naming `what` where
/// it exceeds [`MAX_OUTPUT_BYTES`].
pub fn check_output(dims: &[usize], elem: usize, what: &str) -> PyResult<usize> {
    let bytes = dims.iter().try_fold(elem, |acc, &d| acc.checked_mul(d));
    match bytes {
        Some(b) if b <= MAX_OUTPUT_BYTES => Ok(b),
        _ => Err(PyValueError::new_err(format!(
            "{what}: an array of shape {dims:?} is over the {MAX_OUTPUT_BYTES}-byte limit"
        ))),
    }
}

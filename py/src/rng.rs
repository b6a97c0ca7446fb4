//! `nlgoals_rs.Rng` (numpy's generator with Minigrid's helpers) and the conversion of Python
//! seeds, which every seeded class shares.

use gridworld::Color;
use nprandom::{NpRandom, Pcg64};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBool;

use crate::args::{as_index, read, repr, Int};

/// Little-endian 32-bit words of a non-negative Python (or NumPy) int of any size (numpy's seed entropy).
pub fn seed_words(seed: &Bound<'_, PyAny>) -> PyResult<Vec<u32>> {
    let seed = &as_index(seed, "seed")
        .map_err(|_| PyTypeError::new_err(format!("seed must be a non-negative int, got {}", repr(seed))))?;
    if seed.lt(0)? {
        return Err(PyValueError::new_err(format!("seed must be non-negative, got {seed}")));
    }
    let bits: usize = seed.call_method0("bit_length")?.extract()?;
    let n_words = bits.div_ceil(32).max(1);
    let bytes: Vec<u8> = seed.call_method1("to_bytes", (n_words * 4, "little"))?.extract()?;
    Ok(bytes.chunks(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

/// A non-negative int seed below 2**128 (a BabyAI vector env's or `solve_seeds`' seed).
pub fn seed_u128(seed: &Bound<'_, PyAny>) -> PyResult<u128> {
    let words = seed_words(seed)?;
    if words.len() > 4 {
        return Err(PyValueError::new_err(format!("VecEnv seeds must be below 2**128, got {seed}")));
    }
    Ok(words.iter().rev().fold(0u128, |acc, &w| (acc << 32) | w as u128))
}

/// A seed in 0..2**64 (a Python or numpy int; the tabletop's), or an error naming `what`.
pub fn seed_u64(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<u64> {
    if !obj.is_instance_of::<PyBool>() {
        if let Ok(s) = obj.extract::<u64>() {
            return Ok(s);
        }
        if obj.call_method0("__index__").is_ok() {
            return Err(PyValueError::new_err(format!("{what} must be in 0..2**64, got {obj}")));
        }
    }
    Err(PyTypeError::new_err(format!("{what} must be a non-negative int, got {}", obj.repr()?)))
}

/// The bit generator state `(state, inc, buffered 32-bit half or None)` Python sees.
pub type RngState = (u128, u128, Option<u32>);

/// A bit generator state as Python passes it in, each entry range-checked by [`rng_from_state`].
pub type RngStateIn = (Int, Int, Option<Int>);

/// The generator `state` (a `get_state` value) describes, or an error naming the entry of `what`
/// that is out of range.
pub fn rng_from_state(state: RngStateIn, what: &str) -> PyResult<NpRandom> {
    let (s, inc) = (state.0.get(&format!("{what}[0]"))?, state.1.get(&format!("{what}[1]"))?);
    let half = state.2.map(|h| h.get(&format!("{what}[2]"))).transpose()?;
    Ok(NpRandom::from_bitgen(Pcg64::from_parts(s, inc, half)))
}

/// `(ints, floats)` returned by `Rng.mixed`.
type MixedDraws<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

/// numpy's `Generator(PCG64(SeedSequence(seed)))`, bit for bit, with Minigrid's helpers.
#[pyclass(module = "nlgoals_rs", name = "Rng")]
#[derive(Clone)]
pub struct PyRng {
    inner: NpRandom,
}

#[pymethods]
impl PyRng {
    #[new]
    fn new(seed: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: NpRandom::from_seed_words(&seed_words(seed)?) })
    }

    /// `integers(low, high)`, high exclusive.
    fn integers(&mut self, low: Int, high: Int) -> PyResult<i64> {
        let (low, high): (i64, i64) = (low.get("low")?, high.get("high")?);
        if high <= low {
            return Err(PyValueError::new_err(format!("high must be > low, got low={low} high={high}")));
        }
        Ok(self.inner.integers(low, high))
    }

    /// `uniform(low, high)`; like numpy, `high - low` must be finite and non-negative.
    #[pyo3(signature = (low=0.0, high=1.0))]
    fn uniform(&mut self, low: f64, high: f64) -> PyResult<f64> {
        check_uniform_range(low, high)?;
        Ok(self.inner.uniform(low, high))
    }

    /// A mixed stream of draws in one call: where `ops[k] == 0` draw `integers(int_low[k],
    /// int_high[k])` into `ints[k]`, where `ops[k] == 1` draw `uniform(float_low[k], float_high[k])`
    /// into `floats[k]`. Returns `(ints, floats)`; unused slots hold 0.
    fn mixed<'py>(
        &mut self,
        py: Python<'py>,
        ops: Bound<'py, PyArray1<u8>>,
        int_low: Bound<'py, PyArray1<i64>>,
        int_high: Bound<'py, PyArray1<i64>>,
        float_low: Bound<'py, PyArray1<f64>>,
        float_high: Bound<'py, PyArray1<f64>>,
    ) -> PyResult<MixedDraws<'py>> {
        let (ops, int_low, int_high) =
            (read(&ops, "ops")?, read(&int_low, "int_low")?, read(&int_high, "int_high")?);
        let (float_low, float_high) = (read(&float_low, "float_low")?, read(&float_high, "float_high")?);
        let (ops, il, ih, fl, fh) = (
            ops.as_slice()?,
            int_low.as_slice()?,
            int_high.as_slice()?,
            float_low.as_slice()?,
            float_high.as_slice()?,
        );
        let n = ops.len();
        for (name, len) in
            [("int_low", il.len()), ("int_high", ih.len()), ("float_low", fl.len()), ("float_high", fh.len())]
        {
            if len != n {
                return Err(PyValueError::new_err(format!("{name} has length {len}, ops has {n}")));
            }
        }
        if let Some(k) = (0..n).find(|&k| ops[k] > 1 || (ops[k] == 0 && ih[k] <= il[k])) {
            return Err(PyValueError::new_err(format!(
                "draw {k}: op {} with int_low={} int_high={} is invalid (op must be 0 or 1, and high > low)",
                ops[k], il[k], ih[k]
            )));
        }
        for k in (0..n).filter(|&k| ops[k] == 1) {
            check_uniform_range(fl[k], fh[k]).map_err(|e| PyValueError::new_err(format!("draw {k}: {e}")))?;
        }
        let mut ints = Array1::<i64>::zeros(n);
        let mut floats = Array1::<f64>::zeros(n);
        let rng = &mut self.inner;
        py.detach(|| {
            for k in 0..n {
                if ops[k] == 0 {
                    ints[k] = rng.integers(il[k], ih[k]);
                } else {
                    floats[k] = rng.uniform(fl[k], fh[k]);
                }
            }
        });
        Ok((ints.into_pyarray(py), floats.into_pyarray(py)))
    }

    /// Minigrid `_rand_bool()`.
    fn rand_bool(&mut self) -> bool {
        self.inner.rand_bool()
    }

    /// Minigrid `_rand_elem(seq)`.
    fn rand_elem<'py>(&mut self, seq: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let items: Vec<Bound<'py, PyAny>> = seq.try_iter()?.collect::<PyResult<_>>()?;
        if items.is_empty() {
            return Err(PyValueError::new_err("rand_elem: seq is empty"));
        }
        Ok(items[self.inner.rand_index(items.len())].clone())
    }

    /// Minigrid `_rand_subset(seq, n)` (removal by first equal element, like `list.remove`).
    fn rand_subset<'py>(&mut self, seq: &Bound<'py, PyAny>, n: Int) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let n: usize = n.get("n")?;
        let mut pool: Vec<Bound<'py, PyAny>> = seq.try_iter()?.collect::<PyResult<_>>()?;
        if n > pool.len() {
            return Err(PyValueError::new_err(format!(
                "rand_subset: n = {n} exceeds len(seq) = {}",
                pool.len()
            )));
        }
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let e = pool[self.inner.rand_index(pool.len())].clone();
            let mut first = None;
            for (i, x) in pool.iter().enumerate() {
                // Identity first, as `list.remove` compares (so NaN and arrays are found).
                if x.is(&e) || x.eq(&e)? {
                    first = Some(i);
                    break;
                }
            }
            let first =
                first.ok_or_else(|| PyValueError::new_err("rand_subset: drawn element left the pool"))?;
            pool.remove(first);
            out.push(e);
        }
        Ok(out)
    }

    /// Minigrid `_rand_color()`: a name from the sorted `COLOR_NAMES`.
    fn rand_color(&mut self) -> &'static str {
        Color::random(&mut self.inner).name()
    }

    /// Minigrid `_rand_pos(x_low, x_high, y_low, y_high)`.
    fn rand_pos(&mut self, x_low: Int, x_high: Int, y_low: Int, y_high: Int) -> PyResult<(i64, i64)> {
        let (x_low, x_high): (i64, i64) = (x_low.get("x_low")?, x_high.get("x_high")?);
        let (y_low, y_high): (i64, i64) = (y_low.get("y_low")?, y_high.get("y_high")?);
        if x_high <= x_low || y_high <= y_low {
            return Err(PyValueError::new_err("rand_pos: each high must exceed its low"));
        }
        Ok(self.inner.rand_pos(x_low, x_high, y_low, y_high))
    }

    /// The bit generator state `(state, inc, buffered 32-bit half or None)`.
    fn get_state(&self) -> RngState {
        self.inner.bitgen().parts()
    }

    /// Restore a state returned by `get_state`.
    fn set_state(&mut self, state: RngStateIn) -> PyResult<()> {
        self.inner = rng_from_state(state, "state")?;
        Ok(())
    }

    fn __getstate__(&self) -> RngState {
        self.get_state()
    }

    fn __setstate__(&mut self, state: RngStateIn) -> PyResult<()> {
        self.set_state(state)
    }

    fn __getnewargs__(&self) -> (u32,) {
        (0,)
    }
}

/// `high - low` finite and non-negative, as numpy's `uniform` requires.
fn check_uniform_range(low: f64, high: f64) -> PyResult<()> {
    let range = high - low;
    if range.is_nan() || range < 0.0 || range.is_infinite() {
        return Err(PyValueError::new_err(format!(
            "uniform: high - low must be finite and >= 0, got low={low} high={high}"
        )));
    }
    Ok(())
}

//! numpy-compatible randomness: `SeedSequence` → `PCG64` → `Generator.integers` / `uniform`, bit for
//! bit, plus Minigrid's `_rand_*` helpers. Seed-for-seed identity with Minigrid (the gridworld) and
//! the tabletop's reproducible seeds rest on this crate; it depends on nothing, so both worlds can.

#![warn(missing_docs)]

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;
const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// numpy's `SeedSequence` with the default pool size of four 32-bit words (no spawn key).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

impl SeedSequence {
    /// Seed from entropy given as little-endian 32-bit words (how numpy splits a Python int).
    /// An empty slice is treated as the seed 0.
    pub fn from_words(words: &[u32]) -> Self {
        let mut hash_const = INIT_A;
        let mut hashmix = |v: u32| -> u32 {
            let mut v = v ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_A);
            v = v.wrapping_mul(hash_const);
            v ^ (v >> XSHIFT)
        };
        let mix = |x: u32, y: u32| -> u32 {
            let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
            r ^ (r >> XSHIFT)
        };
        let mut pool = [0u32; POOL_SIZE];
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(words.get(i).copied().unwrap_or(0));
        }
        for src in 0..POOL_SIZE {
            for dst in 0..POOL_SIZE {
                if src != dst {
                    let h = hashmix(pool[src]);
                    pool[dst] = mix(pool[dst], h);
                }
            }
        }
        for &w in words.iter().skip(POOL_SIZE) {
            for slot in pool.iter_mut() {
                let h = hashmix(w);
                *slot = mix(*slot, h);
            }
        }
        Self { pool }
    }

    /// Seed from a non-negative integer (up to 128 bits), as `SeedSequence(seed)` would.
    pub fn from_u128(seed: u128) -> Self {
        let mut words = [0u32; 4];
        let mut n = 0;
        let mut s = seed;
        loop {
            words[n] = s as u32;
            n += 1;
            s >>= 32;
            if s == 0 {
                break;
            }
        }
        Self::from_words(&words[..n])
    }

    /// numpy's `generate_state(n_words, np.uint32)`.
    pub fn generate_state_u32(&self, out: &mut [u32]) {
        let mut hash_const = INIT_B;
        for (i, o) in out.iter_mut().enumerate() {
            let mut d = self.pool[i % POOL_SIZE] ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_B);
            d = d.wrapping_mul(hash_const);
            *o = d ^ (d >> XSHIFT);
        }
    }

    /// numpy's `generate_state(N, np.uint64)`: pairs of 32-bit words, low word first.
    pub fn generate_state_u64<const N: usize>(&self) -> [u64; N] {
        let mut words = vec![0u32; 2 * N];
        self.generate_state_u32(&mut words);
        let mut out = [0u64; N];
        for (k, o) in out.iter_mut().enumerate() {
            *o = words[2 * k] as u64 | ((words[2 * k + 1] as u64) << 32);
        }
        out
    }
}

/// numpy's PCG64 bit generator (XSL-RR 128/64), including its buffered 32-bit output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
    /// The saved upper half of the last 64-bit draw, served by the next 32-bit draw.
    buffered_u32: Option<u32>,
}

impl Pcg64 {
    /// `PCG64(seed_seq)`.
    pub fn from_seed_sequence(seq: &SeedSequence) -> Self {
        let v = seq.generate_state_u64::<4>();
        let init_state = ((v[0] as u128) << 64) | v[1] as u128;
        let init_seq = ((v[2] as u128) << 64) | v[3] as u128;
        let mut g = Self { state: 0, inc: (init_seq << 1) | 1, buffered_u32: None };
        g.step();
        g.state = g.state.wrapping_add(init_state);
        g.step();
        g
    }

    /// Rebuild from a saved `(state, inc, buffered half)` triple.
    pub fn from_parts(state: u128, inc: u128, buffered_u32: Option<u32>) -> Self {
        Self { state, inc, buffered_u32 }
    }

    /// The `(state, inc, buffered half)` triple, for saving and pickling.
    pub fn parts(&self) -> (u128, u128, Option<u32>) {
        (self.state, self.inc, self.buffered_u32)
    }

    #[inline]
    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// Next 64-bit output.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        (hi ^ lo).rotate_right((self.state >> 122) as u32)
    }

    /// Next 32-bit output: the low half of a fresh 64-bit draw, then its high half.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        if let Some(v) = self.buffered_u32.take() {
            return v;
        }
        let n = self.next_u64();
        self.buffered_u32 = Some((n >> 32) as u32);
        n as u32
    }

    /// Next double in [0, 1) with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

/// `numpy.random.Generator` over PCG64, restricted to the draws Minigrid makes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NpRandom {
    bitgen: Pcg64,
}

impl NpRandom {
    /// What gymnasium's `np_random(seed)` builds for a non-negative integer seed.
    pub fn from_seed(seed: u128) -> Self {
        Self { bitgen: Pcg64::from_seed_sequence(&SeedSequence::from_u128(seed)) }
    }

    /// Seed from an arbitrarily large non-negative integer given as little-endian 32-bit words.
    pub fn from_seed_words(words: &[u32]) -> Self {
        Self { bitgen: Pcg64::from_seed_sequence(&SeedSequence::from_words(words)) }
    }

    /// The underlying bit generator.
    pub fn bitgen(&self) -> &Pcg64 {
        &self.bitgen
    }

    /// Wrap an existing bit generator (e.g. restored from a pickle).
    pub fn from_bitgen(bitgen: Pcg64) -> Self {
        Self { bitgen }
    }

    /// `integers(low, high)` (int64, high exclusive). Panics if `high <= low`, as numpy raises.
    #[inline]
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        assert!(high > low, "integers: low >= high ({low} >= {high})");
        // Range size minus one, as numpy computes it (fits u64 for any i64 pair).
        let rng = (high as i128 - low as i128 - 1) as u64;
        low.wrapping_add(self.bounded_u64(rng) as i64)
    }

    /// A uniform draw in `0..=rng` by numpy's rule: 32-bit Lemire when the range fits, else 64-bit.
    #[inline]
    fn bounded_u64(&mut self, rng: u64) -> u64 {
        if rng == 0 {
            // numpy returns `low` without consuming randomness.
            0
        } else if rng < u32::MAX as u64 {
            self.lemire_u32(rng as u32) as u64
        } else if rng == u32::MAX as u64 {
            self.bitgen.next_u32() as u64
        } else if rng == u64::MAX {
            self.bitgen.next_u64()
        } else {
            self.lemire_u64(rng)
        }
    }

    #[inline]
    fn lemire_u32(&mut self, rng: u32) -> u32 {
        let excl = rng + 1;
        let mut m = self.bitgen.next_u32() as u64 * excl as u64;
        let mut leftover = m as u32;
        if leftover < excl {
            let threshold = (u32::MAX - rng) % excl;
            while leftover < threshold {
                m = self.bitgen.next_u32() as u64 * excl as u64;
                leftover = m as u32;
            }
        }
        (m >> 32) as u32
    }

    #[inline]
    fn lemire_u64(&mut self, rng: u64) -> u64 {
        let excl = rng + 1;
        let mut m = self.bitgen.next_u64() as u128 * excl as u128;
        let mut leftover = m as u64;
        if leftover < excl {
            let threshold = (u64::MAX - rng) % excl;
            while leftover < threshold {
                m = self.bitgen.next_u64() as u128 * excl as u128;
                leftover = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// `uniform(low, high)`.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.bitgen.next_f64()
    }

    /// Minigrid `_rand_int(low, high)`.
    #[inline]
    pub fn rand_int(&mut self, low: i64, high: i64) -> i64 {
        self.integers(low, high)
    }

    /// Minigrid `_rand_float(low, high)`.
    #[inline]
    pub fn rand_float(&mut self, low: f64, high: f64) -> f64 {
        self.uniform(low, high)
    }

    /// Minigrid `_rand_bool()`: true iff `integers(0, 2) == 0`.
    #[inline]
    pub fn rand_bool(&mut self) -> bool {
        self.integers(0, 2) == 0
    }

    /// Minigrid `_rand_elem(seq)` as an index: `integers(0, len)`.
    #[inline]
    pub fn rand_index(&mut self, len: usize) -> usize {
        self.integers(0, len as i64) as usize
    }

    /// Minigrid `_rand_elem(seq)`. Panics on an empty slice, as numpy raises.
    #[inline]
    pub fn rand_elem<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.rand_index(items.len())]
    }

    /// Minigrid `_rand_subset(seq, n)`: `n` draws without replacement. Each drawn element is removed
    /// from the pool by *first equal occurrence*, as Python's `list.remove` does, which matters when
    /// the pool holds duplicates.
    pub fn rand_subset<T: Copy + PartialEq>(&mut self, items: &[T], n: usize) -> Vec<T> {
        assert!(n <= items.len(), "rand_subset: n = {n} > {}", items.len());
        let mut pool = items.to_vec();
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let e = self.rand_elem(&pool);
            let first = pool.iter().position(|x| *x == e).expect("drawn element is in the pool");
            pool.remove(first);
            out.push(e);
        }
        out
    }

    /// Minigrid `_rand_pos(x_low, x_high, y_low, y_high)`: x drawn first.
    #[inline]
    pub fn rand_pos(&mut self, x_low: i64, x_high: i64, y_low: i64, y_high: i64) -> (i64, i64) {
        let x = self.integers(x_low, x_high);
        let y = self.integers(y_low, y_high);
        (x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Golden values from the spec (§5.1), measured with numpy.
    #[test]
    fn seed_zero_state_matches_numpy() {
        let g = Pcg64::from_seed_sequence(&SeedSequence::from_u128(0));
        assert_eq!(g.state, 0x1aa1b5345996452d09585eb7a69561e3);
        assert_eq!(g.inc, 0x418ddadb3af71a82588133bc447873a9);
        let mut g = g;
        assert_eq!(g.next_u64(), 0xa30febcfd9c2825f);
        assert_eq!(g.next_u64(), 0x4510bdf882d9d721);
    }

    #[test]
    fn seed_zero_draws_match_numpy() {
        let mut r = NpRandom::from_seed(0);
        let a: Vec<i64> = (0..8).map(|_| r.integers(0, 6)).collect();
        assert_eq!(a, [5, 3, 3, 1, 1, 0, 0, 0]);
        let b: Vec<i64> = (0..4).map(|_| r.integers(0, 4)).collect();
        assert_eq!(b, [0, 3, 2, 3]);
        assert_eq!(r.uniform(0.0, 1.0), 0.6066357757671799);
    }

    #[test]
    fn size_one_range_draws_nothing() {
        let mut a = NpRandom::from_seed(7);
        let mut b = a.clone();
        assert_eq!(a.integers(3, 4), 3);
        assert_eq!(a, b);
        assert_eq!(a.integers(0, 100), b.integers(0, 100));
    }

    #[test]
    fn rand_subset_removes_first_equal() {
        let mut r = NpRandom::from_seed(1);
        let s = r.rand_subset(&[1, 2, 1, 3], 4);
        let mut sorted = s.clone();
        sorted.sort();
        assert_eq!(sorted, [1, 1, 2, 3]);
    }
}

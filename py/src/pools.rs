//! The binding's rayon pools, one per thread count. Every parallel call runs on one of them, never
//! on rayon's global pool, so that fork safety is one rule set up once at module init: a pool's
//! threads do not survive `fork` (the DataLoader-worker hazard), so a forked child forgets the
//! parent's pools and builds its own on first use.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyCFunction, PyDict};
use std::sync::{Arc, Mutex, MutexGuard};

/// The pools of this process by thread count. Locked only with the GIL held and never across a
/// GIL release, so no thread holds it while another forks.
static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());

fn pools() -> MutexGuard<'static, Vec<(usize, Arc<rayon::ThreadPool>)>> {
    POOLS.lock().unwrap_or_else(|p| p.into_inner())
}

/// The most threads a pool may have: a mistyped count is an error, not a thousand-thread spawn.
const MAX_THREADS: usize = 1024;

/// The pool of `threads` threads (0: rayon's default, `RAYON_NUM_THREADS` or one per core), built
/// on first use. Call it with the GIL held.
pub fn pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    if threads > MAX_THREADS {
        return Err(PyValueError::new_err(format!("threads must be in 0..={MAX_THREADS}, got {threads}")));
    }
    let mut pools = pools();
    if let Some((_, p)) = pools.iter().find(|(t, _)| *t == threads) {
        return Ok(p.clone());
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyValueError::new_err(format!("threads={threads}: {e}")))?;
    let p = Arc::new(p);
    pools.push((threads, p.clone()));
    Ok(p)
}

/// In a forked child: drop the parent's pools without tearing them down (their threads do not
/// exist here, and a teardown could wait on a lock one of them held at the fork).
fn forget_pools() {
    std::mem::forget(std::mem::take(&mut *pools()));
}

/// Register [`forget_pools`] to run in every child `os.fork` makes (multiprocessing's `fork`
/// start method included).
pub fn forget_pools_after_fork(py: Python<'_>) -> PyResult<()> {
    let hook = PyCFunction::new_closure(py, None, None, |_args, _kwargs| forget_pools())?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("after_in_child", hook)?;
    py.import("os")?.call_method("register_at_fork", (), Some(&kwargs))?;
    Ok(())
}

//! The fast parts of the core, in one room: the per-DoF kernels of the integrator written as
//! plain chunked Rust (four DoFs or four basis functions at a time), and the one place that
//! compiles them for the CPU at hand.
//!
//! Every kernel here is ordinary safe code over `[f64; 4]` chunks, in one fixed order of
//! operations, with selects in place of branches and no fused multiply-add. [`dispatch`] runs a
//! [`Kernel`] either as compiled for the baseline target (the *scalar* path: whatever the target
//! gives without further CPU features) or inside one `#[target_feature(enable = "avx2")]` entry
//! point, where the same source is compiled again and vectorised by the compiler. IEEE 754
//! arithmetic gives the same bits for the same operations in the same order however wide the
//! registers, so both paths give the same results (a NaN for a NaN; the integrator maps NaN to 0):
//! `tests/simd_paths.rs` compares them on the same machine bit for bit.
//!
//! `CDMP_FORCE_SCALAR=1` in the environment (read once, at the first dispatch) forces the scalar
//! path everywhere; [`with_scalar`] forces it on the calling thread for the duration of a closure
//! (for tests and benchmarks that compare both in one process). [`level`] says which path runs.
//!
//! This module holds all of the crate's `unsafe`: the call into the AVX2 entry point after the CPU
//! check, and [`extend_short`]'s write into a vector's reserved capacity.

pub(crate) mod fit;
pub(crate) mod forcing;
pub(crate) mod lanes;
pub(crate) mod math;

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

/// The instruction set a [`dispatch`] compiles its kernel for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// The baseline target's code (SSE2 on x86-64): every CPU, and every CPU when
    /// `CDMP_FORCE_SCALAR=1` is set.
    Scalar,
    /// x86-64 with AVX2 (the same source, compiled with AVX2 enabled).
    Avx2,
}

impl Level {
    /// The level's name as the benchmarks print it (`scalar`, `avx2`).
    pub fn name(self) -> &'static str {
        match self {
            Level::Scalar => "scalar",
            Level::Avx2 => "avx2",
        }
    }
}

/// Whether `CDMP_FORCE_SCALAR` asks for the scalar path: set, and neither empty nor `0`.
fn forced_by_env(value: Option<&str>) -> bool {
    matches!(value.map(str::trim), Some(v) if !v.is_empty() && v != "0")
}

/// The best level of this CPU, unless the environment forces the scalar path (read once).
#[inline(always)]
fn detected() -> Level {
    static DETECTED: OnceLock<Level> = OnceLock::new();
    match DETECTED.get() {
        Some(l) => *l,
        None => *DETECTED.get_or_init(detect),
    }
}

/// What [`detected`] keeps: `CDMP_FORCE_SCALAR`, then the CPU.
#[cold]
fn detect() -> Level {
    let env = std::env::var("CDMP_FORCE_SCALAR").ok();
    if forced_by_env(env.as_deref()) {
        return Level::Scalar;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return Level::Avx2;
    }
    Level::Scalar
}

thread_local! {
    static SCALAR_HERE: Cell<bool> = const { Cell::new(false) };
}

/// Set by the first [`with_scalar`]: until then no thread can have the scalar path forced, and
/// [`level`] skips the thread-local lookup (a step is a few tens of nanoseconds).
static EVER_FORCED: AtomicBool = AtomicBool::new(false);

/// The level the next [`dispatch`] on this thread runs at.
#[inline(always)]
pub fn level() -> Level {
    if EVER_FORCED.load(Ordering::Relaxed) && SCALAR_HERE.with(Cell::get) {
        Level::Scalar
    } else {
        detected()
    }
}

/// Runs `f` with the scalar path forced on this thread (restored afterwards, also when `f`
/// panics): the same results as without, by the design of this module; tests and benchmarks
/// use it to compare both paths in one process.
pub fn with_scalar<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            SCALAR_HERE.with(|c| c.set(self.0));
        }
    }
    EVER_FORCED.store(true, Ordering::Relaxed);
    let _restore = Restore(SCALAR_HERE.with(|c| c.replace(true)));
    f()
}

/// Work that [`dispatch`] compiles for the CPU's level. `run` is always inlined into the entry
/// point, and so is everything it calls that is marked `#[inline(always)]`: that is what makes
/// the AVX2 entry point's copy vector code.
pub(crate) trait Kernel {
    /// What the work returns.
    type Output;
    /// Does the work.
    fn run(self) -> Self::Output;
}

/// Runs `k` at [`level`]: the AVX2-compiled copy when the CPU has AVX2 (and the scalar path is
/// not forced), else the baseline one. The same results either way.
#[inline(always)]
pub(crate) fn dispatch<K: Kernel>(k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if level() == Level::Avx2 {
        // SAFETY: `level` is Avx2 only when `is_x86_feature_detected!("avx2")` said so
        return unsafe { run_avx2(k) };
    }
    k.run()
}

/// The one AVX2 entry point: `k.run()` and what it inlines, compiled with AVX2 enabled (no
/// FMA: the rounding of every operation stays that of the scalar path).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run()
}

/// Appends `src` to `v` with a few moves of four values instead of a call to `memcpy` (a
/// sample's state is a handful of values: the call would cost more than the copy). The same
/// result as `v.extend_from_slice(src)`.
#[inline(always)]
pub(crate) fn extend_short(v: &mut Vec<f64>, src: &[f64]) {
    let n = src.len();
    v.reserve(n);
    let len = v.len();
    let dst = &mut v.spare_capacity_mut()[..n];
    let copy4 = |dst: &mut [std::mem::MaybeUninit<f64>], i: usize| {
        let a: [f64; 4] = src[i..i + 4].try_into().expect("four values");
        for (d, a) in dst[i..i + 4].iter_mut().zip(a) {
            d.write(a);
        }
    };
    if n >= 4 {
        // chunks of four, the last one overlapping the one before
        let mut i = 0;
        while i + 4 < n {
            copy4(dst, i);
            i += 4;
        }
        copy4(dst, n - 4);
    } else {
        for (d, &a) in dst.iter_mut().zip(src) {
            d.write(a);
        }
    }
    // SAFETY: the `n` values after `len` are within the capacity reserved above and were all
    // written just above
    unsafe { v.set_len(len + n) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_environment_switch_reads_set_and_not_zero() {
        assert!(!forced_by_env(None));
        assert!(!forced_by_env(Some("")));
        assert!(!forced_by_env(Some("0")));
        assert!(forced_by_env(Some("1")));
        assert!(forced_by_env(Some(" yes ")));
    }

    #[test]
    fn with_scalar_forces_the_scalar_level_and_restores_it() {
        let before = level();
        with_scalar(|| {
            assert_eq!(level(), Level::Scalar);
            with_scalar(|| assert_eq!(level(), Level::Scalar));
            assert_eq!(level(), Level::Scalar);
        });
        assert_eq!(level(), before);
        let caught = std::panic::catch_unwind(|| with_scalar(|| panic!("inside")));
        assert!(caught.is_err());
        assert_eq!(level(), before, "restored after a panic");
    }

    #[test]
    fn the_level_follows_the_cpu_and_the_environment() {
        let forced = forced_by_env(std::env::var("CDMP_FORCE_SCALAR").ok().as_deref());
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        let want = if avx2 && !forced {
            Level::Avx2
        } else {
            Level::Scalar
        };
        assert_eq!(level(), want);
    }

    #[test]
    fn extend_short_appends_like_extend_from_slice() {
        for n in 0..12 {
            let src: Vec<f64> = (0..n).map(|i| i as f64 * 1.5 - 2.0).collect();
            let mut a = vec![7.0, 8.0];
            let mut b = a.clone();
            extend_short(&mut a, &src);
            b.extend_from_slice(&src);
            assert_eq!(a, b, "n = {n}");
        }
    }
}

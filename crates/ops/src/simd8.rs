//! Eight lanes of `f64` arithmetic, explicitly vectorised where the CPU can.
//!
//! [`Simd8`] is the handful of lane-wise operations that psi's passes over a panel of frames
//! need (the assembly of `psi-morph`, the metrics of `psi-metrics`), on [`LANES`] (eight) lanes,
//! one per frame of a panel, or one per face of a chunk of faces. It has four implementations
//! with the same results bit for bit: AVX-512 registers through [`pulp::x86::V4`] (one
//! instruction per operation), pairs of AVX2 + FMA registers through [`pulp::x86::V3`], plain
//! arrays ([`Portable`]) for other CPUs, and [`FirstLane`], which computes only lane 0 (for a
//! frame alone). Every operation is IEEE-exact per lane (additions, products, fused
//! multiply-adds, quotients, square roots, rounding to the nearest integer, comparisons,
//! selection), so a lane's value never depends on the implementation or on the other lanes.
//! [`dispatch`] runs a [`WithSimd8`] operation with the best implementation of the CPU, compiled
//! for it.

use crate::FRAMES_PER_PANEL;

/// Lanes per vector: one per frame of a panel.
pub const LANES: usize = 8;

const _: () = assert!(LANES == FRAMES_PER_PANEL, "one lane per frame of a panel");

/// Lane-wise operations on eight `f64`s.
pub trait Simd8: Copy {
    /// Eight values.
    type V: Copy;
    /// Eight booleans.
    type M: Copy;
    /// The same value in every lane.
    fn splat(self, x: f64) -> Self::V;
    /// Eight values from an array.
    fn load(self, a: [f64; LANES]) -> Self::V;
    /// The eight values as an array.
    fn store(self, v: Self::V) -> [f64; LANES];
    /// `a + b`.
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a − b`.
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a b`.
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a b + c`, rounded once.
    fn fma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `a / b`.
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    /// `√a`, correctly rounded.
    fn sqrt(self, a: Self::V) -> Self::V;
    /// The nearest integer, ties to even.
    fn round(self, a: Self::V) -> Self::V;
    /// `a == b`.
    fn eq(self, a: Self::V, b: Self::V) -> Self::M;
    /// `a < b` (false where either is NaN).
    fn lt(self, a: Self::V, b: Self::V) -> Self::M;
    /// `a || b`.
    fn or(self, a: Self::M, b: Self::M) -> Self::M;
    /// Whether any lane of `m` is true.
    fn any(self, m: Self::M) -> bool;
    /// `t` where `m`, else `f`.
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V;
    /// `−a` (exact, also for zeros).
    #[inline(always)]
    fn neg(self, a: Self::V) -> Self::V {
        self.mul(self.splat(-1.0), a)
    }
    /// `b` where `a < b`, else `a`: the larger of the two, and `a` where `b` is NaN (as
    /// [`f64::max`] for an `a` that is not NaN).
    #[inline(always)]
    fn max(self, a: Self::V, b: Self::V) -> Self::V {
        self.select(self.lt(a, b), b, a)
    }
    /// The mask that holds the lanes `lanes` marks true.
    #[inline(always)]
    fn mask(self, lanes: [bool; LANES]) -> Self::M {
        let ones: [f64; LANES] = std::array::from_fn(|l| if lanes[l] { 1.0 } else { 0.0 });
        self.eq(self.load(ones), self.splat(1.0))
    }
}

/// [`Simd8`] on plain arrays: any CPU.
#[derive(Debug, Clone, Copy)]
pub struct Portable;

impl Simd8 for Portable {
    type V = [f64; LANES];
    type M = [bool; LANES];

    #[inline(always)]
    fn splat(self, x: f64) -> Self::V {
        [x; LANES]
    }
    #[inline(always)]
    fn load(self, a: [f64; LANES]) -> Self::V {
        a
    }
    #[inline(always)]
    fn store(self, v: Self::V) -> [f64; LANES] {
        v
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] + b[l])
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] - b[l])
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] * b[l])
    }
    #[inline(always)]
    fn fma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l].mul_add(b[l], c[l]))
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] / b[l])
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        a.map(f64::sqrt)
    }
    #[inline(always)]
    fn round(self, a: Self::V) -> Self::V {
        a.map(f64::round_ties_even)
    }
    #[inline(always)]
    fn eq(self, a: Self::V, b: Self::V) -> Self::M {
        std::array::from_fn(|l| a[l] == b[l])
    }
    #[inline(always)]
    fn lt(self, a: Self::V, b: Self::V) -> Self::M {
        std::array::from_fn(|l| a[l] < b[l])
    }
    #[inline(always)]
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        std::array::from_fn(|l| a[l] | b[l])
    }
    #[inline(always)]
    fn any(self, m: Self::M) -> bool {
        m.iter().any(|&m| m)
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        std::array::from_fn(|l| if m[l] { t[l] } else { f[l] })
    }
}

/// [`Simd8`] on lane 0 alone, as scalars: the other lanes read as zero and are never computed.
#[derive(Debug, Clone, Copy)]
pub struct FirstLane;

impl Simd8 for FirstLane {
    type V = f64;
    type M = bool;

    #[inline(always)]
    fn splat(self, x: f64) -> Self::V {
        x
    }
    #[inline(always)]
    fn load(self, a: [f64; LANES]) -> Self::V {
        a[0]
    }
    #[inline(always)]
    fn store(self, v: Self::V) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        a[0] = v;
        a
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        a * b
    }
    #[inline(always)]
    fn fma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        a / b
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        a.sqrt()
    }
    #[inline(always)]
    fn round(self, a: Self::V) -> Self::V {
        a.round_ties_even()
    }
    #[inline(always)]
    fn eq(self, a: Self::V, b: Self::V) -> Self::M {
        a == b
    }
    #[inline(always)]
    fn lt(self, a: Self::V, b: Self::V) -> Self::M {
        a < b
    }
    #[inline(always)]
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        a | b
    }
    #[inline(always)]
    fn any(self, m: Self::M) -> bool {
        m
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        if m { t } else { f }
    }
}

/// Eight lanes as two AVX2 registers, each operation twice.
#[cfg(target_arch = "x86_64")]
impl Simd8 for pulp::x86::V3 {
    type V = [pulp::f64x4; 2];
    type M = [pulp::m64x4; 2];

    #[inline(always)]
    fn splat(self, x: f64) -> Self::V {
        [self.splat_f64x4(x); 2]
    }
    #[inline(always)]
    fn load(self, a: [f64; LANES]) -> Self::V {
        pulp::cast(a)
    }
    #[inline(always)]
    fn store(self, v: Self::V) -> [f64; LANES] {
        pulp::cast(v)
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        [self.add_f64x4(a[0], b[0]), self.add_f64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        [self.sub_f64x4(a[0], b[0]), self.sub_f64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        [self.mul_f64x4(a[0], b[0]), self.mul_f64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn fma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        [
            self.mul_add_f64x4(a[0], b[0], c[0]),
            self.mul_add_f64x4(a[1], b[1], c[1]),
        ]
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        [
            pulp::Simd::div_f64s(self, a[0], b[0]),
            pulp::Simd::div_f64s(self, a[1], b[1]),
        ]
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        [self.sqrt_f64x4(a[0]), self.sqrt_f64x4(a[1])]
    }
    #[inline(always)]
    fn round(self, a: Self::V) -> Self::V {
        [self.round_f64x4(a[0]), self.round_f64x4(a[1])]
    }
    #[inline(always)]
    fn eq(self, a: Self::V, b: Self::V) -> Self::M {
        [self.cmp_eq_f64x4(a[0], b[0]), self.cmp_eq_f64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn lt(self, a: Self::V, b: Self::V) -> Self::M {
        [self.cmp_lt_f64x4(a[0], b[0]), self.cmp_lt_f64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        [self.or_m64x4(a[0], b[0]), self.or_m64x4(a[1], b[1])]
    }
    #[inline(always)]
    fn any(self, m: Self::M) -> bool {
        let lanes: [u64; LANES] = pulp::cast(m);
        lanes.iter().any(|&m| m != 0)
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        [
            self.select_f64x4(m[0], t[0], f[0]),
            self.select_f64x4(m[1], t[1], f[1]),
        ]
    }
}

/// Eight lanes in one AVX-512 register.
#[cfg(target_arch = "x86_64")]
impl Simd8 for pulp::x86::V4 {
    type V = pulp::f64x8;
    type M = pulp::b8;

    #[inline(always)]
    fn splat(self, x: f64) -> Self::V {
        self.splat_f64x8(x)
    }
    #[inline(always)]
    fn load(self, a: [f64; LANES]) -> Self::V {
        pulp::cast(a)
    }
    #[inline(always)]
    fn store(self, v: Self::V) -> [f64; LANES] {
        pulp::cast(v)
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        pulp::Simd::add_f64s(self, a, b)
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        pulp::Simd::sub_f64s(self, a, b)
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        pulp::Simd::mul_f64s(self, a, b)
    }
    #[inline(always)]
    fn fma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        self.mul_add_f64x8(a, b, c)
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        pulp::Simd::div_f64s(self, a, b)
    }
    #[inline(always)]
    fn sqrt(self, a: Self::V) -> Self::V {
        self.sqrt_f64x8(a)
    }
    #[inline(always)]
    fn round(self, a: Self::V) -> Self::V {
        self.round_f64x8(a)
    }
    #[inline(always)]
    fn eq(self, a: Self::V, b: Self::V) -> Self::M {
        self.cmp_eq_f64x8(a, b)
    }
    #[inline(always)]
    fn lt(self, a: Self::V, b: Self::V) -> Self::M {
        self.cmp_lt_f64x8(a, b)
    }
    #[inline(always)]
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        pulp::b8(a.0 | b.0)
    }
    #[inline(always)]
    fn any(self, m: Self::M) -> bool {
        m.0 != 0
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        self.select_f64x8(m, t, f)
    }
}

/// Runs `op` with the best [`Simd8`] of this CPU: AVX-512 where there is, else AVX2 + FMA,
/// compiled for it (the operation and everything it inlines), else [`Portable`]. With
/// `first_lane_only`, only lane 0 is computed ([`FirstLane`], compiled with FMA where there is).
pub fn dispatch<Op: WithSimd8>(op: Op, first_lane_only: bool) {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(simd) = pulp::x86::V4::try_new() {
            return if first_lane_only {
                pulp::Simd::vectorize(simd, Vectorized(op, FirstLane))
            } else {
                pulp::Simd::vectorize(simd, Vectorized(op, simd))
            };
        }
        if let Some(simd) = pulp::x86::V3::try_new() {
            return if first_lane_only {
                pulp::Simd::vectorize(simd, Vectorized(op, FirstLane))
            } else {
                pulp::Simd::vectorize(simd, Vectorized(op, simd))
            };
        }
    }
    if first_lane_only {
        op.run(FirstLane);
    } else {
        op.run(Portable);
    }
}

/// The implementations of [`Simd8`] that run all lanes, for tests and benchmarks that compare
/// them ([`run_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Level {
    /// [`Portable`].
    Portable,
    /// Pairs of AVX2 registers.
    Avx2,
    /// AVX-512 registers.
    Avx512,
}

/// Runs `op` with the implementation `level`, compiled for it; false (and `op` not run) when
/// the CPU does not have it.
pub fn run_at<Op: WithSimd8>(op: Op, level: Level) -> bool {
    match level {
        Level::Portable => {
            op.run(Portable);
            true
        }
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => pulp::x86::V3::try_new()
            .map(|simd| pulp::Simd::vectorize(simd, Vectorized(op, simd)))
            .is_some(),
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => pulp::x86::V4::try_new()
            .map(|simd| pulp::Simd::vectorize(simd, Vectorized(op, simd)))
            .is_some(),
        #[cfg(not(target_arch = "x86_64"))]
        _ => false,
    }
}

/// An operation written once for any [`Simd8`].
pub trait WithSimd8 {
    /// Runs the operation with `simd` (inline everything it calls: `#[inline(always)]`).
    fn run<S: Simd8>(self, simd: S);
}

/// An operation and the [`Simd8`] it runs with, as a [`pulp::WithSimd`]: pulp calls it from a
/// function compiled for the SIMD level, into which the operation is inlined.
#[cfg(target_arch = "x86_64")]
struct Vectorized<Op, S>(Op, S);

#[cfg(target_arch = "x86_64")]
impl<Op: WithSimd8, L: Simd8> pulp::WithSimd for Vectorized<Op, L> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        self.0.run(self.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `a < b` (as 1 or 0), `max(a, b)` and `a b − 0` (fused), by their bits, and whether any
    /// lane has `a < b`.
    type Outcome = ([[u64; LANES]; 3], bool);

    /// [`Outcome`] of `a` and `b` as one implementation computes it.
    struct Compare<'a> {
        a: [f64; LANES],
        b: [f64; LANES],
        out: &'a mut Option<Outcome>,
    }

    impl WithSimd8 for Compare<'_> {
        fn run<S: Simd8>(self, s: S) {
            let (a, b) = (s.load(self.a), s.load(self.b));
            let lt = s.lt(a, b);
            let ones = s.select(lt, s.splat(1.0), s.splat(0.0));
            let rows = [ones, s.max(a, b), s.fma(a, b, s.splat(-0.0))].map(|v| s.store(v));
            *self.out = Some((rows.map(|r| r.map(f64::to_bits)), s.any(lt)));
        }
    }

    fn compare(a: [f64; LANES], b: [f64; LANES], level: Level) -> Option<Outcome> {
        let mut out = None;
        let ran = run_at(
            Compare {
                a,
                b,
                out: &mut out,
            },
            level,
        );
        ran.then(|| out.expect("ran"))
    }

    #[test]
    fn comparisons_and_max_agree_at_every_level_and_follow_f64() {
        let nan = f64::NAN;
        let cases = [
            (
                [1.0, -2.0, 0.0, -0.0, 3.5, nan, 7.0, -1e300],
                [2.0, -3.0, -0.0, 0.0, 3.5, 1.0, nan, 1e300],
            ),
            ([5.0; LANES], [4.0; LANES]),
        ];
        for (a, b) in cases {
            let (rows, any) = compare(a, b, Level::Portable).unwrap();
            for l in 0..LANES {
                assert_eq!(rows[0][l] == 1f64.to_bits(), a[l] < b[l], "lt, lane {l}");
                // `max` is `b` where `a < b`, else `a`: f64::max wherever `a` is not NaN (and
                // the two are not zeros of different signs, which f64::max may take either of).
                let zeros = a[l] == 0.0 && b[l] == 0.0;
                if !a[l].is_nan() && !zeros {
                    assert_eq!(rows[1][l], a[l].max(b[l]).to_bits(), "max, lane {l}");
                }
            }
            assert_eq!(any, a.iter().zip(&b).any(|(a, b)| a < b));
            for level in [Level::Avx2, Level::Avx512] {
                if let Some(other) = compare(a, b, level) {
                    assert_eq!(other, (rows, any), "{level:?}");
                }
            }
            // A frame alone computes lane 0 the same way.
            let (x, y) = (a[0], b[0]);
            let one = FirstLane.select(FirstLane.lt(x, y), 1.0, 0.0);
            let alone = [one, FirstLane.max(x, y), FirstLane.fma(x, y, -0.0)].map(f64::to_bits);
            assert_eq!(rows.map(|r| r[0]), alone);
        }
    }
}

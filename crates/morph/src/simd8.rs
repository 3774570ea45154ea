//! Eight lanes of `f64` arithmetic, explicitly vectorised where the CPU can, and a sine and
//! cosine on them.
//!
//! [`Simd8`] is the handful of lane-wise operations the panel assembly needs, on
//! [`LANES`] (eight) lanes, one per frame of a panel. It has four implementations with the same
//! results bit for bit: AVX-512 registers through [`pulp::x86::V4`] (one instruction per
//! operation), pairs of AVX2 + FMA registers through [`pulp::x86::V3`], plain arrays
//! ([`Portable`]) for other CPUs, and [`FirstLane`], which computes only lane 0 (for a frame
//! alone). Every operation is IEEE-exact per lane (additions, products, fused multiply-adds,
//! quotients, square roots, rounding to the nearest integer, comparisons, selection), so a
//! lane's value never depends on the implementation or on the other lanes.

use psi_ops::FRAMES_PER_PANEL;

/// Lanes per vector: one per frame of a panel.
pub(crate) const LANES: usize = 8;

const _: () = assert!(LANES == FRAMES_PER_PANEL, "one lane per frame of a panel");

/// Lane-wise operations on eight `f64`s.
pub(crate) trait Simd8: Copy {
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
    /// `a || b`.
    fn or(self, a: Self::M, b: Self::M) -> Self::M;
    /// `t` where `m`, else `f`.
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V;
    /// `−a` (exact, also for zeros).
    #[inline(always)]
    fn neg(self, a: Self::V) -> Self::V {
        self.mul(self.splat(-1.0), a)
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
pub(crate) struct Portable;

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
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        std::array::from_fn(|l| a[l] | b[l])
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        std::array::from_fn(|l| if m[l] { t[l] } else { f[l] })
    }
}

/// [`Simd8`] on lane 0 alone, as scalars: the other lanes read as zero and are never computed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FirstLane;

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
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        a | b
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
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        [self.or_m64x4(a[0], b[0]), self.or_m64x4(a[1], b[1])]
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
    fn or(self, a: Self::M, b: Self::M) -> Self::M {
        pulp::b8(a.0 | b.0)
    }
    #[inline(always)]
    fn select(self, m: Self::M, t: Self::V, f: Self::V) -> Self::V {
        self.select_f64x8(m, t, f)
    }
}

/// Runs `op` with the best [`Simd8`] of this CPU: AVX-512 where there is, else AVX2 + FMA,
/// compiled for it (the operation and everything it inlines), else [`Portable`]. With
/// `first_lane_only`, only lane 0 is computed ([`FirstLane`], compiled with FMA where there is).
pub(crate) fn dispatch<Op: WithSimd8>(op: Op, first_lane_only: bool) {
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

/// The implementations of [`Simd8`] that run all lanes, for tests that compare them.
#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Level {
    /// [`Portable`].
    Portable,
    /// Pairs of AVX2 registers.
    Avx2,
    /// AVX-512 registers.
    Avx512,
}

/// Runs `op` with the implementation `level`, compiled for it; false (and `op` not run) when
/// the CPU does not have it.
#[cfg(test)]
pub(crate) fn run_at<Op: WithSimd8>(op: Op, level: Level) -> bool {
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
pub(crate) trait WithSimd8 {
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

/// Up to this magnitude [`sin_cos`] reduces its argument by two parts of `π/2`; beyond it
/// (never for an interpolated angle) a lane takes `libm`'s exact reduction.
const REDUCTION_LIMIT: f64 = 1e6;

/// `(sin x, cos x)` in every lane: the argument reduced to `|r| ≤ π/4` by the nearest multiple
/// `n` of `π/2` (in two parts, with fused multiply-adds: an error of about one unit in the last
/// place of `r`), then musl's polynomial kernels `__sin` and `__cos` (the ones `libm::sincos`
/// uses) and the quadrant `n mod 4`, all branch-free. Within `4 ε` (absolute) of
/// `libm::sincos` on the tested arguments (up to `|x| ≈ 40`), and exact at 0: `sin 0 = 0`,
/// `cos 0 = 1`.
#[inline(always)]
pub(crate) fn sin_cos<S: Simd8>(simd: S, x: S::V) -> (S::V, S::V) {
    const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2;
    const PIO2_LO: f64 = 6.123_233_995_736_766e-17;
    const S1: f64 = -0.16666666666666632;
    const S2: f64 = 0.00833333333332249;
    const S3: f64 = -0.0001984126982985795;
    const S4: f64 = 2.7557313707070068e-06;
    const S5: f64 = -2.5050760253406863e-08;
    const S6: f64 = 1.58969099521155e-10;
    const C1: f64 = 0.0416666666666666;
    const C2: f64 = -0.001388888888887411;
    const C3: f64 = 2.480158728947673e-05;
    const C4: f64 = -2.7557314351390663e-07;
    const C5: f64 = 2.087572321298175e-09;
    const C6: f64 = -1.1359647557788195e-11;
    let k = |v: f64| simd.splat(v);
    let n = simd.round(simd.mul(x, k(std::f64::consts::FRAC_2_PI)));
    let minus_n = simd.neg(n);
    let r = simd.fma(minus_n, k(PIO2_LO), simd.fma(minus_n, k(PIO2_HI), x));
    let z = simd.mul(r, r);
    let w = simd.mul(z, z);
    let poly = |c: [f64; 3]| simd.fma(z, simd.fma(z, k(c[2]), k(c[1])), k(c[0]));
    // __sin(r, 0) = r + z r (S1 + z (S2 + z (S3 + z S4) + z w (S5 + z S6))).
    let rs = simd.fma(
        simd.mul(z, w),
        simd.fma(z, k(S6), k(S5)),
        poly([S2, S3, S4]),
    );
    let sin = simd.fma(simd.mul(z, r), simd.fma(z, rs, k(S1)), r);
    // __cos(r, 0) = w' + (((1 − w') − z/2) + z rc), w' = 1 − z/2,
    // rc = z (C1 + z (C2 + z C3)) + w² (C4 + z (C5 + z C6)).
    let rc = simd.fma(
        simd.mul(w, w),
        poly([C4, C5, C6]),
        simd.mul(z, poly([C1, C2, C3])),
    );
    let hz = simd.mul(k(0.5), z);
    let one_minus = simd.sub(k(1.0), hz);
    let tail = simd.fma(z, rc, simd.sub(simd.sub(k(1.0), one_minus), hz));
    let cos = simd.add(one_minus, tail);
    // The quadrant m = n mod 4, exactly: floor(n / 4) is the integer nearest to n / 4 − 3/8.
    let quarter = simd.round(simd.sub(simd.mul(k(0.25), n), k(0.375)));
    let m = simd.fma(k(-4.0), quarter, n);
    let (one, two, three) = (simd.eq(m, k(1.0)), simd.eq(m, k(2.0)), simd.eq(m, k(3.0)));
    let odd = simd.or(one, three);
    let (s, c) = (simd.select(odd, cos, sin), simd.select(odd, sin, cos));
    let s = simd.select(simd.or(two, three), simd.neg(s), s);
    let c = simd.select(simd.or(one, two), simd.neg(c), c);
    // Within the limit, and not NaN.
    let reduced = |x: &f64| x.abs() <= REDUCTION_LIMIT;
    let xs = simd.store(x);
    if xs.iter().all(reduced) {
        return (s, c);
    }
    let (mut s, mut c) = (simd.store(s), simd.store(c));
    for (l, x) in xs.iter().enumerate() {
        if !reduced(x) {
            (s[l], c[l]) = libm::sincos(*x);
        }
    }
    (simd.load(s), simd.load(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `sin_cos` on `x` with every implementation and checks that they agree bit for bit.
    fn sin_cos_everywhere(x: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
        let (s, c) = sin_cos(Portable, x);
        for (l, &x) in x.iter().enumerate() {
            let (s1, c1) = sin_cos(FirstLane, x);
            assert_eq!(
                (s1.to_bits(), c1.to_bits()),
                (s[l].to_bits(), c[l].to_bits())
            );
        }
        let bits = |a: [f64; LANES]| a.map(f64::to_bits);
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = pulp::x86::V3::try_new() {
            let (vs, vc) = sin_cos(simd, simd.load(x));
            assert_eq!(bits(simd.store(vs)), bits(s), "sin of {x:?} (AVX2)");
            assert_eq!(bits(simd.store(vc)), bits(c), "cos of {x:?} (AVX2)");
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = pulp::x86::V4::try_new() {
            let (vs, vc) = sin_cos(simd, simd.load(x));
            assert_eq!(bits(simd.store(vs)), bits(s), "sin of {x:?} (AVX-512)");
            assert_eq!(bits(simd.store(vc)), bits(c), "cos of {x:?} (AVX-512)");
        }
        (s, c)
    }

    #[test]
    fn sin_cos_matches_libm_to_a_few_ulps_and_agrees_across_implementations() {
        let mut worst: f64 = 0.0;
        for i in 0..50_000 {
            let x = (i as f64 - 25_000.0) * 5.4e-4 + 0.37e-7 * i as f64;
            let lanes = [
                x,
                -x,
                2.0 * x,
                0.5 * x,
                0.1 * x,
                -3.0 * x,
                x + 0.25,
                1e-3 * x,
            ];
            let (s, c) = sin_cos_everywhere(lanes);
            for (l, x) in lanes.into_iter().enumerate() {
                let (es, ec) = libm::sincos(x);
                worst = worst.max((s[l] - es).abs()).max((c[l] - ec).abs());
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst {worst:e}");
    }

    #[test]
    fn sin_cos_is_exact_at_zero_and_falls_back_for_huge_arguments() {
        assert_eq!(
            sin_cos_everywhere([0.0; LANES]),
            ([0.0; LANES], [1.0; LANES])
        );
        let x = [1e7, -3e9, 1e300, 0.5, -1e6, 2e6, 7.0, -7.0];
        let (s, c) = sin_cos_everywhere(x);
        for l in [0, 1, 2, 5] {
            assert_eq!((s[l], c[l]), libm::sincos(x[l]));
        }
        let (s, c) = sin_cos_everywhere([f64::NAN, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert!(s[0].is_nan() && c[0].is_nan());
        assert!((s[1] - 1f64.sin()).abs() < 1e-15);
    }
}

//! The sine and cosine of the interpolated angles, in [`Simd8`] lanes: one source for the
//! panel assembly and for a frame alone ([`FirstLane`]), so that a face turns by the same
//! rotation in either.

use psi_ops::simd8::Simd8;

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
    use psi_ops::simd8::{FirstLane, LANES, Portable};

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

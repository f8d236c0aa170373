//! Speed for the training kernels: a branch-free tanh (the loops over a block's samples
//! vectorise with it, where they cannot with libm's tanh), and `with_fma`, which compiles a
//! kernel for fused multiply-add and the widest vectors the processor has. Never used for
//! bounds (the verifier's tanh is `Interval::tanh`, rounded outward).

/// 1.5·2⁵²: adding it to |y| < 2⁵¹ rounds y to an integer held in the low mantissa bits.
const ROUNDING: f64 = 6_755_399_441_055_744.0;
/// ln 2 = LN2_HI + LN2_LO, LN2_HI with trailing zero bits so that k·LN2_HI is exact (fdlibm's split).
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);

/// tanh(x) within a few ulp (measured ≤ 4 ulp; see the test), computed as
/// e/(e + 2) with e = expm1(2|x|): 2|x| = k·ln 2 + r, |r| ≤ ln 2 / 2, expm1(r) by its Taylor
/// polynomial to degree 13 in fused Horner steps (remainder < 5e-18 relative),
/// e = 2^k·expm1(r) + (2^k − 1).
/// |x| ≥ 20 gives ±1 (tanh(20) rounds to 1). NaN gives ±1: the kernel never sees NaN.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let y = 2.0 * x.abs().min(20.0);
    let t = y * std::f64::consts::LOG2_E + ROUNDING;
    let k = t - ROUNDING;
    let r = (y - k * LN2_HI) - k * LN2_LO;
    // Σ_{j=1}^{13} r^j / j!, by Horner.
    const C: [f64; 13] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
    ];
    let mut p = C[0];
    for &c in &C[1..] {
        p = p.mul_add(r, c);
    }
    let q = p * r;
    let scale = f64::from_bits(t.to_bits().wrapping_sub(ROUNDING.to_bits()).wrapping_add(1023) << 52);
    let e = scale.mul_add(q, scale - 1.0);
    (e / (e + 2.0)).copysign(x)
}

/// Work to compile for fused multiply-add and wide vectors (`with_fma`): implementors mark
/// `run` `#[inline(always)]`, so that its body is compiled inside the dispatching function
/// with that function's processor features (a closure would not be inlined there).
pub trait Kernel {
    type Output;
    fn run(self) -> Self::Output;
}

/// `k.run()`, compiled for fused multiply-add and the widest vectors the processor has
/// (AVX-512, else AVX2; plain code elsewhere). The kernels use `mul_add`, which rounds once
/// on every processor (in software where there is no FMA instruction), so the results do
/// not depend on which version runs.
#[inline(always)]
pub fn with_fma<K: Kernel>(k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f,avx2,fma")]
        unsafe fn avx512<K: Kernel>(k: K) -> K::Output {
            k.run()
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2<K: Kernel>(k: K) -> K::Output {
            k.run()
        }
        if std::arch::is_x86_feature_detected!("fma") {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor supports AVX-512F and FMA, just checked.
                return unsafe { avx512(k) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor supports AVX2 and FMA, just checked.
                return unsafe { avx2(k) };
            }
        }
    }
    k.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    #[test]
    fn matches_libm_tanh_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for k in 0..200_000 {
            // Dense near 0, where cancellation would show, and out to the saturation.
            let x = if k % 2 == 0 { (k as f64 * 1e-4).powi(2) * 0.02 } else { -(k as f64) * 1.3e-4 };
            worst = worst.max(ulps(tanh(x), x.tanh()));
        }
        for x in [
            1e-300,
            1e-20,
            1e-8,
            0.5 * std::f64::consts::LN_2,
            std::f64::consts::LN_2,
            19.9,
            20.0,
            25.0,
            700.0,
            f64::INFINITY,
        ] {
            worst = worst.max(ulps(tanh(x), x.tanh())).max(ulps(tanh(-x), (-x).tanh()));
        }
        assert!(worst <= 4.0, "worst error {worst} ulp");
        assert_eq!(tanh(0.0), 0.0);
    }
}

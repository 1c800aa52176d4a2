//! Sine and cosine for the chain: every joint angle in one pass, and exact values for D-H twists.
//!
//! Six calls of glibc's `sincos` were two thirds of the tool pose (65 of 95 ns on the UR5) and
//! a quarter of the mass matrix. [`sin_cos_lanes`] evaluates all joints at once with the same
//! operations in every lane and no branches, so the compiler keeps them in SIMD registers
//! (SSE2 of the base x86-64 target: four pairs of lanes): 26 ns for eight lanes here. Its error
//! is within 2⁻⁵² of the true value for |x| ≤ [`LANE_LIMIT`] rad and it returns exactly (0, 1)
//! at 0; beyond that, or for a non-finite angle, every lane takes the library's `sincos`.

/// Lanes of [`sin_cos_lanes`]: a multiple of the SIMD width that holds `MAX_JOINTS`.
pub(crate) const LANES: usize = 8;

/// Angles (rad) up to which the lane reduction is accurate; larger ones use `sin_cos`.
pub(crate) const LANE_LIMIT: f64 = 1.0e5;

// π/2 in three parts (Cody–Waite): P1 and P2 end in zero bits, so k·P1 and k·P2 are exact
// for the k = round(x·2/π) of |x| ≤ LANE_LIMIT, and x − k·π/2 keeps its significant bits.
const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
const PIO2_2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
const PIO2_3: f64 = f64::from_bits(0x3BA3_198A_2E03_7073);

/// 1.5·2⁵²: adding it rounds a float of magnitude < 2⁵¹ to an integer, which its low mantissa
/// bits then hold.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

/// sin and cos of each lane (rad). Lanes the caller does not need may hold anything finite.
#[inline(always)]
pub(crate) fn sin_cos_lanes(x: &[f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    if !x.iter().all(|v| v.abs() <= LANE_LIMIT) {
        let mut s = [0.0; LANES];
        let mut c = [0.0; LANES];
        for i in 0..LANES {
            (s[i], c[i]) = sin_cos(x[i]);
        }
        return (s, c);
    }
    let mut s = [0.0; LANES];
    let mut c = [0.0; LANES];
    for i in 0..LANES {
        let shifted = x[i] * std::f64::consts::FRAC_2_PI + ROUND_SHIFT;
        let quadrant = shifted.to_bits();
        let k = shifted - ROUND_SHIFT;
        let r = ((x[i] - k * PIO2_1) - k * PIO2_2) - k * PIO2_3; // |r| ≤ π/4
        let z = r * r;
        let (sin_r, cos_r) = (r + r * z * sin_tail(z), 1.0 - 0.5 * z + z * z * cos_tail(z));
        // quadrant k mod 4: odd swaps sin and cos; sin is negated in 2 and 3, cos in 1 and 2
        let swap = 0u64.wrapping_sub(quadrant & 1);
        let sin_abs = (cos_r.to_bits() & swap) | (sin_r.to_bits() & !swap);
        let cos_abs = (sin_r.to_bits() & swap) | (cos_r.to_bits() & !swap);
        let sin_sign = ((quadrant >> 1) & 1) << 63;
        let cos_sign = ((quadrant ^ (quadrant >> 1)) & 1) << 63;
        s[i] = f64::from_bits(sin_abs ^ sin_sign);
        c[i] = f64::from_bits(cos_abs ^ cos_sign);
    }
    (s, c)
}

/// (sin r − r) / r³ for z = r², |r| ≤ π/4: Taylor to r¹⁷, whose remainder is below 10⁻¹⁹.
#[inline(always)]
fn sin_tail(z: f64) -> f64 {
    const C: [f64; 8] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 355_687_428_096_000.0,
    ];
    horner(&C, z)
}

/// (cos r − 1 + r²/2) / r⁴ for z = r², |r| ≤ π/4: Taylor to r¹⁶, remainder below 10⁻¹⁷.
#[inline(always)]
fn cos_tail(z: f64) -> f64 {
    const C: [f64; 7] = [
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0,
    ];
    horner(&C, z)
}

#[inline(always)]
fn horner<const N: usize>(c: &[f64; N], z: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * z + ci)
}

/// sin and cos in one call: glibc's `sincos` where there is one (about half the cost of
/// separate `sin` and `cos`, which is what `f64::sin_cos` does), else `f64::sin_cos`.
#[inline(always)]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn sincos(x: f64, sin: *mut f64, cos: *mut f64);
        }
        let (mut s, mut c) = (0.0, 0.0);
        // SAFETY: glibc's libm `sincos` writes one f64 through each valid pointer.
        unsafe { sincos(x, &mut s, &mut c) };
        (s, c)
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        x.sin_cos()
    }
}

/// sin and cos, exact for 0, ±90° and 180° (D-H twists), so that sparse rotations stay sparse.
#[inline(always)]
pub(crate) fn sin_cos_exact(x: f64) -> (f64, f64) {
    use std::f64::consts::{FRAC_PI_2, PI};
    if x == 0.0 {
        (0.0, 1.0)
    } else if x == FRAC_PI_2 {
        (1.0, 0.0)
    } else if x == -FRAC_PI_2 {
        (-1.0, 0.0)
    } else if x == PI || x == -PI {
        (0.0, -1.0)
    } else {
        x.sin_cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lanes of angles spread over ±`span` rad, irrational steps so no two repeat a pattern.
    fn sweep(span: f64, count: usize) -> impl Iterator<Item = [f64; LANES]> {
        (0..count).map(move |k| {
            let mut x = [0.0; LANES];
            for (i, xi) in x.iter_mut().enumerate() {
                let u = ((k * LANES + i) as f64 * 0.618_033_988_749_895).fract();
                *xi = span * (2.0 * u - 1.0);
            }
            x
        })
    }

    #[test]
    fn the_lanes_match_the_library_to_one_unit_in_the_last_place_of_one() {
        for span in [1.0, 4.0, 100.0, LANE_LIMIT] {
            for x in sweep(span, 50_000) {
                let (s, c) = sin_cos_lanes(&x);
                for i in 0..LANES {
                    let (ls, lc) = sin_cos(x[i]);
                    assert!(
                        (s[i] - ls).abs() <= f64::EPSILON && (c[i] - lc).abs() <= f64::EPSILON,
                        "x = {:e}: lanes ({:e}, {:e}), library ({:e}, {:e})",
                        x[i],
                        s[i],
                        c[i],
                        ls,
                        lc
                    );
                }
            }
        }
    }

    #[test]
    fn zero_gives_exactly_zero_and_one_and_quadrants_have_their_signs() {
        let mut x = [0.0; LANES];
        let eighth = std::f64::consts::FRAC_PI_4;
        for (i, xi) in x.iter_mut().enumerate().skip(1) {
            *xi = (2 * i - 1) as f64 * eighth - 4.0 * std::f64::consts::PI; // odd eighths, one turn down
        }
        let (s, c) = sin_cos_lanes(&x);
        assert_eq!((s[0], c[0]), (0.0, 1.0));
        for i in 1..LANES {
            let (ls, lc) = x[i].sin_cos();
            assert_eq!(
                (s[i].signum(), c[i].signum()),
                (ls.signum(), lc.signum()),
                "x = {}",
                x[i]
            );
        }
    }

    #[test]
    fn angles_past_the_limit_and_non_finite_ones_take_the_library() {
        let mut x = [0.5; LANES];
        x[3] = 3.0e9;
        let (s, c) = sin_cos_lanes(&x);
        assert_eq!((s[3], c[3]), sin_cos(3.0e9));
        assert_eq!((s[0], c[0]), sin_cos(0.5));
        x[3] = f64::NAN;
        let (s, c) = sin_cos_lanes(&x);
        assert!(s[3].is_nan() && c[3].is_nan());
        x[3] = f64::INFINITY;
        let (s, _) = sin_cos_lanes(&x);
        assert!(s[3].is_nan());
    }
}

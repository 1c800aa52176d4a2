//! The one place where SI joint quantities and drive units meet.
//!
//! Every axis is a motor with a drive, a gearbox of ratio `G` (motor turns per joint turn) and a
//! mounting direction `d = ±1`:
//!
//! - joint position q [rad] ⇄ position actual [counts]: `counts = d · q · G · counts_per_rev / 2π`
//! - joint velocity q̇ [rad/s] ⇄ velocity actual [counts/s]: same factor
//! - joint torque τ [N·m] ⇄ target / actual torque [‰ of the rated motor torque]:
//!   `‰ = d · τ / (G · τ_rated) · 1000` (an ideal, lossless gearbox)
//!
//! Converting to `i16` checks finiteness and range explicitly: a NaN never becomes 0 by `as`.
//!
//! # Examples
//!
//! ```
//! use arm_bridge::units::AxisUnits;
//! let u = AxisUnits { rated_torque_nm: 1.0, gear_ratio: 100.0, counts_per_rev: 4096, direction: -1 };
//! assert_eq!(u.torque_to_permille(50.0).unwrap(), -500);
//! assert!(u.torque_to_permille(f64::NAN).is_err());
//! assert!((u.counts_to_rad(u.rad_to_counts(0.3)) - 0.3).abs() < 1e-4);
//! ```

use std::f64::consts::TAU;

/// Why a value could not be converted to drive units.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UnitConvertError {
    /// The value is NaN or infinite.
    #[error("value {0} is not finite")]
    NotFinite(f64),
    /// The value does not fit the drive's integer type.
    #[error("value {value} is out of the drive's range ({min} to {max} in drive units)")]
    OutOfRange {
        /// The value in drive units.
        value: f64,
        /// Smallest representable.
        min: f64,
        /// Largest representable.
        max: f64,
    },
}

/// The unit conversion of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisUnits {
    /// Rated torque of the motor (0x6076), N·m, motor side.
    pub rated_torque_nm: f64,
    /// Gear ratio G, motor turns per joint turn (> 0).
    pub gear_ratio: f64,
    /// Encoder counts per motor revolution.
    pub counts_per_rev: u32,
    /// Mounting direction: +1 or −1 (joint positive = motor positive × direction).
    pub direction: i8,
}

impl AxisUnits {
    fn d(&self) -> f64 {
        if self.direction < 0 {
            -1.0
        } else {
            1.0
        }
    }

    /// Counts per joint radian (signed by the direction).
    pub fn counts_per_rad(&self) -> f64 {
        self.d() * self.gear_ratio * self.counts_per_rev as f64 / TAU
    }

    /// Joint N·m per ‰ of rated torque (signed by the direction).
    pub fn nm_per_permille(&self) -> f64 {
        self.d() * self.gear_ratio * self.rated_torque_nm / 1000.0
    }

    /// Joint torque, N·m → target torque, ‰ (rounded), refusing NaN/inf and values past ±32767.
    pub fn torque_to_permille(&self, tau_nm: f64) -> Result<i16, UnitConvertError> {
        if !tau_nm.is_finite() {
            return Err(UnitConvertError::NotFinite(tau_nm));
        }
        let v = (tau_nm / self.nm_per_permille()).round();
        if !(i16::MIN as f64..=i16::MAX as f64).contains(&v) {
            return Err(UnitConvertError::OutOfRange {
                value: v,
                min: i16::MIN as f64,
                max: i16::MAX as f64,
            });
        }
        Ok(v as i16)
    }

    /// Torque actual, ‰ → joint torque, N·m.
    pub fn permille_to_torque(&self, permille: i16) -> f64 {
        permille as f64 * self.nm_per_permille()
    }

    /// A joint torque limit, N·m (≥ 0) → a drive-side clamp, ‰ (for 0x6072), saturated at
    /// `u16::MAX`.
    pub fn torque_limit_to_permille(&self, tau_max_nm: f64) -> u16 {
        let v = (tau_max_nm.abs() / self.nm_per_permille().abs()).ceil();
        if v.is_finite() {
            v.clamp(0.0, u16::MAX as f64) as u16
        } else {
            u16::MAX
        }
    }

    /// Position actual, counts → joint position, rad.
    pub fn counts_to_rad(&self, counts: i32) -> f64 {
        counts as f64 / self.counts_per_rad()
    }

    /// Velocity actual, counts/s → joint velocity, rad/s.
    pub fn counts_per_s_to_rad_per_s(&self, counts_per_s: i32) -> f64 {
        counts_per_s as f64 / self.counts_per_rad()
    }

    /// Joint position, rad → counts (rounded, saturated at the i32 range; for the emulated
    /// drive's encoder, which wraps the same way a real multi-turn encoder saturates).
    pub fn rad_to_counts(&self, q_rad: f64) -> i32 {
        saturate_i32(q_rad * self.counts_per_rad())
    }

    /// Joint velocity, rad/s → counts/s (rounded, saturated).
    pub fn rad_per_s_to_counts_per_s(&self, qd: f64) -> i32 {
        saturate_i32(qd * self.counts_per_rad())
    }

    /// Motor torque, N·m (motor side, unsigned by direction) ⇄ ‰: the drive's own view.
    pub fn motor_nm_per_permille(&self) -> f64 {
        self.rated_torque_nm / 1000.0
    }

    /// Target torque, ‰ → joint torque, N·m (what the emulated drive applies to the joint).
    pub fn permille_to_joint_torque(&self, permille: f64) -> f64 {
        permille * self.nm_per_permille()
    }
}

fn saturate_i32(v: f64) -> i32 {
    if v.is_nan() {
        0
    } else {
        v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sut() -> AxisUnits {
        AxisUnits {
            rated_torque_nm: 2.0,
            gear_ratio: 50.0,
            counts_per_rev: 1 << 17,
            direction: 1,
        }
    }

    #[test]
    fn torque_converts_through_gear_and_rated_torque() {
        let u = sut();
        // 100 N·m joint = 2 N·m motor = 1000 ‰.
        assert_eq!(u.torque_to_permille(100.0).unwrap(), 1000);
        assert_eq!(u.torque_to_permille(-50.0).unwrap(), -500);
        assert!((u.permille_to_torque(250) - 25.0).abs() < 1e-12);
    }

    #[test]
    fn direction_flips_every_quantity() {
        let u = AxisUnits {
            direction: -1,
            ..sut()
        };
        assert_eq!(u.torque_to_permille(100.0).unwrap(), -1000);
        assert!(u.rad_to_counts(1.0) < 0);
        assert!((u.counts_to_rad(u.rad_to_counts(1.0)) - 1.0).abs() < 1e-6);
        assert!((u.permille_to_torque(u.torque_to_permille(30.0).unwrap()) - 30.0).abs() < 0.1);
    }

    #[test]
    fn non_finite_torque_is_refused_not_zeroed() {
        let u = sut();
        assert_eq!(
            u.torque_to_permille(f64::NAN)
                .map_err(|e| matches!(e, UnitConvertError::NotFinite(_))),
            Err(true)
        );
        assert!(u.torque_to_permille(f64::INFINITY).is_err());
        assert!(u.torque_to_permille(f64::NEG_INFINITY).is_err());
    }

    #[test]
    fn out_of_range_torque_is_refused() {
        let u = sut();
        // 3277 N·m joint = 32770 ‰ > i16::MAX.
        assert!(matches!(
            u.torque_to_permille(3277.0),
            Err(UnitConvertError::OutOfRange { .. })
        ));
    }

    #[test]
    fn positions_and_velocities_round_trip_within_one_count() {
        let u = sut();
        let one_count = 1.0 / u.counts_per_rad();
        for q in [-3.0, -0.1, 0.0, 0.7, 2.9] {
            assert!((u.counts_to_rad(u.rad_to_counts(q)) - q).abs() <= one_count);
            assert!(
                (u.counts_per_s_to_rad_per_s(u.rad_per_s_to_counts_per_s(q)) - q).abs()
                    <= one_count
            );
        }
    }

    #[test]
    fn torque_limit_becomes_a_drive_clamp_in_permille() {
        let u = sut();
        assert_eq!(u.torque_limit_to_permille(150.0), 1500);
    }
}

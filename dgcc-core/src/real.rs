//! The scalar type of the filter: `f32` on the target, `f64` on the host.

use nalgebra::RealField;

/// A floating-point scalar the filter can run on.
///
/// Implemented for `f32` and `f64` only. Every constant in the crate is
/// written once in `f64` and converted with [`Real::lit`], so the two
/// precisions run the same operation sequence.
pub trait Real: RealField + Copy + Default + core::fmt::Debug + 'static {
    /// Converts an `f64` literal (rounding to nearest for `f32`).
    fn lit(v: f64) -> Self;
    /// Widens to `f64` (exact for both implementations).
    fn to_f64(self) -> f64;
    /// `true` when neither NaN nor infinite.
    fn finite(self) -> bool;
    /// `e^x` from the `libm` crate (pure Rust): the same bits on every
    /// platform, so a track that uses it is bit-identical on the host and
    /// the target (the platform's `exp` need not be).
    fn exp_portable(self) -> Self;
    /// The natural logarithm from the `libm` crate (see [`Real::exp_portable`]).
    fn ln_portable(self) -> Self;
}

impl Real for f32 {
    #[inline(always)]
    fn lit(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn exp_portable(self) -> Self {
        libm::expf(self)
    }
    #[inline(always)]
    fn ln_portable(self) -> Self {
        libm::logf(self)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn lit(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn exp_portable(self) -> Self {
        libm::exp(self)
    }
    #[inline(always)]
    fn ln_portable(self) -> Self {
        libm::log(self)
    }
}

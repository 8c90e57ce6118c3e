//! The checks' building blocks: an error at a field, and the bounds of a number.

use super::ProfileError;
use super::numbers::num;

pub(super) fn err(path: &str, reason: impl Into<String>) -> Result<(), ProfileError> {
    Err(ProfileError::new(path, reason))
}

pub(super) fn positive(path: &str, v: f64) -> Result<(), ProfileError> {
    if !(v.is_finite() && v > 0.0) {
        return err(path, format!("must be a finite number > 0, got {}", num(v)));
    }
    Ok(())
}

/// A finite number in [lo, hi].
pub(super) fn within(path: &str, v: f64, lo: f64, hi: f64, why: &str) -> Result<(), ProfileError> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        return err(
            path,
            format!(
                "must lie in [{}, {}] ({why}), got {}",
                num(lo),
                num(hi),
                num(v)
            ),
        );
    }
    Ok(())
}

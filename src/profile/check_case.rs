//! The case's own checks (`case`), with the fields they tie it to: dimensions, domain and
//! the pressure's pin.

use super::bounds::{err, positive, within};
use super::numbers::num;
use super::{Case, CornerTreatment, LidProfile, Profile, ProfileError};

/// The checks of `p.case`.
pub(super) fn case(p: &Profile) -> Result<(), ProfileError> {
    let dim = p.dimensions;
    match &p.case {
        Case::TaylorGreen { wavenumber, .. } => {
            if dim != 2 {
                return err(
                    "case.type",
                    "taylor_green is a 2D case: set `dimensions` to 2",
                );
            }
            positive("case.wavenumber", *wavenumber)?;
            resolvable(*wavenumber, p.particles.dp)?;
        }
        Case::Antuono {
            wavenumber,
            phase_r,
            ..
        } => {
            if dim != 3 {
                return err("case.type", "antuono is a 3D case: set `dimensions` to 3");
            }
            positive("case.wavenumber", *wavenumber)?;
            resolvable(*wavenumber, p.particles.dp)?;
            within("case.phase_r", *phase_r, -1e6, 1e6, "a phase parameter")?;
        }
        Case::LidDrivenCavity {
            lid_speed,
            lid,
            corners,
        } => {
            positive("case.lid_speed", *lid_speed)?;
            if *corners == CornerTreatment::Subtracted {
                if dim != 2 {
                    return err(
                        "case.corners",
                        "\"subtracted\" is the 2D corners' Stokes flow: set `dimensions` to 2, \
                         or leave case.corners out",
                    );
                }
                if *lid != LidProfile::Uniform {
                    return err(
                        "case.corners",
                        "\"subtracted\" removes the uniform lid's corner singularity; the \
                         regularised lid has none: leave case.corners out",
                    );
                }
            }
            within(
                "case.lid_speed",
                *lid_speed,
                1e-6,
                1e6,
                "non-dimensional: u_ref is about 1",
            )?;
            if p.pressure.pin.is_none() && !p.pressure.allow_singular {
                return err(
                    "pressure.pin",
                    "every wall of the cavity is Neumann, so the pressure is defined only up to a \
                 constant and the PPE is singular: pin one particle (e.g. [0, 0.5] in 2D, \
                 [0, 0.5, 0] in 3D), or set pressure.allow_singular to run it anyway",
                );
            }
        }
        Case::Manufactured { period } => {
            if dim != 2 {
                return err(
                    "case.type",
                    "manufactured is a 2D case: set `dimensions` to 2",
                );
            }
            if p.domain.length.iter().any(|&l| l != 1.0) {
                return err(
                    "domain.length",
                    "the manufactured flow lives in the unit square: set it to [1, 1]",
                );
            }
            positive("case.period", *period)?;
            within("case.period", *period, 1e-3, 1e6, "a period of about 1")?;
            if p.pressure.pin.is_none() && !p.pressure.allow_singular {
                return err(
                    "pressure.pin",
                    "every wall of the manufactured flow is Neumann, so the PPE is singular: \
                 pin one particle (e.g. [0, 0.5])",
                );
            }
        }
    }
    Ok(())
}

/// A wave of wavenumber k needs two particles a wavelength: k dp ≤ π.
fn resolvable(k: f64, dp: f64) -> Result<(), ProfileError> {
    if k * dp > std::f64::consts::PI {
        return err(
            "case.wavenumber",
            format!(
                "k = {} is not resolved by dp = {}: k dp = {:.3} > π (fewer than two \
                 particles a wavelength)",
                num(k),
                num(dp),
                k * dp
            ),
        );
    }
    Ok(())
}

//! A profile resolved for the machine a run starts on: where the pressure solve runs, when
//! the profile leaves it out, and every AMG option it leaves out as that location's
//! default. What cannot be — a solve on the device without a GPU or without the CUDA
//! hypre, or an AMG option that hypre does not run on a GPU with the solve there — is an
//! error naming the field, never a silent swap. The run records the resolved profile in
//! its `profile.json`.

use super::{Profile, ProfileError, SolverLocation};

/// `p` as a run uses it: `sph_on_gpu` when the workers run the CUDA backend, `cuda_hypre`
/// the CUDA build of hypre this machine has, or why it has none.
pub fn for_run(
    p: &Profile,
    sph_on_gpu: bool,
    cuda_hypre: Result<&std::path::Path, &str>,
) -> Result<Profile, ProfileError> {
    let err = |path: &str, why: String| Err(ProfileError::new(path, why));
    let at = match p.solver.location {
        Some(l) => l,
        None if sph_on_gpu && cuda_hypre.is_ok() => SolverLocation::Device,
        None => SolverLocation::Host,
    };
    if at == SolverLocation::Device {
        // What the profile itself asks that no GPU runs comes first: it is wrong on any
        // machine.
        let why = if p.solver.location.is_some() {
            "solver.location = device"
        } else {
            "chosen: the SPH steps run on a GPU and the CUDA hypre is here"
        };
        super::check::gpu_capable(&p.solver.amg, why)?;
        if !sph_on_gpu {
            return err(
                "solver.location",
                "device needs the PPE on a GPU: run with --backend cuda (or auto on a \
                 machine with a GPU), or set it to host"
                    .into(),
            );
        }
        if let Err(why) = cuda_hypre {
            return err(
                "solver.location",
                format!(
                    "device needs the CUDA build of hypre, and {why}: build it with \
                     `bash scripts/setup.sh --gpu`, or point EISPH_HYPRE_CUDA at one, or \
                     set solver.location to host"
                ),
            );
        }
    } else if p.solver.galerkin_row_blocks > 1 {
        return err(
            "solver.galerkin_row_blocks",
            "the row-block Galerkin product is in the CUDA hypre's set-up, and this run \
             solves on the host: use solver.location = device (or 0)"
                .into(),
        );
    }
    let mut q = p.clone();
    q.solver.location = Some(at);
    q.solver.amg = p.solver.amg.resolved(at);
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{Coarsening, Smoother};

    fn tgv() -> Profile {
        crate::profile::parse(
            r#"{"name": "t", "dimensions": 2,
                "case": {"type": "taylor_green", "wavenumber": 6.283185307179586},
                "domain": {"length": [1.0, 1.0]}, "particles": {"dp": 0.05},
                "fluid": {"reynolds": 100.0}, "time": {"end_time": 0.1}}"#,
        )
        .unwrap()
    }

    #[test]
    fn the_location_and_the_amg_defaults_follow_the_machine() {
        let lib = std::path::Path::new("libHYPRE-cuda.so");
        let p = tgv();
        let gpu = for_run(&p, true, Ok(lib)).unwrap();
        assert_eq!(gpu.solver.location, Some(SolverLocation::Device));
        assert_eq!(gpu.solver.amg.coarsening, Some(Coarsening::Pmis));
        assert_eq!(gpu.solver.amg.smoother, Some(Smoother::L1Jacobi));
        assert_eq!(gpu.solver.amg.keep_transpose, Some(true));
        let cpu = for_run(&p, false, Ok(lib)).unwrap();
        assert_eq!(cpu.solver.location, Some(SolverLocation::Host));
        assert_eq!(cpu.solver.amg.coarsening, Some(Coarsening::Falgout));
        // A GPU without the CUDA hypre: the host solve.
        let host = for_run(&p, true, Err("none was found")).unwrap();
        assert_eq!(host.solver.location, Some(SolverLocation::Host));
    }

    #[test]
    fn what_cannot_run_is_an_error_naming_the_field() {
        let lib = std::path::Path::new("libHYPRE-cuda.so");
        let mut p = tgv();
        p.solver.amg.smoother = Some(Smoother::SymmetricHybridGaussSeidel);
        // On the device (chosen, not asked for) the explicit smoother cannot run.
        let e = for_run(&p, true, Ok(lib)).unwrap_err();
        assert_eq!(e.path, "solver.amg.smoother");
        assert!(e.reason.contains("l1_jacobi"), "{e}");
        // On the host it is fine.
        assert!(for_run(&p, false, Ok(lib)).is_ok());
        let mut q = tgv();
        q.solver.location = Some(SolverLocation::Device);
        assert_eq!(
            for_run(&q, false, Ok(lib)).unwrap_err().path,
            "solver.location"
        );
        let e = for_run(&q, true, Err("none was found")).unwrap_err();
        assert!(e.reason.contains("setup.sh --gpu"), "{e}");
    }
}

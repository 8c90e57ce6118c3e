//! The PPE assembled on the GPU (cuda/ppe.cu): the host keeps the rows' layout and their
//! boundary entries, the kernel the Laplace rows; the matrix never exists on the host.

use super::device::{Args, CudaError, DevBuf};
use super::{CudaBackend, DevicePpe, by_dim};
use crate::ppe::{FixedEntries, Ppe};

impl<const D: usize> CudaBackend<'_, D> {
    /// Assemble the PPE on the device: the Laplace rows by cuda/ppe.cu (their 1/diagonal
    /// into the RHS scale), the boundary rows from `fixed`; `layout` from [`Ppe::layout`].
    pub fn assemble_ppe(
        &mut self,
        layout: &Ppe,
        fixed: &FixedEntries,
    ) -> Result<DevicePpe, CudaError> {
        let nnz = *layout.row_start.last().unwrap_or(&0);
        let out = DevicePpe {
            row_start: DevBuf::from_slice(&layout.row_start)?,
            col: DevBuf::zeros(nnz)?,
            val: DevBuf::zeros(nnz)?,
        };
        let global = if self.lat.is_global() {
            None
        } else {
            Some(DevBuf::from_slice(&self.lat.global[..self.lat.len()])?)
        };
        let name = by_dim::<D>("ppe_laplace_2d", "ppe_laplace_3d");
        let args = Args::new()
            .val(self.sph())
            .buf(&self.row_kind)
            .ptr::<u32>(global.as_ref().map_or(0, |g| g.ptr()))
            .buf(&out.row_start)
            .buf(&out.col)
            .buf(&out.val)
            .buf(&self.value)
            .val(2.0 / self.flow.rho)
            .val(self.lat.owned as i64);
        // SAFETY: row_start holds owned + 1 offsets into col/val (nnz each), sized by the
        // layout of these very rows; value and row_kind hold every owned row.
        unsafe { self.gpu.launch(&self.s, name, self.lat.owned, args)? };
        let (at, fc, fv) = (
            DevBuf::from_slice(&fixed.at)?,
            DevBuf::from_slice(&fixed.col)?,
            DevBuf::from_slice(&fixed.val)?,
        );
        let args = Args::new()
            .buf(&out.col)
            .buf(&out.val)
            .buf(&at)
            .buf(&fc)
            .buf(&fv)
            .val(fixed.at.len() as i64);
        // SAFETY: every `at` index lies below nnz (the layout's boundary rows).
        unsafe {
            self.gpu
                .launch(&self.s, "scatter_entries", fixed.at.len(), args)?
        };
        // The temporaries above go when this returns: the kernels must be done. Their GPU
        // time stays pending for the caller's Build PPE stage.
        self.s.synchronize()?;
        Ok(out)
    }

    /// The rows' RHS scale (1/diagonal of a Laplace row; a boundary row's value).
    pub fn read_rhs_scale(&self, out: &mut [f64]) -> Result<(), CudaError> {
        self.value.read(0, out)
    }
}

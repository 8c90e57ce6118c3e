//! CUDA IPC: a device allocation exported by one process and opened by another
//! (cuIpcGetMemHandle / cuIpcOpenMemHandle; several processes on one GPU need MPS).
//!
//! The token holds the exporter's pid, the device pointer, the 64-byte IPC handle and the
//! handle of a host shared-memory counter of open mappings (the same counter as
//! [`crate::host`]), so that the exporter can refuse to free while an importer maps it.
//! A handle opened in the exporting process itself (rank 0's main thread opening its
//! worker's buffers) uses the device pointer directly: CUDA refuses an IPC open there.
//!
//! The caller keeps a CUDA context current on the calling thread (cudarc's driver API,
//! loaded at run time).

use crate::host::{Mapping, SharedBuf};
use crate::{ElemType, Element, Handle, IpcError, TransportKind};
use cudarc::driver::sys;
use std::marker::PhantomData;

fn cu(what: &str, r: sys::CUresult) -> Result<(), IpcError> {
    if r == sys::CUresult::CUDA_SUCCESS {
        Ok(())
    } else {
        Err(IpcError::Transport(format!("{what}: {r:?}")))
    }
}

/// An exported device allocation (the allocation stays the caller's).
pub struct CudaExport {
    dptr: sys::CUdeviceptr,
    len: usize,
    elem: ElemType,
    counter: SharedBuf<u32>,
    handle: sys::CUipcMemHandle,
}

impl CudaExport {
    /// Export `len` elements of `T` at `dptr`, which must be the start of an allocation.
    ///
    /// # Safety
    /// `dptr` is a live cuMemAlloc allocation of at least `len` `T`s that outlives this
    /// export and every importer's mapping, with its context current on this thread.
    pub unsafe fn new<T: Element>(dptr: sys::CUdeviceptr, len: usize) -> Result<Self, IpcError> {
        let mut handle = std::mem::MaybeUninit::<sys::CUipcMemHandle>::uninit();
        // SAFETY: handle is written by the call; dptr is a live allocation (caller).
        cu("cuIpcGetMemHandle", unsafe {
            sys::cuIpcGetMemHandle(handle.as_mut_ptr(), dptr)
        })?;
        Ok(CudaExport {
            dptr,
            len,
            elem: T::TYPE,
            counter: SharedBuf::new(1)?,
            // SAFETY: initialised by the successful call above.
            handle: unsafe { handle.assume_init() },
        })
    }

    /// The handle an importer opens.
    pub fn export(&self) -> Handle {
        let mut token = Vec::with_capacity(4 + 8 + 64 + 64);
        token.extend_from_slice(&std::process::id().to_le_bytes());
        token.extend_from_slice(&self.dptr.to_le_bytes());
        token.extend(self.handle.reserved.iter().map(|&c| c as u8));
        token.extend_from_slice(&self.counter.export().to_bytes());
        Handle {
            transport: TransportKind::CudaIpc,
            elem: self.elem,
            len: self.len as u64,
            token,
        }
    }

    /// Mappings open now, in any process.
    pub fn opened(&self) -> u32 {
        self.counter.opened()
    }
}

/// An opened device buffer: a device pointer valid in this process.
pub struct CudaMapping<T: Element> {
    dptr: sys::CUdeviceptr,
    len: usize,
    ipc: bool,
    _count: Mapping<u32>,
    _t: PhantomData<T>,
}

impl<T: Element> CudaMapping<T> {
    /// Open a handle, expecting `len` elements of `T`.
    ///
    /// # Safety
    /// A CUDA context of the exporter's device is current on this thread.
    pub unsafe fn open(h: &Handle, len: u64) -> Result<Self, IpcError> {
        h.check::<T>(len)?;
        if h.transport != TransportKind::CudaIpc {
            return Err(IpcError::Transport(format!(
                "a {:?} handle given to the CUDA IPC transport",
                h.transport
            )));
        }
        let t = &h.token;
        if t.len() < 4 + 8 + 64 {
            return Err(IpcError::Malformed("CUDA IPC token too short"));
        }
        let pid = u32::from_le_bytes(t[0..4].try_into().expect("4"));
        let dptr = u64::from_le_bytes(t[4..12].try_into().expect("8"));
        let mut handle = sys::CUipcMemHandle { reserved: [0; 64] };
        for (d, s) in handle.reserved.iter_mut().zip(&t[12..76]) {
            *d = *s as _;
        }
        let count = Handle::from_bytes(&t[76..])?;
        let count = Mapping::<u32>::open(&count, 1)?;
        if pid == std::process::id() {
            return Ok(CudaMapping {
                dptr,
                len: len as usize,
                ipc: false,
                _count: count,
                _t: PhantomData,
            });
        }
        let mut d: sys::CUdeviceptr = 0;
        // SAFETY: d receives the mapping; the handle came from cuIpcGetMemHandle.
        cu("cuIpcOpenMemHandle", unsafe {
            sys::cuIpcOpenMemHandle_v2(
                &mut d,
                handle,
                sys::CUipcMem_flags::CU_IPC_MEM_LAZY_ENABLE_PEER_ACCESS as u32,
            )
        })?;
        Ok(CudaMapping {
            dptr: d,
            len: len as usize,
            ipc: true,
            _count: count,
            _t: PhantomData,
        })
    }

    /// The device pointer in this process.
    pub fn dptr(&self) -> sys::CUdeviceptr {
        self.dptr
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Copy elements [0, dst.len()) to the host (synchronous).
    pub fn read(&self, dst: &mut [T]) -> Result<(), IpcError> {
        assert!(dst.len() <= self.len);
        // SAFETY: the mapping holds len ≥ dst.len() elements of T.
        cu("cuMemcpyDtoH", unsafe {
            sys::cuMemcpyDtoH_v2(
                dst.as_mut_ptr().cast(),
                self.dptr,
                std::mem::size_of_val(dst),
            )
        })
    }

    /// Copy `src` into elements [0, src.len()) (synchronous).
    pub fn write(&mut self, src: &[T]) -> Result<(), IpcError> {
        assert!(src.len() <= self.len);
        // SAFETY: the mapping holds len ≥ src.len() elements of T.
        cu("cuMemcpyHtoD", unsafe {
            sys::cuMemcpyHtoD_v2(self.dptr, src.as_ptr().cast(), std::mem::size_of_val(src))
        })
    }
}

impl<T: Element> Drop for CudaMapping<T> {
    fn drop(&mut self) {
        if self.ipc {
            // SAFETY: opened by cuIpcOpenMemHandle and closed only here.
            let _ = unsafe { sys::cuIpcCloseMemHandle(self.dptr) };
        }
    }
}

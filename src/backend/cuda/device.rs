//! The device layer of the CUDA backend: cudarc's driver API (loaded at run time, so the
//! binary runs where there is no libcuda), a device's primary context, the embedded PTX
//! modules and RAII device buffers. cudarc's `sys` and `result` layers are the raw and
//! checked layers; [`Gpu`] and [`DevBuf`] are the safe one, and their `Drop` never panics.

use cudarc::driver::{result, sys};
use std::collections::HashMap;
use std::ffi::{CString, c_void};
use std::sync::Arc;

mod kernels {
    include!(concat!(env!("OUT_DIR"), "/kernels.rs"));
}

/// A CUDA failure, with what was being done.
#[derive(Debug, Clone, thiserror::Error)]
#[error("CUDA: {0}")]
pub struct CudaError(pub String);

fn ck<T>(what: &str, r: Result<T, result::DriverError>) -> Result<T, CudaError> {
    r.map_err(|e| CudaError(format!("{what}: {e:?}")))
}

/// Whether this binary has kernels and this machine a driver and a GPU: the device count.
pub fn device_count() -> Result<usize, CudaError> {
    if kernels::PTX.is_empty() {
        return Err(CudaError(
            "this binary was built without CUDA kernels (no nvcc at build time)".into(),
        ));
    }
    // SAFETY: only probes for the library.
    if !unsafe { sys::is_culib_present() } {
        return Err(CudaError(
            "no CUDA driver (libcuda.so) on this machine".into(),
        ));
    }
    ck("cuInit", result::init())?;
    let n = ck("cuDeviceGetCount", result::device::get_count())?;
    if n <= 0 {
        return Err(CudaError("the CUDA driver sees no GPU".into()));
    }
    Ok(n as usize)
}

/// One GPU: its primary context and the loaded kernel modules.
pub struct Gpu {
    pub ordinal: usize,
    pub name: String,
    dev: sys::CUdevice,
    ctx: sys::CUcontext,
    modules: Vec<sys::CUmodule>,
    funcs: HashMap<&'static str, sys::CUfunction>,
}

// SAFETY: the driver API is thread-safe; a context and its functions may be used from any
// thread that makes the context current (Gpu::bind does).
unsafe impl Send for Gpu {}
// SAFETY: as above; &Gpu only launches and copies through the driver.
unsafe impl Sync for Gpu {}

/// Every kernel entry point, by module.
const ENTRIES: &[(&str, &[&str])] = &[
    ("velocity_bc", &["scatter_values", "extrapolate_dummies"]),
    (
        "intermediate_velocity",
        &["intermediate_velocity_2d", "intermediate_velocity_3d"],
    ),
    (
        "set_rhs",
        &[
            "set_rhs_2d",
            "set_rhs_3d",
            "scatter_scalar",
            "scatter_scaled",
        ],
    ),
    (
        "project_velocity",
        &["project_velocity_2d", "project_velocity_3d"],
    ),
    ("reduce", &["max_speed"]),
];

/// Threads per block of every launch (the block reductions assume 256).
pub const BLOCK: u32 = 256;

impl Gpu {
    /// Open GPU `ordinal`, make its primary context current on this thread, load the PTX
    /// for its compute capability.
    pub fn open(ordinal: usize) -> Result<Arc<Gpu>, CudaError> {
        let n = device_count()?;
        if ordinal >= n {
            return Err(CudaError(format!("GPU {ordinal} asked for, {n} present")));
        }
        let dev = ck("cuDeviceGet", result::device::get(ordinal as i32))?;
        let name = ck("cuDeviceGetName", result::device::get_name(dev))?;
        // SAFETY: dev is a valid device; the context is released in Drop.
        let ctx = ck("cuDevicePrimaryCtxRetain", unsafe {
            result::primary_ctx::retain(dev)
        })?;
        let mut gpu = Gpu {
            ordinal,
            name,
            dev,
            ctx,
            modules: Vec::new(),
            funcs: HashMap::new(),
        };
        gpu.bind()?;
        // SAFETY: dev is valid; the attribute is an int.
        let major = ck("cuDeviceGetAttribute", unsafe {
            result::device::get_attribute(
                dev,
                sys::CUdevice_attribute::CU_DEVICE_ATTRIBUTE_COMPUTE_CAPABILITY_MAJOR,
            )
        })?;
        let arch = if major >= 9 { 90 } else { 80 };
        for (module, entries) in ENTRIES {
            let ptx = kernels::PTX
                .iter()
                .find(|(a, m, _)| *a == arch && m == module)
                .map(|(_, _, p)| *p)
                .ok_or_else(|| CudaError(format!("no PTX for {module} at compute_{arch}")))?;
            let image = CString::new(ptx).map_err(|_| CudaError("PTX holds a NUL".into()))?;
            // SAFETY: image is a NUL-terminated PTX text; the module is unloaded in Drop.
            let m = ck(&format!("cuModuleLoadData({module})"), unsafe {
                result::module::load_data(image.as_ptr().cast())
            })?;
            gpu.modules.push(m);
            for e in *entries {
                let cname = CString::new(*e).expect("no NUL");
                // SAFETY: m is a loaded module; the name is a C string.
                let f = ck(&format!("cuModuleGetFunction({e})"), unsafe {
                    result::module::get_function(m, cname)
                })?;
                gpu.funcs.insert(e, f);
            }
        }
        Ok(Arc::new(gpu))
    }

    /// Make this GPU's context current on the calling thread.
    pub fn bind(&self) -> Result<(), CudaError> {
        // SAFETY: ctx is a retained primary context.
        ck("cuCtxSetCurrent", unsafe {
            result::ctx::set_current(self.ctx)
        })
    }

    /// Device memory (free, total) in bytes.
    pub fn mem_info(&self) -> Result<(usize, usize), CudaError> {
        ck("cuMemGetInfo", result::mem_get_info())
    }

    /// Launch kernel `name` over `n` threads (blocks of [`BLOCK`]) on the default stream.
    ///
    /// # Safety
    /// `params` points at one value per kernel parameter, of the kernel's types, and every
    /// device pointer in them is live and large enough for `n` threads' accesses.
    pub unsafe fn launch(
        &self,
        name: &str,
        n: usize,
        params: &mut [*mut c_void],
    ) -> Result<(), CudaError> {
        if n == 0 {
            return Ok(());
        }
        let f = *self
            .funcs
            .get(name)
            .ok_or_else(|| CudaError(format!("no kernel {name}")))?;
        let grid = n.div_ceil(BLOCK as usize) as u32;
        // Timed with a pair of events on the stream: the kernel's GPU time is added to the
        // calling thread's busy time (the stage spans take it, see `take_busy_seconds`).
        let (r, ms) = self.time_ms(|| {
            // SAFETY: forwarded from the caller.
            ck(&format!("launch {name}"), unsafe {
                result::launch_kernel(
                    f,
                    (grid, 1, 1),
                    (BLOCK, 1, 1),
                    0,
                    result::stream::null(),
                    params,
                )
            })
        })?;
        r?;
        BUSY_MS.with(|b| b.set(b.get() + ms));
        // The launch's own errors (bad parameters, faults) surface here.
        ck(&format!("after {name}"), result::ctx::synchronize())
    }
}

thread_local! {
    /// GPU time of the kernels this thread launched since the last take (ms).
    static BUSY_MS: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

/// The GPU time (CUDA events) of the kernels the calling thread launched since the last
/// call, in seconds; resets it.
pub fn take_busy_seconds() -> f64 {
    BUSY_MS.with(|b| b.replace(0.0)) * 1e-3
}

impl Drop for Gpu {
    fn drop(&mut self) {
        for m in self.modules.drain(..) {
            // SAFETY: loaded in open and unloaded only here.
            let _ = unsafe { result::module::unload(m) };
        }
        // SAFETY: retained in open and released only here.
        let _ = unsafe { result::primary_ctx::release(self.dev) };
    }
}

/// A device allocation of `len` elements of `T` (at least one byte is allocated).
pub struct DevBuf<T> {
    ptr: sys::CUdeviceptr,
    len: usize,
    _t: std::marker::PhantomData<T>,
}

// SAFETY: a device pointer is an integer; the owner's context is bound where it is used.
unsafe impl<T> Send for DevBuf<T> {}

impl<T: Copy> DevBuf<T> {
    /// Uninitialised... then zero-filled device memory (the context must be current).
    pub fn zeros(len: usize) -> Result<Self, CudaError> {
        let bytes = (len * std::mem::size_of::<T>()).max(1);
        // SAFETY: a fresh allocation of `bytes`, freed in Drop.
        let ptr = ck("cuMemAlloc", unsafe { result::malloc_sync(bytes) })?;
        // SAFETY: ptr holds `bytes` bytes.
        ck("cuMemsetD8", unsafe {
            result::memset_d8_sync(ptr, 0, bytes)
        })?;
        Ok(DevBuf {
            ptr,
            len,
            _t: std::marker::PhantomData,
        })
    }

    /// A device copy of `src`.
    pub fn from_slice(src: &[T]) -> Result<Self, CudaError> {
        let b = Self::zeros(src.len())?;
        b.write(0, src)?;
        Ok(b)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The device pointer (for kernel parameters and IPC).
    pub fn ptr(&self) -> sys::CUdeviceptr {
        self.ptr
    }

    /// Copy `src` into elements [at, at + src.len()).
    pub fn write(&self, at: usize, src: &[T]) -> Result<(), CudaError> {
        assert!(at + src.len() <= self.len, "device write out of range");
        if src.is_empty() {
            return Ok(());
        }
        let dst = self.ptr + (at * std::mem::size_of::<T>()) as u64;
        // SAFETY: the range lies inside the allocation (asserted).
        ck("cuMemcpyHtoD", unsafe {
            result::memcpy_htod_sync(dst, src)
        })
    }

    /// Copy all of `src` (same length) into this buffer, on the device.
    pub fn copy_from(&self, src: &DevBuf<T>) -> Result<(), CudaError> {
        assert_eq!(self.len, src.len, "device copy of unequal buffers");
        if self.len == 0 {
            return Ok(());
        }
        let bytes = self.len * std::mem::size_of::<T>();
        // SAFETY: both allocations hold `bytes` bytes; the null stream is always valid.
        ck("cuMemcpyDtoD", unsafe {
            result::memcpy_dtod_async(self.ptr, src.ptr, bytes, result::stream::null())
        })?;
        ck("cuCtxSynchronize", result::ctx::synchronize())
    }

    /// Copy elements [at, at + dst.len()) to the host.
    pub fn read(&self, at: usize, dst: &mut [T]) -> Result<(), CudaError> {
        assert!(at + dst.len() <= self.len, "device read out of range");
        if dst.is_empty() {
            return Ok(());
        }
        let src = self.ptr + (at * std::mem::size_of::<T>()) as u64;
        // SAFETY: the range lies inside the allocation (asserted).
        ck("cuMemcpyDtoH", unsafe {
            result::memcpy_dtoh_sync(dst, src)
        })
    }
}

impl<T> Drop for DevBuf<T> {
    fn drop(&mut self) {
        // SAFETY: allocated in zeros and freed only here.
        let _ = unsafe { result::free_sync(self.ptr) };
    }
}

impl Gpu {
    /// GPU time of `f`'s work on the default stream, from CUDA events (milliseconds).
    pub fn time_ms<R>(&self, f: impl FnOnce() -> R) -> Result<(R, f64), CudaError> {
        let flags = sys::CUevent_flags::CU_EVENT_DEFAULT;
        let a = ck("cuEventCreate", result::event::create(flags))?;
        let b = ck("cuEventCreate", result::event::create(flags))?;
        let out = (|| {
            // SAFETY: a and b are live events; the null stream is always valid.
            unsafe {
                ck(
                    "cuEventRecord",
                    result::event::record(a, result::stream::null()),
                )?;
                let r = f();
                ck(
                    "cuEventRecord",
                    result::event::record(b, result::stream::null()),
                )?;
                ck("cuEventSynchronize", result::event::synchronize(b))?;
                let ms = ck("cuEventElapsedTime", result::event::elapsed(a, b))?;
                Ok((r, ms as f64))
            }
        })();
        // SAFETY: created above, destroyed once.
        unsafe {
            let _ = result::event::destroy(a);
            let _ = result::event::destroy(b);
        }
        out
    }

    /// Device copy bandwidth (bytes read + written per second) of a 1 GiB device-to-device
    /// copy, best of five, from CUDA events.
    pub fn copy_bandwidth(&self) -> Result<f64, CudaError> {
        let n = 1usize << 27; // 128 Mi f64 = 1 GiB
        let src = DevBuf::<f64>::zeros(n)?;
        let dst = DevBuf::<f64>::zeros(n)?;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let (r, ms) = self.time_ms(|| {
                // SAFETY: both buffers hold n doubles.
                unsafe {
                    result::memcpy_dtod_async(dst.ptr(), src.ptr(), n * 8, result::stream::null())
                }
            })?;
            ck("cuMemcpyDtoD", r)?;
            best = best.min(ms);
        }
        Ok((2 * n * 8) as f64 / (best * 1e-3))
    }
}

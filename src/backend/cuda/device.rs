//! The device layer of the CUDA backend: cudarc's driver API (loaded at run time, so the
//! binary runs where there is no libcuda), a device's primary context, the embedded PTX
//! modules and RAII device buffers. cudarc's `sys` and `result` layers are the raw and
//! checked layers; [`Gpu`], [`Stream`], [`Event`], [`DevBuf`] and [`Args`] are the safe
//! one, and their `Drop` never panics.
//!
//! The safe layer is this crate's, not cudarc's (`CudaContext`, `CudaStream`, `CudaSlice`,
//! the launch builder), because cudarc allocates its slices stream-ordered from the
//! device's memory pool (`cuMemAllocAsync`, freed with `cuMemFreeAsync`) wherever the
//! device supports it: the solver ranks open the worker's buffers through
//! `cuIpcGetMemHandle`, which takes `cuMemAlloc` memory only, and the memory-peak
//! investigations read live allocations (`cuMemGetInfo`, the allocation tracer of
//! scripts/device), which a pool's retained memory would hide. cudarc's launch builder
//! takes only its own streams and slices, so the kernel arguments are built here too
//! ([`Args`]), checked against the kernels' declarations.
// Casts between Rust's sizes and the C interfaces' integer types are checked here.
#![warn(clippy::cast_possible_truncation)]

use cudarc::driver::{result, sys};
use std::collections::HashMap;
use std::ffi::CString;
use std::sync::Arc;

use super::kernels;
use super::launch::DeviceArray;
pub use super::launch::{Args, DevElem, KernelArg, kernel_names};

/// A CUDA failure, with what was being done.
#[derive(Debug, Clone, thiserror::Error)]
#[error("CUDA: {0}")]
pub struct CudaError(pub String);

/// A driver call's result with what was being done.
pub(crate) fn ck<T>(what: &str, r: Result<T, result::DriverError>) -> Result<T, CudaError> {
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

/// The compute capabilities (× 10) this binary has kernels for.
pub fn kernel_archs() -> Vec<u32> {
    let mut a: Vec<u32> = kernels::PTX.iter().map(|k| k.0).collect();
    a.sort_unstable();
    a.dedup();
    a
}

/// One GPU as the driver describes it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GpuInfo {
    pub ordinal: usize,
    pub name: String,
    pub memory_bytes: u64,
    /// Compute capability, major and minor.
    pub compute_capability: (i32, i32),
}

/// The CUDA driver's version ("13.0") and every GPU it sees, or why there are none.
pub fn survey() -> Result<(String, Vec<GpuInfo>), CudaError> {
    // SAFETY: only probes for the library.
    if !unsafe { sys::is_culib_present() } {
        return Err(CudaError(
            "no CUDA driver (libcuda.so) on this machine".into(),
        ));
    }
    ck("cuInit", result::init())?;
    let mut v = 0;
    // SAFETY: one out-parameter, after cuInit.
    let r = unsafe { sys::cuDriverGetVersion(&mut v) };
    ck("cuDriverGetVersion", r.result())?;
    let n = ck("cuDeviceGetCount", result::device::get_count())?;
    let mut gpus = Vec::new();
    for k in 0..n {
        let dev = ck("cuDeviceGet", result::device::get(k))?;
        let attr = |a| {
            // SAFETY: a device handle from cuDeviceGet and a valid attribute.
            ck("cuDeviceGetAttribute", unsafe {
                result::device::get_attribute(dev, a)
            })
        };
        gpus.push(GpuInfo {
            ordinal: k as usize,
            name: ck("cuDeviceGetName", result::device::get_name(dev))?,
            // SAFETY: a device handle from cuDeviceGet.
            memory_bytes: ck("cuDeviceTotalMem", unsafe {
                result::device::total_mem(dev)
            })? as u64,
            compute_capability: (
                attr(sys::CUdevice_attribute::CU_DEVICE_ATTRIBUTE_COMPUTE_CAPABILITY_MAJOR)?,
                attr(sys::CUdevice_attribute::CU_DEVICE_ATTRIBUTE_COMPUTE_CAPABILITY_MINOR)?,
            ),
        });
    }
    Ok((format!("{}.{}", v / 1000, (v % 1000) / 10), gpus))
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
    (
        "velocity_bc",
        &[
            "scatter_scaled_values",
            "extrapolate_dummies",
            "scatter_add_scaled",
        ],
    ),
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
        &["project_velocity_2d", "project_velocity_3d", "blend_stage"],
    ),
    ("reduce", &["max_speed"]),
    (
        "ppe",
        &[
            "ppe_laplace_2d",
            "ppe_laplace_3d",
            "scatter_entries",
            "hypre_rows",
            "split_count",
            "scan_chunks",
            "scan_add",
            "offd_cols",
            "split_fill",
            "split_offd_out",
            "diag_in_place",
            "diag_gather",
            "diag_scatter",
        ],
    ),
    ("errors", &["error_sums_2d", "error_sums_3d"]),
];

/// Threads per block of every launch (the block reductions assume 256).
pub const BLOCK: u32 = 256;

impl Gpu {
    /// Open GPU `ordinal`, make its primary context current on this thread, load the PTX
    /// for its compute capability.
    pub fn open(ordinal: usize) -> Result<Arc<Gpu>, CudaError> {
        let mut gpu = Self::context(ordinal)?;
        // SAFETY: dev is valid; the attribute is an int.
        let major = ck("cuDeviceGetAttribute", unsafe {
            result::device::get_attribute(
                gpu.dev,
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

    /// GPU `ordinal`'s primary context, current on this thread, without kernels (for
    /// what needs only the context: memory readings).
    pub fn context(ordinal: usize) -> Result<Gpu, CudaError> {
        let n = device_count()?;
        if ordinal >= n {
            return Err(CudaError(format!("GPU {ordinal} asked for, {n} present")));
        }
        let ord = i32::try_from(ordinal)
            .map_err(|_| CudaError(format!("GPU {ordinal}: no such ordinal")))?;
        let dev = ck("cuDeviceGet", result::device::get(ord))?;
        let name = ck("cuDeviceGetName", result::device::get_name(dev))?;
        // SAFETY: dev is a valid device; the context is released in Drop.
        let ctx = ck("cuDevicePrimaryCtxRetain", unsafe {
            result::primary_ctx::retain(dev)
        })?;
        let gpu = Gpu {
            ordinal,
            name,
            dev,
            ctx,
            modules: Vec::new(),
            funcs: HashMap::new(),
        };
        gpu.bind()?;
        Ok(gpu)
    }

    /// The context's raw handle (for peer copies between GPUs).
    pub fn ctx_raw(&self) -> sys::CUcontext {
        self.ctx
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

    /// Device memory in use (total − free), None where it cannot be read.
    pub fn used_bytes(&self) -> Option<u64> {
        self.mem_info()
            .ok()
            .map(|(free, total)| (total - free) as u64)
    }

    /// Launch kernel `name` over `n` threads (blocks of [`BLOCK`]) on `stream`, without
    /// waiting for it: a launch's faults surface at the next synchronisation (at the
    /// latest the stage's end, [`take_busy_seconds`]).
    ///
    /// # Safety
    /// Every device pointer in `args` is live and large enough for `n` threads' accesses
    /// until the kernel has run; `stream` belongs to this GPU's context. (The arguments'
    /// number and types are checked against the kernel's declaration.)
    pub unsafe fn launch(
        &self,
        stream: &Stream,
        name: &str,
        n: usize,
        mut args: Args,
    ) -> Result<(), CudaError> {
        args.check(name).map_err(CudaError)?;
        if n == 0 {
            return Ok(());
        }
        let mut params = args.params();
        let f = *self
            .funcs
            .get(name)
            .ok_or_else(|| CudaError(format!("no kernel {name}")))?;
        let grid = u32::try_from(n.div_ceil(BLOCK as usize))
            .map_err(|_| CudaError(format!("launch {name}: {n} threads exceed a 1-D grid")))?;
        // Timed by a pair of events on the stream, read at the stage's end: the kernel's
        // GPU time goes to the calling thread's busy time.
        let (a, b) = PENDING.with(|p| p.borrow_mut().pair())?;
        // SAFETY: a and b are live events; stream is live (caller); params point at one
        // value per parameter, of its type (checked above), alive until this returns.
        unsafe {
            ck("cuEventRecord", result::event::record(a, stream.raw()))?;
            result::launch_kernel(f, (grid, 1, 1), (BLOCK, 1, 1), 0, stream.raw(), &mut params)
                .map_err(|e| CudaError(format!("launch {name}: {e:?}")))?;
            ck("cuEventRecord", result::event::record(b, stream.raw()))?;
        }
        PENDING.with(|p| p.borrow_mut().pending.push((a, b)));
        Ok(())
    }
}

/// Event pairs of this thread's launches not yet read, and spare ones for reuse, all of
/// one context (`ctx`): when the thread's current context changes (a new [`Gpu`] after the
/// last one was released), the old events are forgotten, not used or destroyed — they
/// died with their context.
#[derive(Default)]
struct Pending {
    ctx: usize,
    /// [`CTX_GENERATION`] when the pool was filled: a primary context released to nothing
    /// and retained again may come back with the same handle, its events gone.
    generation: u64,
    pending: Vec<(sys::CUevent, sys::CUevent)>,
    spare: Vec<(sys::CUevent, sys::CUevent)>,
}

/// Counts primary contexts released to nothing (their events died with them).
static CTX_GENERATION: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn generation() -> u64 {
    CTX_GENERATION.load(std::sync::atomic::Ordering::Acquire)
}

fn current_ctx() -> usize {
    let mut c: sys::CUcontext = std::ptr::null_mut();
    // SAFETY: writes the current context (null if none) into c.
    let _ = unsafe { sys::cuCtxGetCurrent(&mut c) };
    c as usize
}

impl Pending {
    fn pair(&mut self) -> Result<(sys::CUevent, sys::CUevent), CudaError> {
        let (ctx, g) = (current_ctx(), generation());
        if ctx != self.ctx || g != self.generation {
            self.pending.clear();
            self.spare.clear();
            self.ctx = ctx;
            self.generation = g;
        }
        if let Some(p) = self.spare.pop() {
            return Ok(p);
        }
        let flags = sys::CUevent_flags::CU_EVENT_DEFAULT;
        Ok((
            ck("cuEventCreate", result::event::create(flags))?,
            ck("cuEventCreate", result::event::create(flags))?,
        ))
    }

    /// Wait for the pending launches; their summed GPU time (ms).
    fn drain(&mut self) -> Result<f64, CudaError> {
        if self.pending.is_empty() {
            return Ok(0.0);
        }
        if current_ctx() != self.ctx || generation() != self.generation {
            // Launched in a context that is gone: nothing to wait for.
            self.pending.clear();
            self.spare.clear();
            return Ok(0.0);
        }
        let mut ms = 0.0;
        let mut first_err = None;
        for (a, b) in self.pending.drain(..) {
            // SAFETY: a and b were recorded by `launch` in the current context.
            match unsafe { result::event::synchronize(b) }
                // SAFETY: both events are complete once b is (same stream, a first).
                .and_then(|_| unsafe { result::event::elapsed(a, b) })
            {
                Ok(t) => ms += t as f64,
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
            self.spare.push((a, b));
        }
        match first_err {
            None => Ok(ms),
            Some(e) => Err(CudaError(format!("a kernel failed: {e:?}"))),
        }
    }
}

// No Drop: at thread exit the context may already be released (its events with it), and
// destroying a dead context's event can crash the driver; a live context frees its own
// events when it goes.

thread_local! {
    /// This thread's launches whose GPU time is not read yet.
    static PENDING: std::cell::RefCell<Pending> = std::cell::RefCell::new(Pending::default());
}

/// The GPU time (CUDA events) of the kernels the calling thread launched since the last
/// call, in seconds, once they have finished; a kernel's failure is the error.
pub fn take_busy_seconds() -> Result<f64, CudaError> {
    PENDING.with(|p| p.borrow_mut().drain()).map(|ms| ms * 1e-3)
}

/// Sample the device memory in use on `gpu` every 5 ms for the memory report
/// ([`crate::measure::memory::Sampler`]): the peaks between the Fig. 13 checkpoints.
pub fn memory_sampler(gpu: Arc<Gpu>) -> crate::measure::memory::Sampler {
    crate::measure::memory::Sampler::start(std::time::Duration::from_millis(5), move || {
        gpu.bind().ok()?;
        gpu.used_bytes()
    })
}

/// Wait for all work of the current context (the solver rank's, after a CUDA hypre solve).
pub fn synchronize() -> Result<(), CudaError> {
    ck("cuCtxSynchronize", result::ctx::synchronize())
}

/// A CUDA stream of the current context (blocking: it orders with the legacy null stream,
/// on which [`DevBuf`]'s synchronous copies run).
pub struct Stream(sys::CUstream);

// SAFETY: a stream handle may be used from any thread with its context current.
unsafe impl Send for Stream {}

impl Stream {
    pub fn new() -> Result<Self, CudaError> {
        ck(
            "cuStreamCreate",
            result::stream::create(result::stream::StreamKind::Default),
        )
        .map(Stream)
    }

    pub fn raw(&self) -> sys::CUstream {
        self.0
    }

    /// Make later work on this stream wait for `e`'s last record.
    pub fn wait(&self, e: &Event) -> Result<(), CudaError> {
        // SAFETY: e is a live event.
        unsafe { self.wait_raw(e.raw()) }
    }

    /// Make later work on this stream wait for `event`'s last record (the event may be of
    /// another context or device).
    ///
    /// # Safety
    /// `event` is a live event (another worker's, kept alive by it for the main loop).
    pub unsafe fn wait_raw(&self, event: sys::CUevent) -> Result<(), CudaError> {
        // SAFETY: both handles are live (the caller's event, by the contract above).
        ck("cuStreamWaitEvent", unsafe {
            result::stream::wait_event(
                self.0,
                event,
                sys::CUevent_wait_flags::CU_EVENT_WAIT_DEFAULT,
            )
        })
    }

    pub fn synchronize(&self) -> Result<(), CudaError> {
        // SAFETY: a live stream.
        ck("cuStreamSynchronize", unsafe {
            result::stream::synchronize(self.0)
        })
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        // SAFETY: created in new, destroyed only here.
        let _ = unsafe { result::stream::destroy(self.0) };
    }
}

/// A CUDA event (for ordering: timing off unless asked).
pub struct Event(sys::CUevent);

// SAFETY: an event handle may be used from any thread.
unsafe impl Send for Event {}

impl Event {
    pub fn new(timing: bool) -> Result<Self, CudaError> {
        let flags = if timing {
            sys::CUevent_flags::CU_EVENT_DEFAULT
        } else {
            sys::CUevent_flags::CU_EVENT_DISABLE_TIMING
        };
        ck("cuEventCreate", result::event::create(flags)).map(Event)
    }

    pub fn raw(&self) -> sys::CUevent {
        self.0
    }

    pub fn record(&self, s: &Stream) -> Result<(), CudaError> {
        // SAFETY: both live.
        ck("cuEventRecord", unsafe {
            result::event::record(self.0, s.raw())
        })
    }

    pub fn synchronize(&self) -> Result<(), CudaError> {
        // SAFETY: a live event.
        ck("cuEventSynchronize", unsafe {
            result::event::synchronize(self.0)
        })
    }

    /// Milliseconds from `start` to this event (both recorded, timing on).
    pub fn since(&self, start: &Event) -> Result<f64, CudaError> {
        self.synchronize()?;
        // SAFETY: both live and recorded.
        ck("cuEventElapsedTime", unsafe {
            result::event::elapsed(start.0, self.0)
        })
        .map(|t| t as f64)
    }
}

impl Drop for Event {
    fn drop(&mut self) {
        // SAFETY: created in new, destroyed only here.
        let _ = unsafe { result::event::destroy(self.0) };
    }
}

impl Drop for Gpu {
    fn drop(&mut self) {
        for m in self.modules.drain(..) {
            // SAFETY: loaded in open and unloaded only here.
            let _ = unsafe { result::module::unload(m) };
        }
        // SAFETY: retained in open and released only here.
        let _ = unsafe { result::primary_ctx::release(self.dev) };
        let (mut flags, mut active) = (0u32, 0i32);
        // SAFETY: writes the primary context's flags and whether it is active.
        let state = unsafe { sys::cuDevicePrimaryCtxGetState(self.dev, &mut flags, &mut active) };
        if state != sys::CUresult::CUDA_SUCCESS || active == 0 {
            CTX_GENERATION.fetch_add(1, std::sync::atomic::Ordering::AcqRel);
        }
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

impl<T> DeviceArray<T> for DevBuf<T> {
    fn device_ptr(&self) -> u64 {
        self.ptr
    }
    fn elements(&self) -> usize {
        self.len
    }
}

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

//! A kernel launch's arguments, typed and checked: each value with the C type it stands
//! for, checked before the launch against the kernel's declaration in `cuda/*.cu`, which
//! build.rs reads into `kernels::SIGNATURES` (src/backend/cuda/kernels.rs).

use super::kernels;

/// Device memory a pointer argument may point into: its address and its length in `T`s.
pub trait DeviceArray<T> {
    fn device_ptr(&self) -> u64;
    fn elements(&self) -> usize;
}

/// A kernel's arguments by value, in its parameter order, each with the C type it stands
/// for: [`Gpu::launch`] checks them against the kernel's declaration in `cuda/*.cu` (read
/// by build.rs into `kernels::SIGNATURES`) before it launches, so that a missing, extra or
/// mistyped argument is an error naming the kernel and the parameter, not a fault.
/// (Not cudarc's launch builder: see `device`'s module doc.)
#[derive(Default)]
pub struct Args {
    /// Each value in its own 8-byte-aligned box: the addresses stay put as values are added.
    vals: Vec<Box<[u64]>>,
    types: Vec<CType>,
    /// The first argument that could not be made (an offset past its buffer).
    error: Option<String>,
}

/// The C type an argument stands for: a value of one of the named types, or a pointer to
/// the named element type.
#[derive(Debug, Clone, Copy, PartialEq)]
enum CType {
    Value(&'static [&'static str]),
    Pointer(&'static str),
}

impl CType {
    /// Whether a parameter declared as `decl` ("double*", "long", "Sph") takes this.
    fn fits(self, decl: &str) -> bool {
        match (self, decl.strip_suffix('*')) {
            (CType::Value(names), None) => names.contains(&decl),
            (CType::Pointer(elem), Some(base)) => base.trim() == elem,
            _ => false,
        }
    }
}

impl std::fmt::Display for CType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CType::Value(names) => write!(f, "{}", names.join(" or ")),
            CType::Pointer(elem) => write!(f, "{elem}*"),
        }
    }
}

/// A value a kernel parameter may take, with the C types it has the layout of.
///
/// # Safety
/// `Self` has the size, alignment and field offsets of each type in `C_TYPES` and an
/// alignment of at most 8; the device addresses it holds are vouched for by the caller of
/// [`Gpu::launch`], as the pointer arguments are.
pub unsafe trait KernelArg: Copy {
    const C_TYPES: &'static [&'static str];
}

// SAFETY: the C types of the same size and alignment (LP64).
unsafe impl KernelArg for i32 {
    const C_TYPES: &'static [&'static str] = &["int"];
}
// SAFETY: as above.
unsafe impl KernelArg for u32 {
    const C_TYPES: &'static [&'static str] = &["unsigned"];
}
// SAFETY: as above.
unsafe impl KernelArg for i64 {
    const C_TYPES: &'static [&'static str] = &["long"];
}
// SAFETY: as above.
unsafe impl KernelArg for f64 {
    const C_TYPES: &'static [&'static str] = &["double"];
}

/// An element type of device memory, as the kernels name it.
pub trait DevElem: Copy {
    const C_NAME: &'static str;
}

impl DevElem for f64 {
    const C_NAME: &'static str = "double";
}
impl DevElem for u8 {
    const C_NAME: &'static str = "unsigned char";
}
impl DevElem for u32 {
    const C_NAME: &'static str = "unsigned";
}
impl DevElem for i32 {
    const C_NAME: &'static str = "int";
}
impl DevElem for i64 {
    const C_NAME: &'static str = "long";
}
impl DevElem for usize {
    const C_NAME: &'static str = "long";
}
impl DevElem for u64 {
    const C_NAME: &'static str = "unsigned long";
}

impl Args {
    pub fn new() -> Self {
        Self::default()
    }

    fn push<T: Copy>(mut self, x: T, ty: CType) -> Self {
        const { assert!(std::mem::align_of::<T>() <= 8) };
        let mut b = vec![0u64; std::mem::size_of::<T>().div_ceil(8).max(1)].into_boxed_slice();
        // SAFETY: b holds at least size_of::<T>() bytes, aligned to 8 ≥ align_of::<T>().
        unsafe { b.as_mut_ptr().cast::<T>().write(x) };
        self.vals.push(b);
        self.types.push(ty);
        self
    }

    /// A value parameter (a scalar, or a struct of cuda/common.cuh).
    pub fn val<T: KernelArg>(self, x: T) -> Self {
        self.push(x, CType::Value(T::C_TYPES))
    }

    /// A pointer parameter: the start of `b`.
    pub fn buf<T: DevElem>(self, b: &impl DeviceArray<T>) -> Self {
        self.push(b.device_ptr(), CType::Pointer(T::C_NAME))
    }

    /// A pointer parameter: element `at` of `b` (at most its length).
    pub fn buf_at<T: DevElem>(mut self, b: &impl DeviceArray<T>, at: usize) -> Self {
        let len = b.elements();
        if at > len && self.error.is_none() {
            self.error = Some(format!(
                "argument {}: element {at} of a buffer of {len}",
                self.types.len()
            ));
        }
        let at = at.min(len) * std::mem::size_of::<T>();
        self.push(b.device_ptr() + at as u64, CType::Pointer(T::C_NAME))
    }

    /// A pointer parameter from a device address that is not a [`DevBuf`] (an IPC
    /// mapping), or 0 for a null pointer.
    pub fn ptr<T: DevElem>(self, address: u64) -> Self {
        self.push(address, CType::Pointer(T::C_NAME))
    }

    /// These arguments against kernel `name`'s declaration.
    pub fn check(&self, name: &str) -> Result<(), String> {
        let decl = kernels::SIGNATURES
            .iter()
            .find(|s| s.0 == name)
            .ok_or_else(|| format!("no kernel {name} in cuda/*.cu"))?
            .1;
        if let Some(e) = &self.error {
            return Err(format!("launch {name}: {e}"));
        }
        if decl.len() != self.types.len() {
            return Err(format!(
                "launch {name}: {} arguments for its {} parameters",
                self.types.len(),
                decl.len()
            ));
        }
        for (k, (t, d)) in self.types.iter().zip(decl).enumerate() {
            if !t.fits(d) {
                return Err(format!(
                    "launch {name}: argument {k} is {t}, the parameter is {d}"
                ));
            }
        }
        Ok(())
    }

    /// The address of each value, in order: the kernel parameter array of
    /// `cuLaunchKernel`, valid while these arguments live.
    pub(super) fn params(&mut self) -> Vec<*mut std::ffi::c_void> {
        self.vals
            .iter_mut()
            .map(|b| b.as_mut_ptr().cast())
            .collect()
    }
}

/// The names of the kernels declared in cuda/*.cu.
pub fn kernel_names() -> Vec<&'static str> {
    kernels::SIGNATURES.iter().map(|s| s.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A launch's arguments are checked against the kernel's declaration: count, value
    /// types and pointer element types, each mismatch naming the kernel and the argument.
    #[test]
    fn launch_arguments_are_checked_against_the_kernels_declaration() {
        // scatter_scalar(double* out, const unsigned* idx, const double* vals, long n)
        let good = || Args::new().ptr::<f64>(0).ptr::<u32>(0).ptr::<f64>(0);
        assert!(good().val(4i64).check("scatter_scalar").is_ok());
        let e = good().check("scatter_scalar").unwrap_err();
        assert!(
            e.contains("scatter_scalar: 3 arguments for its 4 parameters"),
            "{e}"
        );
        let e = good().val(4i32).check("scatter_scalar").unwrap_err();
        assert!(
            e.contains("argument 3 is int, the parameter is long"),
            "{e}"
        );
        let e = Args::new()
            .ptr::<f64>(0)
            .ptr::<u64>(0)
            .ptr::<f64>(0)
            .val(4i64)
            .check("scatter_scalar")
            .unwrap_err();
        assert!(
            e.contains("argument 1 is unsigned long*, the parameter is unsigned*"),
            "{e}"
        );
        let e = good().val(4.0).check("scatter_scalar").unwrap_err();
        assert!(
            e.contains("argument 3 is double, the parameter is long"),
            "{e}"
        );
        assert!(Args::new().check("no_such_kernel").is_err());
    }

    /// Every kernel of cuda/*.cu is in the table, with the parameters as declared.
    #[test]
    fn the_signatures_are_read_from_every_kernel_file() {
        let names: Vec<&str> = kernels::SIGNATURES.iter().map(|s| s.0).collect();
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cuda");
        let mut declared = 0;
        for f in std::fs::read_dir(dir).unwrap() {
            let text = std::fs::read_to_string(f.unwrap().path()).unwrap();
            declared += text.matches("__global__ void ").count();
        }
        assert_eq!(names.len(), declared);
        let (_, p) = kernels::SIGNATURES
            .iter()
            .find(|s| s.0 == "max_speed")
            .unwrap();
        assert_eq!(*p, ["unsigned char*", "CVec3", "int", "long", "double*"]);
    }
}

//! Build script: links hypre (Debian's `libhypre-dev`, a CPU build).
//!
//! The CUDA kernels (`cuda/*.cu` -> PTX) arrive with the CUDA backend; until then the
//! binary is CPU only.

fn main() {
    // hypre from Debian: /usr/lib/x86_64-linux-gnu/libHYPRE.so. HYPRE_DIR overrides it
    // (a CUDA build of hypre, or a local one).
    println!("cargo:rerun-if-env-changed=HYPRE_DIR");
    if let Ok(dir) = std::env::var("HYPRE_DIR") {
        println!("cargo:rustc-link-search=native={dir}/lib");
    }
    println!("cargo:rustc-link-lib=dylib=HYPRE");
}

//! Build script: compiles the CUDA
//! kernels (`cuda/*.cu`) to PTX for compute capability 8.0 and 9.0 with nvcc, embedding
//! them in the binary. nvcc is looked up as $NVCC, then on PATH, then in the pip wheel
//! `nvidia-cuda-nvcc` (site-packages/nvidia/cu13/bin). Without nvcc the build goes on, CPU
//! only, and says so once; with EISPH_REQUIRE_KERNELS=1 (CI) a missing nvcc is an error.
//! A kernel that does not compile fails the build with nvcc's log.
//! With or without nvcc, every kernel's parameter types are read from its declaration
//! (`extern "C" __global__ void name(…)`) into `SIGNATURES`, against which each launch's
//! arguments are checked (src/backend/cuda/device.rs).

use std::path::{Path, PathBuf};
use std::process::Command;

fn find_nvcc() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("NVCC") {
        return Some(PathBuf::from(p));
    }
    if Command::new("nvcc")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        return Some(PathBuf::from("nvcc"));
    }
    for py in ["python3", "python"] {
        let out = Command::new(py)
            .args(["-c", "import nvidia; print(list(nvidia.__path__)[0])"])
            .output();
        if let Ok(o) = out
            && o.status.success()
        {
            let base = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            for sub in ["cu13/bin/nvcc", "cuda_nvcc/bin/nvcc"] {
                let c = base.join(sub);
                if c.exists() {
                    return Some(c);
                }
            }
        }
    }
    None
}

const ARCHS: [u32; 2] = [80, 90];

fn main() {
    // hypre is not linked: src/solver/sys.rs loads it at run time (EISPH_HYPRE).

    println!("cargo:rerun-if-env-changed=NVCC");
    println!("cargo:rerun-if-env-changed=EISPH_REQUIRE_KERNELS");
    println!("cargo:rerun-if-changed=cuda");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let mut sources: Vec<PathBuf> = std::fs::read_dir("cuda")
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    sources.retain(|p| p.extension().is_some_and(|e| e == "cu"));
    sources.sort();
    let mut table = String::new();
    let signatures = signatures(&sources);
    match find_nvcc() {
        Some(nvcc) => {
            for src in &sources {
                println!("cargo:rerun-if-changed={}", src.display());
                let stem = src.file_stem().expect("file").to_string_lossy().to_string();
                for arch in ARCHS {
                    let ptx = out.join(format!("{stem}_{arch}.ptx"));
                    compile(&nvcc, src, &ptx, arch);
                    table.push_str(&format!(
                        "    ({arch}, {stem:?}, include_str!({:?})),\n",
                        ptx.display().to_string()
                    ));
                }
            }
            std::fs::write(
                out.join("kernels.rs"),
                format!(
                    "/// (compute capability × 10, module, PTX) of every kernel file.\n\
                     pub const PTX: &[(u32, &str, &str)] = &[\n{table}];\n{signatures}"
                ),
            )
            .expect("write kernels.rs");
        }
        None => {
            if std::env::var("EISPH_REQUIRE_KERNELS").is_ok_and(|v| v == "1") {
                panic!(
                    "EISPH_REQUIRE_KERNELS=1 but no nvcc was found ($NVCC, PATH, or the pip \
                     wheel nvidia-cuda-nvcc)"
                );
            }
            println!(
                "cargo:warning=nvcc not found: building without CUDA kernels (the CPU backend \
                 only); install the pip wheels of scripts/setup.sh or set NVCC"
            );
            std::fs::write(
                out.join("kernels.rs"),
                format!(
                    "/// No kernels: this build found no nvcc.\n\
                     pub const PTX: &[(u32, &str, &str)] = &[];\n{signatures}"
                ),
            )
            .expect("write kernels.rs");
        }
    }
}

/// `SIGNATURES`: (kernel, its parameters' C types) for every `extern "C" __global__`
/// function of the sources, the types without `const` and without the parameter's name
/// ("double*", "unsigned char*", "long", "Sph").
fn signatures(sources: &[PathBuf]) -> String {
    let mut rows = String::new();
    for src in sources {
        let text = std::fs::read_to_string(src).expect("read a kernel file");
        let mut rest = text.as_str();
        while let Some(at) = rest.find("__global__ void ") {
            rest = &rest[at + "__global__ void ".len()..];
            let open = rest.find('(').expect("a kernel's parameter list");
            let close = rest.find(')').expect("a kernel's parameter list");
            let name = rest[..open].trim();
            let params: Vec<String> = rest[open + 1..close]
                .split(',')
                .map(|p| {
                    let p = p.split_whitespace().collect::<Vec<_>>().join(" ");
                    let p = p.strip_prefix("const ").unwrap_or(&p);
                    let cut = p.rfind(['*', ' ']).expect("a typed parameter");
                    p[..=cut].trim().replace(" *", "*")
                })
                .collect();
            rows.push_str(&format!("    ({name:?}, &{params:?}),\n"));
            rest = &rest[close..];
        }
    }
    format!(
        "/// (kernel, its parameters' C types) of every kernel file.\n\
         pub const SIGNATURES: &[(&str, &[&str])] = &[\n{rows}];\n"
    )
}

fn compile(nvcc: &Path, src: &Path, ptx: &Path, arch: u32) {
    let o = Command::new(nvcc)
        .args([
            "-ptx",
            &format!("-arch=compute_{arch}"),
            "-std=c++17",
            "-Icuda",
            "-o",
        ])
        .arg(ptx)
        .arg(src)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", nvcc.display()));
    if !o.status.success() {
        panic!(
            "nvcc failed on {} (compute_{arch}):\n{}{}",
            src.display(),
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

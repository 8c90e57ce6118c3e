//! What build.rs embeds: the kernels' PTX (one module a `cuda/*.cu` file and compute
//! capability; empty where the build found no nvcc) and every kernel's parameter types.

include!(concat!(env!("OUT_DIR"), "/kernels.rs"));

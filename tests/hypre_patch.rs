//! The patch to hypre's GPU Galerkin product (scripts/hypre-cuda/rap-chunks.patch): its
//! block logic, run on the CPU through Debian's hypre by test-rapchunks.sh, gives hypre's
//! own R·(A·P) for every block count. (Checked by hand that it can fail: a patch without
//! the row-offset shift, or with a block's first entry off by one, fails it.)

mod common;

#[test]
fn the_galerkin_product_in_row_blocks_is_the_product() {
    let script = common::repo().join("scripts/hypre-cuda/test-rapchunks.sh");
    let o = std::process::Command::new("bash")
        .arg(&script)
        .output()
        .expect("bash starts");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{text}");
    assert!(text.contains("largest relative difference"), "{text}");
}

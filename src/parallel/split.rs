//! A partition's exported PPE rows made into a CUDA hypre's arrays on the GPU, where they
//! are: the rows hypre's IJ device assembly reads ([`device_rows`]), or the rows split
//! into hypre's ParCSR diag and offd blocks and written straight into the arrays hypre
//! allocates, or into the exported arrays themselves ([`split_rows`]). Kernels of
//! cuda/ppe.cu; nothing crosses to the host.

use super::protocol::Exports;
use crate::backend::cuda::device::{self, Args, Gpu};
use crate::error::RunError;
use ipc::cuda::CudaMapping;

/// The worker's exported CSR arrays (row offsets, global columns, values) opened through
/// CUDA IPC, for a CUDA hypre; the caller holds the exporter's GPU context current
/// ([`gpu_for`]).
type CsrMappings = (CudaMapping<usize>, CudaMapping<u32>, CudaMapping<f64>);
fn open_csr(e: &Exports) -> Result<CsrMappings, RunError> {
    // SAFETY: the caller holds the exporter's GPU context current (gpu_for).
    unsafe {
        Ok((
            CudaMapping::<usize>::open(&e.row_start, e.rows + 1)?,
            CudaMapping::<u32>::open(&e.col, e.nnz)?,
            CudaMapping::<f64>::open(&e.val, e.nnz)?,
        ))
    }
}

/// A partition's PPE rows left on its GPU for a CUDA hypre (`solver.location = device`):
/// the worker's CSR arrays opened through CUDA IPC and hypre's per-row arrays made from
/// them by a kernel (cuda/ppe.cu `hypre_rows`); nothing crosses to the host.
/// The second value holds the CSR mappings: drop it once hypre has its copy, so that the
/// worker may free them.
pub fn device_rows(
    e: &Exports,
    gpu: &Gpu,
) -> Result<(crate::solver::DeviceRows, Box<dyn std::any::Any>), RunError> {
    let cuda = |err: device::CudaError| RunError::Internal(err.to_string());
    let (rs, col, val) = open_csr(e)?;
    let n = e.rows as usize;
    let ncols = device::DevBuf::<i32>::zeros(n).map_err(cuda)?;
    let rows = device::DevBuf::<i32>::zeros(n).map_err(cuda)?;
    let index = device::DevBuf::<i32>::zeros(n).map_err(cuda)?;
    let stream = device::Stream::new().map_err(cuda)?;
    let args = Args::new()
        .ptr::<usize>(rs.dptr())
        .val(e.first as i32)
        .buf(&ncols)
        .buf(&rows)
        .buf(&index)
        .val(n as i64);
    // SAFETY: row_start holds n + 1 offsets; the three outputs n ints each.
    unsafe { gpu.launch(&stream, "hypre_rows", n, args).map_err(cuda)? };
    device::take_busy_seconds().map_err(cuda)?;
    let d = crate::solver::DeviceRows {
        first: e.first as usize,
        n,
        ncols: ncols.ptr() as *mut i32,
        rows: rows.ptr() as *const i32,
        row_index: index.ptr() as *const i32,
        // u32 global columns below 2³¹ are the same bits as HYPRE_BigInt (i32).
        cols: col.dptr() as *const i32,
        values: val.dptr() as *const f64,
        keep: Box::new((ncols, rows, index, stream)),
    };
    Ok((d, Box::new((rs, col, val))))
}

/// Exclusive scan of `len` device ints at `a` (in place), on `stream`: chunks of
/// `BLOCK × 64` elements a block, the chunk totals scanned the same way, then added.
fn exclusive_scan(
    gpu: &Gpu,
    stream: &device::Stream,
    a: u64,
    len: usize,
) -> Result<(), device::CudaError> {
    const PER: usize = 64;
    let chunk = device::BLOCK as usize * PER;
    let blocks = len.div_ceil(chunk);
    let sums = device::DevBuf::<i32>::zeros(blocks.max(1))?;
    let s = if blocks > 1 { sums.ptr() } else { 0 };
    let args = Args::new()
        .ptr::<i32>(a)
        .val(len as i64)
        .ptr::<i32>(s)
        .val(PER as i64);
    // SAFETY: `a` holds len ints, `sums` one per chunk (or is null for one chunk).
    unsafe {
        gpu.launch(
            stream,
            "scan_chunks",
            blocks.max(1) * device::BLOCK as usize,
            args,
        )?;
    }
    if blocks > 1 {
        exclusive_scan(gpu, stream, sums.ptr(), blocks)?;
        let args = Args::new()
            .ptr::<i32>(a)
            .val(len as i64)
            .buf(&sums)
            .val(chunk as i64);
        // SAFETY: as above; sums holds the scanned chunk offsets.
        unsafe { gpu.launch(stream, "scan_add", len, args)? };
    }
    // `sums` is freed on return: wait for the kernels that read it.
    stream.synchronize()
}

/// A partition's PPE rows split for a direct ParCSR (`solver.assembly = direct`): the
/// worker's CSR arrays opened through CUDA IPC, each row's diag-block and offd-block
/// entries counted and scanned on the GPU (cuda/ppe.cu `split_count`, `scan_chunks`), the
/// offd block's global columns gathered (`offd_cols`; only rows beside other partitions
/// have any), sorted on the host into hypre's col_map_offd, and hypre's arrays filled by
/// `split_fill` once hypre has allocated them. The matrix's values never leave the GPU.
/// The second value holds the CSR mappings, as for [`device_rows`].
///
/// `lent_vectors`: the exported RHS and pressure (device), which hypre's vectors are made
/// over. `in_place` (`solver.assembly = in_place`): hypre's diag block is the exported columns
/// and values themselves, rewritten by `split_offd_out`, `diag_in_place` and (where a
/// partition has offd entries, which leave gaps) `diag_gather` / `diag_scatter` in chunks
/// of at most 1/64 of the entries; the column and value mappings then go with the
/// solver (its `keep`) and only the row offsets' mapping is handed back.
pub fn split_rows<'g>(
    e: &Exports,
    gpu: &'g Gpu,
    in_place: bool,
    lent_vectors: Option<(*mut f64, *mut f64)>,
) -> Result<(crate::solver::SplitRows<'g>, Box<dyn std::any::Any>), RunError> {
    let cuda = |err: device::CudaError| RunError::Internal(err.to_string());
    let (rs, col, val) = open_csr(e)?;
    let n = e.rows as usize;
    let stream = device::Stream::new().map_err(cuda)?;
    let diag_at = device::DevBuf::<i32>::zeros(n + 1).map_err(cuda)?;
    let offd_at = device::DevBuf::<i32>::zeros(n + 1).map_err(cuda)?;
    let missing = device::DevBuf::<i32>::zeros(1).map_err(cuda)?;
    let rows = device::DevBuf::<i32>::zeros(n).map_err(cuda)?;
    let (first, last) = (e.first as i64, e.first as i64 + n as i64 - 1);
    let (p_rs, p_col, p_val) = (rs.dptr(), col.dptr(), val.dptr());
    let args = Args::new()
        .ptr::<usize>(p_rs)
        .ptr::<u32>(p_col)
        .val(first)
        .val(last)
        .buf(&diag_at)
        .buf(&offd_at)
        .buf(&missing)
        .val(n as i64);
    // SAFETY: row_start holds n + 1 offsets and col their entries; the outputs n ints
    // each (and one for `missing`).
    unsafe { gpu.launch(&stream, "split_count", n, args).map_err(cuda)? };
    exclusive_scan(gpu, &stream, diag_at.ptr(), n + 1).map_err(cuda)?;
    exclusive_scan(gpu, &stream, offd_at.ptr(), n + 1).map_err(cuda)?;
    let mut one = [0i32];
    missing.read(0, &mut one).map_err(cuda)?;
    if one[0] > 0 {
        return Err(RunError::Internal(format!(
            "partition at row {}: {} PPE rows have no diagonal entry; hypre's smoothers need one",
            e.first, one[0]
        )));
    }
    let (mut nnz_diag, mut nnz_offd) = ([0i32], [0i32]);
    diag_at.read(n, &mut nnz_diag).map_err(cuda)?;
    offd_at.read(n, &mut nnz_offd).map_err(cuda)?;
    let (nnz_diag, nnz_offd) = (nnz_diag[0] as usize, nnz_offd[0] as usize);
    if (nnz_diag + nnz_offd) as u64 != e.nnz {
        return Err(RunError::Internal(format!(
            "partition at row {}: split into {nnz_diag} + {nnz_offd} entries, exported {}",
            e.first, e.nnz
        )));
    }
    // The offd block's global columns, sorted and unique: hypre's col_map_offd.
    let col_map_offd = {
        let cols = device::DevBuf::<i32>::zeros(nnz_offd.max(1)).map_err(cuda)?;
        let args = Args::new()
            .ptr::<usize>(p_rs)
            .ptr::<u32>(p_col)
            .val(first)
            .val(last)
            .buf(&offd_at)
            .buf(&cols)
            .val(n as i64);
        // SAFETY: offd_at holds each row's offd offset, cols nnz_offd ints.
        unsafe { gpu.launch(&stream, "offd_cols", n, args).map_err(cuda)? };
        let mut h = vec![0i32; nnz_offd];
        stream.synchronize().map_err(cuda)?;
        cols.read(0, &mut h).map_err(cuda)?;
        h.sort_unstable();
        h.dedup();
        h
    };
    // The row indices the vectors use (hypre_rows writes them with two arrays not kept).
    {
        let scratch = device::DevBuf::<i32>::zeros(2 * n).map_err(cuda)?;
        let args = Args::new()
            .ptr::<usize>(p_rs)
            .val(e.first as i32)
            .buf(&scratch)
            .buf(&rows)
            .buf_at(&scratch, n)
            .val(n as i64);
        // SAFETY: row_start holds n + 1 offsets; the three outputs n ints each.
        unsafe { gpu.launch(&stream, "hypre_rows", n, args).map_err(cuda)? };
        stream.synchronize().map_err(cuda)?;
    }
    device::take_busy_seconds().map_err(cuda)?;
    let split = SplitFill {
        row_start: p_rs,
        col: p_col,
        val: p_val,
        first,
        last,
        diag_at: diag_at.ptr(),
        offd_at: offd_at.ptr(),
        m: col_map_offd.len() as i32,
        n: n as i64,
    };
    if in_place {
        let chunks = if nnz_offd > 0 {
            let mut rs_h = vec![0usize; n + 1];
            rs.read(&mut rs_h)?;
            let mut d_h = vec![0i32; n + 1];
            diag_at.read(0, &mut d_h).map_err(cuda)?;
            gap_chunks(&rs_h, &d_h, nnz_diag)
        } else {
            Vec::new()
        };
        let scratch = chunks.iter().map(|c| c.len).max().unwrap_or(0);
        let fill = Box::new(
            move |a: &crate::solver::ParCsrArrays| -> Result<(), String> {
                let err = |e: device::CudaError| e.to_string();
                // SAFETY: the CSR mappings and the scanned offsets are live, hypre's row
                // offsets hold n + 1 entries and its offd block the counted entries; the
                // diag block is the exported arrays (p_col, p_val), each row rewritten
                // within its own segment.
                unsafe {
                    split.launch(gpu, &stream, a, false).map_err(err)?;
                    let args = Args::new()
                        .ptr::<usize>(split.row_start)
                        .ptr::<u32>(split.col)
                        .ptr::<f64>(split.val)
                        .val(split.first)
                        .val(split.last)
                        .val(split.n);
                    gpu.launch(&stream, "diag_in_place", n, args).map_err(err)?;
                }
                if !chunks.is_empty() {
                    let tcol = device::DevBuf::<u32>::zeros(scratch).map_err(err)?;
                    let tval = device::DevBuf::<f64>::zeros(scratch).map_err(err)?;
                    for &GapChunk { r0, r1, at, len } in &chunks {
                        let gather = Args::new()
                            .ptr::<usize>(split.row_start)
                            .ptr::<i32>(split.diag_at)
                            .ptr::<u32>(split.col)
                            .ptr::<f64>(split.val)
                            .val(r0 as i64)
                            .val(r1 as i64)
                            .buf(&tcol)
                            .buf(&tval);
                        let scatter = Args::new()
                            .buf(&tcol)
                            .buf(&tval)
                            .ptr::<u32>(split.col + 4 * at as u64)
                            .ptr::<f64>(split.val + 8 * at as u64)
                            .val(len as i64);
                        // SAFETY: rows [r0, r1) hold `len` diag entries, gathered into the
                        // scratch (`scratch` ≥ len) and written back to [at, at + len),
                        // which ends before row r1's segment (the next chunk's source).
                        unsafe {
                            gpu.launch(&stream, "diag_gather", r1 - r0, gather)
                                .map_err(err)?;
                            gpu.launch(&stream, "diag_scatter", len, scatter)
                                .map_err(err)?;
                        }
                    }
                }
                stream.synchronize().map_err(err)?;
                device::take_busy_seconds().map_err(err)?;
                drop((diag_at, offd_at));
                Ok(())
            },
        );
        let d = crate::solver::SplitRows {
            first: e.first as usize,
            n,
            nnz_diag,
            nnz_offd,
            col_map_offd,
            rows: rows.ptr() as *const i32,
            lent_diag: Some((col.dptr() as *mut i32, val.dptr() as *mut f64)),
            lent_vectors,
            fill,
            keep: Box::new((rows, col, val)),
        };
        return Ok((d, Box::new(rs)));
    }
    let fill = Box::new(
        move |a: &crate::solver::ParCsrArrays| -> Result<(), String> {
            // SAFETY: the CSR mappings and the scanned offsets are live (moved in or held
            // by the caller), hypre's blocks hold n + 1 offsets and the counted entries,
            // col_map_offd m columns.
            unsafe { split.launch(gpu, &stream, a, true) }.map_err(|e| e.to_string())?;
            stream.synchronize().map_err(|e| e.to_string())?;
            device::take_busy_seconds().map_err(|e| e.to_string())?;
            drop((diag_at, offd_at));
            Ok(())
        },
    );
    let d = crate::solver::SplitRows {
        first: e.first as usize,
        n,
        nnz_diag,
        nnz_offd,
        col_map_offd,
        rows: rows.ptr() as *const i32,
        lent_diag: None,
        lent_vectors,
        fill,
        keep: Box::new(rows),
    };
    Ok((d, Box::new((rs, col, val))))
}

/// The exported rows and their scanned diag/offd offsets, as `split_fill` and
/// `split_offd_out` (cuda/ppe.cu) read them.
#[derive(Clone, Copy)]
struct SplitFill {
    row_start: u64,
    col: u64,
    val: u64,
    first: i64,
    last: i64,
    diag_at: u64,
    offd_at: u64,
    m: i32,
    n: i64,
}

impl SplitFill {
    /// hypre's row offsets and offd block from the exported rows, and with `diag` its diag
    /// block too (`split_fill`); without, the in-place assembly's first pass
    /// (`split_offd_out`), the diag block being the exported arrays.
    ///
    /// # Safety
    /// The exported rows and the offsets are live, `a`'s arrays hold n + 1 offsets and the
    /// counted entries, its col_map_offd m columns.
    unsafe fn launch(
        self,
        gpu: &Gpu,
        stream: &device::Stream,
        a: &crate::solver::ParCsrArrays,
        diag: bool,
    ) -> Result<(), device::CudaError> {
        let mut args = Args::new()
            .ptr::<usize>(self.row_start)
            .ptr::<u32>(self.col)
            .ptr::<f64>(self.val)
            .val(self.first)
            .val(self.last)
            .ptr::<i32>(self.diag_at)
            .ptr::<i32>(self.offd_at)
            .ptr::<i32>(a.col_map_offd as u64)
            .val(self.m)
            .ptr::<i32>(a.diag_i as u64);
        if diag {
            args = args
                .ptr::<i32>(a.diag_j as u64)
                .ptr::<f64>(a.diag_data as u64);
        }
        let args = args
            .ptr::<i32>(a.offd_i as u64)
            .ptr::<i32>(a.offd_j as u64)
            .ptr::<f64>(a.offd_data as u64)
            .val(self.n);
        let name = if diag { "split_fill" } else { "split_offd_out" };
        // SAFETY: the arguments are the kernel's, in its order (cuda/ppe.cu); the arrays
        // as the caller promises.
        unsafe { gpu.launch(stream, name, (self.n + 1) as usize, args) }
    }
}

/// Rows [r0, r1) that the in-place assembly moves, together, from their exported segments
/// to their diag-block offsets: `at` is the first's offset, `len` their diag entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct GapChunk {
    pub r0: usize,
    pub r1: usize,
    pub at: usize,
    pub len: usize,
}

/// The chunks of a partition whose rows have offd entries: every row from the first whose
/// diag-block offset (`diag_at`, n + 1) falls behind its exported offset (`row_start`)
/// moves, in order, in chunks of at most max(nnz_diag / 64, 2^16) entries (or one row),
/// so the scratch of each move stays small. A chunk's destination ends at
/// `diag_at[r1] ≤ row_start[r1]`, before the next chunk's source: moved in order, no chunk
/// overwrites entries not yet moved.
pub(crate) fn gap_chunks(row_start: &[usize], diag_at: &[i32], nnz_diag: usize) -> Vec<GapChunk> {
    let n = row_start.len() - 1;
    let cap = (nnz_diag / 64).max(1 << 16);
    let d = |i: usize| diag_at[i] as usize;
    let Some(mut r0) = (0..n).find(|&i| d(i) != row_start[i]) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    while r0 < n {
        let mut r1 = r0 + 1;
        while r1 < n && d(r1 + 1) - d(r0) <= cap {
            r1 += 1;
        }
        out.push(GapChunk {
            r0,
            r1,
            at: d(r0),
            len: d(r1) - d(r0),
        });
        r0 = r1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows with `offd[i]` of their `len[i]` entries outside the partition: the exported
    /// offsets and the diag block's.
    fn offsets(len: &[usize], offd: &[usize]) -> (Vec<usize>, Vec<i32>) {
        let (mut rs, mut d) = (vec![0usize], vec![0i32]);
        for (l, o) in len.iter().zip(offd) {
            rs.push(rs.last().unwrap() + l);
            d.push(d.last().unwrap() + (l - o) as i32);
        }
        (rs, d)
    }

    #[test]
    fn gap_chunks_move_every_shifted_row_once_in_order_without_overtaking() {
        // 300,000 rows of 9 entries; rows 10 and 150,000 have 3 and 2 outside.
        let n = 300_000;
        let len = vec![9usize; n];
        let mut offd = vec![0usize; n];
        offd[10] = 3;
        offd[150_000] = 2;
        let (rs, d) = offsets(&len, &offd);
        let nnz_diag = *d.last().unwrap() as usize;
        let c = gap_chunks(&rs, &d, nnz_diag);
        assert_eq!(c[0].r0, 11, "the first row behind its segment");
        assert_eq!(c.last().unwrap().r1, n);
        let cap = (nnz_diag / 64).max(1 << 16);
        for w in c.windows(2) {
            assert_eq!(w[0].r1, w[1].r0, "contiguous");
        }
        for k in &c {
            assert_eq!(k.at, d[k.r0] as usize);
            assert_eq!(k.len, (d[k.r1] - d[k.r0]) as usize);
            assert!(k.len <= cap || k.r1 == k.r0 + 1);
            // The destination ends before the next chunk's source begins.
            assert!(d[k.r1] as usize <= rs[k.r1]);
        }
        assert!(c.len() > 1, "more than one chunk at this size");
    }

    #[test]
    fn gap_chunks_are_none_without_offd_entries() {
        let (rs, d) = offsets(&[5, 7, 3], &[0, 0, 0]);
        assert!(gap_chunks(&rs, &d, 15).is_empty());
        // Only the last row has offd entries: nothing after it moves.
        let (rs, d) = offsets(&[5, 7, 3], &[0, 0, 2]);
        assert!(gap_chunks(&rs, &d, 13).is_empty());
    }
}

//! The last word of a process that must end where it cannot unwind: memory that ran
//! out, or a main thread stuck where nothing can tell it to stop ([`fail_now`]).
//!
//! Rust's allocation failure aborts the process (SIGABRT, exit 134) and leaves `metrics.json` at `"running"`; [`Guard`], the
//! binary's global allocator, catches the failure instead: it prints an `eisph: error:`
//! line naming the request's size and the step, writes the run's failure record
//! (`"status": "failed"`, the error, `failed_at_step`) where [`arm`] registered one, and
//! ends the process with exit 1.
//!
//! Written by hand because no allocator crate does this: the record is rendered ahead
//! ([`arm`]) and finished in a stack buffer, and written with plain system calls, so that
//! nothing here allocates once memory is gone. The pre-flight
//! ([`crate::profile::estimate::memory_limits`]) refuses most such runs before they
//! start; this guard covers the rest (an estimate too low, memory taken by another
//! process meanwhile).

use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::CString;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The system allocator, with allocation failure turned into [`out_of_memory`].
pub struct Guard;

// SAFETY: every call is passed on to the system allocator unchanged; only a null result
// (a failure) is acted on, and then the process ends without returning.
unsafe impl GlobalAlloc for Guard {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `l` is the system allocator's.
        let p = unsafe { System.alloc(l) };
        if p.is_null() {
            out_of_memory(l.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        // SAFETY: as in alloc.
        let p = unsafe { System.alloc_zeroed(l) };
        if p.is_null() {
            out_of_memory(l.size());
        }
        p
    }

    unsafe fn realloc(&self, ptr: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` was allocated by this allocator (so by System) with `l`.
        let p = unsafe { System.realloc(ptr, l, new_size) };
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, l: Layout) {
        // SAFETY: `ptr` was allocated by this allocator (so by System) with `l`.
        unsafe { System.dealloc(ptr, l) }
    }
}

/// The failure record to write: `metrics.json`'s path, its temporary sibling, and the
/// record's text before and after the error message.
struct Record {
    path: CString,
    tmp: CString,
    head: String,
}

static RECORD: OnceLock<Record> = OnceLock::new();
/// The step the run is in (u64::MAX: before the first).
static STEP: AtomicU64 = AtomicU64::new(u64::MAX);
static FIRED: AtomicBool = AtomicBool::new(false);

/// Register the failure record of this process's run: `metrics` is the path of its
/// `metrics.json`, `failed` the record to write with the error left out (its `error` and
/// `failed_at_step` are filled in when memory runs out). The first call wins.
pub fn arm<T: serde::Serialize>(metrics: &std::path::Path, failed: &T) {
    let Ok(mut v) = serde_json::to_value(failed) else {
        return;
    };
    let (Some(o), Ok(path)) = (
        v.as_object_mut(),
        CString::new(metrics.as_os_str().as_encoded_bytes()),
    ) else {
        return;
    };
    o.remove("error");
    o.remove("failed_at_step");
    let mut head = serde_json::to_string_pretty(&v).unwrap_or_default();
    // Reopen the object for the two fields written last.
    if head.ends_with('}') {
        head.pop();
        while head.ends_with(['\n', ' ']) {
            head.pop();
        }
        head.push_str(",\n  \"error\": \"");
    } else {
        return;
    }
    // The temporary name of crate::files::write_atomic, which a later run sweeps.
    let name = metrics
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let tmp = metrics.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let Ok(tmp) = CString::new(tmp.as_os_str().as_encoded_bytes()) else {
        return;
    };
    let _ = RECORD.set(Record { path, tmp, head });
}

/// The step the run is in, for the failure record.
pub fn at_step(step: u64) {
    STEP.store(step, Ordering::Relaxed);
}

/// The step the run is in (None before the main loop), for a failure whose error does
/// not say it (a worker's, a full disk's).
pub fn current_step() -> Option<u64> {
    Some(STEP.load(Ordering::Relaxed)).filter(|&s| s != u64::MAX)
}

/// A fixed buffer that formats without allocating; what does not fit is cut.
struct Buf {
    bytes: [u8; 512],
    len: usize,
}

impl std::fmt::Write for Buf {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let n = s.len().min(self.bytes.len() - self.len);
        self.bytes[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Write `bytes` whole to `fd`.
fn write_all(fd: libc::c_int, mut bytes: &[u8]) {
    while !bytes.is_empty() {
        // SAFETY: writes from a live slice of the given length.
        let n = unsafe { libc::write(fd, bytes.as_ptr().cast(), bytes.len()) };
        if n <= 0 {
            return;
        }
        bytes = &bytes[n as usize..];
    }
}

/// Say that `size` bytes could not be had, write the failure record, exit 1.
fn out_of_memory(size: usize) -> ! {
    use std::fmt::Write as _;
    if FIRED.swap(true, Ordering::SeqCst) {
        // Another thread is writing the record and will end the process.
        loop {
            // SAFETY: sleeps this thread; no memory is touched.
            unsafe { libc::usleep(100_000) };
        }
    }
    let step = STEP.load(Ordering::Relaxed);
    let mut msg = Buf {
        bytes: [0; 512],
        len: 0,
    };
    let _ = write!(
        msg,
        "out of memory: an allocation of {size} bytes ({:.3} GiB) failed",
        size as f64 / (1u64 << 30) as f64
    );
    if step != u64::MAX {
        let _ = write!(msg, " at step {step}");
    }
    let _ = write!(
        msg,
        " (the host's free memory or a ulimit/cgroup limit): use a larger particles.dp or \
         more memory"
    );
    last_word(&msg.bytes[..msg.len], (step != u64::MAX).then_some(step))
}

/// End the process now (exit 1) with `message` as the run's failure at `step`: the
/// `eisph: error:` line and, where [`arm`] registered one, the failure record. For a
/// thread that watches a main thread stuck where it cannot be told to stop (a collective
/// waiting for a rank that never comes).
pub fn fail_now(message: &str, step: u64) -> ! {
    // A failure another rank recorded first (a solver rank's, which then ended the job)
    // stands: this process only says its own and ends.
    let earlier = RECORD
        .get()
        .and_then(|r| r.path.to_str().ok())
        .is_some_and(|p| super::recorded_failure(std::path::Path::new(p)));
    // The message as a JSON string's inside (quotes and backslashes escaped).
    let quoted = serde_json::to_string(message).unwrap_or_default();
    let inner = quoted
        .strip_prefix('"')
        .and_then(|q| q.strip_suffix('"'))
        .unwrap_or("");
    if FIRED.swap(true, Ordering::SeqCst) {
        loop {
            // SAFETY: sleeps this thread; another is ending the process.
            unsafe { libc::usleep(100_000) };
        }
    }
    if earlier {
        write_all(2, b"eisph: error: ");
        write_all(2, inner.as_bytes());
        write_all(2, b"\n");
        // SAFETY: ends the process at once.
        unsafe { libc::_exit(1) }
    }
    last_word(inner.as_bytes(), Some(step))
}

/// Say `text` on stderr, write the failure record with it, exit 1.
fn last_word(text: &[u8], step: Option<u64>) -> ! {
    use std::fmt::Write as _;
    write_all(2, b"eisph: error: ");
    write_all(2, text);
    write_all(2, b"\n");
    if let Some(r) = RECORD.get() {
        // SAFETY: opens a file by a NUL-terminated path made by `arm`.
        let fd = unsafe {
            libc::open(
                r.tmp.as_ptr(),
                libc::O_WRONLY | libc::O_CREAT | libc::O_TRUNC,
                0o644,
            )
        };
        if fd >= 0 {
            write_all(fd, r.head.as_bytes());
            write_all(fd, text);
            let mut tail = Buf {
                bytes: [0; 512],
                len: 0,
            };
            let _ = match step {
                None => write!(tail, "\",\n  \"failed_at_step\": null\n}}\n"),
                Some(k) => write!(tail, "\",\n  \"failed_at_step\": {k}\n}}\n"),
            };
            write_all(fd, &tail.bytes[..tail.len]);
            // SAFETY: `fd` is the file opened above; the paths are `arm`'s.
            unsafe {
                libc::fsync(fd);
                libc::close(fd);
                libc::rename(r.tmp.as_ptr(), r.path.as_ptr());
            }
        }
    }
    // SAFETY: ends the process at once, running nothing that could allocate.
    unsafe { libc::_exit(1) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_record_is_rendered_ahead_with_the_error_last() {
        #[derive(serde::Serialize)]
        struct R {
            status: &'static str,
            error: Option<String>,
            failed_at_step: Option<u64>,
            profile: &'static str,
        }
        let t = tempfile::tempdir().unwrap();
        let m = t.path().join("metrics.json");
        super::arm(
            &m,
            &R {
                status: "failed",
                error: None,
                failed_at_step: None,
                profile: "x",
            },
        );
        let r = super::RECORD.get().unwrap();
        let whole = format!("{}out of memory\",\n  \"failed_at_step\": 7\n}}\n", r.head);
        let v: serde_json::Value = serde_json::from_str(&whole).unwrap();
        assert_eq!(v["status"], "failed");
        assert_eq!(v["profile"], "x");
        assert_eq!(v["error"], "out of memory");
        assert_eq!(v["failed_at_step"], 7);
    }
}

//! Host shared memory: memfd + mmap (Linux).
//!
//! The exporter creates an anonymous memory file (`memfd_create`), sizes it, maps it and
//! hands out a [`Handle`] whose token names the file as `/proc/<pid>/fd/<fd>` plus a random
//! id. An importer in any process of the same user opens that path, maps the same pages
//! and checks the header the exporter wrote at the start of the file: magic, element type,
//! length and id must all match what the handle and the importer expect.
//!
//! The header also holds the number of open mappings, changed atomically by every open
//! and close in whichever process. [`SharedBuf::free`] refuses while it is not zero, so an
//! exporter cannot free a buffer that an importer still maps. (Dropping a `SharedBuf`
//! without `free` unmaps only the exporter's view: the kernel keeps the pages for as long
//! as any process maps them, so an importer never reads freed memory either way.)
//!
//! [`Doorbell`] is a futex word in shared memory: a process sleeps on it (no busy-wait)
//! until another rings it.
//!
//! Written on `libc` directly: the calls are five (memfd_create, ftruncate, mmap, munmap,
//! futex) and no well-kept crate wraps memfd, mmap of a /proc path and a shared futex
//! together.
// Casts between Rust's sizes and the C interfaces' integer types are checked here.
#![warn(clippy::cast_possible_truncation)]

use crate::{ElemType, Element, Handle, IpcError, TransportKind};
use std::ffi::CString;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

const MAGIC: u64 = 0x4549_5350_4853_484d; // "EISPHSHM"
/// Bytes before the data: one cache line.
const HEADER: usize = 64;

#[repr(C)]
struct Header {
    magic: AtomicU64,
    id: AtomicU64,
    len: AtomicU64,
    elem: AtomicU32,
    opened: AtomicU32,
}

fn os_error(what: &str) -> IpcError {
    IpcError::Transport(format!("{what}: {}", std::io::Error::last_os_error()))
}

/// One mapping of a memory file: the common part of [`SharedBuf`] and [`Mapping`].
struct Map {
    base: *mut u8,
    bytes: usize,
}

// SAFETY: the mapping is plain memory; access is ordered by the users' protocol.
unsafe impl Send for Map {}
// SAFETY: as above; `&Map` only reads the header atomically or hands out slices under
// the protocol documented on the owning types.
unsafe impl Sync for Map {}

impl Map {
    fn new(fd: i32, bytes: usize) -> Result<Self, IpcError> {
        // SAFETY: fd is an open memory file at least `bytes` long; a fresh shared mapping.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                bytes,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd,
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(os_error("mmap"));
        }
        Ok(Map {
            base: base.cast(),
            bytes,
        })
    }

    fn header(&self) -> &Header {
        // SAFETY: the first HEADER bytes of the mapping hold a Header (page aligned).
        unsafe { &*(self.base as *const Header) }
    }

    fn data<T>(&self) -> *mut T {
        // SAFETY: HEADER is within the mapping and 64-byte aligned.
        unsafe { self.base.add(HEADER).cast() }
    }
}

impl Drop for Map {
    fn drop(&mut self) {
        // SAFETY: base/bytes came from a successful mmap and are unmapped only here.
        if unsafe { libc::munmap(self.base.cast(), self.bytes) } != 0 {
            // Nothing to recover: the mapping leaks until the process ends.
        }
    }
}

/// The exporter's buffer of `len` elements of `T`, zero-filled.
pub struct SharedBuf<T: Element> {
    map: Map,
    fd: i32,
    len: usize,
    id: u64,
    _t: PhantomData<T>,
}

/// The importer's mapping of a buffer another process (or thread) exported.
pub struct Mapping<T: Element> {
    map: Map,
    len: usize,
    _t: PhantomData<T>,
}

/// Why [`SharedBuf::free`] refused.
#[derive(Debug)]
pub struct StillOpen<T: Element> {
    /// The buffer, still alive.
    pub buf: SharedBuf<T>,
    /// Mappings still open.
    pub opened: u32,
}

fn random_id() -> u64 {
    let mut x = 0u64;
    // SAFETY: getrandom writes at most 8 bytes into x.
    let n = unsafe { libc::getrandom((&mut x as *mut u64).cast(), 8, 0) };
    if n != 8 {
        // Fall back on the clock and the pid: ids only guard against fd reuse.
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            // The low 64 bits of the nanoseconds: a seed needs no more.
            .map_or(0, |d| {
                u64::try_from(d.as_nanos() % (1u128 << 64)).unwrap_or(0)
            });
        x = t ^ ((std::process::id() as u64) << 32);
    }
    x
}

impl<T: Element> SharedBuf<T> {
    /// A new zero-filled shared buffer.
    pub fn new(len: usize) -> Result<Self, IpcError> {
        let name = CString::new("eisph").expect("no NUL");
        // SAFETY: name is a valid C string; flags are valid.
        let fd = unsafe { libc::memfd_create(name.as_ptr(), libc::MFD_CLOEXEC) };
        if fd < 0 {
            return Err(os_error("memfd_create"));
        }
        // memfd_create makes the file mode 0777: the owner alone may open it (the ranks of
        // a job run as one user).
        // SAFETY: fd is the memory file just created.
        if unsafe { libc::fchmod(fd, 0o600) } != 0 {
            let e = os_error("fchmod");
            // SAFETY: fd is ours and closed once.
            unsafe { libc::close(fd) };
            return Err(e);
        }
        let bytes = HEADER + len.max(1) * std::mem::size_of::<T>();
        // SAFETY: fd is the memory file just created.
        if unsafe { libc::ftruncate(fd, bytes as libc::off_t) } != 0 {
            let e = os_error("ftruncate");
            // SAFETY: fd is ours and closed once.
            unsafe { libc::close(fd) };
            return Err(e);
        }
        let map = match Map::new(fd, bytes) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: fd is ours and closed once.
                unsafe { libc::close(fd) };
                return Err(e);
            }
        };
        let id = random_id();
        let h = map.header();
        h.id.store(id, Ordering::Relaxed);
        h.len.store(len as u64, Ordering::Relaxed);
        h.elem.store(T::TYPE as u32, Ordering::Relaxed);
        h.opened.store(0, Ordering::Relaxed);
        h.magic.store(MAGIC, Ordering::Release);
        Ok(SharedBuf {
            map,
            fd,
            len,
            id,
            _t: PhantomData,
        })
    }

    /// A shared buffer holding a copy of `src`.
    pub fn from_slice(src: &[T]) -> Result<Self, IpcError> {
        let mut b = Self::new(src.len())?;
        b.copy_from_slice(src);
        Ok(b)
    }

    /// The handle an importer opens; plain bytes through [`Handle::to_bytes`].
    pub fn export(&self) -> Handle {
        let mut token = Vec::with_capacity(16);
        token.extend_from_slice(&std::process::id().to_le_bytes());
        token.extend_from_slice(&self.fd.to_le_bytes());
        token.extend_from_slice(&self.id.to_le_bytes());
        Handle {
            transport: TransportKind::HostShm,
            elem: T::TYPE,
            len: self.len as u64,
            token,
        }
    }

    /// Mappings of this buffer open now, in any process.
    pub fn opened(&self) -> u32 {
        self.map.header().opened.load(Ordering::Acquire)
    }

    /// Free the buffer; refused (the buffer comes back) while a mapping is open.
    pub fn free(self) -> Result<(), StillOpen<T>> {
        let opened = self.opened();
        if opened > 0 {
            return Err(StillOpen { buf: self, opened });
        }
        drop(self);
        Ok(())
    }
}

impl<T: Element> std::fmt::Debug for SharedBuf<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedBuf<{:?}>[{}]", T::TYPE, self.len)
    }
}

impl<T: Element> Drop for SharedBuf<T> {
    fn drop(&mut self) {
        // SAFETY: fd is ours and closed only here; the map is unmapped by its own Drop.
        unsafe { libc::close(self.fd) };
    }
}

impl<T: Element> std::ops::Deref for SharedBuf<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: the mapping holds len elements of T after the header; T is plain data
        // and the memory was zero-filled by ftruncate. Writers in other processes are
        // ordered by the users' protocol (see the crate docs).
        unsafe { std::slice::from_raw_parts(self.map.data::<T>(), self.len) }
    }
}

impl<T: Element> std::ops::DerefMut for SharedBuf<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as for Deref; &mut self gives exclusive access within this process.
        unsafe { std::slice::from_raw_parts_mut(self.map.data::<T>(), self.len) }
    }
}

fn parse_token(h: &Handle) -> Result<(u32, i32, u64), IpcError> {
    if h.transport != TransportKind::HostShm {
        return Err(IpcError::Transport(format!(
            "a {:?} handle given to the host shared-memory transport",
            h.transport
        )));
    }
    if h.token.len() != 16 {
        return Err(IpcError::Malformed("host shm token is not 16 bytes"));
    }
    let pid = u32::from_le_bytes(h.token[0..4].try_into().expect("4"));
    let fd = i32::from_le_bytes(h.token[4..8].try_into().expect("4"));
    let id = u64::from_le_bytes(h.token[8..16].try_into().expect("8"));
    Ok((pid, fd, id))
}

impl<T: Element> Mapping<T> {
    /// Open a handle, expecting `len` elements of `T`.
    pub fn open(h: &Handle, len: u64) -> Result<Self, IpcError> {
        h.check::<T>(len)?;
        let (pid, fd, id) = parse_token(h)?;
        let path = CString::new(format!("/proc/{pid}/fd/{fd}")).expect("no NUL");
        // SAFETY: path is a valid C string.
        let f = unsafe { libc::open(path.as_ptr(), libc::O_RDWR | libc::O_CLOEXEC) };
        if f < 0 {
            return Err(os_error(&format!("open /proc/{pid}/fd/{fd}")));
        }
        let Ok(n) = usize::try_from(len) else {
            // SAFETY: f is ours and not used after this.
            unsafe { libc::close(f) };
            return Err(IpcError::Malformed(
                "the handle's length does not fit this machine",
            ));
        };
        let bytes = HEADER + n.max(1) * std::mem::size_of::<T>();
        // SAFETY: libc::stat is plain integers, for which all zeroes is a valid value.
        let mut st: libc::stat = unsafe { std::mem::zeroed() };
        // SAFETY: f is open; fstat fills st.
        let ok = unsafe { libc::fstat(f, &mut st) } == 0
            && usize::try_from(st.st_size).is_ok_and(|s| s >= bytes);
        let map = if ok {
            Map::new(f, bytes)
        } else {
            Err(IpcError::Malformed(
                "memory file shorter than the handle says",
            ))
        };
        // SAFETY: f is ours; the mapping keeps the pages alive without it.
        unsafe { libc::close(f) };
        let map = map?;
        let hd = map.header();
        if hd.magic.load(Ordering::Acquire) != MAGIC || hd.id.load(Ordering::Relaxed) != id {
            return Err(IpcError::Malformed(
                "the memory file is not the exported buffer (id differs)",
            ));
        }
        let (found_len, found) = (
            hd.len.load(Ordering::Relaxed),
            hd.elem.load(Ordering::Relaxed),
        );
        if found_len != len || found != T::TYPE as u32 {
            return Err(IpcError::Mismatch {
                expected: T::TYPE,
                expected_len: len,
                found: u8::try_from(found)
                    .ok()
                    .and_then(ElemType::from_u8)
                    .unwrap_or(T::TYPE),
                found_len,
            });
        }
        hd.opened.fetch_add(1, Ordering::AcqRel);
        Ok(Mapping {
            map,
            len: n,
            _t: PhantomData,
        })
    }

    /// Close the mapping (as dropping it does).
    pub fn close(self) {
        drop(self)
    }
}

impl<T: Element> Drop for Mapping<T> {
    fn drop(&mut self) {
        self.map.header().opened.fetch_sub(1, Ordering::AcqRel);
    }
}

impl<T: Element> std::ops::Deref for Mapping<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: open checked the header: len elements of T follow it.
        unsafe { std::slice::from_raw_parts(self.map.data::<T>(), self.len) }
    }
}

impl<T: Element> std::ops::DerefMut for Mapping<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as for Deref; exclusive within this process through &mut self.
        unsafe { std::slice::from_raw_parts_mut(self.map.data::<T>(), self.len) }
    }
}

/// The host shared-memory transport.
#[derive(Debug, Clone, Copy, Default)]
pub struct HostShm;

impl crate::Transport for HostShm {
    type Exported<T: Element> = SharedBuf<T>;
    type Opened<T: Element> = Mapping<T>;
    fn alloc<T: Element>(&self, len: usize) -> Result<SharedBuf<T>, IpcError> {
        SharedBuf::new(len)
    }
    fn export<T: Element>(&self, buf: &SharedBuf<T>) -> Handle {
        buf.export()
    }
    fn open<T: Element>(&self, handle: &Handle, len: u64) -> Result<Mapping<T>, IpcError> {
        Mapping::open(handle, len)
    }
    fn opened<T: Element>(&self, buf: &SharedBuf<T>) -> u32 {
        buf.opened()
    }
}

/// A futex word in shared memory: `wait` sleeps until `ring` moves the counter on.
///
/// Lives in element 0 of a `u32` buffer (exporter: [`SharedBuf`], importer: [`Mapping`]);
/// use that element only through the doorbell.
pub struct Doorbell<'a> {
    word: &'a AtomicU32,
}

/// Element `i` of a `u32` buffer as an atomic word, for the control words that another
/// process reads or writes while this one runs (`i` must lie in the buffer).
fn word_at(map: &Map, len: usize, i: usize) -> &AtomicU32 {
    assert!(i < len, "control word {i} past a buffer of {len}");
    // SAFETY: element i lies in the mapping (checked), is 4-byte aligned (the data start
    // is 64-byte aligned), and lives as long as the map it borrows.
    unsafe { &*(map.data::<u32>().add(i) as *const AtomicU32) }
}

impl SharedBuf<u32> {
    /// Element `i` as an atomic word, shared with the processes that opened the buffer.
    pub fn word(&self, i: usize) -> &AtomicU32 {
        word_at(&self.map, self.len, i)
    }
}

impl Mapping<u32> {
    /// Element `i` as an atomic word, shared with the exporter and the other importers.
    pub fn word(&self, i: usize) -> &AtomicU32 {
        word_at(&self.map, self.len, i)
    }
}

impl<'a> Doorbell<'a> {
    /// The doorbell in element 0 of an exported `u32` buffer.
    pub fn of_buf(buf: &'a SharedBuf<u32>) -> Self {
        Self::at(&buf.map)
    }

    /// The doorbell in element 0 of an opened `u32` buffer.
    pub fn of_mapping(m: &'a Mapping<u32>) -> Self {
        Self::at(&m.map)
    }

    fn at(map: &'a Map) -> Self {
        // SAFETY: element 0 lies in the mapping (len ≥ 1 is allocated), is 4-byte aligned,
        // and every process touches it only through atomics.
        let word = unsafe { &*(map.data::<u32>() as *const AtomicU32) };
        Doorbell { word }
    }

    /// The counter now.
    pub fn value(&self) -> u32 {
        self.word.load(Ordering::Acquire)
    }

    /// Move the counter on and wake every sleeper.
    pub fn ring(&self) {
        self.word.fetch_add(1, Ordering::AcqRel);
        // SAFETY: FUTEX_WAKE on a valid aligned word of a shared mapping (no PRIVATE flag).
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word.as_ptr(),
                libc::FUTEX_WAKE,
                i32::MAX,
                std::ptr::null::<libc::timespec>(),
            )
        };
    }

    /// Sleep until the counter differs from `seen`; returns the new value.
    pub fn wait(&self, seen: u32) -> u32 {
        loop {
            let v = self.value();
            if v != seen {
                return v;
            }
            // SAFETY: FUTEX_WAIT on a valid aligned word: sleeps only while it still holds
            // `seen`, so a ring between the load and the call is not lost.
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    self.word.as_ptr(),
                    libc::FUTEX_WAIT,
                    seen,
                    std::ptr::null::<libc::timespec>(),
                )
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_the_owners_alone() {
        use std::os::unix::fs::PermissionsExt;
        let b = SharedBuf::<f64>::new(10).unwrap();
        let meta = std::fs::metadata(format!("/proc/self/fd/{}", b.fd)).unwrap();
        assert_eq!(meta.permissions().mode() & 0o777, 0o600);
    }

    #[test]
    fn export_open_share_the_same_memory() {
        let mut b = SharedBuf::<f64>::new(1000).unwrap();
        assert!(b.iter().all(|&x| x == 0.0), "zero-filled");
        b[7] = 3.5;
        let h = Handle::from_bytes(&b.export().to_bytes()).unwrap();
        let mut m = Mapping::<f64>::open(&h, 1000).unwrap();
        assert_eq!(m[7], 3.5);
        m[8] = -1.0;
        assert_eq!(b[8], -1.0);
        assert_eq!(b.opened(), 1);
        // Freeing while mapped is refused; after the close it goes through.
        let b = b.free().unwrap_err().buf;
        m.close();
        assert_eq!(b.opened(), 0);
        b.free().unwrap();
    }

    #[test]
    fn open_checks_type_length_and_identity() {
        let b = SharedBuf::<u32>::new(10).unwrap();
        let h = b.export();
        assert!(matches!(
            Mapping::<u32>::open(&h, 11),
            Err(IpcError::Mismatch { .. })
        ));
        assert!(matches!(
            Mapping::<f64>::open(&h, 10),
            Err(IpcError::Mismatch { .. })
        ));
        // A handle whose header lies about the type is caught by the file's own header.
        let mut forged = h.clone();
        forged.elem = ElemType::I32;
        assert!(matches!(
            Mapping::<i32>::open(&forged, 10),
            Err(IpcError::Mismatch { .. })
        ));
        let mut wrong_id = h.clone();
        wrong_id.token[8] ^= 1;
        assert!(matches!(
            Mapping::<u32>::open(&wrong_id, 10),
            Err(IpcError::Malformed(_))
        ));
        assert_eq!(b.opened(), 0);
    }

    #[test]
    fn doorbell_wakes_a_sleeper() {
        let b = SharedBuf::<u32>::new(1).unwrap();
        let h = b.export();
        let t = std::thread::spawn(move || {
            let m = Mapping::<u32>::open(&h, 1).unwrap();
            let bell = Doorbell::of_mapping(&m);
            bell.wait(0)
        });
        std::thread::sleep(std::time::Duration::from_millis(50));
        Doorbell::of_buf(&b).ring();
        assert_eq!(t.join().unwrap(), 1);
    }
}

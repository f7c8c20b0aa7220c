//! The module's allocator: the system one for small blocks. Blocks from 256 KiB up are
//! mapped here, the largest on transparent huge pages where the kernel offers them on
//! request (`madvise` mode, Debian's default), and freed ones are kept for reuse.
//!
//! Why huge pages: at a million points the mesh arrays span about 100 MB. With 4 KiB pages
//! that is some 25 000 pages against a TLB of a few thousand entries, so the walks, flips
//! and rotations of triangulation and refinement missed the TLB on most steps. On 2 MiB
//! pages the conforming triangulation of 1e6 points ran about 10 % faster.
//!
//! Why keep freed blocks: every first touch of fresh memory is a page fault in which the
//! kernel clears the page, and on a VM that hands freed memory back to its host the host
//! faults the page in again as well. On the development VM that cost 5–10 µs per 4 KiB.
//! glibc unmaps large blocks when they are freed and trims its heap, so every call paid
//! it again for nearly all its arrays: 70–110 ns per point of page clearing at 1e6 points
//! (a sixth of the run), and a step in the time per point between inputs whose arrays
//! glibc happened to keep and larger ones. Kept blocks are handed out again best-fit, split
//! to the size asked, merged with free neighbours when freed, and grown in place into a
//! free neighbour, so a repeated call of the same size maps no fresh memory. At most
//! `CACHE_BYTES` are kept; `release()` (`tin_refine.release_memory()`) hands them back.

use std::alloc::{GlobalAlloc, Layout, System};

pub struct LargeBlockAlloc;

/// Blocks from this size on are mapped here.
const MAPPED_FROM: usize = 256 << 10;
/// Blocks from this size on are aligned to huge pages and advised to use them.
const HUGE_FROM: usize = 4 << 20;
const HUGE_PAGE: usize = 2 << 20;
/// Mapped lengths below `HUGE_FROM` are multiples of this.
const GRAIN: usize = 64 << 10;
/// At most this many freed bytes are kept, in at most `CACHE_SLOTS` ranges.
const CACHE_BYTES: usize = 1 << 30;
const CACHE_SLOTS: usize = 128;

fn is_mapped(size: usize, align: usize) -> bool {
    size >= MAPPED_FROM && align <= 4096
}

/// The mapped length of a block of `size` bytes: whole huge pages for large blocks.
fn mapped_len(size: usize) -> usize {
    if size >= HUGE_FROM {
        size.next_multiple_of(HUGE_PAGE)
    } else {
        size.next_multiple_of(GRAIN)
    }
}

unsafe impl GlobalAlloc for LargeBlockAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if is_mapped(layout.size(), layout.align()) {
            mapped::alloc(mapped_len(layout.size()), 0)
        } else {
            System.alloc(layout)
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if is_mapped(layout.size(), layout.align()) {
            mapped::alloc(mapped_len(layout.size()), layout.size())
        } else {
            System.alloc_zeroed(layout)
        }
    }

    unsafe fn dealloc(&self, block: *mut u8, layout: Layout) {
        if is_mapped(layout.size(), layout.align()) {
            mapped::free(block as usize, mapped_len(layout.size()))
        } else {
            System.dealloc(block, layout)
        }
    }

    unsafe fn realloc(&self, block: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let align = layout.align();
        match (is_mapped(layout.size(), align), is_mapped(new_size, align)) {
            (false, false) => System.realloc(block, layout, new_size),
            (true, true) => mapped::resize(
                block as usize,
                mapped_len(layout.size()),
                mapped_len(new_size),
            ),
            _ => {
                // Crossing the threshold: a new block of the other kind, and a copy.
                let new_layout = Layout::from_size_align_unchecked(new_size, align);
                let moved = self.alloc(new_layout);
                if !moved.is_null() {
                    std::ptr::copy_nonoverlapping(block, moved, layout.size().min(new_size));
                    self.dealloc(block, layout);
                }
                moved
            }
        }
    }
}

/// Unmaps every kept block. Returns the bytes handed back.
pub fn release() -> usize {
    mapped::release()
}

/// Free mapped ranges as (address, length), kept for reuse. Pure bookkeeping, so that its
/// choices can be tested apart from the process-wide allocator. Ranges never overlap, and
/// two adjacent ones are always merged into one.
#[derive(Debug)]
struct FreeRanges {
    ranges: [(usize, usize); CACHE_SLOTS],
    len: usize,
    bytes: usize,
}

/// What `FreeRanges::take` found for a request.
#[derive(Debug, PartialEq, Eq)]
enum Taken {
    /// A free range of at least the requested length, cut to it (the rest stays free).
    Fits(usize),
    /// The longest free range, shorter than the request: grow it.
    Grow(usize, usize),
    /// Nothing free.
    Empty,
}

impl FreeRanges {
    const fn new() -> Self {
        FreeRanges {
            ranges: [(0, 0); CACHE_SLOTS],
            len: 0,
            bytes: 0,
        }
    }

    fn kept(&self) -> &[(usize, usize)] {
        &self.ranges[..self.len]
    }

    /// Keeps a freed range, merged with its free neighbours. Where there is no room, the
    /// error is the stretch the caller must unmap (the range with whatever neighbours were
    /// merged in, although a merge frees a slot, so a refused range has none today).
    fn keep(&mut self, mut addr: usize, mut len: usize) -> Result<(), (usize, usize)> {
        if self.bytes + len > CACHE_BYTES {
            return Err((addr, len));
        }
        if let Some(i) = self.kept().iter().position(|r| r.0 + r.1 == addr) {
            let (before, before_len) = self.remove(i);
            addr = before;
            len += before_len;
        }
        if let Some(i) = self.kept().iter().position(|r| r.0 == addr + len) {
            len += self.remove(i).1;
        }
        if self.len == CACHE_SLOTS {
            return Err((addr, len));
        }
        self.put(addr, len);
        Ok(())
    }

    /// The shortest free range that holds `len` bytes, with its tail kept apart; else the
    /// longest range, to be grown (growing keeps its pages and maps only the difference).
    fn take(&mut self, len: usize) -> Taken {
        if let Some(addr) = self.take_fitting(len) {
            return Taken::Fits(addr);
        }
        let kept = self.kept();
        let Some(i) = (0..kept.len()).max_by_key(|&i| kept[i].1) else {
            return Taken::Empty;
        };
        let (addr, have) = self.remove(i);
        Taken::Grow(addr, have)
    }

    /// The start of the shortest free range that holds `len` bytes, its tail kept apart.
    fn take_fitting(&mut self, len: usize) -> Option<usize> {
        let kept = self.kept();
        let i = (0..kept.len())
            .filter(|&i| kept[i].1 >= len)
            .min_by_key(|&i| kept[i].1)?;
        let (addr, have) = self.remove(i);
        if have > len {
            self.put(addr + len, have - len);
        }
        Some(addr)
    }

    /// `extra` bytes of the free range that starts at `addr`, if it holds them: growing a
    /// block in place into its free neighbour.
    fn take_at(&mut self, addr: usize, extra: usize) -> bool {
        let Some(i) = self.kept().iter().position(|r| r.0 == addr && r.1 >= extra) else {
            return false;
        };
        let (_, have) = self.remove(i);
        if have > extra {
            self.put(addr + extra, have - extra);
        }
        true
    }

    /// Adds a range that has no free neighbour, into a slot known to be free.
    fn put(&mut self, addr: usize, len: usize) {
        self.ranges[self.len] = (addr, len);
        self.len += 1;
        self.bytes += len;
    }

    fn remove(&mut self, i: usize) -> (usize, usize) {
        let range = self.ranges[i];
        self.len -= 1;
        self.ranges[i] = self.ranges[self.len];
        self.bytes -= range.1;
        range
    }

    fn drain(&mut self) -> ([(usize, usize); CACHE_SLOTS], usize) {
        let out = (self.ranges, self.len);
        self.len = 0;
        self.bytes = 0;
        out
    }
}

#[cfg(target_os = "linux")]
mod mapped {
    use super::{FreeRanges, Taken, HUGE_FROM, HUGE_PAGE};
    use std::cell::UnsafeCell;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Once;

    /// The free ranges behind a spin lock rather than a `Mutex`: a child forked while
    /// another thread held the lock would wait for it for ever, and only a lock of our own
    /// can be reset in the child (see `forget_in_child`). Held for a few hundred
    /// nanoseconds per large allocation, so spinning costs nothing.
    struct Locked {
        held: AtomicBool,
        ranges: UnsafeCell<FreeRanges>,
    }

    // SAFETY: `ranges` is only reached through `Guard`, which holds `held`.
    unsafe impl Sync for Locked {}

    static FREE: Locked = Locked {
        held: AtomicBool::new(false),
        ranges: UnsafeCell::new(FreeRanges::new()),
    };
    static AT_FORK: Once = Once::new();

    struct Guard;

    impl std::ops::Deref for Guard {
        type Target = FreeRanges;
        fn deref(&self) -> &FreeRanges {
            // SAFETY: the guard holds the lock.
            unsafe { &*FREE.ranges.get() }
        }
    }

    impl std::ops::DerefMut for Guard {
        fn deref_mut(&mut self) -> &mut FreeRanges {
            // SAFETY: the guard holds the lock.
            unsafe { &mut *FREE.ranges.get() }
        }
    }

    impl Drop for Guard {
        fn drop(&mut self) {
            FREE.held.store(false, Ordering::Release);
        }
    }

    fn free_ranges() -> Guard {
        AT_FORK.call_once(|| {
            // SAFETY: registers a plain function; glibc's own allocator serves the call.
            unsafe { libc::pthread_atfork(None, None, Some(forget_in_child)) };
        });
        let mut spins = 0u32;
        while FREE
            .held
            .compare_exchange_weak(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            spins += 1;
            if spins < 64 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        Guard
    }

    /// Holds the lock, for a test of what a fork then does.
    #[cfg(test)]
    pub fn lock_for_test() -> impl Drop {
        free_ranges()
    }

    /// In a forked child only the forking thread exists: if another one held the lock,
    /// its update may be half done. The child forgets the kept ranges (they stay mapped,
    /// unused) and starts unlocked.
    extern "C" fn forget_in_child() {
        // SAFETY: single-threaded here; nothing else can hold a reference.
        unsafe {
            let ranges = &mut *FREE.ranges.get();
            ranges.len = 0;
            ranges.bytes = 0;
        }
        FREE.held.store(false, Ordering::Release);
    }

    /// A block of `len` bytes with its first `zero` bytes zeroed.
    pub unsafe fn alloc(len: usize, zero: usize) -> *mut u8 {
        let taken = free_ranges().take(len);
        let (block, dirty) = match taken {
            Taken::Fits(addr) => (addr as *mut u8, len),
            // The grown part is fresh, hence zero already.
            Taken::Grow(addr, have) => (grow(addr, have, len, false), have),
            Taken::Empty => (map(len), 0),
        };
        if !block.is_null() && zero > 0 {
            std::ptr::write_bytes(block, 0, zero.min(dirty));
        }
        block
    }

    /// Fresh memory (zero); large blocks aligned to a huge page so that whole huge pages
    /// can back them.
    unsafe fn map(len: usize) -> *mut u8 {
        let align = if len >= HUGE_FROM { HUGE_PAGE } else { 0 };
        let raw = libc::mmap(
            std::ptr::null_mut(),
            len + align,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
            -1,
            0,
        );
        if raw == libc::MAP_FAILED {
            return std::ptr::null_mut();
        }
        if align == 0 {
            return raw as *mut u8;
        }
        let raw = raw as usize;
        let start = raw.next_multiple_of(HUGE_PAGE);
        unmap(raw, start - raw);
        unmap(start + len, raw + align - start);
        // Advice only: where the kernel has no huge pages to give, pages stay small.
        libc::madvise(start as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        start as *mut u8
    }

    unsafe fn unmap(addr: usize, len: usize) {
        if len > 0 {
            libc::munmap(addr as *mut libc::c_void, len);
        }
    }

    pub unsafe fn free(addr: usize, len: usize) {
        let kept = free_ranges().keep(addr, len);
        if let Err((stretch, stretch_len)) = kept {
            unmap(stretch, stretch_len);
        }
    }

    /// Resizes a block, keeping its contents: shrinking frees the tail, growing takes the
    /// free range after the block if it is long enough, else moves the pages (the kernel
    /// moves page tables, not bytes) and maps only the difference.
    pub unsafe fn resize(addr: usize, len: usize, new_len: usize) -> *mut u8 {
        if new_len <= len {
            if new_len < len {
                free(addr + new_len, len - new_len);
            }
            return addr as *mut u8;
        }
        if free_ranges().take_at(addr + len, new_len - len) {
            return addr as *mut u8;
        }
        // A kept range that fits is worth a copy: its pages are (nearly always) faulted in
        // already, while growing maps the difference fresh, and the kernel's clearing of
        // a fresh page costs more than copying one (5-10 µs per 4 KiB on the development
        // VM). Repeated 1e6-point calls went from 600-1 700 page faults each to 0-40.
        let fitting = free_ranges().take_fitting(new_len);
        if let Some(moved) = fitting {
            std::ptr::copy_nonoverlapping(addr as *const u8, moved as *mut u8, len);
            free(addr, len);
            return moved as *mut u8;
        }
        grow(addr, len, new_len, true)
    }

    /// The block at `addr` grown to `new_len`, its first `len` bytes kept if `keep`.
    unsafe fn grow(addr: usize, len: usize, new_len: usize, keep: bool) -> *mut u8 {
        let moved = libc::mremap(
            addr as *mut libc::c_void,
            len,
            new_len,
            libc::MREMAP_MAYMOVE,
        );
        if moved != libc::MAP_FAILED {
            return moved as *mut u8;
        }
        // A range that the kernel keeps in more than one mapping (two free neighbours
        // merged here) cannot be moved whole: fresh memory then, and a copy if needed.
        let fresh = map(new_len);
        if !fresh.is_null() {
            if keep {
                std::ptr::copy_nonoverlapping(addr as *const u8, fresh, len);
            }
            free(addr, len);
        }
        fresh
    }

    pub fn release() -> usize {
        // Taken out under the lock, unmapped after it.
        let (ranges, n) = free_ranges().drain();
        let mut bytes = 0;
        for &(addr, len) in &ranges[..n] {
            // SAFETY: free ranges are mappings of this module that nothing else holds.
            unsafe { unmap(addr, len) };
            bytes += len;
        }
        bytes
    }
}

/// Elsewhere mapped blocks come from the system allocator and are returned at once.
#[cfg(not(target_os = "linux"))]
mod mapped {
    use std::alloc::{GlobalAlloc, Layout, System};

    fn layout(len: usize) -> Layout {
        Layout::from_size_align(len, 4096).expect("valid layout")
    }

    pub unsafe fn alloc(len: usize, zero: usize) -> *mut u8 {
        if zero > 0 {
            System.alloc_zeroed(layout(len))
        } else {
            System.alloc(layout(len))
        }
    }

    pub unsafe fn free(addr: usize, len: usize) {
        System.dealloc(addr as *mut u8, layout(len))
    }

    pub unsafe fn resize(addr: usize, len: usize, new_len: usize) -> *mut u8 {
        System.realloc(addr as *mut u8, layout(len), new_len)
    }

    pub fn release() -> usize {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MB: usize = 1 << 20;

    /// Tests that allocate mapped blocks, one at a time: they share the process's ranges.
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(|p| p.into_inner())
    }

    #[test]
    fn blocks_keep_their_contents_across_every_kind_of_resize() {
        let _serial = serial();
        let sizes = [
            64usize,
            MAPPED_FROM - 1,
            MAPPED_FROM,
            HUGE_FROM - 1,
            HUGE_FROM,
            3 * HUGE_FROM + 12_345,
        ];
        for &from in &sizes {
            for &to in &sizes {
                let layout = Layout::from_size_align(from, 8).unwrap();
                unsafe {
                    let block = LargeBlockAlloc.alloc_zeroed(layout);
                    assert!(!block.is_null());
                    assert!((0..from).step_by(4093).all(|i| *block.add(i) == 0));
                    block.write(3);
                    block.add(from.min(to) - 1).write(7);
                    let moved = LargeBlockAlloc.realloc(block, layout, to);
                    assert!(!moved.is_null());
                    assert_eq!((*moved, *moved.add(from.min(to) - 1)), (3, 7));
                    moved.add(to - 1).write(1);
                    LargeBlockAlloc.dealloc(moved, Layout::from_size_align(to, 8).unwrap());
                }
            }
        }
    }

    #[test]
    fn a_reused_dirty_block_is_zeroed_when_asked() {
        let _serial = serial();
        for size in [MAPPED_FROM + 5, HUGE_FROM + 5] {
            let layout = Layout::from_size_align(size, 8).unwrap();
            unsafe {
                for _ in 0..3 {
                    let block = LargeBlockAlloc.alloc(layout);
                    std::ptr::write_bytes(block, 0xAB, size);
                    LargeBlockAlloc.dealloc(block, layout);
                    let zeroed = LargeBlockAlloc.alloc_zeroed(layout);
                    assert!((0..size).step_by(997).all(|i| *zeroed.add(i) == 0));
                    assert_eq!(*zeroed.add(size - 1), 0);
                    LargeBlockAlloc.dealloc(zeroed, layout);
                }
            }
        }
    }

    #[test]
    fn a_freed_block_is_reused_and_release_hands_it_back() {
        let _serial = serial();
        release();
        let layout = Layout::from_size_align(3 * HUGE_FROM, 8).unwrap();
        unsafe {
            let block = LargeBlockAlloc.alloc(layout);
            block.write(9);
            LargeBlockAlloc.dealloc(block, layout);
            let again = LargeBlockAlloc.alloc(layout);
            if cfg!(target_os = "linux") {
                assert_eq!(again, block, "the kept block is handed out again");
            }
            LargeBlockAlloc.dealloc(again, layout);
        }
        if cfg!(target_os = "linux") {
            assert_eq!(release(), mapped_len(layout.size()));
        }
        assert_eq!(release(), 0);
    }

    #[test]
    fn a_block_that_cannot_grow_in_place_moves_into_a_kept_range_that_fits() {
        let _serial = serial();
        release();
        let small = Layout::from_size_align(2 * HUGE_FROM, 8).unwrap();
        let large = Layout::from_size_align(4 * HUGE_FROM, 8).unwrap();
        unsafe {
            let spare = LargeBlockAlloc.alloc(large);
            let block = LargeBlockAlloc.alloc(small);
            LargeBlockAlloc.dealloc(spare, large);
            std::ptr::write_bytes(block, 5, small.size());
            let grown = LargeBlockAlloc.realloc(block, small, large.size());
            assert!((0..small.size()).step_by(4091).all(|i| *grown.add(i) == 5));
            if cfg!(target_os = "linux") {
                // Moved into the kept range (the old block is kept now), or grown in place
                // into it where the kernel mapped it right after the block; either way
                // 8 MB stay kept. Growing by fresh pages would have left all 16 kept.
                assert!(grown == spare || grown == block);
                assert_eq!(release(), mapped_len(small.size()));
            }
            LargeBlockAlloc.dealloc(grown, large);
        }
        release();
    }

    /// A child forked while another thread holds the allocator's lock can still allocate.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_child_forked_while_the_lock_is_held_can_allocate() {
        let _serial = serial();
        let (held_tx, held_rx) = std::sync::mpsc::channel();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let holder = std::thread::spawn(move || {
            let _guard = mapped::lock_for_test();
            held_tx.send(()).unwrap();
            done_rx.recv().unwrap();
        });
        held_rx.recv().unwrap();
        // SAFETY: the child only allocates through this module and exits at once.
        let pid = unsafe { libc::fork() };
        if pid == 0 {
            let layout = Layout::from_size_align(3 * HUGE_FROM, 8).unwrap();
            let ok = unsafe {
                let block = LargeBlockAlloc.alloc(layout);
                let fine = !block.is_null();
                LargeBlockAlloc.dealloc(block, layout);
                fine
            };
            unsafe { libc::_exit(if ok { 0 } else { 1 }) };
        }
        assert!(pid > 0, "fork failed");
        let mut status = 0;
        let mut exited = false;
        for _ in 0..500 {
            if unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) } == pid {
                exited = true;
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        if !exited {
            unsafe { libc::kill(pid, libc::SIGKILL) };
            unsafe { libc::waitpid(pid, &mut status, 0) };
        }
        done_tx.send(()).unwrap();
        holder.join().unwrap();
        assert!(exited, "the child hung on the allocator's lock");
        assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0);
    }

    #[test]
    fn the_shortest_fitting_range_is_taken_and_its_tail_kept() {
        let mut free = FreeRanges::new();
        free.keep(100 * MB, 8 * MB).unwrap();
        free.keep(200 * MB, 20 * MB).unwrap();
        free.keep(300 * MB, 6 * MB).unwrap();
        assert_eq!(free.take(4 * MB), Taken::Fits(300 * MB));
        // The 2 MB tail of that range is kept and is now the best fit for 2 MB.
        assert_eq!(free.take(2 * MB), Taken::Fits(304 * MB));
        assert_eq!(free.take(10 * MB), Taken::Fits(200 * MB));
        assert_eq!(free.bytes, 8 * MB + 10 * MB);
        // Nothing holds 30 MB: the longest range is handed out to be grown.
        assert_eq!(free.take(30 * MB), Taken::Grow(210 * MB, 10 * MB));
        assert_eq!(free.take(30 * MB), Taken::Grow(100 * MB, 8 * MB));
        assert_eq!(free.take(2 * MB), Taken::Empty);
        assert_eq!(free.bytes, 0);
    }

    #[test]
    fn neighbours_merge_and_a_block_grows_into_its_free_neighbour() {
        let mut free = FreeRanges::new();
        free.keep(10 * MB, 2 * MB).unwrap();
        free.keep(14 * MB, 2 * MB).unwrap();
        free.keep(12 * MB, 2 * MB).unwrap();
        assert_eq!(free.kept(), &[(10 * MB, 6 * MB)]);
        assert!(free.take_at(10 * MB, 4 * MB));
        assert_eq!(free.kept(), &[(14 * MB, 2 * MB)]);
        assert!(!free.take_at(14 * MB, 4 * MB), "too short");
        assert!(!free.take_at(12 * MB, MB), "not a free range's start");
    }

    #[test]
    fn the_cache_is_bounded_and_what_it_cannot_keep_is_unmapped_whole() {
        let mut free = FreeRanges::new();
        assert_eq!(
            free.keep(0, CACHE_BYTES + HUGE_PAGE),
            Err((0, CACHE_BYTES + HUGE_PAGE))
        );
        for i in 0..CACHE_SLOTS {
            free.keep(i * 4 * MB, 2 * MB).unwrap();
        }
        // Every slot taken: a range with no free neighbour is refused ...
        assert_eq!(free.keep(1 << 40, 2 * MB), Err((1 << 40, 2 * MB)));
        // ... while one that merges with a neighbour needs no slot of its own.
        assert_eq!(free.keep(2 * MB, MB), Ok(()));
        assert_eq!(
            (free.len, free.kept()[..].contains(&(0, 3 * MB))),
            (CACHE_SLOTS, true)
        );
        let (_, n) = free.drain();
        assert_eq!((n, free.len, free.bytes), (CACHE_SLOTS, 0, 0));
    }

    proptest! {
        /// Any sequence of keeps and takes leaves disjoint, unmerged ranges whose bytes
        /// add up, and never hands out a byte twice.
        #[test]
        fn ranges_stay_disjoint_merged_and_counted(ops in proptest::collection::vec((0usize..3, 0usize..64, 1usize..8), 1..200)) {
            let mut free = FreeRanges::new();
            let mut live: Vec<(usize, usize)> = Vec::new();
            let mut next = 0usize;
            for (op, pick, units) in ops {
                let len = units * GRAIN;
                match op {
                    0 => {
                        // A fresh block far from everything else.
                        next += 1 << 30;
                        live.push((next, len));
                    }
                    1 if !live.is_empty() => {
                        let (addr, len) = live.swap_remove(pick % live.len());
                        if free.keep(addr, len).is_err() { /* unmapped: gone */ }
                    }
                    _ => match free.take(len) {
                        Taken::Fits(addr) => live.push((addr, len)),
                        Taken::Grow(addr, have) => {
                            prop_assert!(have < len);
                            next += 1 << 30;
                            let _ = addr;
                            live.push((next, len));
                        }
                        Taken::Empty => prop_assert_eq!(free.bytes, 0),
                    },
                }
                let mut all: Vec<(usize, usize)> = free.kept().to_vec();
                prop_assert_eq!(all.iter().map(|r| r.1).sum::<usize>(), free.bytes);
                all.sort();
                for w in all.windows(2) {
                    prop_assert!(w[0].0 + w[0].1 < w[1].0, "overlapping or unmerged: {:?}", w);
                }
                all.extend(live.iter().copied());
                all.sort();
                for w in all.windows(2) {
                    prop_assert!(w[0].0 + w[0].1 <= w[1].0, "a byte handed out twice: {:?}", w);
                }
            }
        }
    }
}

//! The module's allocator: the system one, with large blocks backed by transparent huge
//! pages where the kernel offers them on request (`madvise` mode, Debian's default).
//!
//! Why: at a million points the mesh arrays span about 100 MB. With 4 KiB pages that is
//! some 25 000 pages against a TLB of a few thousand entries, so the walks, flips and
//! rotations of triangulation and refinement missed the TLB on most steps, and each page
//! cost a fault on first touch. On 2 MiB pages the conforming triangulation of 1e6 points
//! ran about 10 % faster; at 1e5 points everything fits the TLB and nothing changes.
//! Small blocks are left alone: a huge page is only ever requested for whole 2 MiB
//! stretches inside one block, so no other allocation's memory is affected.

use std::alloc::{GlobalAlloc, Layout, System};

pub struct HugePageAlloc;

/// Blocks from this size on are advised; smaller ones rarely hold a whole aligned huge page.
const ADVISE_FROM: usize = 4 << 20;

unsafe impl GlobalAlloc for HugePageAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let block = System.alloc(layout);
        advise(block, layout.size());
        block
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // Fresh zeroed blocks of this size come straight from mmap and are not touched
        // yet, so the advice still decides how their pages are faulted in.
        let block = System.alloc_zeroed(layout);
        advise(block, layout.size());
        block
    }

    unsafe fn dealloc(&self, block: *mut u8, layout: Layout) {
        System.dealloc(block, layout)
    }

    unsafe fn realloc(&self, block: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let moved = System.realloc(block, layout, new_size);
        advise(moved, new_size);
        moved
    }
}

/// Asks for huge pages on every whole, aligned 2 MiB stretch of the block. Advice only:
/// where the kernel has none to give (THP off, memory fragmented) pages stay small.
#[cfg(target_os = "linux")]
fn advise(block: *mut u8, size: usize) {
    const HUGE_PAGE: usize = 2 << 20;
    if block.is_null() || size < ADVISE_FROM {
        return;
    }
    let start = (block as usize).next_multiple_of(HUGE_PAGE);
    let end = (block as usize + size) & !(HUGE_PAGE - 1);
    if end > start {
        // SAFETY: the range lies inside a block this process owns; MADV_HUGEPAGE changes
        // no contents, only how future faults in the range are served.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_block: *mut u8, _size: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_and_small_blocks_keep_their_contents() {
        for size in [
            64usize,
            ADVISE_FROM - 1,
            ADVISE_FROM,
            3 * ADVISE_FROM + 12_345,
        ] {
            let layout = Layout::from_size_align(size, 8).unwrap();
            unsafe {
                let block = HugePageAlloc.alloc_zeroed(layout);
                assert!(!block.is_null());
                assert!((0..size).step_by(4093).all(|i| *block.add(i) == 0));
                block.add(size - 1).write(7);
                let grown = HugePageAlloc.realloc(block, layout, 2 * size);
                assert_eq!(*grown.add(size - 1), 7);
                HugePageAlloc.dealloc(grown, Layout::from_size_align(2 * size, 8).unwrap());
            }
        }
    }
}

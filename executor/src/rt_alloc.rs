//! The executor process's global allocator: small blocks for the control-loop thread from a
//! fixed pool in static memory, everything else from the system allocator.
//!
//! Why: the executor's own cycle ([`crate::Executor::cycle`]) never allocates, but iceoryx2
//! (0.10) does inside its publish path: every loaned sample holds an `Rc` (48 bytes) to its
//! publisher's state, allocated at the loan and freed at the send, and a subscriber that meets
//! a new publisher allocates the connection's names once. In a cycle that publishes the joint
//! and gripper commands that is two heap allocations per millisecond. Rather than trust the
//! system allocator's fast path, the loop thread is marked ([`enter_loop_thread`]) and its
//! requests of up to [`BLOCK`] bytes are served in O(1), without a system call or a lock, from
//! [`BLOCKS`] blocks of static memory (locked with the rest of the process by `mlockall`),
//! kept on a lock-free free list (crossbeam `ArrayQueue`, filled by [`init`] at start-up).
//! A block freed on any thread goes back to the list. Requests the pool cannot take (larger,
//! over-aligned, or the pool exhausted) go to the system allocator and are counted
//! ([`pool_stats`]); while [`crate::alloc_count`] counting is on, they count as allocations,
//! which is how `executor/tests/node_alloc.rs` shows that a process cycle makes none.
//!
//! Install it in a binary with
//! `#[global_allocator] static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use crossbeam::queue::ArrayQueue;

/// Size of a pool block (bytes): the largest request the pool serves.
pub const BLOCK: usize = 256;
/// Number of pool blocks (the pool is `BLOCK * BLOCKS` bytes of static memory).
pub const BLOCKS: usize = 1024;
/// Largest alignment the pool serves.
const ALIGN: usize = 64;

#[repr(C, align(64))]
struct Block([u8; BLOCK]);

struct Pool(UnsafeCell<[Block; BLOCKS]>);

// SAFETY: a block is handed to one owner at a time (the free list holds each index once), and
// the pool's memory is only reached through the pointers handed out.
unsafe impl Sync for Pool {}

static POOL: Pool = Pool(UnsafeCell::new([const { Block([0; BLOCK]) }; BLOCKS]));
static FREE: OnceLock<ArrayQueue<u16>> = OnceLock::new();
static SERVED: AtomicU64 = AtomicU64::new(0);
static FALLBACKS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // const-initialised, no destructor: reading it never allocates
    static LOOP_THREAD: Cell<bool> = const { Cell::new(false) };
}

/// Fills the free list (allocates it, once). Call at start-up, before the loop; until then
/// every request goes to the system allocator.
pub fn init() {
    FREE.get_or_init(|| {
        let q = ArrayQueue::new(BLOCKS);
        for i in 0..BLOCKS {
            // the queue holds exactly BLOCKS entries
            let _ = q.push(i as u16);
        }
        q
    });
}

/// Marks the calling thread as the control loop: its small requests come from the pool.
pub fn enter_loop_thread() {
    LOOP_THREAD.with(|c| c.set(true));
}

/// Unmarks the calling thread (after the loop): its requests go to the system allocator again.
pub fn leave_loop_thread() {
    LOOP_THREAD.with(|c| c.set(false));
}

/// What the pool did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PoolStats {
    /// Requests of the loop thread served from the pool.
    pub served: u64,
    /// Requests of the loop thread the pool could not take (too large, over-aligned, or no
    /// free block) and the system allocator served.
    pub fallbacks: u64,
    /// Blocks free now.
    pub free: usize,
}

/// The pool's counters.
pub fn pool_stats() -> PoolStats {
    PoolStats {
        served: SERVED.load(Ordering::Relaxed),
        fallbacks: FALLBACKS.load(Ordering::Relaxed),
        free: FREE.get().map_or(0, ArrayQueue::len),
    }
}

fn base() -> usize {
    POOL.0.get() as usize
}

/// The block index of `ptr`, if it points into the pool.
fn block_of(ptr: *mut u8) -> Option<usize> {
    let p = ptr as usize;
    let b = base();
    (p >= b && p < b + BLOCK * BLOCKS).then(|| (p - b) / BLOCK)
}

fn on_loop_thread() -> bool {
    LOOP_THREAD.try_with(Cell::get).unwrap_or(false)
}

/// The system allocator with the loop thread's pool (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct RtPool;

impl RtPool {
    fn take(layout: Layout) -> Option<*mut u8> {
        if !on_loop_thread() {
            return None;
        }
        let free = FREE.get()?;
        if layout.size() <= BLOCK && layout.align() <= ALIGN {
            if let Some(i) = free.pop() {
                SERVED.fetch_add(1, Ordering::Relaxed);
                return Some((base() + usize::from(i) * BLOCK) as *mut u8);
            }
        }
        FALLBACKS.fetch_add(1, Ordering::Relaxed);
        None
    }

    fn give_back(block: usize) {
        if let Some(free) = FREE.get() {
            // each block is on the list at most once, so the queue has room
            let _ = free.push(block as u16);
        }
    }
}

// SAFETY: pool blocks are BLOCK bytes aligned to ALIGN, each handed out once until returned;
// every other call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for RtPool {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if let Some(p) = Self::take(layout) {
            return p;
        }
        crate::alloc_count::note();
        // SAFETY: forwarded to the system allocator with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match block_of(ptr) {
            Some(b) => Self::give_back(b),
            // SAFETY: not a pool block, so the system allocator handed it out with `layout`.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        match block_of(ptr) {
            Some(_) if new_size <= BLOCK => ptr,
            Some(b) => {
                // SAFETY: a valid layout (the caller's alignment, a size the caller asks for).
                let new = unsafe {
                    self.alloc(Layout::from_size_align_unchecked(new_size, layout.align()))
                };
                if !new.is_null() {
                    // SAFETY: both regions are valid for the old size, and distinct.
                    unsafe { std::ptr::copy_nonoverlapping(ptr, new, layout.size()) };
                    Self::give_back(b);
                }
                new
            }
            None => {
                crate::alloc_count::note();
                // SAFETY: not a pool block: the system allocator's, with `layout`.
                unsafe { System.realloc(ptr, layout, new_size) }
            }
        }
    }
}

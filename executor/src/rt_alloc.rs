//! The executor process's global allocator: blocks for the control-loop thread from fixed
//! pools in static memory, everything else from the system allocator.
//!
//! Why: the executor's own cycle ([`crate::Executor::cycle`]) never allocates, but iceoryx2
//! (0.10) does inside its publish path: every loaned sample holds an `Rc` (48 bytes) to its
//! publisher's state, allocated at the loan and freed at the send, and a subscriber that meets
//! a new publisher allocates the connection's state once (480 bytes, measured: a planner that
//! starts after the executor is met inside a cycle). In a cycle that publishes the joint and
//! gripper commands that is two heap allocations per millisecond. Rather than trust the system
//! allocator's fast path, the loop thread is marked ([`enter_loop_thread`]) and its requests
//! are served in O(1), without a system call or a lock, from two pools of static memory
//! (locked with the rest of the process by `mlockall`): [`BLOCKS`] blocks of [`BLOCK`] bytes
//! for the per-sample requests, [`LARGE_BLOCKS`] of [`LARGE_BLOCK`] bytes for the rare larger
//! ones (connections), each kept on a lock-free free list (crossbeam `ArrayQueue`, filled by
//! [`init`] at start-up). A block freed on any thread goes back to its list. Requests neither
//! pool can take (larger, over-aligned, or the pool exhausted) go to the system allocator and
//! are counted with their largest size ([`pool_stats`]); while [`crate::alloc_count`] counting
//! is on, they count as allocations, which is how `executor/tests/node_alloc.rs` shows that a
//! process cycle makes none.
//!
//! Install it in a binary with
//! `#[global_allocator] static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use crossbeam::queue::ArrayQueue;

/// Size of a small pool block (bytes): the per-sample requests.
pub const BLOCK: usize = 256;
/// Number of small pool blocks.
pub const BLOCKS: usize = 1024;
/// Size of a large pool block (bytes): the largest request the pools serve.
pub const LARGE_BLOCK: usize = 4096;
/// Number of large pool blocks.
pub const LARGE_BLOCKS: usize = 64;
/// Largest alignment the pools serve.
const ALIGN: usize = 64;

#[repr(C, align(64))]
struct Block<const N: usize>([u8; N]);

struct Pool<const N: usize, const M: usize>(UnsafeCell<[Block<N>; M]>);

// SAFETY: a block is handed to one owner at a time (the free list holds each index once), and
// the pool's memory is only reached through the pointers handed out.
unsafe impl<const N: usize, const M: usize> Sync for Pool<N, M> {}

static SMALL: Pool<BLOCK, BLOCKS> = Pool(UnsafeCell::new([const { Block([0; BLOCK]) }; BLOCKS]));
static LARGE: Pool<LARGE_BLOCK, LARGE_BLOCKS> = Pool(UnsafeCell::new(
    [const { Block([0; LARGE_BLOCK]) }; LARGE_BLOCKS],
));
static SMALL_FREE: OnceLock<ArrayQueue<u16>> = OnceLock::new();
static LARGE_FREE: OnceLock<ArrayQueue<u16>> = OnceLock::new();
static SERVED: AtomicU64 = AtomicU64::new(0);
static FALLBACKS: AtomicU64 = AtomicU64::new(0);
static LARGEST_FALLBACK: AtomicU64 = AtomicU64::new(0);

/// One pool: where its blocks are, their size and count, its free list.
struct Class {
    base: usize,
    size: usize,
    count: usize,
    free: &'static OnceLock<ArrayQueue<u16>>,
}

impl Class {
    fn small() -> Class {
        Class {
            base: SMALL.0.get() as usize,
            size: BLOCK,
            count: BLOCKS,
            free: &SMALL_FREE,
        }
    }

    fn large() -> Class {
        Class {
            base: LARGE.0.get() as usize,
            size: LARGE_BLOCK,
            count: LARGE_BLOCKS,
            free: &LARGE_FREE,
        }
    }

    /// The pool for a request of `layout` (the smallest whose blocks hold it).
    fn for_layout(layout: Layout) -> Option<Class> {
        if layout.align() > ALIGN {
            None
        } else if layout.size() <= BLOCK {
            Some(Class::small())
        } else if layout.size() <= LARGE_BLOCK {
            Some(Class::large())
        } else {
            None
        }
    }

    /// The pool `ptr` points into, and its block index there.
    fn of(ptr: *mut u8) -> Option<(Class, usize)> {
        let p = ptr as usize;
        [Class::small(), Class::large()].into_iter().find_map(|c| {
            (p >= c.base && p < c.base + c.size * c.count).then(|| {
                let i = (p - c.base) / c.size;
                (c, i)
            })
        })
    }

    fn init(&self) {
        self.free.get_or_init(|| {
            let q = ArrayQueue::new(self.count);
            for i in 0..self.count {
                // the queue holds exactly `count` entries
                let _ = q.push(i as u16);
            }
            q
        });
    }

    fn pop(&self) -> Option<*mut u8> {
        let i = self.free.get()?.pop()?;
        Some((self.base + usize::from(i) * self.size) as *mut u8)
    }

    fn give_back(&self, block: usize) {
        if let Some(free) = self.free.get() {
            // each block is on its list at most once, so the queue has room
            let _ = free.push(block as u16);
        }
    }
}

thread_local! {
    // const-initialised, no destructor: reading it never allocates
    static LOOP_THREAD: Cell<bool> = const { Cell::new(false) };
}

/// Fills the free lists (allocates them, once). Call at start-up, before the loop; until then
/// every request goes to the system allocator.
pub fn init() {
    Class::small().init();
    Class::large().init();
}

/// Marks the calling thread as the control loop: its requests come from the pools.
pub fn enter_loop_thread() {
    LOOP_THREAD.with(|c| c.set(true));
}

/// Unmarks the calling thread (after the loop): its requests go to the system allocator again.
pub fn leave_loop_thread() {
    LOOP_THREAD.with(|c| c.set(false));
}

/// What the pools did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PoolStats {
    /// Requests of the loop thread served from a pool.
    pub served: u64,
    /// Requests of the loop thread no pool could take (too large, over-aligned, or no free
    /// block) and the system allocator served.
    pub fallbacks: u64,
    /// The largest request (bytes) among the fallbacks: what a pool block would have to hold.
    pub largest_fallback: u64,
    /// Small blocks free now.
    pub free: usize,
    /// Large blocks free now.
    pub large_free: usize,
}

/// The pools' counters.
pub fn pool_stats() -> PoolStats {
    PoolStats {
        served: SERVED.load(Ordering::Relaxed),
        fallbacks: FALLBACKS.load(Ordering::Relaxed),
        largest_fallback: LARGEST_FALLBACK.load(Ordering::Relaxed),
        free: SMALL_FREE.get().map_or(0, ArrayQueue::len),
        large_free: LARGE_FREE.get().map_or(0, ArrayQueue::len),
    }
}

fn on_loop_thread() -> bool {
    LOOP_THREAD.try_with(Cell::get).unwrap_or(false)
}

/// The system allocator with the loop thread's pools (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct RtPool;

impl RtPool {
    fn take(layout: Layout) -> Option<*mut u8> {
        if !on_loop_thread() || SMALL_FREE.get().is_none() {
            return None;
        }
        if let Some(p) = Class::for_layout(layout).and_then(|c| c.pop()) {
            SERVED.fetch_add(1, Ordering::Relaxed);
            return Some(p);
        }
        FALLBACKS.fetch_add(1, Ordering::Relaxed);
        LARGEST_FALLBACK.fetch_max(layout.size() as u64, Ordering::Relaxed);
        None
    }
}

// SAFETY: pool blocks are their class's size, aligned to ALIGN, each handed out once until
// returned; every other call is forwarded unchanged to the system allocator.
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
        match Class::of(ptr) {
            Some((c, b)) => c.give_back(b),
            // SAFETY: not a pool block, so the system allocator handed it out with `layout`.
            None => unsafe { System.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        match Class::of(ptr) {
            Some((c, _)) if new_size <= c.size => ptr,
            Some((c, b)) => {
                // SAFETY: a valid layout (the caller's alignment, a size the caller asks for).
                let new = unsafe {
                    self.alloc(Layout::from_size_align_unchecked(new_size, layout.align()))
                };
                if !new.is_null() {
                    // SAFETY: both regions are valid for the old size, and distinct.
                    unsafe { std::ptr::copy_nonoverlapping(ptr, new, layout.size()) };
                    c.give_back(b);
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

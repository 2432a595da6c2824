// Transparent huge pages for the process's heap. keysmith's arrays are large
// (a full head's mixing matrix is 40 MB, each batch of results 10 MB) and
// mostly written once, so first-touch page faults are a real share of a job:
// on the 2-core VM of BENCHMARKS.md one 4 KiB fault costs about 10 us, and
// faults were a fifth of a full-head retarget's set-up. With 2 MiB pages they
// all but vanish. glibc (2.35 and later) backs malloc with huge pages only when
// the tunable glibc.malloc.hugetlb=1 is in the environment at start-up, so the
// command-line programs restart themselves once with it (tools/keysmith.cpp).
#pragma once

namespace keysmith {

// Whether large allocations of this process get transparent huge pages: the
// kernel gives them to every process ("always"), or it gives them on request
// ("madvise") and glibc.malloc.hugetlb=1 makes malloc ask.
bool transparent_huge_pages();

// Restarts the running program (/proc/self/exe, the same arguments) with
// glibc.malloc.hugetlb=1 added to $GLIBC_TUNABLES, when that would change
// anything: Linux with glibc 2.35 or later, the kernel's mode "madvise", the
// tunable not set yet, and $KEYSMITH_HUGE_PAGES not "0". Returns when it does
// not restart (or the restart fails): the program then runs as it is.
void restart_with_huge_pages(char** argv);

// Keeps freed memory in the process for reuse. By default glibc gives blocks
// above its mmap threshold (128 KiB, rising to 32 MiB) back to the kernel when
// they are freed, and trims the heap's free top, so each batch's fresh arrays
// fault their pages in again: on the VM of BENCHMARKS.md that was a third of a
// full-head retarget's system time and the slow outliers of its set-up.
// Allocations up to 32 MiB now come from the heap and freed ones stay there;
// peak memory is unchanged (the same blocks are reused batch after batch).
// A no-op outside glibc.
void keep_freed_memory();

}  // namespace keysmith

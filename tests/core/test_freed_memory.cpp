// keep_freed_memory (host/core/huge_pages.h): blocks up to 32 MiB come from
// the heap, not from mappings of their own, and a freed one stays in the
// process for the next batch instead of going back to the kernel.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>

#include "host/core/huge_pages.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace ks = keysmith;

// Under AddressSanitizer malloc is its own, and mallinfo2 says nothing of it.
#if defined(__SANITIZE_ADDRESS__)
#define KS_OTHER_ALLOCATOR 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define KS_OTHER_ALLOCATOR 1
#endif
#endif

TEST(FreedMemory, ABatchSizedBlockIsReusedNotReturnedToTheKernel) {
#if !defined(__GLIBC__) || defined(KS_OTHER_ALLOCATOR)
  GTEST_SKIP() << "glibc's own allocator only";
#else
  ks::keep_freed_memory();
  constexpr size_t bytes = size_t{24} << 20;  // above glibc's default 128 KiB threshold, below 32 MiB
  const size_t mapped_before = mallinfo2().hblkhd;
  char* block = static_cast<char*>(std::malloc(bytes));
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, bytes);
  EXPECT_EQ(mallinfo2().hblkhd, mapped_before) << "the block got a mapping of its own";
  std::free(block);
  // Freed, it stays with the allocator (in the main arena or this thread's)
  // as free space of at least its size, ready for the next allocation.
  EXPECT_GE(mallinfo2().fordblks, bytes);
#endif
}

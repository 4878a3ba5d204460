#pragma once
// Counts heap allocations made by the current thread, to prove that real-time paths allocate
// nothing. The replacement global operator new/delete must exist once per executable: exactly
// one test source of test_drivers defines TELEOP_DEFINE_ALLOC_COUNTER before including this
// header (test_memory_bus.cpp does); every other source just includes it.
//
//   teleop::test::AllocationCounter counter;   // starts counting
//   bus.send(frame);
//   EXPECT_EQ(counter.allocations(), 0U);
#include <cstddef>
#include <cstdint>

namespace teleop::test {

// Defined with the replacement operators below.
std::uint64_t thread_allocation_count() noexcept;

class AllocationCounter {
 public:
  AllocationCounter() noexcept : start_(thread_allocation_count()) {}
  [[nodiscard]] std::uint64_t allocations() const noexcept {
    return thread_allocation_count() - start_;
  }

 private:
  std::uint64_t start_;
};

}  // namespace teleop::test

#ifdef TELEOP_DEFINE_ALLOC_COUNTER
#include <cstdlib>
#include <new>

namespace teleop::test {
namespace {
thread_local std::uint64_t allocation_count = 0;

void* counted_allocate(std::size_t size) {
  ++allocation_count;
  if (void* memory = std::malloc(size == 0 ? 1 : size)) return memory;
  throw std::bad_alloc();
}

void* counted_allocate_aligned(std::size_t size, std::align_val_t alignment) {
  ++allocation_count;
  const auto align = static_cast<std::size_t>(alignment);
  // aligned_alloc wants a size that is a multiple of the alignment.
  const std::size_t rounded = (size + align - 1) / align * align;
  if (void* memory = std::aligned_alloc(align, rounded == 0 ? align : rounded)) return memory;
  throw std::bad_alloc();
}
}  // namespace

std::uint64_t thread_allocation_count() noexcept { return allocation_count; }
}  // namespace teleop::test

void* operator new(std::size_t size) { return teleop::test::counted_allocate(size); }
void* operator new[](std::size_t size) { return teleop::test::counted_allocate(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return teleop::test::counted_allocate(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return teleop::test::counted_allocate(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t size, std::align_val_t alignment) {
  return teleop::test::counted_allocate_aligned(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment) {
  return teleop::test::counted_allocate_aligned(size, alignment);
}
void operator delete(void* memory) noexcept { std::free(memory); }
void operator delete[](void* memory) noexcept { std::free(memory); }
void operator delete(void* memory, std::size_t) noexcept { std::free(memory); }
void operator delete[](void* memory, std::size_t) noexcept { std::free(memory); }
void operator delete(void* memory, std::align_val_t) noexcept { std::free(memory); }
void operator delete[](void* memory, std::align_val_t) noexcept { std::free(memory); }
void operator delete(void* memory, std::size_t, std::align_val_t) noexcept { std::free(memory); }
void operator delete[](void* memory, std::size_t, std::align_val_t) noexcept { std::free(memory); }
#endif  // TELEOP_DEFINE_ALLOC_COUNTER

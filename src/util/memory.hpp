#pragma once
// Transparent huge pages for the big arrays of composition and the solvers: they are gathered
// from at random, and with 4 KiB pages nearly every access also misses the TLB
// (bench/README.md).
#include <cstddef>
#include <vector>

namespace musel::detail {

/// The size of a huge page (2 MiB on x86-64 Linux).
inline constexpr std::size_t huge_page_bytes = std::size_t{2} << 20;

/// Asks the kernel to back the 2 MiB-aligned part of [data, data + bytes) with huge pages
/// (THP in "madvise" mode). Advice only: a refusal, or a system without it, keeps small pages.
/// Blocks under two huge pages are left alone.
void advise_huge_pages(void* data, std::size_t bytes) noexcept;

/// Room for n elements in `v`, advised for huge pages before anything touches it, so that
/// filling a large vector the first time faults 2 MiB at a time (a fresh 800 MB cost vector
/// took 3.9 s to fill in 4 KiB faults at 10^7 states). Call it on an empty vector, or one
/// whose capacity is already enough; the elements are not constructed.
template <class T>
void reserve_huge_pages(std::vector<T>& v, std::size_t n) {
  if (v.capacity() >= n) return;
  v.reserve(n);
  advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

}  // namespace musel::detail

#pragma once
// Transparent huge pages for the big arrays of composition and the solvers: they are gathered
// from at random, and with 4 KiB pages nearly every access also misses the TLB
// (bench/README.md).
#include <cstddef>

namespace musel::detail {

/// The size of a huge page (2 MiB on x86-64 Linux).
inline constexpr std::size_t huge_page_bytes = std::size_t{2} << 20;

/// Asks the kernel to back the 2 MiB-aligned part of [data, data + bytes) with huge pages
/// (THP in "madvise" mode). Advice only: a refusal, or a system without it, keeps small pages.
/// Blocks under two huge pages are left alone.
void advise_huge_pages(void* data, std::size_t bytes) noexcept;

}  // namespace musel::detail

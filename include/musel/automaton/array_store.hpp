#pragma once
/// An array an automaton either owns or borrows: a memory-mapped binary plant lends its
/// sections to the automaton instead of copying them (docs/model-format.md, "Binary plants").
#include <cstddef>
#include <memory>
#include <span>
#include <utility>
#include <vector>

namespace musel::detail {

/// Owned (a std::vector) or borrowed (read-only memory kept alive by `owner`). Reads never
/// copy; the first write to a borrowed array copies it into an owned one (copy on write), so
/// a mapped plant's pages are never written and a copy of an automaton shares them.
template <class T>
class array_store {
 public:
  array_store() = default;
  array_store(std::vector<T> v) : own_(std::move(v)) {}  // NOLINT: a vector is an owned store
  array_store(std::size_t n, const T& value) : own_(n, value) {}

  /// A view of `data`, valid as long as `owner` lives.
  static array_store borrow(std::span<const T> data, std::shared_ptr<const void> owner) {
    array_store a;
    a.borrowed_ = data;
    a.owner_ = std::move(owner);
    return a;
  }

  bool borrowed() const noexcept { return owner_ != nullptr; }
  const T* data() const noexcept { return owner_ ? borrowed_.data() : own_.data(); }
  std::size_t size() const noexcept { return owner_ ? borrowed_.size() : own_.size(); }
  bool empty() const noexcept { return size() == 0; }
  const T& operator[](std::size_t i) const noexcept { return data()[i]; }
  std::span<const T> view() const noexcept { return {data(), size()}; }
  operator std::span<const T>() const noexcept { return view(); }  // NOLINT: a read-only view
  const T* begin() const noexcept { return data(); }
  const T* end() const noexcept { return data() + size(); }

  /// The owned vector, for writing: a borrowed array is copied into it first.
  std::vector<T>& writable() {
    if (owner_) {
      own_.assign(borrowed_.begin(), borrowed_.end());
      borrowed_ = {};
      owner_.reset();
    }
    return own_;
  }

 private:
  std::vector<T> own_;
  std::span<const T> borrowed_;
  std::shared_ptr<const void> owner_;
};

}  // namespace musel::detail

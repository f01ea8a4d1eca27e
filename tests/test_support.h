// Helpers the test files share: thread-count scopes, point clouds, sorted rows.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "rivulet/core.h"
#include "rivulet/neighbors.h"

namespace rivulet::test {

/// Restores the thread count on scope exit; with threads > 0 sets it for the scope.
class ThreadScope {
 public:
  explicit ThreadScope(int threads = 0) : saved_(thread_count()) {
    if (threads > 0) set_thread_count(threads);
  }
  ~ThreadScope() { set_thread_count(saved_); }
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int saved_;
};

/// Points as three float arrays (m).
struct Cloud {
  std::vector<float> x, y, z;
  void add(double px, double py, double pz) {
    x.push_back(static_cast<float>(px));
    y.push_back(static_cast<float>(py));
    z.push_back(static_cast<float>(pz));
  }
  size_t size() const { return x.size(); }
  PointsView view() const { return {x.data(), y.data(), z.data(), x.size()}; }
};

/// The rows of a neighbour list, each sorted: the neighbour sets.
inline std::vector<std::vector<uint32_t>> sorted_rows(const NeighborList& l) {
  std::vector<std::vector<uint32_t>> rows(l.rows());
  for (size_t i = 0; i < l.rows(); ++i) {
    rows[i].assign(l.index.begin() + l.start[i], l.index.begin() + l.start[i + 1]);
    std::sort(rows[i].begin(), rows[i].end());
  }
  return rows;
}

}  // namespace rivulet::test

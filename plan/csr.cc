#include <vector>

#include "plan/plan.h"

namespace taxel::plan {

CsrMatrix Transposed(const CsrMatrix& m) {
  CsrMatrix t;
  t.rows = m.cols;
  t.cols = m.rows;
  t.row_begin.assign(size_t{t.rows} + 1, 0);
  for (uint32_t c : m.column) ++t.row_begin[c + 1];
  for (uint32_t r = 0; r < t.rows; ++r) t.row_begin[r + 1] += t.row_begin[r];
  t.column.resize(m.column.size());
  t.value.resize(m.value.size());
  std::vector<uint32_t> next(t.row_begin.begin(), t.row_begin.end() - 1);
  // Rows of m in order, so each row of the transpose lists its columns ascending.
  for (uint32_t r = 0; r < m.rows; ++r) {
    for (uint32_t e = m.row_begin[r]; e < m.row_begin[r + 1]; ++e) {
      const uint32_t slot = next[m.column[e]]++;
      t.column[slot] = r;
      t.value[slot] = m.value[e];
    }
  }
  return t;
}

}  // namespace taxel::plan

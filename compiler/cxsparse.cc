#include "compiler/cxsparse.h"

#include <algorithm>

namespace taxel::compiler {

Expected<ir::SparseMatrix> ToRows(const cs_di* columns) {
  CsMatrix by_rows(cs_di_transpose(columns, 1));  // the transpose's columns are the rows
  if (!by_rows) return Status::Error("out of memory transposing a sparse operator");
  ir::SparseMatrix m;
  m.rows = static_cast<uint32_t>(columns->m);
  m.cols = static_cast<uint32_t>(columns->n);
  m.row_begin.assign(by_rows->p, by_rows->p + m.rows + 1);
  m.column.assign(by_rows->i, by_rows->i + by_rows->p[m.rows]);
  m.value.assign(by_rows->x, by_rows->x + by_rows->p[m.rows]);
  return m;
}

CsMatrix ToColumns(const ir::SparseMatrix& m) {
  CsMatrix triplets(cs_di_spalloc(static_cast<int>(m.rows), static_cast<int>(m.cols),
                                  static_cast<int>(m.column.size()), 1, 1));
  if (!triplets) return nullptr;
  for (uint32_t i = 0; i < m.rows; ++i) {
    for (uint32_t e = m.row_begin[i]; e < m.row_begin[i + 1]; ++e) {
      if (!cs_di_entry(triplets.get(), static_cast<int>(i), static_cast<int>(m.column[e]), m.value[e])) return nullptr;
    }
  }
  return CsMatrix(cs_di_compress(triplets.get()));
}

Expected<CsMatrix> Compress(uint32_t rows, uint32_t cols,
                            const std::vector<std::tuple<uint32_t, uint32_t, double>>& entries) {
  CsMatrix triplets(cs_di_spalloc(static_cast<int>(rows), static_cast<int>(cols),
                                  static_cast<int>(std::max<size_t>(entries.size(), 1)), 1, 1));
  if (!triplets) return Status::Error("out of memory building a sparse operator");
  for (const auto& [r, c, v] : entries) {
    if (!cs_di_entry(triplets.get(), static_cast<int>(r), static_cast<int>(c), v)) {
      return Status::Error("out of memory building a sparse operator");
    }
  }
  CsMatrix m(cs_di_compress(triplets.get()));
  if (!m || !cs_di_dupl(m.get())) return Status::Error("out of memory compressing a sparse operator");
  return m;
}

}  // namespace taxel::compiler

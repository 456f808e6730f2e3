// CXSparse at the compiler's edge: its compressed-column matrices owned by a unique_ptr, and
// the conversions to and from the IR's compressed rows. Internal to the compiler (the library
// links CXSparse privately; no public header includes cs.h).
#pragma once

#include <cstdint>
#include <memory>
#include <tuple>
#include <vector>

#include "ir/model.h"
#include "support/status.h"

#include <cs.h>  // CXSparse; declares its own extern "C"

namespace taxel::compiler {

struct CsFree {
  void operator()(cs_di* m) const { cs_di_spfree(m); }
};
using CsMatrix = std::unique_ptr<cs_di, CsFree>;

// Compressed columns (CXSparse's form) to compressed rows, each row's columns ascending.
Expected<ir::SparseMatrix> ToRows(const cs_di* columns);
// Compressed rows back to compressed columns (CXSparse multiplies in that form); null when out
// of memory.
CsMatrix ToColumns(const ir::SparseMatrix& rows);
// Entries (row, col, value) into a compressed-column matrix, duplicates summed.
Expected<CsMatrix> Compress(uint32_t rows, uint32_t cols,
                            const std::vector<std::tuple<uint32_t, uint32_t, double>>& entries);

}  // namespace taxel::compiler

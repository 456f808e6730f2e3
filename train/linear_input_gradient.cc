#include "train/linear_input_gradient.h"

#include "train/vector_math.h"

namespace taxel::train {
namespace {

// The set bits of `needed`, lowest first; returns how many.
uint32_t ListBits(uint32_t needed, uint32_t listed[32]) {
  uint32_t count = 0;
  for (; needed != 0; needed &= needed - 1) listed[count++] = static_cast<uint32_t>(__builtin_ctz(needed));
  return count;
}

// Four dots at a time share the loads of g (Dot4 is bit-identical to Dot).
void BlockAnyWidth(const float* g, const float* first_row, uint32_t outputs, const uint32_t* listed, uint32_t count,
                   float* out) {
  uint32_t k = 0;
  for (; k + 4 <= count; k += 4) {
    const float* w[4] = {first_row + size_t{listed[k]} * outputs, first_row + size_t{listed[k + 1]} * outputs,
                         first_row + size_t{listed[k + 2]} * outputs, first_row + size_t{listed[k + 3]} * outputs};
    float dots[4];
    Dot4(g, w, outputs, dots);
    for (uint32_t j = 0; j < 4; ++j) out[listed[k + j]] = dots[j];
  }
  for (; k < count; ++k) out[listed[k]] = Dot(g, first_row + size_t{listed[k]} * outputs, outputs);
}

// The same for widths of kChunks whole chunks (and a tail): g's chunks are loaded once for the
// block and the chunk loop is unrolled, the same bits as BlockAnyWidth.
template <uint32_t kChunks>
void BlockInRegisters(const float* g, const float* first_row, uint32_t outputs, const uint32_t* listed,
                      uint32_t count, float* out) {
  Float16 g_chunks[kChunks];
  for (uint32_t c = 0; c < kChunks; ++c) g_chunks[c] = Load16(g + 16 * c);
  uint32_t k = 0;
  for (; k + 4 <= count; k += 4) {
    const float* w[4] = {first_row + size_t{listed[k]} * outputs, first_row + size_t{listed[k + 1]} * outputs,
                         first_row + size_t{listed[k + 2]} * outputs, first_row + size_t{listed[k + 3]} * outputs};
    float dots[4];
    Dot4Loaded(g_chunks, g, w, outputs, dots);
    for (uint32_t j = 0; j < 4; ++j) out[listed[k + j]] = dots[j];
  }
  for (; k < count; ++k) out[listed[k]] = DotLoaded(g_chunks, g, first_row + size_t{listed[k]} * outputs, outputs);
}

}  // namespace

void LinearInputGradient::Block(size_t row, uint32_t block, uint32_t needed, float* out) const {
  uint32_t listed[32];
  const uint32_t count = ListBits(needed, listed);
  if (count == 0) return;
  const float* g = grad_out + row * outputs;
  const float* first_row = weight_by_input + size_t{block} * 32 * outputs;
  // The widths of the shipped models' hidden layers (128, 256; 36 is two chunks and a tail).
  switch (outputs / 16) {
    case 2: return BlockInRegisters<2>(g, first_row, outputs, listed, count, out);
    case 8: return BlockInRegisters<8>(g, first_row, outputs, listed, count, out);
    case 16: return BlockInRegisters<16>(g, first_row, outputs, listed, count, out);
    default: return BlockAnyWidth(g, first_row, outputs, listed, count, out);
  }
}

}  // namespace taxel::train

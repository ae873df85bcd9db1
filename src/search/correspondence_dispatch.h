// Internal to search/correspondence (not a public API): which kernel family of
// search/correspondence_kernels.h runs, from the CPU (core/cpu_features.h) and the options' cap.
#pragma once

#include <cstdint>

#include "search/correspondence.h"
#include "search/correspondence_kernels.h"

namespace inspire::correspondence_internal {

// The kernels one index uses (fixed at its build).
struct KernelChoice {
  Isa isa = Isa::kScalar;  // float family: options.simd, capped by the CPU
  bool int8 = false;       // the 8-bit scan (AVX-512 VNNI; options.int8_scan)
  bool bf16 = false;       // the bfloat16 projection (AVX-512 BF16; options.bf16_projection)
};
KernelChoice choose_kernels(const CorrespondenceIndexOptions& options);

// Library row coordinates (correspondence_kernels.h) with the chosen family; the scalar form
// for dims above 63 or without AVX2.
void model_coords(const KernelChoice& kernels, const std::uint16_t* row, const PartSpace& ps, float* out);

// The float scan of a family and the library rows it blocks.
struct ScanKernel {
  int rows;  // R
  void (*fn)(const ScanArgs&);
};
ScanKernel scan_kernel(Isa isa);

}  // namespace inspire::correspondence_internal

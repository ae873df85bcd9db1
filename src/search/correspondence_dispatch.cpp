#include "search/correspondence_dispatch.h"

#include "core/cpu_features.h"

namespace inspire::correspondence_internal {

namespace {

// The best float family the CPU runs (every extension its kernels' target attributes name).
Isa cpu_isa() {
  const CpuFeatures& cpu = cpu_features();
  if (cpu.avx512f && cpu.avx512bw) return Isa::kAvx512;
  if (cpu.avx2 && cpu.fma && cpu.bmi) return Isa::kAvx2;
  return Isa::kScalar;
}

}  // namespace

KernelChoice choose_kernels(const CorrespondenceIndexOptions& options) {
  const CpuFeatures& cpu = cpu_features();
  KernelChoice c;
  c.isa = cpu_isa();
  if (options.simd == CorrespondenceSimd::kAvx2 && c.isa == Isa::kAvx512) c.isa = Isa::kAvx2;
  if (options.simd == CorrespondenceSimd::kScalar) c.isa = Isa::kScalar;
  const bool avx512 = c.isa == Isa::kAvx512;  // implies avx512f and avx512bw
  c.int8 = options.int8_scan && cpu.avx512vnni && avx512;
  c.bf16 = options.bf16_projection && cpu.avx512bf16 && avx512;
  return c;
}

void model_coords(const KernelChoice& kernels, const std::uint16_t* row, const PartSpace& ps, float* out) {
  bool done = false;
  if (kernels.isa == Isa::kAvx512) {
    done = (kernels.bf16 && model_coords_bf16(row, ps, out)) || model_coords_avx512(row, ps, out);
  } else if (kernels.isa == Isa::kAvx2) {
    done = model_coords_avx2(row, ps, out);
  }
  if (!done) model_coords_scalar(row, ps, out);
}

ScanKernel scan_kernel(Isa isa) {
  if (isa == Isa::kAvx512) return {kAvx512ScanRows, scan_avx512};
  if (isa == Isa::kAvx2) return {kAvx2ScanRows, scan_avx2};
  return {kScalarScanRows, scan_scalar};
}

}  // namespace inspire::correspondence_internal

// The instruction-set extensions of the CPU the process runs on, for kernels that pick a
// vectorized form at run time (functions compiled with __attribute__((target(...)))).
#pragma once

namespace inspire {

// What the CPU supports (all false off x86). Extensions only, each as the CPU reports it: a
// kernel checks every one its target attribute names.
struct CpuFeatures {
  bool sse41 = false;
  bool avx2 = false;
  bool fma = false;
  bool bmi = false;         // BMI1
  bool avx512f = false;
  bool avx512bw = false;
  bool avx512vnni = false;  // 8-bit dot products (vpdpbusd)
  bool avx512bf16 = false;  // bfloat16 dot products (vdpbf16ps)
};

// Detected once, on first use (safe during static initialization and from any thread).
const CpuFeatures& cpu_features();

}  // namespace inspire

// Which of LibTorch's CPU kernels (ATen's vectorised element-wise ops,
// reductions, softmax) a process runs. Debian's LibTorch 1.13 carries AVX-512
// builds of them but runs the AVX2 ones on this project's AMD cores unless
// ATEN_CPU_CAPABILITY=avx512 is set; with them Stereo Anywhere bf16 took 3%
// less and Depth Anything v2 vits 6% (fp32) to 10% (bf16) less here, its
// parity with the reference unchanged.
#ifndef DEPTH_MODEL_CPU_KERNELS_H_
#define DEPTH_MODEL_CPU_KERNELS_H_

namespace depth::model {

// Whether this CPU has AVX-512 F, BW, DQ and VL (false off x86-64): what
// ATen's AVX-512 kernels and this project's own need.
bool CpuHasAvx512();

// Sets ATEN_CPU_CAPABILITY=avx512 when the CPU has AVX-512 (F, BW, DQ, VL)
// and the variable is unset (a value given by the user is kept). ATen reads
// it once, at its first operation: call before any tensor is made. Returns
// the value in force afterwards ("" when none).
const char* PreferAvx512Kernels();

}  // namespace depth::model

#endif  // DEPTH_MODEL_CPU_KERNELS_H_

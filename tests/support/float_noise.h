// What "equal" means between two runs of the same float computation. BLAS and
// oneDNN kernels may round differently with buffer alignment, batch size and
// blocking, so two runs can differ in their last bits: these tests allow a few
// float ulps of the larger magnitude, far below any real change (each test
// also shows that a real change exceeds it).
#ifndef DEPTH_TESTS_SUPPORT_FLOAT_NOISE_H_
#define DEPTH_TESTS_SUPPORT_FLOAT_NOISE_H_

#include <algorithm>

namespace depth::testing {

// The largest difference allowed between values of magnitude up to `magnitude`.
inline double FloatNoise(double magnitude) { return 4e-6 * std::max(1.0, magnitude); }

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_FLOAT_NOISE_H_

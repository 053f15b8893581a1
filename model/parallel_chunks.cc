#include "model/parallel_chunks.h"

#include <ATen/Parallel.h>
#include <ATen/ThreadLocalState.h>

namespace depth::model {

void ParallelChunks(int64_t count, const std::function<void(int64_t, int64_t)>& body) {
  const at::ThreadLocalState caller_state;
  at::parallel_for(0, count, /*grain_size=*/1, [&](int64_t begin, int64_t end) {
    const at::ThreadLocalStateGuard state_guard(caller_state);
    body(begin, end);
  });
}

}  // namespace depth::model

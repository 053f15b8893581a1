#include "model/host_memory.h"

#include <malloc.h>

#include <climits>

namespace depth::model {

bool KeepFreedTensorMemory() {
  // No mmap for large blocks (so no unmapping on free), and no trimming of
  // the heap's free top.
  return mallopt(M_MMAP_MAX, 0) == 1 && mallopt(M_TRIM_THRESHOLD, INT_MAX) == 1;
}

bool ReturnFreedMemory() { return malloc_trim(0) == 1; }

}  // namespace depth::model

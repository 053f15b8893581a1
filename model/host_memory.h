// Process-wide setting of the C allocator for large CPU tensors.
#ifndef DEPTH_MODEL_HOST_MEMORY_H_
#define DEPTH_MODEL_HOST_MEMORY_H_

namespace depth::model {

// glibc serves blocks over 32 MiB with mmap and unmaps them when freed, so each
// large tensor (a 64-channel 256 x 512 feature map of two views is 64 MiB) is
// page-faulted and zero-filled by the kernel again on every use: measured here,
// that doubled the Stereo Anywhere encoders' time. After this call freed blocks
// stay in the heap for reuse; the process keeps its peak heap until
// ReturnFreedMemory (the server calls it once idle). Call once at start-up,
// before other threads run.
// Returns false when the allocator refused the settings.
bool KeepFreedTensorMemory();

// Gives the heap's free pages back to the system (malloc_trim: the free top
// and whole free pages inside, in every arena), whatever the setting above.
// For an idle server: the next large allocations page-fault again. Returns
// true when some memory was returned.
bool ReturnFreedMemory();

}  // namespace depth::model

#endif  // DEPTH_MODEL_HOST_MEMORY_H_

// Work split over LibTorch's intra-op threads, from this project's code.
//
// at::parallel_for is inline: its OpenMP pragma is compiled in the caller's
// translation unit and was ignored in ours (built without -fopenmp), so a loop
// handed to it ran every chunk on the calling thread. This one unit is built
// with OpenMP, against the same libgomp as LibTorch, so its region is
// LibTorch's: ATen ops called inside run on their chunk's thread, and
// at::set_num_threads bounds it.
#ifndef DEPTH_MODEL_PARALLEL_CHUNKS_H_
#define DEPTH_MODEL_PARALLEL_CHUNKS_H_

#include <cstdint>
#include <functional>

namespace depth::model {

// Calls body(begin, end) on disjoint chunks covering [0, count), one chunk per
// intra-op thread (at most count), each with the caller's thread-local state
// (inference mode, autocast, grad mode). Runs inline, as one chunk, inside a
// parallel region or with one thread. Blocks until every chunk is done; the
// first exception a chunk throws is rethrown here.
void ParallelChunks(int64_t count, const std::function<void(int64_t, int64_t)>& body);

}  // namespace depth::model

#endif  // DEPTH_MODEL_PARALLEL_CHUNKS_H_

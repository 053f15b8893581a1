#include "model/parallel_chunks.h"

#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

namespace depth::model {
namespace {

struct Chunk {
  int64_t begin, end;
  std::thread::id thread;
  bool inference_mode;
};

std::vector<Chunk> RunChunks(int64_t count) {
  std::mutex mutex;
  std::vector<Chunk> chunks;
  ParallelChunks(count, [&](int64_t begin, int64_t end) {
    const Chunk chunk{begin, end, std::this_thread::get_id(), c10::InferenceMode::is_enabled()};
    const std::lock_guard<std::mutex> lock(mutex);
    chunks.push_back(chunk);
  });
  return chunks;
}

// Fails where the loop's chunks all ran on the calling thread (at::parallel_for
// compiled without OpenMP).
TEST(ParallelChunksTest, SpreadsOverLibTorchThreadsCoveringEveryIndexOnce) {
  at::set_num_threads(2);
  const std::vector<Chunk> chunks = RunChunks(32);
  std::set<std::thread::id> threads;
  std::vector<int> covered(32, 0);
  for (const Chunk& chunk : chunks) {
    threads.insert(chunk.thread);
    for (int64_t i = chunk.begin; i < chunk.end; ++i) ++covered[i];
  }
  EXPECT_EQ(threads.size(), 2u);
  EXPECT_EQ(chunks.size(), 2u);
  for (int i = 0; i < 32; ++i) EXPECT_EQ(covered[i], 1) << i;
}

TEST(ParallelChunksTest, ChunksRunWithTheCallersThreadLocalState) {
  at::set_num_threads(2);
  const c10::InferenceMode inference;
  const std::vector<Chunk> chunks = RunChunks(4);
  ASSERT_EQ(chunks.size(), 2u);
  for (const Chunk& chunk : chunks) EXPECT_TRUE(chunk.inference_mode);
}

TEST(ParallelChunksTest, OneThreadOrANestedCallRunsInline) {
  at::set_num_threads(1);
  const std::vector<Chunk> alone = RunChunks(8);
  ASSERT_EQ(alone.size(), 1u);
  EXPECT_EQ(alone[0].thread, std::this_thread::get_id());
  EXPECT_EQ(alone[0].end - alone[0].begin, 8);

  at::set_num_threads(2);
  std::mutex mutex;
  std::vector<std::pair<int64_t, size_t>> inner_chunks;  // outer chunk's begin, inner chunks
  ParallelChunks(2, [&](int64_t begin, int64_t) {
    const std::vector<Chunk> inner = RunChunks(6);
    const std::lock_guard<std::mutex> lock(mutex);
    inner_chunks.emplace_back(begin, inner.size());
  });
  ASSERT_EQ(inner_chunks.size(), 2u);
  for (const auto& [begin, count] : inner_chunks) EXPECT_EQ(count, 1u) << begin;
}

TEST(ParallelChunksTest, AChunksExceptionReachesTheCaller) {
  at::set_num_threads(2);
  EXPECT_THROW(ParallelChunks(4,
                              [](int64_t begin, int64_t) {
                                if (begin > 0) throw std::runtime_error("chunk failed");
                              }),
               std::runtime_error);
}

}  // namespace
}  // namespace depth::model

// Randomly corrupted and truncated inputs: every reader must either succeed
// or throw CheckpointError, never crash or leak another exception type. The
// same inputs are meant to seed a fuzzing corpus.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>
#include <string>

#include "model/checkpoint/byte_writer.h"
#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/pickle_writer.h"
#include "model/checkpoint/zip_writer.h"

namespace depth::model {
namespace {

// A small archive exercising dicts, a wrapper, shared storage and views.
std::string SampleArchive() {
  pickle::TensorSpec view;
  view.storage_numel = 6;
  view.offset = 1;
  view.size = {2, 2};
  view.stride = {3, 1};
  pickle::TensorSpec whole = view;
  whole.offset = 0;
  whole.size = {6};
  whole.stride = {1};
  const std::string body = pickle::Dict(
      {{"state_dict", pickle::Dict({{"a", pickle::Tensor(view)},
                                    {"b", pickle::Dict({{"c", pickle::Tensor(whole)}})}})}});
  return WriteZip({{"ckpt/data.pkl", pickle::Program(body)},
                   {"ckpt/byteorder", "little"},
                   {"ckpt/data/0", std::string(24, '\x3f')},
                   {"ckpt/version", "3\n"}});
}

std::string SampleSafetensors() {
  const std::string header = R"({"a":{"dtype":"F32","shape":[2,2],"data_offsets":[0,16]},)"
                             R"("b":{"dtype":"I64","shape":[1],"data_offsets":[16,24]},)"
                             R"("__metadata__":{"k":"v\u00e9"}})";
  return LittleEndianBytes(header.size(), 8) + header + std::string(24, '\x01');
}

template <typename Read>
void ExpectOnlyCheckpointErrors(const std::string& original, Read read) {
  ASSERT_NO_THROW(read(original));
  for (std::size_t size = 0; size < original.size(); ++size) {
    try {
      read(original.substr(0, size));
    } catch (const CheckpointError&) {
    }
  }
  std::mt19937 random(1234);
  std::uniform_int_distribution<std::size_t> position(0, original.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int trial = 0; trial < 3000; ++trial) {
    std::string mutated = original;
    for (int flips = 1 + trial % 3; flips > 0; --flips) {
      mutated[position(random)] = static_cast<char>(byte(random));
    }
    try {
      read(mutated);
    } catch (const CheckpointError&) {
    }
  }
}

TEST(CorruptionTest, TorchArchiveReaderThrowsOnlyCheckpointErrors) {
  ExpectOnlyCheckpointErrors(SampleArchive(), [](const std::string& bytes) {
    return ReadTorchCheckpointFromBuffer(bytes);
  });
}

TEST(CorruptionTest, SafetensorsReaderThrowsOnlyCheckpointErrors) {
  ExpectOnlyCheckpointErrors(SampleSafetensors(), [](const std::string& bytes) {
    return ReadSafetensorsFromBuffer(bytes);
  });
}

}  // namespace
}  // namespace depth::model

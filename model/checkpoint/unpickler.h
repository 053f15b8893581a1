// A restricted unpickler for the data.pkl of torch.save archives. It builds
// plain data (dicts, lists, tuples, strings, numbers) and tensors, and never
// executes anything: the only globals it knows are collections.OrderedDict,
// torch._utils._rebuild_tensor_v2 / _rebuild_parameter and the torch.*Storage
// types; any other global raises CheckpointError naming it.
#ifndef DEPTH_MODEL_CHECKPOINT_UNPICKLER_H_
#define DEPTH_MODEL_CHECKPOINT_UNPICKLER_H_

#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace depth::model {

// Index of an object in Unpickled::objects.
using PickleId = std::uint32_t;

struct PickleObject {
  enum class Kind {
    kNone,
    kBool,
    kInt,
    kFloat,
    kString,
    kTuple,
    kList,
    kDict,
    kGlobal,
    kStorage,
    kTensor
  };

  Kind kind = Kind::kNone;
  std::int64_t integer = 0;     // kBool (0 or 1), kInt
  double real = 0.0;            // kFloat
  std::string text;             // kString; kGlobal as "module.name"
  std::vector<PickleId> items;  // kTuple, kList; kDict as key, value, key, ...
  torch::Tensor tensor;         // kStorage (1-d, the whole storage), kTensor
};

// The objects of one pickle. They refer to each other by index, so this owns
// them all and shared or cyclic references cannot dangle or leak.
struct Unpickled {
  std::vector<PickleObject> objects;
  PickleId root = 0;

  const PickleObject& operator[](PickleId id) const { return objects.at(id); }
};

// Loads the storage that a persistent id names: record `key` holding `numel`
// elements of `dtype`, returned as a 1-d CPU tensor.
using StorageLoader = std::function<torch::Tensor(const std::string& key, torch::ScalarType dtype,
                                                  std::int64_t numel)>;

// Runs the pickle (the opcodes torch.save emits, protocols 2 to 5). Tensor
// views are checked against their storage. Throws CheckpointError naming the
// byte offset of the offending opcode.
Unpickled Unpickle(std::string_view bytes, const StorageLoader& load_storage);

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_UNPICKLER_H_

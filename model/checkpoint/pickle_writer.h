// Pickle programs (protocol 2) with the opcodes torch.save emits for a state
// dict, the counterpart of unpickler.h: strings, ints, int tuples, globals,
// tensors rebuilt from persistent storages, dicts. Each function returns the
// opcodes of one value; Program() makes a complete data.pkl of one. For
// benchmarks and tests that write checkpoints without Python; the service
// never writes one. Pure functions, no errors (values are not validated).
#ifndef DEPTH_MODEL_CHECKPOINT_PICKLE_WRITER_H_
#define DEPTH_MODEL_CHECKPOINT_PICKLE_WRITER_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace depth::model::pickle {

std::string Str(const std::string& text);
std::string Int(std::int32_t value);
std::string IntTuple(const std::vector<std::int64_t>& values);
// The global `module`.`name` (a class or function).
std::string Global(const std::string& module, const std::string& name);

// One tensor: a view of the storage record `storage_key` (data/<key> in the
// archive) holding `storage_numel` elements of `storage_type`.
struct TensorSpec {
  std::string storage_key = "0";
  std::string storage_type = "FloatStorage";
  std::int64_t storage_numel = 4;
  std::int64_t offset = 0;  // in elements
  std::vector<std::int64_t> size = {4};
  std::vector<std::int64_t> stride = {1};
};

// _rebuild_tensor_v2(<persistent storage>, offset, size, stride, False,
// OrderedDict()), as torch.save writes a tensor.
std::string Tensor(const TensorSpec& spec);

// A dict of (key, value opcodes) pairs, in order.
std::string Dict(const std::vector<std::pair<std::string, std::string>>& items);

// A complete pickle of the value `body`: protocol header, body, STOP.
std::string Program(const std::string& body);

}  // namespace depth::model::pickle

#endif  // DEPTH_MODEL_CHECKPOINT_PICKLE_WRITER_H_

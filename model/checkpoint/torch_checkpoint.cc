// ReadTorchCheckpoint: the zip archive of torch.save (PyTorch >= 1.6), i.e.
// <folder>/data.pkl with tensors' storages in <folder>/data/<key>, read with
// the restricted unpickler.
#include <map>
#include <optional>
#include <string>
#include <utility>

#include "model/checkpoint/checkpoint.h"
#include "model/checkpoint/read_file.h"
#include "model/checkpoint/tensor_bytes.h"
#include "model/checkpoint/unpickler.h"
#include "model/checkpoint/zip_archive.h"

namespace depth::model {
namespace {

using Kind = PickleObject::Kind;

// Deeper nesting than any state dict; it also stops cyclic dicts.
constexpr int kMaxDictDepth = 32;

// torch.save names the archive's single top-level folder after the file.
std::string RecordFolder(const ZipArchive& archive) {
  std::optional<std::string> folder;
  for (const auto& [name, data] : archive.entries()) {
    const std::size_t slash = name.find('/');
    if (slash == std::string::npos || name.substr(slash) != "/data.pkl") continue;
    if (folder) throw CheckpointError("archive holds more than one data.pkl");
    folder = name.substr(0, slash);
  }
  if (!folder) {
    throw CheckpointError("zip archive without <folder>/data.pkl: not written by torch.save");
  }
  return *folder;
}

bool IsBigEndian(const ZipArchive& archive, const std::string& folder) {
  // Archives from before the record existed are little-endian.
  const std::optional<std::string_view> order = archive.Find(folder + "/byteorder");
  if (!order || *order == "little") return false;
  if (*order == "big") return true;
  throw CheckpointError("unknown byteorder record \"" + std::string(*order) + "\"");
}

// Storages by key; tensors sharing a storage share the loaded tensor.
class StorageCache {
 public:
  StorageCache(const ZipArchive& archive, std::string folder)
      : archive_(archive), folder_(std::move(folder)), big_endian_(IsBigEndian(archive, folder_)) {}

  torch::Tensor Load(const std::string& key, torch::ScalarType dtype, std::int64_t numel) {
    const auto cached = storages_.find(key);
    if (cached != storages_.end()) {
      const torch::Tensor& storage = cached->second;
      if (storage.scalar_type() != dtype || storage.numel() != numel) {
        throw CheckpointError("storage " + key + " is referenced with different types or sizes");
      }
      return storage;
    }
    const std::string record = folder_ + "/data/" + key;
    const std::optional<std::string_view> bytes = archive_.Find(record);
    if (!bytes) throw CheckpointError("storage record " + record + " is missing");
    if (static_cast<std::uint64_t>(ByteSize({numel}, dtype)) != bytes->size()) {
      throw CheckpointError("storage record " + record + " has " + std::to_string(bytes->size()) +
                            " bytes, not " + std::to_string(numel) + " " +
                            c10::toString(dtype) + " elements");
    }
    torch::Tensor storage = TensorFromBytes(*bytes, dtype, {numel}, big_endian_);
    storages_.emplace(key, storage);
    return storage;
  }

 private:
  const ZipArchive& archive_;
  const std::string folder_;
  const bool big_endian_;
  std::map<std::string, torch::Tensor> storages_;
};

// The value stored under string `key` in a dict, or nullptr.
const PickleObject* Lookup(const Unpickled& pickle, const PickleObject& dict,
                           const std::string& key) {
  for (std::size_t i = 0; i + 1 < dict.items.size(); i += 2) {
    const PickleObject& name = pickle[dict.items[i]];
    if (name.kind == Kind::kString && name.text == key) return &pickle[dict.items[i + 1]];
  }
  return nullptr;
}

// Tensors of a dict by key, nested dicts' keys joined with '.'; other values
// (and entries with non-string keys) are not weights and are skipped.
void CollectTensors(const Unpickled& pickle, const PickleObject& dict,
                    const std::string& prefix, int depth, NamedTensors& tensors) {
  if (depth > kMaxDictDepth) {
    throw CheckpointError("dicts nested deeper than " + std::to_string(kMaxDictDepth));
  }
  for (std::size_t i = 0; i + 1 < dict.items.size(); i += 2) {
    const PickleObject& key = pickle[dict.items[i]];
    const PickleObject& value = pickle[dict.items[i + 1]];
    if (key.kind != Kind::kString) continue;
    const std::string name = prefix + key.text;
    if (value.kind == Kind::kDict) {
      CollectTensors(pickle, value, name + ".", depth + 1, tensors);
    } else if (value.kind == Kind::kTensor &&
               !tensors.emplace(name, value.tensor).second) {
      throw CheckpointError("tensor \"" + name + "\" appears twice");
    }
  }
}

NamedTensors StateDictOf(const Unpickled& pickle) {
  const PickleObject& root = pickle[pickle.root];
  if (root.kind != Kind::kDict) {
    throw CheckpointError("the pickled object is not a dict of tensors");
  }
  const PickleObject* state_dict = &root;
  for (const char* wrapper : {"state_dict", "model"}) {
    const PickleObject* inner = Lookup(pickle, root, wrapper);
    if (inner != nullptr && inner->kind == Kind::kDict) {
      state_dict = inner;
      break;
    }
  }
  NamedTensors tensors;
  CollectTensors(pickle, *state_dict, "", 0, tensors);
  return tensors;
}

NamedTensors ParseTorchCheckpoint(std::string_view bytes) {
  const ZipArchive archive(bytes);
  const std::string folder = RecordFolder(archive);
  StorageCache storages(archive, folder);
  const Unpickled pickle = Unpickle(
      *archive.Find(folder + "/data.pkl"),
      [&](const std::string& key, torch::ScalarType dtype, std::int64_t numel) {
        return storages.Load(key, dtype, numel);
      });
  return StateDictOf(pickle);
}

}  // namespace

NamedTensors ReadTorchCheckpointFromBuffer(std::string_view bytes, const std::string& name) {
  return WithInputName(name, [&] { return ParseTorchCheckpoint(bytes); });
}

NamedTensors ReadTorchCheckpoint(const std::string& path) {
  return ReadTorchCheckpointFromBuffer(ReadFileBytes(path), path);
}

}  // namespace depth::model

// ReadTorchCheckpoint: the zip archive of torch.save (PyTorch >= 1.6), i.e.
// <folder>/data.pkl with tensors' storages in <folder>/data/<key>, read with
// the restricted unpickler.
#include <map>
#include <optional>
#include <set>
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

// Deeper nesting than any state dict; bounds the recursion.
constexpr int kMaxDictDepth = 32;

// torch.save names the archive's single top-level folder after the file.
std::string RecordFolder(const ZipArchive& archive) {
  std::optional<std::string> folder;
  for (const std::string& name : archive.Names()) {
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
                            " bytes, not " + std::to_string(numel) + " " + c10::toString(dtype) +
                            " elements");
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

// The value stored under string `key` in a dict.
std::optional<PickleId> Lookup(const Unpickled& pickle, const PickleObject& dict,
                               const std::string& key) {
  for (std::size_t i = 0; i + 1 < dict.items.size(); i += 2) {
    const PickleObject& name = pickle[dict.items[i]];
    if (name.kind == Kind::kString && name.text == key) return dict.items[i + 1];
  }
  return std::nullopt;
}

// Collects the tensors of nested dicts, keys joined with '.'; other values
// (and entries with non-string keys) are not weights and are skipped.
class TensorCollector {
 public:
  explicit TensorCollector(const Unpickled& pickle) : pickle_(pickle) {}

  NamedTensors Collect(PickleId dict) {
    Visit(dict, "", 0);
    return std::move(tensors_);
  }

 private:
  void Visit(PickleId id, const std::string& prefix, int depth) {
    // A dict reached twice (shared or cyclic) is never written by torch.save;
    // following it again could take exponential time.
    if (!visited_.insert(id).second) {
      throw CheckpointError("dict under \"" + prefix + "\" is referenced twice");
    }
    if (depth > kMaxDictDepth) {
      throw CheckpointError("dicts nested deeper than " + std::to_string(kMaxDictDepth));
    }
    const PickleObject& dict = pickle_[id];
    for (std::size_t i = 0; i + 1 < dict.items.size(); i += 2) {
      const PickleObject& key = pickle_[dict.items[i]];
      const PickleId value = dict.items[i + 1];
      if (key.kind != Kind::kString) continue;
      const std::string name = prefix + key.text;
      if (pickle_[value].kind == Kind::kDict) {
        Visit(value, name + ".", depth + 1);
      } else if (pickle_[value].kind == Kind::kTensor &&
                 !tensors_.emplace(name, pickle_[value].tensor).second) {
        throw CheckpointError("tensor \"" + name + "\" appears twice");
      }
    }
  }

  const Unpickled& pickle_;
  std::set<PickleId> visited_;
  NamedTensors tensors_;
};

// The state dict: the root dict, or what its 'state_dict' / 'model' key holds.
NamedTensors StateDictOf(const Unpickled& pickle) {
  const PickleObject& root = pickle[pickle.root];
  if (root.kind != Kind::kDict) {
    throw CheckpointError("the pickled object is not a dict of tensors");
  }
  PickleId state_dict = pickle.root;
  for (const char* wrapper : {"state_dict", "model"}) {
    const std::optional<PickleId> inner = Lookup(pickle, root, wrapper);
    if (inner && pickle[*inner].kind == Kind::kDict) {
      state_dict = *inner;
      break;
    }
  }
  return TensorCollector(pickle).Collect(state_dict);
}

NamedTensors ParseTorchCheckpoint(std::string_view bytes) {
  const ZipArchive archive(bytes);
  const std::string folder = RecordFolder(archive);
  if (archive.Contains(folder + "/constants.pkl")) {
    throw CheckpointError(
        "a TorchScript module, not a torch.save state dict: "
        "load it with torch::jit::load");
  }
  StorageCache storages(archive, folder);
  const Unpickled pickle =
      Unpickle(*archive.Find(folder + "/data.pkl"),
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

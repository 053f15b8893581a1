// Reading model weights without Python: PyTorch's torch.save zip archives (a
// restricted pickle subset, never executing anything) and .safetensors files.
//
// Every function throws CheckpointError with a message naming the file and the
// problem; none of them crash on malformed input.
#ifndef DEPTH_MODEL_CHECKPOINT_CHECKPOINT_H_
#define DEPTH_MODEL_CHECKPOINT_CHECKPOINT_H_

#include <torch/types.h>

#include <map>
#include <string>
#include <string_view>

#include "model/checkpoint/checkpoint_error.h"

namespace torch::nn {
class Module;
}

namespace depth::model {

// Tensors by state-dict key.
using NamedTensors = std::map<std::string, torch::Tensor>;

// The tensors of a torch.save zip archive (PyTorch >= 1.6) whose pickle is a
// dict / OrderedDict of tensors, as torch.save(model.state_dict()) writes; a
// {'state_dict': {...}} or {'model': {...}} wrapper is unwrapped. Nested dicts
// contribute "outer.inner" keys; values that are neither tensors nor dicts are
// skipped. Any global beyond tensor rebuilding and OrderedDict is refused.
NamedTensors ReadTorchCheckpoint(const std::string& path);
NamedTensors ReadTorchCheckpointFromBuffer(std::string_view bytes,
                                           const std::string& name = "<buffer>");

// A .safetensors file. Tensors must tile its data buffer exactly, as the
// format's reference implementation requires.
struct SafetensorsContents {
  NamedTensors tensors;
  std::map<std::string, std::string> metadata;  // "__metadata__" entries
};
SafetensorsContents ReadSafetensors(const std::string& path);
SafetensorsContents ReadSafetensorsFromBuffer(std::string_view bytes,
                                              const std::string& name = "<buffer>");

// Either format, chosen by the file's magic bytes.
NamedTensors ReadCheckpoint(const std::string& path);

struct LoadStateDictOptions {
  // Prefix removed from every key when present (DataParallel's "module.").
  std::string strip_prefix = "module.";
  // Ignore, instead of reporting, file keys that the module lacks (e.g. when
  // loading one part of a larger network).
  bool allow_unexpected = false;
};

// Copies tensors into the module's parameters and buffers by name,
// converting dtype and device to the module's (fp16 files compute in fp32).
// Throws CheckpointError listing every missing key, unexpected key and shape
// mismatch by name; the module is left untouched then.
void LoadStateDict(torch::nn::Module& module, const NamedTensors& tensors,
                   const LoadStateDictOptions& options = {});

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_CHECKPOINT_H_

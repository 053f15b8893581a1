// LoadStateDict: copies checkpoint tensors into a module's parameters and
// buffers, matching them by state-dict name.
#include <torch/nn/module.h>

#include <string>
#include <vector>

#include "model/checkpoint/checkpoint.h"

namespace depth::model {
namespace {

// Keys with the prefix removed where present; two keys colliding after the
// removal (say "module.w" and "w") are an error rather than a silent pick.
NamedTensors StripPrefix(const NamedTensors& tensors, const std::string& prefix) {
  NamedTensors stripped;
  for (const auto& [key, tensor] : tensors) {
    const bool prefixed = !prefix.empty() && key.compare(0, prefix.size(), prefix) == 0;
    const std::string name = prefixed ? key.substr(prefix.size()) : key;
    if (!stripped.emplace(name, tensor).second) {
      throw CheckpointError("checkpoint keys \"" + key + "\" and \"" + name + "\" both name \"" +
                            name + "\" once \"" + prefix + "\" is stripped");
    }
  }
  return stripped;
}

// The module's parameters and buffers by state-dict name.
NamedTensors ModuleTensors(const torch::nn::Module& module) {
  NamedTensors targets;
  for (const auto& item : module.named_parameters()) {
    if (item.value().defined()) targets.emplace(item.key(), item.value());
  }
  for (const auto& item : module.named_buffers()) {
    if (item.value().defined()) targets.emplace(item.key(), item.value());
  }
  return targets;
}

std::string Join(const std::vector<std::string>& items) {
  std::string joined;
  for (const std::string& item : items) joined += (joined.empty() ? "" : ", ") + item;
  return joined;
}

}  // namespace

void LoadStateDict(torch::nn::Module& module, const NamedTensors& tensors,
                   const LoadStateDictOptions& options) {
  const NamedTensors sources = StripPrefix(tensors, options.strip_prefix);
  const NamedTensors targets = ModuleTensors(module);

  std::vector<std::string> missing, unexpected, mismatched;
  for (const auto& [name, target] : targets) {
    const auto source = sources.find(name);
    if (source == sources.end()) {
      missing.push_back(name);
    } else if (source->second.sizes() != target.sizes()) {
      mismatched.push_back(name + " (checkpoint " + c10::str(source->second.sizes()) + ", module " +
                           c10::str(target.sizes()) + ")");
    }
  }
  for (const auto& [name, source] : sources) {
    if (targets.count(name) == 0) unexpected.push_back(name);
  }
  if (options.allow_unexpected) unexpected.clear();

  // Nothing is copied unless everything fits, so a failed load leaves the
  // module as it was.
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty()) {
    std::string problems;
    const auto add = [&](const char* what, const std::vector<std::string>& names) {
      if (names.empty()) return;
      problems += std::string(problems.empty() ? "" : "; ") + what + " (" +
                  std::to_string(names.size()) + "): " + Join(names);
    };
    add("missing keys", missing);
    add("unexpected keys", unexpected);
    add("shape mismatches", mismatched);
    throw CheckpointError("state dict does not fit the module: " + problems);
  }

  torch::NoGradGuard no_grad;
  for (const auto& [name, target] : targets) {
    // copy_ converts dtype and device, e.g. float16 files into float32 weights.
    target.copy_(sources.at(name));
  }
}

}  // namespace depth::model

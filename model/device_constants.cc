#include "model/device_constants.h"

#include <map>
#include <mutex>
#include <utility>

namespace depth::model {
namespace {

struct Kept {
  std::mutex mu;
  std::map<std::pair<std::string, std::string>, at::Tensor> tensors;
};

Kept& TheKept() {
  static Kept* kept = new Kept();  // never destroyed: used until exit
  return *kept;
}

}  // namespace

at::Tensor DeviceConstant(const std::string& key, const c10::Device& device,
                          const std::function<at::Tensor()>& make) {
  Kept& kept = TheKept();
  const std::pair<std::string, std::string> id(key, device.str());
  {
    std::lock_guard<std::mutex> lock(kept.mu);
    const auto it = kept.tensors.find(id);
    if (it != kept.tensors.end()) return it->second;
  }
  at::Tensor made = make().to(device);
  std::lock_guard<std::mutex> lock(kept.mu);
  if (kept.tensors.size() >= kMaxDeviceConstants) return made;
  return kept.tensors.emplace(id, std::move(made)).first->second;
}

size_t DeviceConstantCount() {
  Kept& kept = TheKept();
  std::lock_guard<std::mutex> lock(kept.mu);
  return kept.tensors.size();
}

}  // namespace depth::model

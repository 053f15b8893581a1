#include "model/precision_name.h"

namespace depth::model {

std::optional<Precision> PrecisionNamed(std::string_view name) {
  for (const Precision p : {Precision::kFloat32, Precision::kBFloat16, Precision::kFloat16}) {
    if (name == PrecisionName(p)) return p;
  }
  return std::nullopt;
}

std::string PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kBFloat16: return "bf16";
    case Precision::kFloat16: return "fp16";
    case Precision::kFloat32: break;
  }
  return "fp32";
}

}  // namespace depth::model

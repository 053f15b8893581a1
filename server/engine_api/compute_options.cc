#include "server/engine_api/compute_options.h"

#include <optional>
#include <string_view>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace depth::server {
namespace {

constexpr absl::string_view kCudaPrefix = "cuda:";

// A CUDA ordinal written as plain decimal digits without leading zeros, so
// that every accepted text is the one ComputeDeviceName prints.
bool ParseOrdinal(absl::string_view digits, int* ordinal) {
  if (digits.empty() || (digits.size() > 1 && digits[0] == '0')) return false;
  for (char c : digits) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(c))) return false;
  }
  return absl::SimpleAtoi(digits, ordinal);  // false on overflow
}

}  // namespace

bool operator==(const ComputeDevice& a, const ComputeDevice& b) {
  return a.kind == b.kind && a.cuda_ordinal == b.cuda_ordinal;
}

absl::StatusOr<ComputeDevice> ParseComputeDevice(absl::string_view text) {
  if (text == "cpu") return ComputeDevice::Cpu();
  if (text == "cuda") return ComputeDevice::Cuda();
  int ordinal = 0;
  if (absl::StartsWith(text, kCudaPrefix) &&
      ParseOrdinal(text.substr(kCudaPrefix.size()), &ordinal)) {
    return ComputeDevice::Cuda(ordinal);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--device: '", text, "' is not cpu, cuda or cuda:N (N = 0, 1, ...)"));
}

std::string ComputeDeviceName(const ComputeDevice& device) {
  if (!device.is_cuda()) return "cpu";
  if (device.cuda_ordinal == ComputeDevice::kCurrentCuda) return "cuda";
  return absl::StrCat(kCudaPrefix, device.cuda_ordinal);
}

absl::StatusOr<model::Precision> ParseComputePrecision(absl::string_view text) {
  const std::optional<model::Precision> precision =
      model::PrecisionNamed(std::string_view(text.data(), text.size()));
  if (precision) return *precision;
  return absl::InvalidArgumentError(
      absl::StrCat("--precision: unknown precision '", text, "' (expected fp32, bf16 or fp16)"));
}

bool AbslParseFlag(absl::string_view text, ComputeDevice* device, std::string* error) {
  absl::StatusOr<ComputeDevice> parsed = ParseComputeDevice(text);
  if (!parsed.ok()) {
    *error = std::string(parsed.status().message());
    return false;
  }
  *device = *parsed;
  return true;
}

std::string AbslUnparseFlag(const ComputeDevice& device) { return ComputeDeviceName(device); }

}  // namespace depth::server

namespace depth::model {

bool AbslParseFlag(absl::string_view text, Precision* precision, std::string* error) {
  absl::StatusOr<Precision> parsed = server::ParseComputePrecision(text);
  if (!parsed.ok()) {
    *error = std::string(parsed.status().message());
    return false;
  }
  *precision = *parsed;
  return true;
}

std::string AbslUnparseFlag(Precision precision) { return PrecisionName(precision); }

}  // namespace depth::model

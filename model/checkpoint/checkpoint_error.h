// The one exception type of model/checkpoint, kept apart from checkpoint.h so
// that the byte-level parsers need no LibTorch headers.
#ifndef DEPTH_MODEL_CHECKPOINT_CHECKPOINT_ERROR_H_
#define DEPTH_MODEL_CHECKPOINT_CHECKPOINT_ERROR_H_

#include <stdexcept>
#include <string>

namespace depth::model {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Runs `parse`, prefixing the message of any CheckpointError it throws with
// `name` (the file or buffer being read) so that every error names its input.
template <typename Parse>
auto WithInputName(const std::string& name, Parse&& parse) -> decltype(parse()) {
  try {
    return parse();
  } catch (const CheckpointError& error) {
    throw CheckpointError(name + ": " + error.what());
  }
}

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_CHECKPOINT_ERROR_H_

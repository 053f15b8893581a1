// Whole-file reads for the checkpoint readers.
#ifndef DEPTH_MODEL_CHECKPOINT_READ_FILE_H_
#define DEPTH_MODEL_CHECKPOINT_READ_FILE_H_

#include <string>

namespace depth::model {

// The bytes of the file at `path`; throws CheckpointError when it cannot be
// read.
std::string ReadFileBytes(const std::string& path);

}  // namespace depth::model

#endif  // DEPTH_MODEL_CHECKPOINT_READ_FILE_H_

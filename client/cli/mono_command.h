// `depthctl mono`: one image -> mono.pfm and mono_color.png.
#ifndef DEPTH_CLIENT_CLI_MONO_COMMAND_H_
#define DEPTH_CLIENT_CLI_MONO_COMMAND_H_

#include <string>

#include "absl/status/status.h"
#include "client/client_options.h"
#include "client/depth_client.h"

namespace depth::client::cli {

struct MonoCommandOptions {
  ClientOptions client;
  // Sent as the file's encoded bytes.
  std::string image_path;
  std::string out_dir;
  MonoCallOptions call;
};

// Prints a one-line summary on stdout.
absl::Status RunMono(const MonoCommandOptions& options);

}  // namespace depth::client::cli

#endif  // DEPTH_CLIENT_CLI_MONO_COMMAND_H_

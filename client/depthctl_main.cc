// depthctl: command-line client of the depth service.
//
//   depthctl <stereo|mono|stream|bench|eval|health|info> --server=HOST:PORT [flags]
//   depthctl calibrate --left_glob=... --right_glob=... [flags]
//   depthctl <command> --help
//
// Exit status: 0 on success, 1 when the call or a file failed, 2 for usage errors.
#include <algorithm>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "client/calibration_files.h"
#include "client/file_bytes.h"
#include "client/cli/bench_command.h"
#include "client/cli/calibrate_command.h"
#include "client/cli/eval_command.h"
#include "client/cli/mono_command.h"
#include "client/cli/server_commands.h"
#include "client/cli/stereo_command.h"
#include "client/cli/stream_command.h"

namespace {

// The flags' defaults are the option structs' own, so that each is written once.
const depth::client::ClientOptions kClientDefaults;
const depth::client::cli::StereoCommandOptions kStereoDefaults;
const depth::client::cli::MonoCommandOptions kMonoDefaults;
const depth::client::cli::StreamCommandOptions kStreamDefaults;
const depth::client::cli::BenchCommandOptions kBenchDefaults;
const depth::client::cli::CalibrateCommandOptions kCalibrateDefaults;
const depth::client::cli::EvalCommandOptions kEvalDefaults;

// As --encoding spells it: "float32" for MAP_ENCODING_FLOAT32.
std::string EncodingName(depth::v1::MapEncoding encoding) {
  return absl::AsciiStrToLower(
      absl::StripPrefix(depth::v1::MapEncoding_Name(encoding), "MAP_ENCODING_"));
}

}  // namespace

// Connection.
ABSL_FLAG(std::string, server, kClientDefaults.target,
          "Server address: host:port, ipv4:h1:p1,h2:p2 or dns:///name:port");
ABSL_FLAG(int64_t, deadline_ms, kClientDefaults.deadline_ms,
          "Deadline of each call in ms (0 = none; streams: none)");
ABSL_FLAG(std::string, token, kClientDefaults.bearer_token,
          "Bearer token sent as 'authorization: Bearer <token>' (visible to other users in "
          "`ps`: prefer --token_file)");
ABSL_FLAG(std::string, token_file, "",
          "File holding the bearer token (surrounding whitespace ignored); instead of --token");
ABSL_FLAG(std::string, client_id, kClientDefaults.client_id,
          "Sent as depth-client-id: the caller the server shares its queues fairly with");
ABSL_FLAG(bool, tls, kClientDefaults.tls.enabled, "Use TLS");
ABSL_FLAG(std::string, tls_ca, kClientDefaults.tls.root_certs_path,
          "PEM file of the CA that signs the server certificate");
ABSL_FLAG(std::string, tls_cert, kClientDefaults.tls.cert_chain_path,
          "PEM client certificate chain (mutual TLS)");
ABSL_FLAG(std::string, tls_key, kClientDefaults.tls.private_key_path,
          "PEM client private key (mutual TLS)");
ABSL_FLAG(std::string, tls_server_name, kClientDefaults.tls.server_name_override,
          "Name expected in the server certificate");
ABSL_FLAG(int, retries, kClientDefaults.retry.max_attempts,
          "Attempts per call on UNAVAILABLE, including the first");
ABSL_FLAG(int, keepalive_ms, kClientDefaults.keepalive_time_ms,
          "Keepalive ping interval in ms (0 = off)");
// One flag for both directions, which ClientOptions gives the same default.
ABSL_FLAG(int, max_message_mb, kClientDefaults.max_send_message_bytes >> 20,
          "Largest message sent or received, MiB");
// Inputs and outputs.
ABSL_FLAG(std::string, left, "", "Left image file (PNG/JPEG)");
ABSL_FLAG(std::string, right, "", "Right image file (PNG/JPEG)");
ABSL_FLAG(std::string, image, "", "Image file (PNG/JPEG)");
ABSL_FLAG(std::string, out_dir, "", "Output folder (created)");
ABSL_FLAG(std::string, mono_left, "", "Client mono map of the left view (PFM)");
ABSL_FLAG(std::string, mono_right, "", "Client mono map of the right view (PFM)");
ABSL_FLAG(std::string, gt, "", "Ground-truth disparity PNG (0 = unknown) for bad-2");
ABSL_FLAG(double, gt_scale, kStereoDefaults.gt_scale,
          "Ground-truth disparity = stored value / gt_scale");
ABSL_FLAG(std::string, left_glob, "", "Left frames, e.g. 'seq/left/*.png'");
ABSL_FLAG(std::string, right_glob, "", "Right frames, e.g. 'seq/right/*.png'");
ABSL_FLAG(std::string, video, "", "Side-by-side stereo video (left half | right half)");
ABSL_FLAG(std::string, left_video, "", "Video of the left view");
ABSL_FLAG(std::string, right_video, "", "Video of the right view");
ABSL_FLAG(int64_t, max_frames, kStreamDefaults.max_frames, "Stop after this many frames (0 = all)");
ABSL_FLAG(double, color_min, -1, "Disparity at the bottom of the preview colormap (<0 = auto)");
ABSL_FLAG(double, color_max, -1, "Disparity at the top of the preview colormap (<0 = auto)");
// Call options.
ABSL_FLAG(int, iters, 0, "Refinement iterations (0 = server default)");
ABSL_FLAG(std::string, encoding, EncodingName(kMonoDefaults.call.encoding),
          "Map encoding on the wire: float32, float16, png16");
ABSL_FLAG(double, focal_baseline, 0, "Focal length (px) x baseline (m); > 0 also returns depth");
ABSL_FLAG(int, latency_budget_ms, 0, "Latency budget per call in ms (0 = none)");
ABSL_FLAG(std::string, priority, "normal",
          "Scheduling class: high, normal or background (stereo, stream, bench, mono)");
ABSL_FLAG(std::string, model, "",
          "The server's model repository model to answer with (depthctl info lists them); "
          "empty = its default (stereo, stream, bench, mono)");
ABSL_FLAG(std::string, policy, "all", "Stream frame policy: all or latest");
ABSL_FLAG(int, window, kStreamDefaults.stream.window, "Stream frames in flight");
ABSL_FLAG(int64_t, reconnect_timeout_ms, kClientDefaults.reconnect_timeout_ms,
          "Stream: how long to keep resuming on a new call after losing the server "
          "(0 = fail at once)");
ABSL_FLAG(bool, warm_start, false, "Stream: start each frame from the previous one");
ABSL_FLAG(int, concurrency, kBenchDefaults.concurrency, "Bench: calls in flight");
ABSL_FLAG(int64_t, requests, kBenchDefaults.requests, "Bench: number of calls");
ABSL_FLAG(double, duration_s, kBenchDefaults.duration_s,
          "Bench: run for this many seconds instead");
ABSL_FLAG(std::string, service, "", "Health: service name ('' = whole server)");
// Calibrated cameras and geometry.
ABSL_FLAG(std::string, calib, "",
          "Calibration: OpenCV YAML/XML (K1 D1 K2 D2 R T), Middlebury calib.txt or KITTI "
          "calib_cam_to_cam.txt, or two files separated by a comma: ROS camera_info "
          "left.yaml,right.yaml or OpenCV's intrinsics.yml,extrinsics.yml; also writes "
          "depth.pfm, depth_mm.png (metres) and points.ply");
ABSL_FLAG(std::string, outputs, "",
          "Comma-separated outputs to ask for: disparity, confidence, scaled_mono_left, "
          "scaled_mono_right, mono_left, mono_right, depth, point_cloud, disparity_right, "
          "stereo_confidence ('' = the image and mono maps, plus depth and point_cloud when "
          "they can be computed)");
ABSL_FLAG(double, min_confidence, 0, "Stereo confidence below which pixels are invalid (0 = off)");
ABSL_FLAG(int, max_disparity, 0, "SGBM search range in pixels (0 = the engine's default)");
ABSL_FLAG(std::string, board,
          absl::StrCat(kCalibrateDefaults.chessboard.board.width, "x",
                       kCalibrateDefaults.chessboard.board.height),
          "Calibrate: inner corners of the chessboard, COLSxROWS");
ABSL_FLAG(double, square, kCalibrateDefaults.chessboard.square_m,
          "Calibrate: side of a chessboard square in metres");
ABSL_FLAG(std::string, out, "calib.yml", "Calibrate: the calibration file written");
ABSL_FLAG(std::string, dataset, "", "Eval: the dataset folder");
ABSL_FLAG(std::string, format, depth::client::cli::DatasetFormatName(kEvalDefaults.format),
          "Eval: dataset layout, middlebury (MiddEval3's disp0GT.pfm or the 2014 scenes' "
          "disp0.pfm; mask0nocc.png for non-occluded figures) or kitti (2015; disp_noc_0 for "
          "non-occluded figures)");

namespace {

using depth::client::ClientOptions;
namespace cli = depth::client::cli;
namespace v1 = depth::v1;

constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct UsageError {
  std::string message;
};

const std::vector<std::string> kConnectionFlags = {
    "server", "deadline_ms", "token", "token_file", "client_id", "tls", "tls_ca", "tls_cert",
    "tls_key", "tls_server_name", "retries", "keepalive_ms", "max_message_mb"};

// --token, or the contents of --token_file (which keeps the secret out of
// the process list).
std::string TokenFromFlags() {
  const std::string path = absl::GetFlag(FLAGS_token_file);
  if (path.empty()) return absl::GetFlag(FLAGS_token);
  if (!absl::GetFlag(FLAGS_token).empty()) {
    throw UsageError{"give --token or --token_file, not both"};
  }
  absl::StatusOr<std::string> bytes = depth::client::ReadFileBytes(path);
  if (!bytes.ok()) throw UsageError{absl::StrCat("--token_file: ", bytes.status().message())};
  const std::string token(absl::StripAsciiWhitespace(*bytes));
  if (token.empty()) throw UsageError{absl::StrCat("--token_file: ", path, " is empty")};
  return token;
}

ClientOptions ClientFromFlags() {
  ClientOptions o;
  o.target = absl::GetFlag(FLAGS_server);
  o.deadline_ms = absl::GetFlag(FLAGS_deadline_ms);
  o.reconnect_timeout_ms = absl::GetFlag(FLAGS_reconnect_timeout_ms);
  o.bearer_token = TokenFromFlags();
  o.client_id = absl::GetFlag(FLAGS_client_id);
  o.tls.enabled = absl::GetFlag(FLAGS_tls);
  o.tls.root_certs_path = absl::GetFlag(FLAGS_tls_ca);
  o.tls.cert_chain_path = absl::GetFlag(FLAGS_tls_cert);
  o.tls.private_key_path = absl::GetFlag(FLAGS_tls_key);
  o.tls.server_name_override = absl::GetFlag(FLAGS_tls_server_name);
  o.retry.max_attempts = absl::GetFlag(FLAGS_retries);
  o.keepalive_time_ms = absl::GetFlag(FLAGS_keepalive_ms);
  o.max_send_message_bytes = o.max_receive_message_bytes = absl::GetFlag(FLAGS_max_message_mb)
                                                           << 20;
  if (o.target.empty()) throw UsageError{"--server is required"};
  return o;
}

v1::MapEncoding EncodingFromFlag() {
  const std::string name = absl::GetFlag(FLAGS_encoding);
  if (name == "float32") return v1::MAP_ENCODING_FLOAT32;
  if (name == "float16") return v1::MAP_ENCODING_FLOAT16;
  if (name == "png16") return v1::MAP_ENCODING_PNG16;
  throw UsageError{absl::StrCat("--encoding must be float32, float16 or png16, not ", name)};
}

v1::Priority PriorityFromFlag() {
  const std::string name = absl::GetFlag(FLAGS_priority);
  if (name == "normal") return v1::PRIORITY_NORMAL;
  if (name == "high") return v1::PRIORITY_HIGH;
  if (name == "background") return v1::PRIORITY_BACKGROUND;
  throw UsageError{absl::StrCat("--priority must be high, normal or background, not ", name)};
}

depth::client::StereoCallOptions CallFromFlags() {
  depth::client::StereoCallOptions call;
  v1::StereoOptions& stereo = call.stereo;
  stereo.set_priority(PriorityFromFlag());
  stereo.set_iterations(absl::GetFlag(FLAGS_iters));
  call.model = absl::GetFlag(FLAGS_model);
  stereo.set_encoding(EncodingFromFlag());
  stereo.set_focal_baseline(absl::GetFlag(FLAGS_focal_baseline));
  stereo.set_latency_budget_ms(absl::GetFlag(FLAGS_latency_budget_ms));
  const float min_confidence = static_cast<float>(absl::GetFlag(FLAGS_min_confidence));
  if (min_confidence < 0 || min_confidence > 1) {
    throw UsageError{"--min_confidence must be in [0, 1]"};
  }
  stereo.set_min_confidence(min_confidence);
  if (absl::GetFlag(FLAGS_max_disparity) < 0) throw UsageError{"--max_disparity must be >= 0"};
  stereo.set_max_disparity(static_cast<uint32_t>(absl::GetFlag(FLAGS_max_disparity)));
  const std::string outputs = absl::GetFlag(FLAGS_outputs);
  if (!outputs.empty()) {
    absl::StatusOr<std::vector<v1::Output>> parsed = depth::client::ParseOutputNames(outputs);
    if (!parsed.ok()) throw UsageError{absl::StrCat("--outputs: ", parsed.status().message())};
    depth::client::SetOutputs(*parsed, &stereo);
  }
  return call;
}

// The --calib file, if given; its read error (naming the file and entry) otherwise.
absl::StatusOr<std::optional<depth::client::CalibrationFile>> CalibrationFromFlag() {
  const std::string path = absl::GetFlag(FLAGS_calib);
  if (path.empty()) return std::nullopt;
  absl::StatusOr<depth::client::CalibrationFile> file = depth::client::ReadCalibrationFlag(path);
  if (!file.ok()) return file.status();
  return std::optional<depth::client::CalibrationFile>(*std::move(file));
}

std::string Required(const absl::Flag<std::string>& flag, const char* name) {
  std::string value = absl::GetFlag(flag);
  if (value.empty()) throw UsageError{absl::StrCat("--", name, " is required")};
  return value;
}

absl::Status Stereo() {
  cli::StereoCommandOptions o;
  o.client = ClientFromFlags();
  o.left_path = Required(FLAGS_left, "left");
  o.right_path = Required(FLAGS_right, "right");
  o.out_dir = Required(FLAGS_out_dir, "out_dir");
  o.mono_left_path = absl::GetFlag(FLAGS_mono_left);
  o.mono_right_path = absl::GetFlag(FLAGS_mono_right);
  o.call = CallFromFlags();
  absl::StatusOr<std::optional<depth::client::CalibrationFile>> calibration = CalibrationFromFlag();
  if (!calibration.ok()) return calibration.status();
  o.calibration = *std::move(calibration);
  o.gt_path = absl::GetFlag(FLAGS_gt);
  o.gt_scale = absl::GetFlag(FLAGS_gt_scale);
  if (o.gt_scale <= 0) throw UsageError{"--gt_scale must be > 0"};
  return cli::RunStereo(o);
}

absl::Status Mono() {
  cli::MonoCommandOptions o;
  o.client = ClientFromFlags();
  o.image_path = Required(FLAGS_image, "image");
  o.out_dir = Required(FLAGS_out_dir, "out_dir");
  o.call.encoding = EncodingFromFlag();
  o.call.priority = PriorityFromFlag();
  o.call.model = absl::GetFlag(FLAGS_model);
  return cli::RunMono(o);
}

absl::Status Stream() {
  cli::StreamCommandOptions o;
  o.client = ClientFromFlags();
  o.left_glob = absl::GetFlag(FLAGS_left_glob);
  o.right_glob = absl::GetFlag(FLAGS_right_glob);
  o.video_path = absl::GetFlag(FLAGS_video);
  o.left_video_path = absl::GetFlag(FLAGS_left_video);
  o.right_video_path = absl::GetFlag(FLAGS_right_video);
  o.out_dir = Required(FLAGS_out_dir, "out_dir");
  o.max_frames = absl::GetFlag(FLAGS_max_frames);
  o.stream.window = absl::GetFlag(FLAGS_window);
  if (o.stream.window < 1) throw UsageError{"--window must be >= 1"};
  o.call = CallFromFlags();
  o.call.stereo.set_warm_start(absl::GetFlag(FLAGS_warm_start));
  absl::StatusOr<std::optional<depth::client::CalibrationFile>> calibration = CalibrationFromFlag();
  if (!calibration.ok()) return calibration.status();
  o.calibration = *std::move(calibration);
  const std::string policy = absl::GetFlag(FLAGS_policy);
  if (policy == "all") {
    o.call.stereo.set_frame_policy(v1::FRAME_POLICY_ALL);
  } else if (policy == "latest") {
    o.call.stereo.set_frame_policy(v1::FRAME_POLICY_LATEST);
  } else {
    throw UsageError{absl::StrCat("--policy must be all or latest, not ", policy)};
  }
  if (absl::GetFlag(FLAGS_color_min) >= 0) o.colors.min_value = absl::GetFlag(FLAGS_color_min);
  if (absl::GetFlag(FLAGS_color_max) >= 0) o.colors.max_value = absl::GetFlag(FLAGS_color_max);
  return cli::RunStream(o);
}

absl::Status Bench() {
  cli::BenchCommandOptions o;
  o.client = ClientFromFlags();
  o.left_path = Required(FLAGS_left, "left");
  o.right_path = Required(FLAGS_right, "right");
  o.concurrency = absl::GetFlag(FLAGS_concurrency);
  o.requests = absl::GetFlag(FLAGS_requests);
  o.duration_s = absl::GetFlag(FLAGS_duration_s);
  if ((o.requests > 0) == (o.duration_s > 0)) {
    throw UsageError{"give exactly one of --requests and --duration_s"};
  }
  o.call = CallFromFlags();
  return cli::RunBench(o);
}

absl::Status Calibrate() {
  cli::CalibrateCommandOptions o;
  o.left_glob = Required(FLAGS_left_glob, "left_glob");
  o.right_glob = Required(FLAGS_right_glob, "right_glob");
  o.out_path = Required(FLAGS_out, "out");
  const std::vector<std::string> board = absl::StrSplit(absl::GetFlag(FLAGS_board), 'x');
  if (board.size() != 2 || !absl::SimpleAtoi(board[0], &o.chessboard.board.width) ||
      !absl::SimpleAtoi(board[1], &o.chessboard.board.height) || o.chessboard.board.width < 2 ||
      o.chessboard.board.height < 2) {
    throw UsageError{absl::StrCat("--board must be COLSxROWS inner corners (each >= 2), not ",
                                  absl::GetFlag(FLAGS_board))};
  }
  o.chessboard.square_m = absl::GetFlag(FLAGS_square);
  if (!(o.chessboard.square_m > 0)) throw UsageError{"--square must be > 0"};
  return cli::RunCalibrate(o);
}

absl::Status Eval() {
  cli::EvalCommandOptions o;
  o.client = ClientFromFlags();
  o.dataset_dir = Required(FLAGS_dataset, "dataset");
  absl::StatusOr<cli::DatasetFormat> format = cli::ParseDatasetFormat(absl::GetFlag(FLAGS_format));
  if (!format.ok()) throw UsageError{std::string(format.status().message())};
  o.format = *format;
  o.call = CallFromFlags();
  return cli::RunEval(o);
}

absl::Status Health() { return cli::RunHealth(ClientFromFlags(), absl::GetFlag(FLAGS_service)); }

absl::Status Info() { return cli::RunInfo(ClientFromFlags()); }

struct Command {
  const char* name;
  const char* summary;
  std::vector<std::string> flags;  // Besides the connection flags.
  std::function<absl::Status()> run;
  bool uses_server = true;
};

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"stereo", "Estimate disparity of one pair; writes PFM/PNG maps to --out_dir",
       {"left", "right", "out_dir", "iters", "mono_left", "mono_right", "encoding",
        "focal_baseline", "latency_budget_ms", "gt", "gt_scale", "calib", "outputs",
        "min_confidence", "max_disparity", "priority"},
       Stereo},
      {"mono", "Monocular relative depth of one image; writes mono.pfm, mono_color.png",
       {"image", "out_dir", "encoding", "priority"},
       Mono},
      {"stream", "Stream a sequence; writes <out_dir>/<frame>/ per answered frame",
       {"left_glob", "right_glob", "video", "left_video", "right_video", "out_dir", "max_frames",
        "policy", "window", "iters", "encoding", "focal_baseline", "latency_budget_ms",
        "warm_start", "color_min", "color_max", "calib", "outputs", "min_confidence",
        "max_disparity", "priority", "reconnect_timeout_ms"},
       Stream},
      {"bench", "Load test: send one pair repeatedly with --concurrency calls in flight",
       {"left", "right", "concurrency", "requests", "duration_s", "iters", "encoding",
        "latency_budget_ms", "priority"},
       Bench},
      {"eval", "Score every pair of a Middlebury 2014 or KITTI 2015 folder (bad-1/2/3, EPE, D1)",
       {"dataset", "format", "iters", "encoding", "latency_budget_ms", "max_disparity"},
       Eval},
      {"calibrate", "Stereo calibration from chessboard pairs; writes the YAML --calib reads",
       {"left_glob", "right_glob", "board", "square", "out"},
       Calibrate,
       false},
      {"health", "grpc.health.v1 check; exit 0 only when SERVING", {"service"}, Health},
      {"info", "Print the server's engines, models, limits and pools", {}, Info},
  };
  return commands;
}

std::string FlagHelp(const std::string& name) {
  const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
  return absl::StrCat("  --", name, "  ", flag->Help(), " (default: \"", flag->DefaultValue(),
                      "\")\n");
}

std::string CommandHelp(const Command& command) {
  std::string text = absl::StrCat("Usage: depthctl ", command.name, " [flags]\n",
                                  command.summary, "\n\nFlags:\n");
  for (const std::string& flag : command.flags) text += FlagHelp(flag);
  if (!command.uses_server) return text;
  text += "\nConnection flags:\n";
  for (const std::string& flag : kConnectionFlags) text += FlagHelp(flag);
  return text;
}

std::string MainHelp() {
  std::string text = "Usage: depthctl <command> [--server=ADDR] [flags]\n\nCommands:\n";
  for (const Command& command : Commands()) {
    absl::StrAppend(&text, "  ", command.name, "  ", command.summary, "\n");
  }
  return text + "\n'depthctl <command> --help' lists a command's flags.\n";
}

bool IsHelp(const std::string& arg) {
  return arg == "--help" || arg == "-help" || arg == "-h" || arg == "--helpfull";
}

bool Contains(const std::vector<std::string>& names, const std::string& name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// depthctl's flags set on the command line that `command` does not use.
std::vector<std::string> MisplacedFlags(const Command& command) {
  std::vector<std::string> misplaced;
  for (const Command& other : Commands()) {
    for (const std::string& name : other.flags) {
      const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
      // Flags left at their default are indistinguishable from absent ones.
      if (flag->CurrentValue() == flag->DefaultValue() || Contains(command.flags, name) ||
          Contains(misplaced, "--" + name)) {
        continue;
      }
      misplaced.push_back("--" + name);
    }
  }
  return misplaced;
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(MainHelp());
  const std::string name = argc > 1 ? argv[1] : "";
  const auto command = std::find_if(Commands().begin(), Commands().end(),
                                    [&](const Command& c) { return name == c.name; });
  if (command == Commands().end()) {
    if (IsHelp(name)) {
      std::printf("%s", MainHelp().c_str());
      return 0;
    }
    std::fprintf(stderr, "%s%s", name.empty() ? "" : ("unknown command '" + name + "'\n\n").c_str(),
                 MainHelp().c_str());
    return kExitUsage;
  }
  for (int i = 2; i < argc; ++i) {
    if (IsHelp(argv[i])) {
      std::printf("%s", CommandHelp(*command).c_str());
      return 0;
    }
  }
  // Parse the flags after the command name.
  std::vector<char*> args = {argv[0]};
  args.insert(args.end(), argv + 2, argv + argc);
  const std::vector<char*> positional = absl::ParseCommandLine(static_cast<int>(args.size()),
                                                               args.data());
  try {
    if (positional.size() > 1) {
      throw UsageError{absl::StrCat("unexpected argument '", positional[1], "'")};
    }
    if (const std::vector<std::string> misplaced = MisplacedFlags(*command); !misplaced.empty()) {
      throw UsageError{absl::StrCat(absl::StrJoin(misplaced, ", "), " not used by '",
                                    command->name, "'")};
    }
    const absl::Status status = command->run();
    if (!status.ok()) {
      std::fprintf(stderr, "depthctl %s: %s\n", command->name, status.ToString().c_str());
      return kExitFailure;
    }
  } catch (const UsageError& error) {
    std::fprintf(stderr, "depthctl %s: %s\n\n%s", command->name, error.message.c_str(),
                 CommandHelp(*command).c_str());
    return kExitUsage;
  }
  return 0;
}

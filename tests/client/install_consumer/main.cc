// Links the installed library: a PFM round trip and a call to a closed port.
#include <cstdio>

#include <opencv2/core.hpp>

#include "client/depth_client.h"
#include "client/map_io.h"

int main(int argc, char** argv) {
  const std::string pfm = std::string(argc > 1 ? argv[1] : ".") + "/consumer.pfm";
  const cv::Mat map(3, 4, CV_32FC1, cv::Scalar(2.5));
  if (!depth::client::WritePfm(pfm, map).ok()) return 1;
  absl::StatusOr<cv::Mat> read = depth::client::ReadPfm(pfm);
  if (!read.ok() || cv::norm(*read, map, cv::NORM_INF) != 0) return 1;

  depth::client::ClientOptions options;
  options.target = "127.0.0.1:1";
  options.retry.max_attempts = 1;
  absl::StatusOr<std::unique_ptr<depth::client::DepthClient>> client =
      depth::client::DepthClient::Create(options);
  if (!client.ok()) return 1;
  const absl::Status status = (*client)->GetServerInfo().status();
  std::printf("%s\n", status.ToString().c_str());
  return status.code() == absl::StatusCode::kUnavailable ? 0 : 1;
}

// A corpus of malformed and borderline requests against an SGBM server: each
// is answered with a status naming the problem (or, for odd but valid sizes,
// with maps of that size), and the server keeps SERVING after every one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "tests/hardening/hardening_server.h"

namespace depth::testing {
namespace {

using depth::v1::StereoRequest;
using depth::v1::StereoResponse;

constexpr int kW = 48, kH = 32;

// A PNG whose IHDR claims `w` x `h` (no pixel data: the header is enough).
std::string PngClaiming(uint32_t w, uint32_t h) {
  std::string png = EncodePng(RandomRgb(4, 4, 1));
  for (int i = 0; i < 4; ++i) {
    png[16 + i] = char(w >> (24 - 8 * i));
    png[20 + i] = char(h >> (24 - 8 * i));
  }
  return png;
}

void SetMono(int w, int h, float value, depth::v1::MonoMap* map) {
  std::vector<float> values(size_t(w) * size_t(h), value);
  map->set_width(uint32_t(w));
  map->set_height(uint32_t(h));
  map->set_data(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
}

struct BadCase {
  std::string name;
  std::function<void(StereoRequest*)> mutate;
  grpc::StatusCode code;
  std::string message_part;  // what the error must name
};

class BadInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server::DepthServerOptions options = SgbmServerOptions();
    options.service.limits.image.max_pixels = 200 * 200;
    options.max_message_bytes = 1 << 20;
    server_ = std::make_unique<InProcessServer>(std::move(options));
    ASSERT_TRUE(server_->ok());
  }

  void ExpectRejected(const BadCase& c) {
    StereoRequest request = RawPair(kW, kH, 7, c.name);
    c.mutate(&request);
    StereoResponse response;
    const grpc::Status s = server_->Stereo(request, &response);
    EXPECT_EQ(s.error_code(), c.code) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.message_part), std::string::npos)
        << c.name << ": '" << s.error_message() << "' does not name " << c.message_part;
    EXPECT_TRUE(server_->Serving()) << "after " << c.name;
  }

  // OK with disparity and confidence of `w` x `h`.
  void ExpectAnswered(const StereoRequest& request, int w, int h, const std::string& name) {
    StereoResponse response;
    const grpc::Status s = server_->Stereo(request, &response);
    ASSERT_TRUE(s.ok()) << name << ": " << s.error_message();
    EXPECT_EQ(response.disparity().width(), uint32_t(w)) << name;
    EXPECT_EQ(response.disparity().height(), uint32_t(h)) << name;
    EXPECT_EQ(response.disparity().data().size(), size_t(w) * size_t(h) * 4) << name;
    EXPECT_EQ(response.confidence().width(), uint32_t(w)) << name;
    EXPECT_TRUE(server_->Serving()) << "after " << name;
  }

  std::unique_ptr<InProcessServer> server_;
};

TEST_F(BadInputTest, MalformedImagesAreInvalidArgumentNamingTheField) {
  const std::string png = EncodePng(RandomRgb(kW, kH, 3));
  const std::string jpeg = EncodeJpeg(RandomRgb(kW, kH, 3));
  const auto invalid = grpc::StatusCode::INVALID_ARGUMENT;
  const std::vector<BadCase> cases = {
      {"empty encoded", [](StereoRequest* r) { SetEncoded("", r->mutable_left()); }, invalid,
       "left.data: empty image"},
      {"not an image", [](StereoRequest* r) { SetEncoded("GIF89a....", r->mutable_left()); },
       invalid, "left.data: not a PNG or JPEG"},
      {"PNG truncated in its header",
       [&](StereoRequest* r) { SetEncoded(png.substr(0, 20), r->mutable_left()); }, invalid,
       "left.data: truncated PNG header"},
      {"PNG truncated in its pixels",
       [&](StereoRequest* r) { SetEncoded(png.substr(0, png.size() / 2), r->mutable_right()); },
       invalid, "right.data: undecodable"},
      {"PNG with corrupt pixels",
       [&](StereoRequest* r) {
         std::string bad = png;
         for (size_t i = 60; i < bad.size() - 20; i += 7) bad[i] = char(~bad[i]);
         SetEncoded(bad, r->mutable_left());
       },
       invalid, "left.data: undecodable"},
      {"PNG without IHDR",
       [&](StereoRequest* r) {
         std::string bad = png;
         bad.replace(12, 4, "JUNK");
         SetEncoded(bad, r->mutable_left());
       },
       invalid, "PNG without IHDR"},
      {"JPEG truncated before its frame header",
       [&](StereoRequest* r) { SetEncoded(jpeg.substr(0, 10), r->mutable_left()); }, invalid,
       "left.data: truncated JPEG"},
      {"JPEG with a corrupt marker stream",
       [&](StereoRequest* r) {
         std::string bad = jpeg;
         bad[2] = 0x00;
         SetEncoded(bad, r->mutable_left());
       },
       invalid, "corrupt JPEG marker"},
      {"PNG bomb claiming 50000x50000",
       [](StereoRequest* r) { SetEncoded(PngClaiming(50000, 50000), r->mutable_left()); },
       invalid, "50000x50000 exceeds max_pixels"},
      {"PNG over max_pixels",
       [](StereoRequest* r) {
         SetEncoded(EncodePng(RandomRgb(300, 200, 1)), r->mutable_left());
         SetEncoded(EncodePng(RandomRgb(300, 200, 2)), r->mutable_right());
       },
       invalid, "300x200 exceeds max_pixels"},
      {"PNG claiming 2^31 columns",
       [](StereoRequest* r) { SetEncoded(PngClaiming(0x80000000u, 1), r->mutable_left()); },
       invalid, "out of range"},
      {"PNG header 0x0",
       [](StereoRequest* r) { SetEncoded(PngClaiming(0, 0), r->mutable_left()); }, invalid,
       "zero width or height"},
      {"unknown pixel format",
       [](StereoRequest* r) { r->mutable_left()->set_format(depth::v1::PixelFormat(42)); },
       invalid, "left.format: unknown pixel format 42"},
  };
  for (const BadCase& c : cases) ExpectRejected(c);
}

TEST_F(BadInputTest, BadRawBuffersAndSizesAreInvalidArgument) {
  const auto invalid = grpc::StatusCode::INVALID_ARGUMENT;
  const std::vector<BadCase> cases = {
      {"left/right size mismatch",
       [](StereoRequest* r) { SetRaw(RandomRgb(kW + 1, kH, 2), r->mutable_right()); }, invalid,
       "right: size 49x32 differs from left 48x32"},
      {"0x0 raw",
       [](StereoRequest* r) {
         r->mutable_left()->set_width(0);
         r->mutable_left()->set_height(0);
         r->mutable_left()->clear_data();
       },
       invalid, "left: zero width or height"},
      {"raw one byte short", [](StereoRequest* r) { r->mutable_left()->mutable_data()->pop_back(); },
       invalid, "left.data: holds"},
      {"raw one byte long", [](StereoRequest* r) { r->mutable_right()->mutable_data()->push_back('x'); },
       invalid, "right.data: holds"},
      {"stride below a row", [](StereoRequest* r) { r->mutable_left()->set_stride(kW * 3 - 1); },
       invalid, "left.stride"},
      {"stride padding without the bytes",
       [](StereoRequest* r) { r->mutable_left()->set_stride(kW * 3 + 16); }, invalid,
       "left.data: holds"},
      {"raw claiming 65536x65536",
       [](StereoRequest* r) {
         r->mutable_left()->set_width(65536);
         r->mutable_left()->set_height(65536);
       },
       invalid, "exceeds max_pixels"},
      {"raw claiming UINT32_MAX x UINT32_MAX",
       [](StereoRequest* r) {
         r->mutable_left()->set_width(UINT32_MAX);
         r->mutable_left()->set_height(UINT32_MAX);
         r->mutable_left()->set_stride(UINT32_MAX);
       },
       invalid, "exceeds max_pixels"},
      {"gray buffer declared as RGB",
       [](StereoRequest* r) {
         r->mutable_left()->set_data(std::string(size_t(kW) * kH, '\x80'));
       },
       invalid, "left.data: holds"},
      {"missing right", [](StereoRequest* r) { r->clear_right(); }, invalid, "right: missing"},
  };
  for (const BadCase& c : cases) ExpectRejected(c);
}

TEST_F(BadInputTest, BadMonoMapsAndOptionsAreInvalidArgument) {
  const auto invalid = grpc::StatusCode::INVALID_ARGUMENT;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const std::vector<BadCase> cases = {
      {"mono of the wrong size",
       [](StereoRequest* r) {
         SetMono(kW, kH - 1, 0.5f, r->mutable_mono_left());
         SetMono(kW, kH, 0.5f, r->mutable_mono_right());
       },
       invalid, "mono_left: 48x31 does not match the image size 48x32"},
      {"mono with too few bytes",
       [](StereoRequest* r) {
         SetMono(kW, kH, 0.5f, r->mutable_mono_left());
         SetMono(kW, kH, 0.5f, r->mutable_mono_right());
         r->mutable_mono_right()->mutable_data()->resize(10);
       },
       invalid, "mono_right.data: holds 10 bytes"},
      {"mono holding NaN",
       [&](StereoRequest* r) {
         SetMono(kW, kH, nan, r->mutable_mono_left());
         SetMono(kW, kH, 0.5f, r->mutable_mono_right());
       },
       invalid, "mono_left.data: holds NaN or Inf"},
      {"mono holding Inf",
       [&](StereoRequest* r) {
         SetMono(kW, kH, 0.5f, r->mutable_mono_left());
         SetMono(kW, kH, inf, r->mutable_mono_right());
       },
       invalid, "mono_right.data: holds NaN or Inf"},
      {"one mono map only",
       [](StereoRequest* r) { SetMono(kW, kH, 0.5f, r->mutable_mono_left()); }, invalid,
       "mono_right: missing"},
      {"iterations above the maximum",
       [](StereoRequest* r) { r->mutable_options()->set_iterations(257); }, invalid,
       "options.iterations: 257 exceeds the maximum 256"},
      {"iterations UINT32_MAX",
       [](StereoRequest* r) { r->mutable_options()->set_iterations(UINT32_MAX); }, invalid,
       "options.iterations"},
      {"unknown output",
       [](StereoRequest* r) { r->mutable_options()->add_outputs(depth::v1::Output(99)); },
       invalid, "options.outputs[0]: unknown value 99"},
      {"unknown encoding",
       [](StereoRequest* r) { r->mutable_options()->set_encoding(depth::v1::MapEncoding(-3)); },
       invalid, "options.encoding: unknown value -3"},
      {"NaN png16 scale",
       [&](StereoRequest* r) { r->mutable_options()->set_png16_scale(nan); }, invalid,
       "options.png16_scale"},
      {"negative focal_baseline",
       [](StereoRequest* r) { r->mutable_options()->set_focal_baseline(-1); }, invalid,
       "options.focal_baseline"},
      {"depth without focal_baseline",
       [](StereoRequest* r) { r->mutable_options()->add_outputs(depth::v1::OUTPUT_DEPTH); },
       invalid, "OUTPUT_DEPTH needs calibration or options.focal_baseline"},
  };
  for (const BadCase& c : cases) ExpectRejected(c);
}

TEST_F(BadInputTest, MessageOverTheSizeLimitIsResourceExhausted) {
  // 1 MiB limit (SetUp); 2 x 600x600x3 bytes of raw pixels is over it.
  const BadCase c{"oversized message",
                  [](StereoRequest* r) {
                    SetRaw(RandomRgb(600, 600, 1), r->mutable_left());
                    SetRaw(RandomRgb(600, 600, 2), r->mutable_right());
                  },
                  grpc::StatusCode::RESOURCE_EXHAUSTED, "larger than max"};
  ExpectRejected(c);
}

TEST_F(BadInputTest, OddSizesAreAnsweredWithMapsOfThatSize) {
  for (auto [w, h] : std::vector<std::pair<int, int>>{
           {31, 33}, {33, 31}, {17, 1}, {1, 17}, {2, 2}, {7, 5}, {199, 3}, {3, 199}}) {
    const std::string name = absl::StrCat(w, "x", h);
    ExpectAnswered(RawPair(w, h, w * h), w, h, name);
  }
}

// 1x1 is a valid image: SGBM answers it (a single pixel has no match, so
// disparity and confidence are 0).
TEST_F(BadInputTest, OnePixelPairIsAnsweredWithAHole) {
  StereoRequest request = RawPair(1, 1, 5);
  StereoResponse response;
  const grpc::Status s = server_->Stereo(request, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(response.disparity().data().size(), 4u);
  float d = -1, c = -1;
  std::memcpy(&d, response.disparity().data().data(), 4);
  std::memcpy(&c, response.confidence().data().data(), 4);
  EXPECT_EQ(d, 0.0f);
  EXPECT_EQ(c, 0.0f);
  EXPECT_TRUE(server_->Serving());
}

// What the server does with PNG variants: IMREAD_COLOR converts them all to
// 8-bit RGB (16-bit scaled down, alpha dropped, gray replicated), so they are
// answered, not rejected.
TEST_F(BadInputTest, SixteenBitGrayAndAlphaPngsAreConvertedToRgb) {
  cv::Mat rgb16(kH, kW, CV_16UC3), gray(kH, kW, CV_8UC1), bgra(kH, kW, CV_8UC4),
      gray16(kH, kW, CV_16UC1);
  cv::RNG rng(11);
  for (cv::Mat* m : {&rgb16, &gray, &bgra, &gray16}) rng.fill(*m, cv::RNG::UNIFORM, 0, 60000);
  for (const auto& [name, mat] : std::vector<std::pair<std::string, cv::Mat>>{
           {"16-bit RGB", rgb16}, {"gray", gray}, {"4-channel", bgra}, {"16-bit gray", gray16}}) {
    StereoRequest request;
    SetEncoded(EncodePng(mat), request.mutable_left());
    SetEncoded(EncodePng(mat), request.mutable_right());
    ExpectAnswered(request, kW, kH, name);
  }
  // Mixed variants of one size make a valid pair too.
  StereoRequest mixed;
  SetEncoded(EncodePng(rgb16), mixed.mutable_left());
  SetEncoded(EncodeJpeg(RandomRgb(kW, kH, 1)), mixed.mutable_right());
  ExpectAnswered(mixed, kW, kH, "16-bit PNG + JPEG");
}

TEST_F(BadInputTest, RawPaddedStrideAndGrayAreAccepted) {
  const cv::Mat left = RandomRgb(kW, kH, 1);
  StereoRequest request = RawPair(kW, kH, 1);
  const int stride = kW * 3 + 5;
  std::string padded;
  for (int y = 0; y < kH; ++y) {
    padded.append(reinterpret_cast<const char*>(left.ptr(y)), size_t(kW) * 3);
    padded.append(5, '\0');
  }
  request.mutable_left()->set_stride(stride);
  request.mutable_left()->set_data(padded);
  ExpectAnswered(request, kW, kH, "padded stride");
  padded.resize(padded.size() - 5);  // the last row's padding may be left out
  request.mutable_left()->set_data(padded);
  ExpectAnswered(request, kW, kH, "padded stride, short last row");

  StereoRequest gray = RawPair(kW, kH, 1);
  for (depth::v1::Image* image : {gray.mutable_left(), gray.mutable_right()}) {
    image->set_format(depth::v1::PIXEL_FORMAT_GRAY8);
    image->set_data(std::string(size_t(kW) * kH, '\x40'));
  }
  ExpectAnswered(gray, kW, kH, "gray8");
}

TEST_F(BadInputTest, EmptyStreamIsOkWithOnlyAStatsMessage) {
  grpc::ClientContext context;
  auto stream = server_->stub()->StreamStereo(&context);
  ASSERT_TRUE(stream->WritesDone());
  std::vector<StereoResponse> responses;
  StereoResponse r;
  while (stream->Read(&r)) responses.push_back(r);
  const grpc::Status s = stream->Finish();
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(responses.size(), 1u);
  EXPECT_TRUE(responses[0].has_stream_stats());
  EXPECT_EQ(responses[0].stream_stats().frames(), 0u);
  EXPECT_FALSE(responses[0].has_disparity());
  EXPECT_TRUE(server_->Serving());
}

// Runs a stream of `requests`; returns the final status and the responses.
grpc::Status RunStream(InProcessServer& server, const std::vector<StereoRequest>& requests,
                       std::vector<StereoResponse>* responses) {
  grpc::ClientContext context;
  auto stream = server.stub()->StreamStereo(&context);
  for (const StereoRequest& request : requests) {
    if (!stream->Write(request)) break;
  }
  stream->WritesDone();
  StereoResponse r;
  while (stream->Read(&r)) responses->push_back(r);
  return stream->Finish();
}

TEST_F(BadInputTest, StreamFrameChangingSizeIsInvalidArgument) {
  std::vector<StereoResponse> responses;
  const grpc::Status s = RunStream(
      *server_, {RawPair(kW, kH, 1, "a"), RawPair(kW, kH, 2, "b"), RawPair(kW + 2, kH, 3, "c")},
      &responses);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("frame 2: left: size 50x32 differs from the stream's 48x32"),
            std::string::npos)
      << s.error_message();
  for (const StereoResponse& r : responses) EXPECT_FALSE(r.has_stream_stats());
  EXPECT_TRUE(server_->Serving());
}

TEST_F(BadInputTest, StreamWithABadFrameFailsNamingTheFrame) {
  StereoRequest bad = RawPair(kW, kH, 2, "bad");
  bad.mutable_right()->mutable_data()->pop_back();
  std::vector<StereoResponse> responses;
  const grpc::Status s = RunStream(*server_, {RawPair(kW, kH, 1), bad}, &responses);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("frame 1: right.data"), std::string::npos)
      << s.error_message();
  EXPECT_TRUE(server_->Serving());
}

// The lines of the server's metrics that count computed batches.
std::string BatchCounts(InProcessServer& server) {
  std::string counts;
  for (absl::string_view line : absl::StrSplit(server.server().metrics().Serialize(), '\n')) {
    if (absl::StartsWith(line, "depth_batch_size_count")) absl::StrAppend(&counts, line, "\n");
  }
  return counts;
}

// A request whose raw maps cannot fit in max_message_bytes is refused with
// RESOURCE_EXHAUSTED before any compute; PNG16 maps, whose size is known only
// once compressed, are computed and fit here. The server keeps serving.
TEST(ResponseSizeTest, ResponseThatCannotFitIsRefusedBeforeCompute) {
  server::DepthServerOptions options = SgbmServerOptions();
  options.max_message_bytes = 100 << 10;
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  // Flat images compress to a tiny request; their two float maps are 200 KiB.
  const cv::Mat flat(160, 160, CV_8UC3, cv::Scalar(10, 20, 30));
  StereoRequest request;
  SetEncoded(EncodePng(flat), request.mutable_left());
  SetEncoded(EncodePng(flat), request.mutable_right());
  // Empty or not (warm-up runs outside the pools' batches), any computed
  // batch would change it.
  const std::string batches_before = BatchCounts(server);
  StereoResponse response;
  grpc::Status s = server.Stereo(request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("2 map(s) of 160x160 as MAP_ENCODING_FLOAT32"),
            std::string::npos)
      << s.error_message();
  EXPECT_EQ(BatchCounts(server), batches_before) << "the refused request was computed";
  EXPECT_TRUE(server.Serving());

  request.mutable_options()->set_encoding(depth::v1::MAP_ENCODING_PNG16);
  s = server.Stereo(request, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.disparity().width(), 160u);
  EXPECT_NE(BatchCounts(server), batches_before);
}

// libjpeg would pad a JPEG cut inside its entropy-coded scan with grey and
// only warn: the server refuses a JPEG without its end-of-image marker.
TEST_F(BadInputTest, JpegCutInsideItsScanIsRejected) {
  const std::string jpeg = EncodeJpeg(RandomRgb(kW, kH, 3));
  ExpectRejected({"JPEG cut in its scan",
                  [&](StereoRequest* r) { SetEncoded(jpeg.substr(0, jpeg.size() / 2), r->mutable_left()); },
                  grpc::StatusCode::INVALID_ARGUMENT, "end-of-image"});
}

}  // namespace
}  // namespace depth::testing

#include "server/codec/rectifier.h"

#include <opencv2/imgproc.hpp>

namespace depth::server {
namespace {

// Every number the tables depend on, bit for bit.
std::string CacheKey(const StereoCameraModel& model, int width, int height) {
  std::string key;
  auto put = [&key](const void* data, size_t bytes) {
    key.append(static_cast<const char*>(data), bytes);
  };
  put(&width, sizeof(width));
  put(&height, sizeof(height));
  put(model.k_left.val, sizeof(model.k_left.val));
  put(model.k_right.val, sizeof(model.k_right.val));
  for (const cv::Mat* d : {&model.d_left, &model.d_right}) {
    const int n = int(d->total());
    put(&n, sizeof(n));
    put(d->ptr<double>(), n * sizeof(double));
  }
  put(&model.lens, sizeof(model.lens));
  put(model.rotation.val, sizeof(model.rotation.val));
  put(model.translation.val, sizeof(model.translation.val));
  return key;
}

}  // namespace

size_t RectificationTables::bytes() const {
  size_t total = 0;
  for (const cv::Mat* m : {&left_map1, &left_map2, &right_map1, &right_map2}) {
    total += m->total() * m->elemSize();
  }
  return total;
}

absl::StatusOr<std::shared_ptr<const RectificationTables>> BuildRectificationTables(
    const StereoCameraModel& model, int width, int height) {
  absl::StatusOr<RectifiedGeometry> geometry = RectifiedGeometryOf(model, width, height);
  if (!geometry.ok()) return geometry.status();
  auto tables = std::make_shared<RectificationTables>();
  tables->geometry = *geometry;
  const cv::Size size(width, height);
  wire::UndistortRectifyMap(model.lens, model.k_left, model.d_left, geometry->r1, geometry->p1,
                            size, CV_16SC2, &tables->left_map1, &tables->left_map2);
  wire::UndistortRectifyMap(model.lens, model.k_right, model.d_right, geometry->r2, geometry->p2,
                            size, CV_16SC2, &tables->right_map1, &tables->right_map2);
  return std::shared_ptr<const RectificationTables>(std::move(tables));
}

cv::Mat RectifyView(const RectificationTables& tables, StereoView view, const cv::Mat& raw) {
  const bool left = view == StereoView::kLeft;
  cv::Mat out;
  cv::remap(raw, out, left ? tables.left_map1 : tables.right_map1,
            left ? tables.left_map2 : tables.right_map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar::all(0));
  return out;
}

Rectifier::Rectifier(Options options) : cache_([&] {
        TableCache::Options cache;
        cache.max_entries = options.max_entries;
        cache.max_bytes = options.max_bytes;
        cache.bytes_of = [](const std::shared_ptr<const RectificationTables>& tables) {
          return tables->bytes();
        };
        cache.on_event = std::move(options.on_event);
        return cache;
      }()) {}

absl::StatusOr<std::shared_ptr<const RectificationTables>> Rectifier::Tables(
    const StereoCameraModel& model, int width, int height) {
  std::string key = CacheKey(model, width, height);
  {
    absl::MutexLock lock(&mu_);
    if (const auto* found = cache_.Find(key)) return *found;
  }
  absl::StatusOr<std::shared_ptr<const RectificationTables>> built =
      BuildRectificationTables(model, width, height);
  if (!built.ok()) return built.status();
  absl::MutexLock lock(&mu_);
  // Another caller may have built the same tables meanwhile: then its copy
  // is kept and shared.
  return cache_.InsertIfAbsent(std::move(key), *std::move(built));
}

size_t Rectifier::size() const {
  absl::MutexLock lock(&mu_);
  return cache_.size();
}

}  // namespace depth::server

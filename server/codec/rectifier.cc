#include "server/codec/rectifier.h"

#include <opencv2/calib3d.hpp>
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
  cv::initUndistortRectifyMap(cv::Mat(model.k_left), model.d_left, cv::Mat(geometry->r1),
                              cv::Mat(geometry->p1), size, CV_16SC2, tables->left_map1,
                              tables->left_map2);
  cv::initUndistortRectifyMap(cv::Mat(model.k_right), model.d_right, cv::Mat(geometry->r2),
                              cv::Mat(geometry->p2), size, CV_16SC2, tables->right_map1,
                              tables->right_map2);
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

absl::StatusOr<std::shared_ptr<const RectificationTables>> Rectifier::Tables(
    const StereoCameraModel& model, int width, int height) {
  std::string key = CacheKey(model, width, height);
  std::shared_ptr<const RectificationTables> hit;
  {
    absl::MutexLock lock(&mu_);
    if (auto it = index_.find(key); it != index_.end()) {
      entries_.splice(entries_.begin(), entries_, it->second);
      hit = it->second->second;
    }
  }
  Notify(hit ? CacheEvent::kHit : CacheEvent::kMiss);
  if (hit) return hit;
  absl::StatusOr<std::shared_ptr<const RectificationTables>> built =
      BuildRectificationTables(model, width, height);
  if (!built.ok()) return built.status();

  int evictions = 0;
  std::shared_ptr<const RectificationTables> kept;
  {
    absl::MutexLock lock(&mu_);
    if (auto it = index_.find(key); it != index_.end()) {
      // Another caller built the same tables meanwhile: share its copy.
      kept = it->second->second;
    } else {
      kept = *built;
      entries_.emplace_front(std::move(key), kept);
      index_[entries_.front().first] = entries_.begin();
      bytes_ += kept->bytes();
      while (entries_.size() > 1 &&
             (entries_.size() > options_.max_entries || bytes_ > options_.max_bytes)) {
        bytes_ -= entries_.back().second->bytes();
        index_.erase(entries_.back().first);
        entries_.pop_back();
        ++evictions;
      }
    }
  }
  for (int i = 0; i < evictions; ++i) Notify(CacheEvent::kEviction);
  return kept;
}

size_t Rectifier::size() const {
  absl::MutexLock lock(&mu_);
  return entries_.size();
}

}  // namespace depth::server

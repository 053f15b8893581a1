// crop_image IN OUT X Y W H: writes the W x H crop of IN at (X, Y) to OUT.
// scripts/load_test.sh uses it to make a small stereo pair from Aloe.
#include <cstdio>
#include <cstdlib>

#include <opencv2/imgcodecs.hpp>

int main(int argc, char** argv) {
  if (argc != 7) {
    std::fprintf(stderr, "usage: crop_image IN OUT X Y W H\n");
    return 2;
  }
  const cv::Mat image = cv::imread(argv[1], cv::IMREAD_UNCHANGED);
  const cv::Rect rect(std::atoi(argv[3]), std::atoi(argv[4]), std::atoi(argv[5]), std::atoi(argv[6]));
  if (image.empty() || (rect & cv::Rect(0, 0, image.cols, image.rows)) != rect || rect.empty()) {
    std::fprintf(stderr, "crop_image: cannot read %s or crop it to that rectangle\n", argv[1]);
    return 1;
  }
  return cv::imwrite(argv[2], image(rect)) ? 0 : 1;
}

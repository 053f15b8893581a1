// JPEG files with an EXIF orientation, for the tests of how it is honoured.
#ifndef DEPTH_TESTS_SERVER_CODEC_EXIF_JPEG_H_
#define DEPTH_TESTS_SERVER_CODEC_EXIF_JPEG_H_

#include <cstdint>
#include <string>

namespace depth::server::testing {

// `jpeg` with an EXIF APP1 segment (little-endian TIFF, one IFD entry)
// saying `orientation` (3 = rotated 180 degrees, 6 = 90 clockwise).
inline std::string WithExifOrientation(const std::string& jpeg, uint16_t orientation) {
  std::string tiff("II*\0\x08\0\0\0", 8);
  const unsigned char entry[] = {1, 0,  0x12, 0x01, 3, 0, 1, 0, 0, 0,
                                 static_cast<unsigned char>(orientation), 0, 0, 0, 0, 0, 0, 0};
  tiff.append(reinterpret_cast<const char*>(entry), sizeof(entry));
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  const size_t length = payload.size() + 2;
  std::string app1("\xFF\xE1", 2);
  app1 += char(length >> 8);
  app1 += char(length & 0xFF);
  return jpeg.substr(0, 2) + app1 + payload + jpeg.substr(2);
}

}  // namespace depth::server::testing

#endif  // DEPTH_TESTS_SERVER_CODEC_EXIF_JPEG_H_

// Float images and their files. Pixels are interleaved, row-major, values in
// [0, 1] for colour; OpenCV and OpenEXR stay inside the .cc files.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"

namespace ugs {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> data;  // (y * width + x) * channels + c

  Image() = default;
  Image(int w, int h, int c) : width(w), height(h), channels(c), data(std::size_t(w) * h * c, 0.f) {}
  float& at(int x, int y, int c) { return data[(std::size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return data[(std::size_t(y) * width + x) * channels + c]; }
};

// Caps on what an image file may claim, checked before anything is decoded
// (docs/formats.md): the size caps of a camera (kMaxImageSide,
// kMaxImagePixels) for every image; for a PNG, the pixel bytes its IHDR
// claims at most kMaxPngExpansion times the file's size (deflate cannot expand
// more, so a larger claim is a decompression bomb or a lie); for an EXR, at
// most kMaxExrChannels channels and float pixel bytes at most
// kMaxExrExpansion times the file's size (ZIP compression of a constant
// picture reaches about 1000), and a single-part header of at most
// kMaxExrHeaderBytes whose every attribute fits in it (walked before OpenEXR
// allocates from the attribute sizes).
inline constexpr long long kMaxPngExpansion = 1040;
inline constexpr int kMaxExrChannels = 64;
inline constexpr long long kMaxExrExpansion = 4096;
inline constexpr std::size_t kMaxExrHeaderBytes = std::size_t{1} << 20;

// PNG/JPEG (8 or 16 bit; PNM too) -> RGB (3 channels) or grey (1) in [0, 1].
// Throws FormatError if missing, of another format (by its first bytes,
// whatever its name), unreadable, or beyond the caps above.
Image ReadImage(const std::string& path);
// 1 or 3 channels (4: RGBA), clamped to [0, 1], 8-bit PNG.
void WritePng(const std::string& path, const Image& image);

// A named single-channel float layer for EXR files.
struct ExrChannel {
  std::string name;
  std::vector<float> values;  // width * height
};
// Writes a scanline EXR with FLOAT channels (ZIP compression).
void WriteExr(const std::string& path, int width, int height, const std::vector<ExrChannel>& channels);
// Reads every channel of an EXR as float.
std::vector<ExrChannel> ReadExr(const std::string& path, int* width, int* height);

// Resamples a distorted image to camera.WithoutDistortion() (bilinear), the
// same size, fx, fy, cx, cy: each output pixel samples the input at
// camera.Distort of its ray, so it honours either model (radial-tangential
// with the rational terms, fisheye). The same map as OpenCV's
// initUndistortRectifyMap (or cv::fisheye's) with R = I and new K = K.
Image UndistortImage(const Image& image, const PinholeCamera& camera);

// Resize: area averaging when shrinking, bilinear when enlarging.
Image ResizeImage(const Image& image, int new_width, int new_height);

}  // namespace ugs

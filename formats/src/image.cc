#include "ugs/formats/image.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>

#include "ugs/formats/error.h"

namespace ugs {
namespace {

void CheckImage(const Image& image, const char* caller) {
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
      image.data.size() != std::size_t(image.width) * image.height * image.channels) {
    throw std::invalid_argument(std::string(caller) + ": inconsistent image " +
                                std::to_string(image.width) + "x" + std::to_string(image.height) +
                                "x" + std::to_string(image.channels) + " with " +
                                std::to_string(image.data.size()) + " values");
  }
}

// A cv::Mat header over the image's pixels, for OpenCV calls that only read
// them (OpenCV has no const Mat constructor from a pointer).
cv::Mat ReadOnlyMat(const Image& image) {
  return cv::Mat(image.height, image.width, CV_32FC(image.channels),
                 const_cast<float*>(image.data.data()));
}

Image FromMat(const cv::Mat& mat) {
  CV_Assert(mat.depth() == CV_32F && mat.isContinuous());
  Image image(mat.cols, mat.rows, mat.channels());
  std::copy_n(mat.ptr<float>(), image.data.size(), image.data.data());
  return image;
}

// Drops alpha (and the alpha of grey + alpha) and reorders BGR to RGB.
cv::Mat ToGreyOrRgb(const cv::Mat& decoded, const std::string& path) {
  cv::Mat out;
  switch (decoded.channels()) {
    case 1:
      return decoded;
    case 2:
      cv::extractChannel(decoded, out, 0);
      return out;
    case 3:
      cv::cvtColor(decoded, out, cv::COLOR_BGR2RGB);
      return out;
    case 4:
      cv::cvtColor(decoded, out, cv::COLOR_BGRA2RGB);
      return out;
    default:
      throw FormatError(path, "channels",
                        std::to_string(decoded.channels()) + " channels are not supported");
  }
}

double UnitScale(int depth, const std::string& path) {
  switch (depth) {
    case CV_8U:
      return 1.0 / 255;
    case CV_16U:
      return 1.0 / 65535;
    case CV_32F:
      return 1.0;
    default:
      throw FormatError(
          path, "depth",
          "pixel type " + cv::typeToString(depth) + " is not supported (8 or 16 bit, or float)");
  }
}

// Bilinear sample of every channel at (u, v) into out. Samples inside the
// image area [-0.5, W - 0.5] x [-0.5, H - 0.5] use the nearest pixels there
// (edge pixels extend to the border); outside it they are 0.
void SampleBilinear(const Image& image, double u, double v, float* out) {
  if (!(u >= -0.5 && u <= image.width - 0.5 && v >= -0.5 && v <= image.height - 0.5)) {
    std::fill_n(out, image.channels, 0.f);
    return;
  }
  const double x0 = std::floor(u), y0 = std::floor(v);
  const float wx = float(u - x0), wy = float(v - y0);
  const int xa = std::max(int(x0), 0), xb = std::min(int(x0) + 1, image.width - 1);
  const int ya = std::max(int(y0), 0), yb = std::min(int(y0) + 1, image.height - 1);
  const float* const p00 = &image.data[(std::size_t(ya) * image.width + xa) * image.channels];
  const float* const p01 = &image.data[(std::size_t(ya) * image.width + xb) * image.channels];
  const float* const p10 = &image.data[(std::size_t(yb) * image.width + xa) * image.channels];
  const float* const p11 = &image.data[(std::size_t(yb) * image.width + xb) * image.channels];
  for (int c = 0; c < image.channels; ++c) {
    const float top = p00[c] + wx * (p01[c] - p00[c]);
    const float bottom = p10[c] + wx * (p11[c] - p10[c]);
    out[c] = top + wy * (bottom - top);
  }
}

}  // namespace

Image ReadImage(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw FormatError(path, "file", "does not exist");
  // UNCHANGED keeps 16-bit depth; it also ignores EXIF orientation, which is
  // what the camera intrinsics (made from the stored pixel grid) expect.
  cv::Mat decoded;
  try {
    decoded = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw FormatError(path, "file", std::string("cannot be decoded: ") + e.what());
  }
  if (decoded.empty()) throw FormatError(path, "file", "cannot be decoded as an image");
  const double scale = UnitScale(decoded.depth(), path);
  cv::Mat unit;
  ToGreyOrRgb(decoded, path).convertTo(unit, CV_32F, scale);
  return FromMat(unit);
}

void WritePng(const std::string& path, const Image& image) {
  CheckImage(image, "WritePng");
  if (image.channels != 1 && image.channels != 3 && image.channels != 4) {
    throw std::invalid_argument("WritePng: " + std::to_string(image.channels) +
                                " channels (1, 3 or 4 supported)");
  }
  cv::Mat bytes;
  // convertTo saturates to [0, 255] and rounds, which clamps [0, 1].
  ReadOnlyMat(image).convertTo(bytes, CV_8U, 255.0);
  if (image.channels == 3) cv::cvtColor(bytes, bytes, cv::COLOR_RGB2BGR);
  if (image.channels == 4) cv::cvtColor(bytes, bytes, cv::COLOR_RGBA2BGRA);
  bool written = false;
  try {
    written = cv::imwrite(path, bytes);
  } catch (const cv::Exception& e) {
    throw FormatError(path, "file", std::string("PNG write failed: ") + e.what());
  }
  if (!written) throw FormatError(path, "file", "PNG write failed");
}

void WriteExr(const std::string& path, int width, int height,
              const std::vector<ExrChannel>& channels) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("WriteExr: invalid size " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  if (channels.empty()) throw std::invalid_argument("WriteExr: no channels");
  std::set<std::string> names;
  for (const ExrChannel& channel : channels) {
    if (channel.name.empty() || !names.insert(channel.name).second) {
      throw std::invalid_argument("WriteExr: channel names must be unique and non-empty (\"" +
                                  channel.name + "\")");
    }
    if (channel.values.size() != std::size_t(width) * height) {
      throw std::invalid_argument("WriteExr: channel " + channel.name + " has " +
                                  std::to_string(channel.values.size()) + " values for " +
                                  std::to_string(width) + "x" + std::to_string(height));
    }
  }
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer frame_buffer;
    for (const ExrChannel& channel : channels) {
      header.channels().insert(channel.name, Imf::Channel(Imf::FLOAT));
      // OpenEXR's Slice takes a mutable char* even for writing.
      char* const base = const_cast<char*>(reinterpret_cast<const char*>(channel.values.data()));
      frame_buffer.insert(channel.name,
                          Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * width));
    }
    Imf::OutputFile file(path.c_str(), header);
    file.setFrameBuffer(frame_buffer);
    file.writePixels(height);
  } catch (const std::exception& e) {
    throw FormatError(path, "exr", std::string("write failed: ") + e.what());
  }
}

// Channels come back in the file's order, which OpenEXR keeps sorted by name.
std::vector<ExrChannel> ReadExr(const std::string& path, int* width, int* height) {
  if (width == nullptr || height == nullptr) {
    throw std::invalid_argument("ReadExr: null width or height");
  }
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i window = file.header().dataWindow();
    const int w = window.max.x - window.min.x + 1;
    const int h = window.max.y - window.min.y + 1;
    std::vector<ExrChannel> channels;
    Imf::FrameBuffer frame_buffer;
    const Imf::ChannelList& list = file.header().channels();
    for (auto it = list.begin(); it != list.end(); ++it) {
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1) {
        throw FormatError(path, it.name(), "subsampled channels are not supported");
      }
      channels.push_back({it.name(), std::vector<float>(std::size_t(w) * h)});
    }
    // Slices point into the vectors: insert them only once channels stops
    // growing.
    for (ExrChannel& channel : channels) {
      frame_buffer.insert(channel.name, Imf::Slice::Make(Imf::FLOAT, channel.values.data(), window,
                                                         sizeof(float), sizeof(float) * w));
    }
    file.setFrameBuffer(frame_buffer);
    file.readPixels(window.min.y, window.max.y);
    *width = w;
    *height = h;
    return channels;
  } catch (const FormatError&) {
    throw;
  } catch (const std::exception& e) {
    throw FormatError(path, "exr", std::string("read failed: ") + e.what());
  }
}

// For each pixel of the undistorted camera: its ray, distorted with our own
// model (so this is exactly consistent with PinholeCamera::Project), sampled
// bilinearly from the input.
Image UndistortImage(const Image& image, const PinholeCamera& camera) {
  CheckImage(image, "UndistortImage");
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw std::invalid_argument("UndistortImage: " + problem);
  }
  if (image.width != camera.width || image.height != camera.height) {
    throw std::invalid_argument("UndistortImage: image is " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + ", camera " +
                                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  if (camera.distortion.IsZero()) return image;
  Image out(image.width, image.height, image.channels);
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      const Eigen::Vector2d ray((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy);
      const Eigen::Vector2d d = camera.Distort(ray);
      const double u = camera.fx * d.x() + camera.cx;
      const double v = camera.fy * d.y() + camera.cy;
      SampleBilinear(image, u, v, &out.at(x, y, 0));
    }
  }
  return out;
}

Image ResizeImage(const Image& image, int new_width, int new_height) {
  CheckImage(image, "ResizeImage");
  if (new_width <= 0 || new_height <= 0) {
    throw std::invalid_argument("ResizeImage: invalid size " + std::to_string(new_width) + "x" +
                                std::to_string(new_height));
  }
  // Area averaging avoids aliasing when shrinking; it degenerates to
  // nearest-neighbour when enlarging, where bilinear is the right choice.
  const bool shrinking = new_width <= image.width && new_height <= image.height;
  cv::Mat resized;
  cv::resize(ReadOnlyMat(image), resized, cv::Size(new_width, new_height), 0, 0,
             shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
  return FromMat(resized);
}

}  // namespace ugs

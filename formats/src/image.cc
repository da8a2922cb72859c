#include "ugs/formats/image.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <utility>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string_view>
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

// "<width>x<height>" is refused when a camera of that size would be.
void CheckImageSize(long long width, long long height, const std::string& path, const std::string& field) {
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (width <= 0 || height <= 0) throw FormatError(path, field, "image size " + size + " is empty");
  if (width > kMaxImageSide || height > kMaxImageSide || width * height > kMaxImagePixels) {
    throw FormatError(path, field,
                      "image size " + size + " is beyond the caps (width and height at most " +
                          std::to_string(kMaxImageSide) + ", at most " + std::to_string(kMaxImagePixels) +
                          " pixels)");
  }
}

std::uintmax_t FileSize(const std::string& path) {
  std::error_code error;
  const std::uintmax_t size = std::filesystem::file_size(path, error);
  if (error) throw FormatError(path, "file", "cannot get size: " + error.message());
  return size;
}

// cv::imread picks its decoder by the file's content, not its name, and
// Debian's OpenCV carries decoders (GDCM's DICOM among them) that abort the
// process on malformed input rather than fail: a 132-byte file with "DICM"
// at byte 128 reached an assertion in GDCM (found by fuzz_png). So only the
// formats photos come in reach it: PNG, JPEG, and binary or ASCII PNM (P1-P6,
// which the tests write byte by byte).
void CheckSignature(const std::string& path) {
  constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  unsigned char head[8] = {};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(head), sizeof(head));
  const std::streamsize n = in.gcount();
  const bool png = n == 8 && std::equal(kPng, kPng + 8, head);
  const bool jpeg = n >= 3 && head[0] == 0xff && head[1] == 0xd8 && head[2] == 0xff;
  const bool pnm = n >= 2 && head[0] == 'P' && head[1] >= '1' && head[1] <= '6';
  if (png || jpeg || pnm) return;
  std::string hex;
  for (std::streamsize i = 0; i < n; ++i) {
    constexpr char kDigits[] = "0123456789abcdef";
    hex += std::string(i ? " " : "") + kDigits[head[i] >> 4] + kDigits[head[i] & 15];
  }
  throw FormatError(path, "signature",
                    "not a PNG, JPEG or PNM file (first bytes: " + (hex.empty() ? std::string("none") : hex) + ")");
}

// A PNG's IHDR (the first chunk, which the format requires) is checked
// before OpenCV decodes anything: its size against the caps, its pixel bytes
// against what deflate can expand the file to. Other formats are left to
// OpenCV's own limits and checked once decoded.
void CheckPngHeader(const std::string& path) {
  constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  unsigned char head[33] = {};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(head), sizeof(head));
  if (in.gcount() < 8 || !std::equal(kSignature, kSignature + 8, head)) return;  // not a PNG
  if (in.gcount() < std::streamsize(sizeof(head)) || std::string_view(reinterpret_cast<char*>(head + 12), 4) != "IHDR") {
    throw FormatError(path, "IHDR", "missing or truncated (it must be the first chunk)");
  }
  const auto be32 = [&](int at) {
    return (std::uint32_t(head[at]) << 24) | (std::uint32_t(head[at + 1]) << 16) | (std::uint32_t(head[at + 2]) << 8) |
           std::uint32_t(head[at + 3]);
  };
  const long long width = be32(16), height = be32(20);
  CheckImageSize(width, height, path, "IHDR");
  // Colour type 6 (RGBA) of 16-bit samples is the largest: 8 bytes a pixel.
  const int bit_depth = head[24], colour_type = head[25];
  const int samples = colour_type == 6 ? 4 : colour_type == 2 ? 3 : colour_type == 4 ? 2 : 1;
  const long long bytes = width * height * samples * std::max(bit_depth, 8) / 8;
  const std::uintmax_t file_size = FileSize(path);
  if (bytes > kMaxPngExpansion * static_cast<long long>(std::min<std::uintmax_t>(file_size, 1ULL << 40))) {
    throw FormatError(path, "IHDR",
                      "image size " + std::to_string(width) + "x" + std::to_string(height) + " needs " +
                          std::to_string(bytes) + " bytes but the file has " + std::to_string(file_size) +
                          " (deflate expands at most " + std::to_string(kMaxPngExpansion) +
                          " times): a decompression bomb or a corrupt header");
  }
}

// OpenEXR's header reader allocates each attribute from the 32-bit size it
// reads (an unknown type up to 2 GiB, zero-filled) before anything can check
// it. So the header is walked first: magic, a single-part file, then each
// attribute (name, type, size) with its size against the bytes left in the
// file, up to the empty name that ends the header, within kMaxExrHeaderBytes.
void CheckExrHeader(const std::string& path, std::uintmax_t file_size) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes(static_cast<std::size_t>(std::min<std::uintmax_t>(file_size, kMaxExrHeaderBytes)), '\0');
  in.read(bytes.data(), std::streamsize(bytes.size()));
  bytes.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  if (bytes.size() < 8 || bytes.compare(0, 4, "\x76\x2f\x31\x01") != 0) {
    throw FormatError(path, "magic", "not an OpenEXR file");
  }
  const auto flags = static_cast<unsigned char>(bytes[5]);
  if (flags & 0x10) throw FormatError(path, "version", "multi-part EXR files are not supported");
  std::size_t pos = 8;
  const auto text = [&](const char* what) {
    const std::size_t end = bytes.find('\0', pos);
    if (end == std::string::npos) {
      throw FormatError(path, "header",
                        std::string("attribute ") + what + " runs past the first " +
                            std::to_string(bytes.size()) + " bytes (headers are read up to " +
                            std::to_string(kMaxExrHeaderBytes) + ")");
    }
    std::string value = bytes.substr(pos, end - pos);
    pos = end + 1;
    return value;
  };
  const auto le32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
    return v;
  };
  std::optional<std::pair<long long, long long>> size;  // dataWindow's width and height
  long long channels = 0;
  while (true) {
    const std::string name = text("name");
    if (name.empty()) break;
    const std::string type = text("type");
    if (bytes.size() - pos < 4) throw FormatError(path, name, "attribute size truncated");
    const std::uint32_t bytes_left = std::uint32_t(std::min<std::size_t>(bytes.size() - pos - 4, UINT32_MAX));
    const std::uint32_t attribute_bytes = le32(pos);
    pos += 4;
    if (attribute_bytes > bytes_left) {
      throw FormatError(path, name,
                        "attribute of " + std::to_string(attribute_bytes) + " bytes, but only " +
                            std::to_string(bytes_left) + " remain in the header");
    }
    if (name == "dataWindow" && type == "box2i" && attribute_bytes == 16) {
      const auto at = [&](int k) { return static_cast<long long>(static_cast<std::int32_t>(le32(pos + 4 * k))); };
      size = std::make_pair(at(2) - at(0) + 1, at(3) - at(1) + 1);
    }
    if (name == "channels" && type == "chlist") {  // entries: name NUL, 16 bytes; a NUL ends the list
      for (std::size_t c = pos; c < pos + attribute_bytes && bytes[c] != '\0'; ++channels) {
        c = bytes.find('\0', c);
        if (c == std::string::npos || c >= pos + attribute_bytes) break;
        c += 1 + 16;
      }
    }
    pos += attribute_bytes;
  }
  if (!size) throw FormatError(path, "dataWindow", "missing (a box2i attribute of 16 bytes)");
  const auto [width, height] = *size;
  CheckImageSize(width, height, path, "dataWindow");
  if (channels > kMaxExrChannels) {
    throw FormatError(path, "channels",
                      std::to_string(channels) + " channels (at most " + std::to_string(kMaxExrChannels) + ")");
  }
  const long long pixel_bytes = width * height * channels * static_cast<long long>(sizeof(float));
  if (pixel_bytes > kMaxExrExpansion * static_cast<long long>(std::min<std::uintmax_t>(file_size, 1ULL << 40))) {
    throw FormatError(path, "dataWindow",
                      "image size " + std::to_string(width) + "x" + std::to_string(height) + " with " +
                          std::to_string(channels) + " channels needs " + std::to_string(pixel_bytes) +
                          " bytes but the file has " + std::to_string(file_size) + " (at most " +
                          std::to_string(kMaxExrExpansion) + " times the file)");
  }
}

}  // namespace

Image ReadImage(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw FormatError(path, "file", "does not exist");
  CheckSignature(path);
  CheckPngHeader(path);
  // UNCHANGED keeps 16-bit depth; it also ignores EXIF orientation, which is
  // what the camera intrinsics (made from the stored pixel grid) expect.
  cv::Mat decoded;
  try {
    decoded = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw FormatError(path, "file", std::string("cannot be decoded: ") + e.what());
  }
  if (decoded.empty()) throw FormatError(path, "file", "cannot be decoded as an image");
  CheckImageSize(decoded.cols, decoded.rows, path, "size");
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
  // OpenEXR's own header check then refuses larger data windows before it
  // sizes its line offset tables.
  static std::once_flag exr_caps;
  std::call_once(exr_caps, [] {
    Imf::Header::setMaxImageSize(kMaxImageSide, kMaxImageSide);
    Imf::Header::setMaxTileSize(kMaxImageSide, kMaxImageSide);
  });
  const std::uintmax_t file_size = FileSize(path);
  CheckExrHeader(path, file_size);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i window = file.header().dataWindow();
    const long long wide = static_cast<long long>(window.max.x) - window.min.x + 1;
    const long long high = static_cast<long long>(window.max.y) - window.min.y + 1;
    CheckImageSize(wide, high, path, "dataWindow");
    const int w = int(wide), h = int(high);
    std::vector<ExrChannel> channels;
    Imf::FrameBuffer frame_buffer;
    const Imf::ChannelList& list = file.header().channels();
    long long num_channels = 0;
    for (auto it = list.begin(); it != list.end(); ++it) ++num_channels;
    // The header walk counted the same list; a disagreement means OpenEXR
    // parsed something else than was checked.
    if (num_channels > kMaxExrChannels) {
      throw FormatError(path, "channels",
                        std::to_string(num_channels) + " channels (at most " + std::to_string(kMaxExrChannels) + ")");
    }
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

// Linear radiance images as 32-bit float EXR (OpenEXR 3). The only file that
// includes OpenEXR, so it stays a private dependency out of every header.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStdIO.h>
#include <ImfStringAttribute.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>

#include "io/atomic_file.h"
#include "io/image.h"
#include "util/error.h"
#include "util/text_file.h"

namespace penumbra {
namespace {

static_assert(sizeof(Rgb) == 3 * sizeof(float), "Rgb must be three packed floats for the EXR slices");

const char* const kChannels[3] = {"R", "G", "B"};

void check_writable(const std::string& path, const Image& image) {
  check_image_shape(path, image);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (const Rgb& c = image.at(x, y); !c.finite())
        throw RunError(path + ": pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                       ") is not finite (" + std::to_string(c.r) + ", " + std::to_string(c.g) + ", " +
                       std::to_string(c.b) + ")");
}

/// Slices for R, G, B into interleaved Rgb pixels; `origin` is the pixel at
/// the data window's minimum corner. OpenEXR addresses pixel (x, y) as
/// base + x*xs + y*ys with absolute x and y; Slice::Make takes the base back
/// from the origin in integer arithmetic (a window far from 0, which a file
/// may claim, put the pointer arithmetic out of range here before).
Imf::FrameBuffer rgb_frame_buffer(const Rgb* origin, const Imath::Box2i& window, int width) {
  Imf::FrameBuffer fb;
  const std::size_t xs = sizeof(Rgb), ys = sizeof(Rgb) * std::size_t(width);
  for (int c = 0; c < 3; ++c)
    fb.insert(kChannels[c], Imf::Slice::Make(Imf::FLOAT, reinterpret_cast<const char*>(origin) + std::size_t(c) * sizeof(float), window, xs, ys));
  return fb;
}

/// Writes through our own std::ofstream: ~OutputFile swallows errors while it
/// writes the offset table, so the stream state is the reliable witness of a
/// short write (full disk).
void write_exr_file(const std::string& path, const std::string& tmp, const Image& image) {
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw RunError(path + ": cannot open " + tmp + ": " + std::strerror(errno));
  try {
    Imf::StdOFStream stream(out, tmp.c_str());
    Imf::Header header(image.width, image.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    for (const char* name : kChannels) header.channels().insert(name, Imf::Channel(Imf::FLOAT));
    for (const auto& [key, value] : image.metadata) header.insert(key, Imf::StringAttribute(value));
    Imf::OutputFile file(stream, header);
    file.setFrameBuffer(rgb_frame_buffer(image.pixels.data(), header.dataWindow(), image.width));
    file.writePixels(image.height);
  } catch (const std::exception& e) {
    throw RunError(path + ": EXR write failed: " + e.what());
  }
  out.close();
  if (out.fail()) throw RunError(path + ": EXR write failed: " + std::strerror(errno));
}

/// The bytes of an EXR header that OpenEXR 3 reads before any pixel, and
/// what it allocates from the header's own claims (Header::readFrom): an
/// attribute's value is read by its type's fixed size, by its content (a
/// channel list: names up to an empty one, each followed by 16 bytes), as a
/// preview image (a width and a height, then 4 bytes for each pixel they
/// claim, allocated first), or by the size the attribute states (strings,
/// vectors, types it does not know). Every such claim must fit in what is
/// left of the file: OpenEXR allocates it first and only then finds the
/// file short (a 947-byte file claiming a 1.9 GB string resized a string to
/// it; a claimed preview of 65535 x 65535 pixels would fill 17 GB).
class ExrHeaderWalk {
 public:
  ExrHeaderWalk(const std::string& path, std::string head, std::uint64_t file_size)
      : path_(path), head_(std::move(head)), file_size_(file_size) {}

  /// Walks every header (several in a multi-part file); stops quietly where
  /// OpenEXR would refuse the file itself (no magic number, a name without
  /// its NUL, a negative size) or past the bytes read.
  void check() {
    if (head_.size() < 8 || u32(0) != 20000630) return;
    const bool multipart = u32(4) & 0x1000;
    at_ = 8;
    do {
      if (!walk_header()) return;
    } while (multipart && at_ < head_.size() && head_[at_] != 0);
  }

 private:
  std::uint32_t u32(std::size_t at) const {
    std::uint32_t v = 0;  // little-endian
    for (std::size_t k = 0; k < 4; ++k) v |= std::uint32_t(static_cast<unsigned char>(head_[at + k])) << (8 * k);
    return v;
  }
  /// The NUL-terminated name at at_ (OpenEXR reads at most 255 characters);
  /// false when there is none.
  bool name(std::string& out) {
    const std::size_t end = head_.find('\0', at_);
    if (end == std::string::npos || end - at_ > 255) return false;
    out = head_.substr(at_, end - at_);
    at_ = end + 1;
    return true;
  }
  /// One header's attributes, up to the empty name that ends it.
  bool walk_header() {
    for (std::string attribute, type;;) {
      start_ = at_;
      if (!name(attribute)) return false;
      if (attribute.empty()) return true;
      if (!name(type) || at_ + 4 > head_.size() || std::int32_t(u32(at_)) < 0) return false;
      const std::uint32_t size = u32(at_);
      at_ += 4;
      if (!value(attribute, type, size)) return false;
    }
  }
  /// Steps over one value as OpenEXR reads it, refusing a claim beyond the file.
  bool value(const std::string& attribute, const std::string& type, std::uint32_t size) {
    if (type == "chlist") return channel_list();
    if (attribute == "dataWindow" && type == "box2i" && at_ + 16 <= head_.size()) check_window();
    if (const std::size_t fixed = fixed_size(type)) {
      at_ += fixed;
      return at_ <= head_.size();
    }
    std::uint64_t claim = size;
    if (type == "preview") {
      if (at_ + 8 > head_.size()) return false;
      claim = 8 + 4 * std::uint64_t(u32(at_)) * u32(at_ + 4);
    }
    if (claim > file_size_ - std::min<std::uint64_t>(file_size_, at_))
      throw InputError(path_, 0, "EXR attribute '" + attribute + "' (" + type + ") at byte " + std::to_string(start_) +
                                     " claims " + std::to_string(claim) + " bytes; the file has " +
                                     std::to_string(file_size_ - std::min<std::uint64_t>(file_size_, at_)) +
                                     " left: it is truncated or corrupt");
    at_ += claim;
    return at_ <= head_.size();
  }
  /// The data window's size, before OpenEXR sizes its tables of lines and
  /// chunks by it (a kilobyte claiming 2^30 lines asked for 8 GB there).
  void check_window() const {
    const auto coord = [&](std::size_t k) { return (long long)std::int32_t(u32(at_ + 4 * k)); };
    const long long w = coord(2) - coord(0) + 1, h = coord(3) - coord(1) + 1;
    if (w <= 0 || h <= 0 || w > kMaxImagePixels || h > kMaxImagePixels || w * h > kMaxImagePixels)
      throw InputError(path_, 0, "unsupported image size " + std::to_string(w) + "x" + std::to_string(h));
  }
  bool channel_list() {
    for (std::string channel;;) {
      if (!name(channel)) return false;
      if (channel.empty()) return true;
      at_ += 16;  // pixel type, linearity, 3 reserved bytes, x and y sampling
    }
  }
  /// Bytes OpenEXR reads for a value of a fixed-size type, 0 for the others.
  static std::size_t fixed_size(const std::string& type) {
    static const std::pair<const char*, std::size_t> kFixed[] = {
        {"box2i", 16}, {"box2f", 16},   {"compression", 1}, {"chromaticities", 32}, {"deepImageState", 1},
        {"double", 8}, {"envmap", 1},   {"float", 4},       {"int", 4},             {"keycode", 28},
        {"lineOrder", 1}, {"m33d", 72}, {"m33f", 36},      {"m44d", 128},          {"m44f", 64},
        {"rational", 8}, {"tiledesc", 9}, {"timecode", 8}, {"v2d", 16},             {"v2f", 8},
        {"v2i", 8},    {"v3d", 24},     {"v3f", 12},        {"v3i", 12}};
    for (const auto& [name, bytes] : kFixed)
      if (type == name) return bytes;
    return 0;
  }

  const std::string& path_;
  std::string head_;
  std::uint64_t file_size_;
  std::size_t at_ = 0, start_ = 0;  // where the walk is, where its attribute began
};

/// Headers beyond this are not walked (OpenEXR's own refusals then apply).
constexpr std::size_t kHeaderScan = std::size_t(1) << 24;

void check_exr_header(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::uint64_t>(std::max<std::streamoff>(0, in.tellg()));
  std::string head(std::size_t(std::min<std::uint64_t>(size, kHeaderScan)), '\0');
  in.seekg(0);
  in.read(head.data(), std::streamsize(head.size()));
  ExrHeaderWalk(path, std::move(head), size).check();
}

Image read_exr_pixels(const std::string& path) {
  if (const std::string why = input_problem(path); !why.empty()) throw InputError(path, 0, why);
  check_exr_header(path);
  Imf::InputFile file(path.c_str());
  const Imath::Box2i window = file.header().dataWindow();
  const long long w = (long long)window.max.x - window.min.x + 1,
                  h = (long long)window.max.y - window.min.y + 1;
  if (w <= 0 || h <= 0 || w * h > kMaxImagePixels)
    throw InputError(path, 0, "unsupported image size " + std::to_string(w) + "x" + std::to_string(h));
  // Before the pixels are allocated: every chunk of the data window must be
  // in the file (a truncated file would only fail later, in readPixels).
  if (!file.isComplete()) throw InputError(path, 0, "incomplete EXR: pixels of its data window are missing");
  const Imf::ChannelList& channels = file.header().channels();
  for (const char* name : kChannels) {
    if (channels.findChannel(name)) continue;
    std::string present;
    for (auto it = channels.begin(); it != channels.end(); ++it) present += std::string(" ") + it.name();
    throw InputError(path, 0, std::string("no ") + name + " channel (channels:" + present + ")");
  }
  Image image{static_cast<int>(w), static_cast<int>(h)};
  file.setFrameBuffer(rgb_frame_buffer(image.pixels.data(), window, image.width));
  file.readPixels(window.min.y, window.max.y);  // converts HALF and UINT to FLOAT
  return image;
}

void check_finite(const std::string& path, const Image& image) {
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (!image.at(x, y).finite())
        throw InputError(path, 0,
                         "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is not finite");
}

}  // namespace

void write_exr(const std::string& path, const Image& image) {
  check_writable(path, image);
  write_atomically(path, [&](const std::string& tmp) { write_exr_file(path, tmp, image); });
}

Image read_exr(const std::string& path) {
  Image image;
  try {
    image = read_exr_pixels(path);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {  // Iex::BaseExc derives from std::exception
    throw InputError(path, 0, std::string("cannot read EXR: ") + e.what());
  }
  check_finite(path, image);
  return image;
}

}  // namespace penumbra

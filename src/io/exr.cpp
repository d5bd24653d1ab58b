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
/// the data window's minimum corner.
Imf::FrameBuffer rgb_frame_buffer(const Rgb* origin, const Imath::Box2i& window, int width) {
  Imf::FrameBuffer fb;
  const std::size_t xs = sizeof(Rgb), ys = sizeof(Rgb) * std::size_t(width);
  // OpenEXR addresses pixel (x, y) as base + x*xs + y*ys, with absolute x, y.
  const char* base = reinterpret_cast<const char*>(origin) -
                     std::ptrdiff_t(window.min.x) * std::ptrdiff_t(xs) -
                     std::ptrdiff_t(window.min.y) * std::ptrdiff_t(ys);
  for (int c = 0; c < 3; ++c)
    fb.insert(kChannels[c],
              Imf::Slice(Imf::FLOAT, const_cast<char*>(base) + std::size_t(c) * sizeof(float), xs, ys));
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

/// The header is read with its string attributes: OpenEXR resizes a string
/// to the size the file claims before it finds the file short (a 947-byte
/// file claiming 1.9 GB allocated it all). A string attribute is the name's
/// NUL, "string", a NUL and a little-endian size: each such size within the
/// first kHeaderScan bytes must fit in the file. Pixel data could hold the
/// pattern only by chance (eight given bytes, then a size beyond the file).
constexpr std::size_t kHeaderScan = std::size_t(1) << 24;

void check_exr_strings(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::uint64_t>(std::max<std::streamoff>(0, in.tellg()));
  std::string head(std::size_t(std::min<std::uint64_t>(size, kHeaderScan)), '\0');
  in.seekg(0);
  in.read(head.data(), std::streamsize(head.size()));
  static const std::string kString("\0string\0", 8);
  for (std::size_t at = head.find(kString); at != std::string::npos && at + 12 <= head.size();
       at = head.find(kString, at + 1)) {
    std::uint32_t claimed = 0;
    for (std::size_t k = 0; k < 4; ++k) claimed |= std::uint32_t(static_cast<unsigned char>(head[at + 8 + k])) << (8 * k);
    if (claimed > size)
      throw InputError(path, 0, "EXR string attribute at byte " + std::to_string(at + 1) + " claims " +
                                    std::to_string(claimed) + " bytes; the file has " + std::to_string(size) +
                                    ": it is truncated or corrupt");
  }
}

Image read_exr_pixels(const std::string& path) {
  if (const std::string why = input_problem(path); !why.empty()) throw InputError(path, 0, why);
  check_exr_strings(path);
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

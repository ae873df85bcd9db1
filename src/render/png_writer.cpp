#include "render/png_writer.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>

#include "core/error.h"

// Debian's libstb-dev also ships libstb.so with these implementations; compiling them here
// with internal linkage (STB_*_STATIC) keeps the render area free of that link dependency and
// cannot clash with anyone who does link libstb.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_ONLY_BMP
#define STBI_ONLY_JPEG
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_easy_font.h>
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace inspire {

std::uint8_t to_byte(float c) {
  if (!(c > 0.0f)) return 0;  // also maps NaN to 0
  if (c >= 1.0f) return 255;
  return static_cast<std::uint8_t>(std::lround(c * 255.0f));
}

Image::Image(int w, int h, const Vec3& fill, float alpha) {
  if (w < 0 || h < 0)
    throw InputError("image: negative size " + std::to_string(w) + " by " + std::to_string(h));
  width = w;
  height = h;
  rgba.resize(static_cast<size_t>(w) * h * 4);
  const std::uint8_t px[4] = {to_byte(fill.x()), to_byte(fill.y()), to_byte(fill.z()), to_byte(alpha)};
  for (size_t i = 0; i < rgba.size(); i += 4) std::copy(px, px + 4, rgba.begin() + static_cast<std::ptrdiff_t>(i));
}

void blit(const Image& src, Image& dst, int x, int y) {
  const int x0 = std::max(0, x), x1 = std::min(dst.width, x + src.width);
  const int y0 = std::max(0, y), y1 = std::min(dst.height, y + src.height);
  if (x0 >= x1) return;
  for (int yy = y0; yy < y1; ++yy)
    std::copy(src.pixel(x0 - x, yy - y), src.pixel(x0 - x, yy - y) + 4 * (x1 - x0), dst.pixel(x0, yy));
}

namespace {

// Blends rgb with opacity a over the rectangle [x0, x1) by [y0, y1), clipped.
void fill_rect(Image& img, int x0, int y0, int x1, int y1, const Vec3& rgb, float a) {
  x0 = std::max(x0, 0);
  y0 = std::max(y0, 0);
  x1 = std::min(x1, img.width);
  y1 = std::min(y1, img.height);
  a = std::clamp(a, 0.0f, 1.0f);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      std::uint8_t* p = img.pixel(x, y);
      for (int c = 0; c < 3; ++c) p[c] = to_byte(a * rgb[c] + (1.0f - a) * (p[c] / 255.0f));
    }
}

}  // namespace

int draw_text(Image& img, int x, int y, const std::string& text, const Vec3& rgb, int scale,
              float box_alpha, const Vec3& box_rgb) {
  if (text.empty() || img.empty()) return 0;
  scale = std::max(scale, 1);
  std::string clean;
  for (char ch : text)
    if (ch >= 32 && ch < 127) clean.push_back(ch);
  if (clean.empty()) return 0;
  // stb_easy_font emits axis-aligned quads (4 vertices of 16 bytes: x, y, z floats and a
  // colour) in font units (glyphs about 7 units tall); each quad is filled as a rectangle.
  // It needs about 270 bytes per character on average; 1 KiB per character is ample.
  std::vector<char> buf(clean.size() * 1024 + 64);
  const int quads = stb_easy_font_print(0.0f, 0.0f, clean.data(), nullptr, buf.data(), static_cast<int>(buf.size()));
  const int w = stb_easy_font_width(clean.data()) * scale;
  const int h = stb_easy_font_height(clean.data()) * scale;
  if (box_alpha > 0.0f) fill_rect(img, x - scale, y - scale, x + w + scale, y + h + scale, box_rgb, box_alpha);
  for (int q = 0; q < quads; ++q) {
    const float* v0 = reinterpret_cast<const float*>(buf.data() + q * 64);
    const float* v2 = reinterpret_cast<const float*>(buf.data() + q * 64 + 32);
    const int qx0 = x + static_cast<int>(std::lround(std::min(v0[0], v2[0]) * scale));
    const int qx1 = x + static_cast<int>(std::lround(std::max(v0[0], v2[0]) * scale));
    const int qy0 = y + static_cast<int>(std::lround(std::min(v0[1], v2[1]) * scale));
    const int qy1 = y + static_cast<int>(std::lround(std::max(v0[1], v2[1]) * scale));
    fill_rect(img, qx0, qy0, qx1, qy1, rgb, 1.0f);
  }
  return w;
}

Image tile_images(const std::vector<Image>& images, const TileOptions& o) {
  if (o.columns < 0 || o.padding < 0)
    throw InputError("tile_images: negative columns (" + std::to_string(o.columns) + ") or padding (" +
                     std::to_string(o.padding) + ")");
  if (!o.labels.empty() && o.labels.size() != images.size())
    throw InputError("tile_images: " + std::to_string(o.labels.size()) + " labels for " +
                     std::to_string(images.size()) + " images");
  if (images.empty()) return Image();
  const int n = static_cast<int>(images.size());
  const int cols = o.columns > 0 ? std::min(o.columns, n)
                                 : static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  const int rows = (n + cols - 1) / cols;
  int cw = 0, ch = 0;
  for (const Image& im : images) {
    cw = std::max(cw, im.width);
    ch = std::max(ch, im.height);
  }
  Image out(cols * cw + (cols + 1) * o.padding, rows * ch + (rows + 1) * o.padding, o.background);
  for (int i = 0; i < n; ++i) {
    const int cx = o.padding + (i % cols) * (cw + o.padding);
    const int cy = o.padding + (i / cols) * (ch + o.padding);
    const Image& im = images[static_cast<size_t>(i)];
    if (!im.empty()) blit(im, out, cx + (cw - im.width) / 2, cy + (ch - im.height) / 2);
    if (!o.labels.empty() && !o.labels[static_cast<size_t>(i)].empty()) {
      const int m = 2 * std::max(o.label_scale, 1);
      // A faint box in the opposite brightness of the text keeps captions legible.
      const Vec3 box = o.label_color.mean() > 0.5f ? Vec3(0, 0, 0) : Vec3(1, 1, 1);
      draw_text(out, cx + m, cy + m, o.labels[static_cast<size_t>(i)], o.label_color, o.label_scale, 0.6f, box);
    }
  }
  return out;
}

namespace {

void check_image(const Image& img, const std::string& what) {
  if (img.empty())
    throw InputError(what + ": empty image (" + std::to_string(img.width) + " by " + std::to_string(img.height) + ")");
  if (img.rgba.size() != static_cast<size_t>(img.width) * img.height * 4)
    throw InputError(what + ": image buffer has " + std::to_string(img.rgba.size()) + " bytes, expected " +
                     std::to_string(static_cast<size_t>(img.width) * img.height * 4));
}

void append_bytes(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(context);
  const auto* p = static_cast<const std::uint8_t*>(data);
  out->insert(out->end(), p, p + size);
}

}  // namespace

std::vector<std::uint8_t> encode_png(const Image& img) {
  check_image(img, "encode_png");
  std::vector<std::uint8_t> out;
  if (!stbi_write_png_to_func(append_bytes, &out, img.width, img.height, 4, img.rgba.data(), img.width * 4))
    throw InputError("encode_png: PNG encoding failed for a " + std::to_string(img.width) + " by " +
                     std::to_string(img.height) + " image");
  return out;
}

void write_png(const Image& img, const std::filesystem::path& path) {
  check_image(img, "write_png " + path.string());
  const std::vector<std::uint8_t> bytes = encode_png(img);
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw InputError("write_png: cannot open " + path.string() + " for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) throw InputError("write_png: failed writing " + path.string());
}

Image read_png(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError("read_png: cannot open " + path.string());
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.empty()) throw InputError("read_png: " + path.string() + " is empty");
  int w = 0, h = 0, comp = 0;
  unsigned char* data = stbi_load_from_memory(bytes.data(), static_cast<int>(bytes.size()), &w, &h, &comp, 4);
  if (!data) throw InputError("read_png: cannot decode " + path.string() + ": " + stbi_failure_reason());
  Image img;
  img.width = w;
  img.height = h;
  img.rgba.assign(data, data + static_cast<size_t>(w) * h * 4);
  stbi_image_free(data);
  return img;
}

}  // namespace inspire

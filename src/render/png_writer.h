// RGBA8 images, grid tiling with optional text captions (contact sheets), and PNG encoding /
// decoding. The image type shared by the off-screen renderer (render/offscreen_renderer.h)
// and its callers (`inspire render`, suggestion contact sheets, the server).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

// An 8-bit RGBA image, rows top to bottom, pixels left to right, 4 bytes per pixel
// (straight, not premultiplied, alpha). A value type that owns its pixels; safe for
// concurrent reads.
struct Image {
  int width = 0;                   // pixels
  int height = 0;                  // pixels
  std::vector<std::uint8_t> rgba;  // width * height * 4 bytes, pixel (x, y) at 4 * (y * width + x)

  Image() = default;
  // A width by height image filled with `fill` (RGB in [0, 1], values clamped) and `alpha`
  // in [0, 1]. Throws InputError when width or height is negative.
  Image(int width, int height, const Vec3& fill, float alpha = 1.0f);

  bool empty() const { return width <= 0 || height <= 0; }
  // Pointer to the 4 bytes of pixel (x, y); precondition 0 <= x < width, 0 <= y < height.
  std::uint8_t* pixel(int x, int y) { return rgba.data() + 4 * (static_cast<size_t>(y) * width + x); }
  const std::uint8_t* pixel(int x, int y) const {
    return rgba.data() + 4 * (static_cast<size_t>(y) * width + x);
  }
};

// Converts a colour channel in [0, 1] to a byte (clamped, rounded).
std::uint8_t to_byte(float c);

// Copies `src` into `dst` with its top-left corner at (x, y), clipped to dst. No blending.
void blit(const Image& src, Image& dst, int x, int y);

// Draws one line of text (printable ASCII; other bytes are skipped) with its top-left corner
// at (x, y), in a built-in 7 pixel tall vector font magnified `scale` times, clipped to the
// image. `rgb` in [0, 1]. When `box_alpha` > 0 a box of `box_rgb` is blended under the text
// (alpha in [0, 1]) so it stays legible on any picture. Returns the width of the text in pixels.
int draw_text(Image& img, int x, int y, const std::string& text, const Vec3& rgb, int scale = 2,
              float box_alpha = 0.0f, const Vec3& box_rgb = Vec3(1, 1, 1));

struct TileOptions {
  int columns = 0;                  // grid columns; 0 = ceil(sqrt(number of images))
  int padding = 0;                  // pixels between cells and around the grid
  Vec3 background = Vec3(1, 1, 1);  // RGB in [0, 1] of padding and unused cell area
  std::vector<std::string> labels;  // empty, or one caption per image drawn in its cell's
                                    // top-left corner ("" = none)
  int label_scale = 2;              // magnification of the 7 pixel font for captions
  Vec3 label_color = Vec3(0, 0, 0); // caption RGB in [0, 1]
};

// Tiles images row-major into a grid of equal cells, each as large as the largest image;
// an image smaller than its cell is centred in it. Output size:
//   columns * cell_w + (columns + 1) * padding  by  rows * cell_h + (rows + 1) * padding.
// An empty list gives an empty image (0 by 0). Throws InputError when labels is neither empty
// nor one per image, or a count is negative.
Image tile_images(const std::vector<Image>& images, const TileOptions& options = {});

// Encodes an image as PNG bytes (8-bit RGBA). Throws InputError for an empty or inconsistent
// image (rgba.size() != width * height * 4).
std::vector<std::uint8_t> encode_png(const Image& img);

// Writes an image as an 8-bit RGBA PNG file. Throws InputError naming the path when the
// image is empty or inconsistent or the file cannot be written.
void write_png(const Image& img, const std::filesystem::path& path);

// Reads a PNG (or any format stb_image decodes) as RGBA8. Throws InputError naming the path
// when it cannot be read or decoded.
Image read_png(const std::filesystem::path& path);

}  // namespace inspire

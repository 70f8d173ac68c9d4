// A small bitmap font of our own for the labels and captions: printable ASCII in 5x8 cells (7
// rows above the baseline, one below for descenders), drawn at an integer scale into rgb24
// frames. Other bytes are drawn as '?'.
#pragma once

#include <cstdint>
#include <string>

namespace llanim::render {

struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
};

// An rgb24 image being drawn on (rows of 3 * width bytes).
struct Image {
  uint8_t* pixels = nullptr;
  int width = 0, height = 0;
};

constexpr int kGlyphWidth = 5, kGlyphHeight = 8, kGlyphAdvance = 6;

// The text as the font draws it: each UTF-8 character beyond ASCII (or a stray byte) one '?'.
std::string ascii_text(const std::string& utf8);

// Width and height in pixels of `text` drawn at `scale`.
int text_width(const std::string& text, int scale);
inline int text_height(int scale) { return kGlyphHeight * scale; }

// Draws `text` with its top-left corner at (x, y); pixels outside the image are clipped.
void draw_text(Image& image, int x, int y, const std::string& text, int scale, Rgb8 color);

// Darkens the rectangle [x0, x1) x [y0, y1) towards `color` by `alpha` (a caption's backing).
void fill_box(Image& image, int x0, int y0, int x1, int y1, Rgb8 color, float alpha);

}  // namespace llanim::render

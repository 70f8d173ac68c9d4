// What is drawn over the figures: each figure's label under it (unless blind), the word captions
// at the bottom of the frame while words are spoken (in the bitmap font), a rule between figures.
#pragma once

#include <string>
#include <vector>

#include "core/render/bitmap_font.h"
#include "core/render/render_video.h"

namespace llanim::render {

// The caption line at time t (seconds): the words that started so far in t's two-second window,
// shown until half a second after the last of them ends; "" when none. Words are in time order.
// At most `max_chars` characters: the earliest words give way.
std::string caption_at(const std::vector<Caption>& captions, double t, size_t max_chars);

struct OverlayLayout {
  int scale = 2;            // font pixels per glyph pixel
  int viewport_width = 0;   // figures side by side, each this wide, starting at `left`
  int left = 0;
  bool caption_row = false; // the bottom line is kept for captions (the request has some)
};
OverlayLayout overlay_layout(int width, int height, int figures);

// Rules between the figures, their labels (one per figure; none when empty) and the caption line
// onto an rgb24 frame.
void draw_overlays(Image& frame, const OverlayLayout& layout, const std::vector<std::string>& labels,
                   const std::string& caption);

}  // namespace llanim::render

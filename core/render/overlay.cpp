// Labels and captions (docs/render.md "Text"): white text on a translucent dark band, so that
// it reads over the floor and the body alike.
#include "core/render/overlay.h"

#include <algorithm>
#include <cmath>

namespace llanim::render {

namespace {

constexpr double kWindow = 2.0;   // seconds of words shown together
constexpr double kLinger = 0.5;   // seconds a line stays after its last word ends
const Rgb8 kText{255, 255, 255}, kBand{20, 24, 32}, kRule{150, 156, 166};

// A text line centred at cx with its top at y, on a band.
void draw_line(Image& frame, int cx, int y, const std::string& text, int scale) {
  const int w = text_width(text, scale), h = text_height(scale), pad = 2 * scale;
  const int x = cx - w / 2;
  fill_box(frame, x - pad, y - pad, x + w + pad, y + h + pad, kBand, 0.6f);
  draw_text(frame, x, y, text, scale, kText);
}

}  // namespace

std::string caption_at(const std::vector<Caption>& captions, double t, size_t max_chars) {
  const double window = std::floor(t / kWindow) * kWindow;
  // The words that started in [window, t], found by their start times (in time order).
  const auto by_start = [](const Caption& c, double v) { return c.start < v; };
  const auto first = std::lower_bound(captions.begin(), captions.end(), window, by_start);
  std::vector<const Caption*> words;
  for (auto it = first; it != captions.end() && it->start <= t; ++it) words.push_back(&*it);
  if (words.empty() || t > words.back()->end + kLinger) return "";
  std::string line;
  for (auto it = words.rbegin(); it != words.rend(); ++it) {
    const std::string next = line.empty() ? (*it)->text : (*it)->text + " " + line;
    if (next.size() > max_chars && !line.empty()) break;
    line = next.size() > max_chars ? next.substr(0, max_chars) : next;
  }
  return line;
}

OverlayLayout overlay_layout(int width, int height, int figures) {
  OverlayLayout l;
  l.scale = std::max(1, static_cast<int>(std::lround(height / 240.0)));
  l.viewport_width = width / std::max(1, figures);
  l.left = (width - l.viewport_width * std::max(1, figures)) / 2;
  return l;
}

void draw_overlays(Image& frame, const OverlayLayout& layout, const std::vector<std::string>& labels,
                   const std::string& caption) {
  const int s = layout.scale, line = text_height(s) + 5 * s;
  // A thin rule between figures side by side: each is a scene of its own (the floors differ).
  for (size_t i = 1; i < labels.size(); ++i) {
    const int x = layout.left + layout.viewport_width * static_cast<int>(i);
    fill_box(frame, x - (s + 1) / 2, 0, x + s / 2 + 1, frame.height, kRule, 1.0f);
  }
  int bottom = frame.height - line;  // top of the lowest text line
  if (!caption.empty()) draw_line(frame, frame.width / 2, bottom, ascii_text(caption), s);
  if (layout.caption_row) bottom -= line;  // labels stay put whether a word is spoken or not
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].empty()) continue;
    const size_t fit = static_cast<size_t>(std::max(1, (layout.viewport_width - 4 * s) / (kGlyphAdvance * s)));
    std::string text = ascii_text(labels[i]);
    if (text.size() > fit) text.resize(fit);
    draw_line(frame, layout.left + layout.viewport_width * static_cast<int>(i) + layout.viewport_width / 2, bottom,
              text, s);
  }
}

}  // namespace llanim::render

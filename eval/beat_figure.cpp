// SVG rendering of the beat-timing figure (see beat_figure.h).
#include "eval/beat_figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace llanim::eval {

namespace {

constexpr double kWidth = 960, kLeft = 78, kRight = 24;
constexpr double kPlotW = kWidth - kLeft - kRight;

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

std::string escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

// A dark-to-bright colour ramp (black, purple, orange, pale yellow), t in [0, 1].
std::string ramp(double t) {
  static const double stops[4][3] = {{0, 0, 4}, {120, 28, 109}, {237, 105, 37}, {252, 253, 191}};
  t = std::clamp(t, 0.0, 1.0) * 3.0;
  const int i = std::min(2, static_cast<int>(t));
  const double f = t - i;
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", static_cast<int>(stops[i][0] + f * (stops[i + 1][0] - stops[i][0])),
                static_cast<int>(stops[i][1] + f * (stops[i + 1][1] - stops[i][1])),
                static_cast<int>(stops[i][2] + f * (stops[i + 1][2] - stops[i][2])));
  return b;
}

struct Panel {
  double top, height;
};

constexpr Panel kSpectrogram{48, 200}, kEnvelope{290, 120}, kSpeed{452, 150};

// The figure being written: its time range, the audio frames [fa, fb] inside it and the SVG so far.
struct Figure {
  const BeatFigureData& d;
  const OnsetAnalysis& a;
  const double t0, t1;
  const double height = kSpeed.top + kSpeed.height + 62;
  const double dt;     // seconds per audio frame (0 without audio)
  const int64_t fa, fb;
  std::ostringstream o;

  explicit Figure(const BeatFigureData& data)
      : d(data), a(data.audio), t0(data.start), t1(data.start + std::max(data.seconds, 0.1)),
        dt(a.sample_rate > 0 ? double(a.hop_length) / a.sample_rate : 0.0),
        fa(dt > 0 ? std::max<int64_t>(0, static_cast<int64_t>(std::floor(t0 / dt))) : 0),
        fb(dt > 0 ? std::min<int64_t>(a.frames - 1, static_cast<int64_t>(std::ceil(t1 / dt))) : -1) {}

  double x(double t) const { return kLeft + (t - t0) / (t1 - t0) * kPlotW; }
  // A vertical line at time t across panel p; none outside the shown range.
  void vline(double t, const Panel& p, const char* colour, double width, const char* extra) {
    if (t < t0 || t > t1) return;
    o << "<line x1=\"" << num(x(t)) << "\" x2=\"" << num(x(t)) << "\" y1=\"" << num(p.top) << "\" y2=\""
      << num(p.top + p.height) << "\" stroke=\"" << colour << "\" stroke-width=\"" << width << "\" " << extra << "/>\n";
  }
  // Speed sample i lies within the shown range (give or take a frame).
  bool speed_in_range(size_t i) const {
    const double t = d.speed_offset + double(i) / d.fps;
    return t >= t0 - 1.0 / d.fps && t <= t1 + 1.0 / d.fps;
  }
};

// The <svg> element, the title and the clip path that keeps the curves inside the plot.
void write_header(Figure& f) {
  const BeatFigureData& d = f.d;
  std::ostringstream& o = f.o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kWidth << "\" height=\"" << num(f.height)
    << "\" viewBox=\"0 0 " << kWidth << " " << num(f.height) << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << kLeft << "\" y=\"22\" font-size=\"15\">Beat timing: " << escape(d.clip) << " ("
    << escape(d.variant) << "), " << num(f.t0) << "-" << num(f.t1) << " s, joint " << escape(d.joint) << "</text>\n";
  o << "<defs><clipPath id=\"plot\"><rect x=\"" << kLeft << "\" y=\"0\" width=\"" << kPlotW << "\" height=\""
    << num(f.height) << "\"/></clipPath></defs>\n<g clip-path=\"url(#plot)\">\n";
}

// Spectrogram: pairs of mel bands averaged, 24 colour levels, equal neighbours merged (a run of
// frames of one level is one <rect>, which keeps the file small).
void draw_spectrogram(Figure& f) {
  const OnsetAnalysis& a = f.a;
  const int64_t fa = f.fa, fb = f.fb;
  const double dt = f.dt;
  const Panel& spec = kSpectrogram;
  std::ostringstream& o = f.o;
  if (a.mel_db.empty() || fb < fa) return;
  const int M = a.n_mels, rows = (M + 1) / 2;
  double hi = -1e300;
  for (int64_t t = fa; t <= fb; ++t)
    for (int m = 0; m < M; ++m) hi = std::max(hi, double(a.mel_db[static_cast<size_t>(t * M + m)]));
  const double lo = hi - 80.0, rh = spec.height / rows;
  for (int r = 0; r < rows; ++r) {
    int last = -1;
    double run_start = 0;
    const auto flush = [&](double x_end) {
      if (last < 0) return;
      o << "<rect x=\"" << num(run_start) << "\" y=\"" << num(spec.top + spec.height - (r + 1) * rh) << "\" width=\""
        << num(x_end - run_start + 0.6) << "\" height=\"" << num(rh + 0.6) << "\" fill=\"" << ramp(last / 23.0)
        << "\"/>\n";
    };
    for (int64_t t = fa; t <= fb; ++t) {
      double v = 0;
      int cnt = 0;
      for (int m = 2 * r; m < std::min(M, 2 * r + 2); ++m, ++cnt) v += a.mel_db[static_cast<size_t>(t * M + m)];
      const int level = std::clamp(static_cast<int>(std::lround((v / cnt - lo) / 80.0 * 23.0)), 0, 23);
      const double x = f.x((double(t) - 0.5) * dt);
      if (level != last) {
        flush(x);
        last = level;
        run_start = x;
      }
    }
    flush(f.x((double(fb) + 0.5) * dt));
  }
}

// Onset envelope, normalised to the shown range, with the raw peaks and the onsets.
void draw_envelope(Figure& f, const std::vector<double>& onsets) {
  const OnsetAnalysis& a = f.a;
  const int64_t fa = f.fa, fb = f.fb;
  const Panel& env = kEnvelope;
  std::ostringstream& o = f.o;
  if (fb <= fa || a.envelope.empty()) return;
  double emax = 1e-12;
  for (int64_t t = fa; t <= fb; ++t) emax = std::max(emax, a.envelope[static_cast<size_t>(t)]);
  o << "<polyline fill=\"none\" stroke=\"#333\" stroke-width=\"1.2\" points=\"";
  for (int64_t t = fa; t <= fb; ++t)
    o << num(f.x(double(t) * f.dt)) << "," << num(env.top + env.height * (1 - a.envelope[static_cast<size_t>(t)] / emax))
      << " ";
  o << "\"/>\n";
  for (const int64_t p : a.peaks) f.vline(a.frame_time(p), env, "#ff9800", 1.2, "stroke-dasharray=\"4,3\"");
  for (const double t : onsets) f.vline(t, env, "#d50000", 1.6, "");
}

// One joint speed curve scaled by smax, with its motion beats as triangles.
void draw_speed_curve(Figure& f, double smax, const std::vector<double>& s, const std::vector<double>& beats,
                      const char* colour, const char* dash) {
  const BeatFigureData& d = f.d;
  const Panel& spd = kSpeed;
  std::ostringstream& o = f.o;
  o << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1.5\" " << dash << " points=\"";
  for (size_t i = 0; i < s.size(); ++i)
    if (f.speed_in_range(i))
      o << num(f.x(d.speed_offset + double(i) / d.fps)) << "," << num(spd.top + spd.height * (1 - s[i] / smax)) << " ";
  o << "\"/>\n";
  for (const double t : beats) {
    if (t < f.t0 || t > f.t1) continue;
    const auto i = static_cast<size_t>(std::lround((t - d.speed_offset) * d.fps));
    const double v = i < s.size() ? s[i] : 0.0;
    const double x = f.x(t), y = spd.top + spd.height * (1 - v / smax);
    o << "<path d=\"M" << num(x) << "," << num(y + 2) << " l-4,8 l8,0 z\" fill=\"" << colour << "\"/>\n";
  }
}

// Joint speed with motion beats, both curves on the scale of the larger one in the shown range.
void draw_speeds(Figure& f, const std::vector<double>& onsets) {
  const BeatFigureData& d = f.d;
  double smax = 1e-12;
  for (const auto* s : {&d.speed_generated, &d.speed_real})
    for (size_t i = 0; i < s->size(); ++i)
      if (f.speed_in_range(i)) smax = std::max(smax, (*s)[i]);
  for (const double t : onsets) f.vline(t, kSpeed, "#d50000", 1.0, "stroke-opacity=\"0.35\"");
  if (!d.speed_real.empty()) draw_speed_curve(f, smax, d.speed_real, d.beats_real, "#9e9e9e", "stroke-dasharray=\"5,3\"");
  if (!d.speed_generated.empty()) draw_speed_curve(f, smax, d.speed_generated, d.beats_generated, "#1565c0", "");
}

// Frames, time ticks and axis labels.
void draw_axes(Figure& f) {
  const BeatFigureData& d = f.d;
  const Panel &spec = kSpectrogram, &env = kEnvelope, &spd = kSpeed;
  std::ostringstream& o = f.o;
  for (const Panel* p : {&spec, &env, &spd})
    o << "<rect x=\"" << kLeft << "\" y=\"" << num(p->top) << "\" width=\"" << kPlotW << "\" height=\""
      << num(p->height) << "\" fill=\"none\" stroke=\"#222\"/>\n";
  const double span = f.t1 - f.t0, step = span <= 3 ? 0.5 : span <= 12 ? 1.0 : 5.0;
  for (double t = std::ceil(f.t0 / step) * step; t <= f.t1 + 1e-9; t += step)
    for (const Panel* p : {&spec, &env, &spd}) {
      o << "<line x1=\"" << num(f.x(t)) << "\" x2=\"" << num(f.x(t)) << "\" y1=\"" << num(p->top + p->height)
        << "\" y2=\"" << num(p->top + p->height + 4) << "\" stroke=\"#222\"/>\n";
      if (p == &spd)
        o << "<text x=\"" << num(f.x(t)) << "\" y=\"" << num(p->top + p->height + 18) << "\" text-anchor=\"middle\">"
          << num(t) << "</text>\n";
    }
  o << "<text x=\"" << num(kLeft + kPlotW / 2) << "\" y=\"" << num(spd.top + spd.height + 36)
    << "\" text-anchor=\"middle\">time (s)</text>\n";
  const auto ylabel = [&](const Panel& p, const std::string& text) {
    o << "<text transform=\"translate(" << num(kLeft - 14) << "," << num(p.top + p.height / 2)
      << ") rotate(-90)\" text-anchor=\"middle\">" << escape(text) << "</text>\n";
  };
  ylabel(spec, "mel band (" + std::to_string(f.a.n_mels) + ")");
  ylabel(env, "onset strength");
  ylabel(spd, "speed (" + d.speed_unit + ")");
}

void draw_legend(Figure& f) {
  const double ly = kSpeed.top + kSpeed.height + 54;
  f.o << "<text x=\"" << kLeft << "\" y=\"" << num(ly) << "\">"
      << "<tspan fill=\"#00acc1\">| audio onsets</tspan>   <tspan fill=\"#ff9800\">: raw onset peaks</tspan>   "
      << "<tspan fill=\"#1565c0\">- generated speed, ^ motion beats</tspan>   "
      << "<tspan fill=\"#757575\">- - real speed, ^ motion beats</tspan></text>\n";
}

}  // namespace

std::string beat_figure_svg(const BeatFigureData& d) {
  Figure f(d);
  write_header(f);
  draw_spectrogram(f);
  const auto onsets = f.a.onset_times();
  for (const double t : onsets) f.vline(t, kSpectrogram, "#00e5ff", 1.6, "");
  draw_envelope(f, onsets);
  draw_speeds(f, onsets);
  f.o << "</g>\n";
  draw_axes(f);
  draw_legend(f);
  f.o << "</svg>\n";
  return f.o.str();
}

}  // namespace llanim::eval

// BVH reading and writing (see bvh.h). The hierarchy is read token by token (so indentation,
// tabs, CRLF and braces on the keyword's line are all fine); the frame lines, which are nearly
// the whole file, are read line by line with std::from_chars straight into the value array.
#include "core/motion/bvh.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string_view>
#include <unordered_map>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::motion {

namespace {

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    const auto x = static_cast<unsigned char>(a[i]);
    const auto y = static_cast<unsigned char>(b[i]);
    if (std::tolower(x) != std::tolower(y)) return false;
  }
  return true;
}

bool istarts_with(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && iequals(s.substr(0, prefix.size()), prefix);
}

// Channel names are matched case-insensitively: some exporters write "XPOSITION".
bool parse_channel(std::string_view tok, Channel& out) {
  static constexpr Channel all[] = {Channel::Xposition, Channel::Yposition, Channel::Zposition,
                                    Channel::Xrotation, Channel::Yrotation, Channel::Zrotation};
  for (Channel c : all)
    if (iequals(tok, channel_name(c))) {
      out = c;
      return true;
    }
  return false;
}

// A number token in the text for messages, cut short so that a garbage line stays one line.
std::string quoted(std::string_view tok) {
  if (tok.size() > 40) return "'" + std::string(tok.substr(0, 40)) + "...'";
  return "'" + std::string(tok) + "'";
}

enum class NumberStatus { ok, not_a_number, not_finite };

// Parses a whole token as a finite double (a leading '+' is accepted, unlike from_chars).
NumberStatus parse_double(const char* first, const char* last, double& out, const char** end) {
  const char* p = first;
  if (p < last && *p == '+') ++p;
  const auto r = std::from_chars(p, last, out);
  *end = r.ptr;
  if (r.ec == std::errc::result_out_of_range) return NumberStatus::not_finite;
  if (r.ec != std::errc() || (r.ptr < last && !is_space(*r.ptr))) return NumberStatus::not_a_number;
  return std::isfinite(out) ? NumberStatus::ok : NumberStatus::not_finite;
}

// The hierarchy part of a BVH file, up to and including the MOTION keyword.
class HierarchyParser {
 public:
  HierarchyParser(const std::string& text, const std::string& name) : text_(text), name_(name) {
    if (text_.compare(0, 3, "\xEF\xBB\xBF") == 0) pos_ = 3;  // UTF-8 byte order mark
  }

  // Parses HIERARCHY and the ROOT joint. Afterwards has_motion() tells whether a MOTION
  // keyword followed; anything else after the root is an error.
  Skeleton parse() {
    if (!advance()) fail(name_, "empty file: missing HIERARCHY");
    if (!iequals(tok_, "HIERARCHY"))
      fail_at(name_, tok_line_, "missing HIERARCHY (the file starts with " + quoted(tok_) + ")");
    if (!advance()) fail(name_, "unexpected end of file after HIERARCHY: no ROOT joint");
    if (!iequals(tok_, "ROOT"))
      fail_at(name_, tok_line_, "expected ROOT after HIERARCHY, found " + quoted(tok_));
    parse_joint(-1, false, 0);
    if (advance()) {
      if (iequals(tok_, "MOTION")) {
        has_motion_ = true;
      } else if (iequals(tok_, "ROOT")) {
        fail_at(name_, tok_line_, "a second ROOT: only one root joint is supported");
      } else if (tok_ == "}") {
        fail_at(name_, tok_line_, "unbalanced braces: '}' without a matching '{'");
      } else {
        fail_at(name_, tok_line_, "expected MOTION after the hierarchy, found " + quoted(tok_));
      }
    }
    skeleton_.index_channels();
    // Without channels the frame lines are empty, so nothing in the file bounds or checks
    // "Frames:", and every later stage would allocate per frame for nothing.
    if (skeleton_.num_channels == 0)
      fail(name_, "the hierarchy declares no channels, so the MOTION section holds no values");
    return std::move(skeleton_);
  }

  bool has_motion() const { return has_motion_; }

  // Reads "Frames: N" and "Frame Time: T" after MOTION; leaves the cursor at the start of the
  // first frame line.
  void parse_motion_header(int64_t& frames, double& frame_time, long& next_line, size_t& next_pos) {
    if (!advance()) fail(name_, "unexpected end of file after MOTION: missing 'Frames:'");
    std::string_view count;
    if (iequals(tok_, "Frames:")) {
      if (!advance()) fail(name_, "unexpected end of file: 'Frames:' without a value");
      count = tok_;
    } else if (istarts_with(tok_, "Frames:")) {
      count = tok_.substr(7);
    } else {
      fail_at(name_, tok_line_, "missing 'Frames:' after MOTION (found " + quoted(tok_) + ")");
    }
    const auto r = std::from_chars(count.data(), count.data() + count.size(), frames);
    if (r.ec != std::errc() || r.ptr != count.data() + count.size() || frames < 0)
      fail_at(name_, tok_line_, "invalid 'Frames:' value " + quoted(count));

    if (!advance()) fail(name_, "unexpected end of file: missing 'Frame Time:'");
    const long time_line = tok_line_;
    std::string_view value;
    if (iequals(tok_, "Frame") && advance() && tok_line_ == time_line &&
        istarts_with(tok_, "Time:")) {
      if (tok_.size() > 5) {
        value = tok_.substr(5);
      } else if (advance() && tok_line_ == time_line) {
        value = tok_;
      } else {
        fail_at(name_, time_line, "'Frame Time:' without a value");
      }
    } else {
      fail_at(name_, time_line, "missing 'Frame Time:' after 'Frames:'");
    }
    const char* end = nullptr;
    const auto st = parse_double(value.data(), value.data() + value.size(), frame_time, &end);
    if (st != NumberStatus::ok || end != value.data() + value.size() || !(frame_time > 0))
      fail_at(name_, time_line, "invalid 'Frame Time:' value " + quoted(value) +
                                    " (must be a positive number of seconds)");
    // The rest of the Frame Time line must be empty.
    while (pos_ < text_.size() && text_[pos_] != '\n') {
      if (!is_space(text_[pos_]))
        fail_at(name_, time_line, "unexpected text after 'Frame Time:' value");
      ++pos_;
    }
    if (pos_ < text_.size()) ++pos_;  // the '\n'
    next_pos = pos_;
    next_line = line_ + 1;
  }

 private:
  // Next token into tok_/tok_line_; false at end of text. Braces are tokens of their own.
  bool advance() {
    const size_t n = text_.size();
    while (pos_ < n && is_space(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= n) {
      tok_ = {};
      tok_line_ = line_;
      return false;
    }
    const size_t start = pos_;
    if (text_[pos_] == '{' || text_[pos_] == '}') {
      ++pos_;
    } else {
      while (pos_ < n && !is_space(text_[pos_]) && text_[pos_] != '{' && text_[pos_] != '}') ++pos_;
    }
    tok_ = std::string_view(text_).substr(start, pos_ - start);
    tok_line_ = line_;
    return true;
  }

  [[noreturn]] void fail_eof(const std::string& joint, long open_line) {
    fail(name_, "unexpected end of file: joint '" + joint + "' opened at line " +
                    std::to_string(open_line) + " is never closed (unbalanced braces)");
  }

  double read_offset_value(const std::string& joint, long open_line) {
    if (!advance()) fail_eof(joint, open_line);
    double v = 0;
    const char* end = nullptr;
    const auto st = parse_double(tok_.data(), tok_.data() + tok_.size(), v, &end);
    if (st == NumberStatus::not_a_number || end != tok_.data() + tok_.size())
      fail_at(name_, tok_line_, "invalid OFFSET value " + quoted(tok_) + " in joint '" + joint + "'");
    if (st == NumberStatus::not_finite)
      fail_at(name_, tok_line_, "NaN or Inf OFFSET value " + quoted(tok_) + " in joint '" + joint + "'");
    return v;
  }

  void read_channels(int index, long open_line) {
    const std::string jname = skeleton_.joints[index].name;
    const long line = tok_line_;
    if (!advance()) fail_eof(jname, open_line);
    int count = -1;
    const auto r = std::from_chars(tok_.data(), tok_.data() + tok_.size(), count);
    if (r.ec != std::errc() || r.ptr != tok_.data() + tok_.size() || count < 0 || count > 6)
      fail_at(name_, tok_line_, "invalid CHANNELS count " + quoted(tok_) + " in joint '" + jname +
                                    "' (expected 0 to 6)");
    std::vector<Channel> channels;
    for (int k = 0; k < count; ++k) {
      if (!advance()) fail_eof(jname, open_line);
      Channel c;
      if (!parse_channel(tok_, c)) {
        if (tok_line_ != line || tok_ == "{" || tok_ == "}" || is_keyword(tok_))
          fail_at(name_, line, "CHANNELS " + std::to_string(count) + " of joint '" + jname +
                                   "' lists only " + std::to_string(k) + " channel names");
        fail_at(name_, tok_line_, "unknown channel name " + quoted(tok_) + " in joint '" + jname +
                                      "' (expected Xposition ... Zrotation)");
      }
      if (std::find(channels.begin(), channels.end(), c) != channels.end())
        fail_at(name_, tok_line_, "joint '" + jname + "' lists " + channel_name(c) + " twice");
      channels.push_back(c);
    }
    skeleton_.joints[index].channels = std::move(channels);
    channels_line_ = line;
  }

  static bool is_keyword(std::string_view t) {
    for (const char* k : {"OFFSET", "CHANNELS", "JOINT", "End", "ROOT", "MOTION", "HIERARCHY"})
      if (iequals(t, k)) return true;
    return false;
  }

  // tok_ is ROOT, JOINT or End.
  void parse_joint(int parent, bool end_site, int depth) {
    // Guards the recursion against absurd (or hostile) nesting.
    if (depth > 1000) fail_at(name_, tok_line_, "hierarchy nested more than 1000 levels deep");
    const long open_line = tok_line_;
    std::string jname;
    if (end_site) {
      if (!advance() || !iequals(tok_, "Site"))
        fail_at(name_, open_line, "expected 'End Site'");
      // pymo's naming; a second end site under one parent gets a number to stay unique.
      jname = skeleton_.joints[parent].name + "_End";
      for (int k = 2; names_.count(jname); ++k)
        jname = skeleton_.joints[parent].name + "_End" + std::to_string(k);
    } else {
      const std::string kw(tok_);
      if (!advance()) fail(name_, "unexpected end of file after " + kw + ": no joint name");
      if (tok_ == "{" || tok_ == "}")
        fail_at(name_, tok_line_, kw + " without a joint name");
      jname = std::string(tok_);
      const auto it = names_.find(jname);
      if (it != names_.end())
        fail_at(name_, tok_line_, "duplicate joint name '" + jname + "' (first at line " +
                                      std::to_string(it->second) + ")");
    }
    names_.emplace(jname, open_line);
    if (!advance()) fail_eof(jname, open_line);
    if (tok_ != "{")
      fail_at(name_, tok_line_, "expected '{' after joint '" + jname + "', found " + quoted(tok_));

    const int index = static_cast<int>(skeleton_.joints.size());
    Joint joint;
    joint.name = jname;
    joint.parent = parent;
    joint.end_site = end_site;
    skeleton_.joints.push_back(std::move(joint));  // no references kept: children reallocate

    bool have_offset = false, have_channels = false;
    for (;;) {
      if (!advance()) fail_eof(jname, open_line);
      if (tok_ == "}") break;
      if (iequals(tok_, "OFFSET")) {
        if (have_offset) fail_at(name_, tok_line_, "joint '" + jname + "' has a second OFFSET");
        std::array<double, 3> off{};
        for (double& v : off) v = read_offset_value(jname, open_line);
        skeleton_.joints[index].offset = off;
        have_offset = true;
      } else if (iequals(tok_, "CHANNELS")) {
        if (end_site) fail_at(name_, tok_line_, "End Site of '" + jname + "' cannot have CHANNELS");
        if (have_channels)
          fail_at(name_, tok_line_, "joint '" + jname + "' has a second CHANNELS line");
        read_channels(index, open_line);
        have_channels = true;
      } else if (iequals(tok_, "JOINT") || iequals(tok_, "End")) {
        if (end_site)
          fail_at(name_, tok_line_, "End Site of '" + jname + "' cannot have child joints");
        parse_joint(index, iequals(tok_, "End"), depth + 1);
      } else if (iequals(tok_, "MOTION") || iequals(tok_, "ROOT")) {
        fail_at(name_, tok_line_, "unexpected " + std::string(tok_) + ": joint '" + jname +
                                      "' opened at line " + std::to_string(open_line) +
                                      " is not closed (unbalanced braces)");
      } else if (tok_ == "{") {
        fail_at(name_, tok_line_, "unexpected '{' in joint '" + jname + "' (unbalanced braces)");
      } else {
        Channel c;
        if (have_channels && parse_channel(tok_, c))
          fail_at(name_, channels_line_, "CHANNELS " +
                                             std::to_string(skeleton_.joints[index].channels.size()) +
                                             " of joint '" + jname + "' lists more channel names");
        fail_at(name_, tok_line_, "unexpected " + quoted(tok_) + " in joint '" + jname + "'");
      }
    }
    if (!have_offset) fail_at(name_, open_line, "joint '" + jname + "' has no OFFSET");
  }

  const std::string& text_;
  const std::string name_;  // a copy: callers may pass a temporary
  size_t pos_ = 0;
  long line_ = 1;
  std::string_view tok_;
  long tok_line_ = 1;
  long channels_line_ = 0;
  bool has_motion_ = false;
  Skeleton skeleton_;
  std::unordered_map<std::string, long> names_;  // joint name -> line it was declared on
};

// Frame lines from `pos` to the end of the text, into motion.values.
void parse_frames(const std::string& text, const std::string& name, size_t pos, long line,
                  int64_t frames, BvhMotion& motion) {
  const int64_t nch = motion.skeleton.num_channels;
  const char* p = text.data() + pos;
  const char* const end = text.data() + text.size();
  motion.num_frames = frames;
  if (nch == 0) return;   // refused by the hierarchy parser; kept for skeletons built in code

  // A frame line takes at least 2 bytes per value, which bounds what a truncated file with an
  // absurd "Frames:" can make us allocate.
  const int64_t max_rows = static_cast<int64_t>(end - p) / (2 * nch) + 1;
  int64_t rows = std::min(frames, max_rows);
  motion.values.assign(static_cast<size_t>(rows * nch), 0.0);

  int64_t found = 0;
  for (; p < end; ++line) {
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
    if (!eol) eol = end;
    const char* q = p;
    while (q < eol && is_space(*q)) ++q;
    if (q == eol) {  // blank line
      p = eol == end ? end : eol + 1;
      continue;
    }
    if (found == frames)
      fail_at(name, line, "more frame lines than 'Frames: " + std::to_string(frames) + "' says");
    if (found == rows) {  // cannot happen given max_rows, but never write out of bounds
      rows = std::min(frames, rows * 2 + 1);
      motion.values.resize(static_cast<size_t>(rows * nch));
    }
    double* row = motion.values.data() + found * nch;
    int64_t count = 0;
    while (q < eol) {
      if (count == nch) {  // too many: count the rest for the message
        while (q < eol) {
          while (q < eol && !is_space(*q)) ++q;
          ++count;
          while (q < eol && is_space(*q)) ++q;
        }
        break;
      }
      const char* tok_end = nullptr;
      const auto st = parse_double(q, eol, row[count], &tok_end);
      if (st != NumberStatus::ok) {
        const char* te = q;
        while (te < eol && !is_space(*te)) ++te;
        const std::string tok = quoted(std::string_view(q, static_cast<size_t>(te - q)));
        fail_at(name, line, (st == NumberStatus::not_finite ? "NaN or Inf value " : "non-numeric value ") +
                                tok + " (value " + std::to_string(count + 1) + " of the line)");
      }
      ++count;
      q = tok_end;
      while (q < eol && is_space(*q)) ++q;
    }
    if (count != nch)
      fail_at(name, line, "expected " + std::to_string(nch) + " values, got " + std::to_string(count));
    ++found;
    p = eol == end ? end : eol + 1;
  }
  if (found < frames)
    fail(name, "Frames: says " + std::to_string(frames) + ", found " + std::to_string(found) +
                   " frame lines (truncated file?)");
  motion.values.resize(static_cast<size_t>(found * nch));
}

// Shortest round-trip decimal in fixed notation with at least one decimal: "0.0", "91.593".
void append_shortest(std::string& out, double v) {
  char buf[400];  // fixed notation of any double fits (longest: the smallest subnormal, ~330)
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed);
  out.append(buf, r.ptr);
  if (std::find(buf, r.ptr, '.') == r.ptr) out += ".0";
}

// Frame Time as the GENEA files print it: 1/30 -> "0.0333333". Values that are exact in at most
// 7 decimals keep their shortest form (0.0333333, 0.04, 0.0083333); others get 7 decimals, unless
// those would round to zero.
std::string format_frame_time(double t) {
  char buf[400];
  auto r = std::to_chars(buf, buf + sizeof buf, t, std::chars_format::fixed);
  std::string shortest(buf, r.ptr);
  const size_t dot = shortest.find('.');
  if (dot == std::string::npos) return shortest + ".0";
  if (shortest.size() - dot - 1 <= 7) return shortest;
  r = std::to_chars(buf, buf + sizeof buf, t, std::chars_format::fixed, 7);
  std::string seven(buf, r.ptr);
  if (seven.find_first_not_of("0.") != std::string::npos) return seven;
  r = std::to_chars(buf, buf + sizeof buf, t);  // tiny: shortest general form ("1e-09")
  return std::string(buf, r.ptr);
}

int count_channels(const Skeleton& s) {
  int n = 0;
  for (const Joint& j : s.joints) n += static_cast<int>(j.channels.size());
  return n;
}

// Whole-file read with one sized allocation: several times faster than fs_util::read_file's
// stream copy on a multi-megabyte clip, which matters when a data set is scanned.
std::string read_whole_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (in) {
    const std::streamoff size = in.tellg();
    if (size >= 0) {
      std::string text(static_cast<size_t>(size), '\0');
      in.seekg(0);
      if (in.read(text.data(), size) && in.peek() == std::char_traits<char>::eof()) return text;
    }
  }
  return fs_util::read_file(path);  // its errors ("file not found", ...), or an odd file
}

}  // namespace

BvhMotion parse_bvh(const std::string& text, const std::string& name) {
  HierarchyParser parser(text, name);
  BvhMotion motion;
  motion.skeleton = parser.parse();
  if (!parser.has_motion()) fail(name, "missing MOTION section (the file ends after the hierarchy)");
  int64_t frames = 0;
  long line = 0;
  size_t pos = 0;
  parser.parse_motion_header(frames, motion.frame_time, line, pos);
  parse_frames(text, name, pos, line, frames, motion);
  return motion;
}

BvhMotion read_bvh(const std::filesystem::path& path) {
  return parse_bvh(read_whole_file(path), path.string());
}

Skeleton read_bvh_skeleton(const std::filesystem::path& path) {
  // Reads only up to the MOTION keyword: the frames are most of a clip and not needed here.
  std::ifstream in(path, std::ios::binary);
  if (!in) fs_util::read_file(path);  // throws the usual "file not found" / "cannot open"
  std::string text;
  bool cut = false;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    const size_t old = text.size();
    text.append(buf, static_cast<size_t>(in.gcount()));
    // MOTION as a whole token; one that ends the buffer waits for the next chunk.
    for (size_t i = text.find("MOTION", old >= 7 ? old - 7 : 0); i != std::string::npos;
         i = text.find("MOTION", i + 1)) {
      const bool starts = i == 0 || is_space(text[i - 1]) || text[i - 1] == '}';
      if (starts && i + 6 < text.size() && is_space(text[i + 6])) {
        text.resize(i + 6);
        cut = true;
        break;
      }
    }
    if (cut) break;
  }
  if (in.bad()) fail(path, "read error");
  try {
    HierarchyParser parser(text, path.string());
    return parser.parse();
  } catch (const Error&) {
    if (!cut) throw;
  }
  // The cut fell somewhere odd (a joint named MOTION?): parse the whole file for the right error.
  const std::string whole = fs_util::read_file(path);
  HierarchyParser parser(whole, path.string());
  return parser.parse();
}

std::string format_bvh_header(const Skeleton& skeleton) {
  const int n = skeleton.num_joints();
  if (n == 0) throw Error("format_bvh_header: the skeleton has no joints");
  std::string out = "HIERARCHY\n";
  out.reserve(64 * static_cast<size_t>(n));
  std::vector<int> open;  // joints whose '{' is not yet closed, root first
  for (int j = 0; j < n; ++j) {
    const Joint& jt = skeleton.joints[j];
    const auto bad = [&](const std::string& what) {
      throw Error("format_bvh_header: joint " + std::to_string(j) + " '" + jt.name + "' " + what);
    };
    if (j == 0 && jt.parent != -1) bad("is first but has a parent");
    if (j > 0 && jt.parent < 0) bad("is a second root (only one ROOT is supported)");
    // Closing every open joint that is not the parent: in depth-first order the parent must
    // then be on top, otherwise the file order would not match the joint (and channel) order.
    while (!open.empty() && open.back() != jt.parent) {
      out += "}\n";
      open.pop_back();
    }
    if (j > 0 && open.empty()) bad("is not in depth-first order after its parent");
    if (jt.parent >= 0 && skeleton.joints[jt.parent].end_site) bad("has an End Site as parent");
    if (!jt.end_site && (jt.name.empty() || std::any_of(jt.name.begin(), jt.name.end(), is_space)))
      bad("has an empty name or one with whitespace");
    if (jt.end_site) {
      if (!jt.channels.empty()) bad("is an End Site with channels");
      out += "End Site\n";
    } else {
      out += j == 0 ? "ROOT " : "JOINT ";
      out += jt.name;
      out += '\n';
    }
    out += "{\nOFFSET ";
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(jt.offset[k])) bad("has a NaN or Inf offset");
      if (k) out += ' ';
      append_shortest(out, jt.offset[k]);
    }
    out += '\n';
    if (!jt.end_site) {
      out += "CHANNELS " + std::to_string(jt.channels.size());
      for (Channel c : jt.channels) {
        out += ' ';
        out += channel_name(c);
      }
      out += '\n';
    }
    open.push_back(j);
  }
  for (size_t k = 0; k < open.size(); ++k) out += "}\n";
  return out;
}

std::string format_bvh(const BvhMotion& motion, int precision) {
  const Skeleton& sk = motion.skeleton;
  if (precision < 0 || precision > 17)
    throw Error("format_bvh: precision " + std::to_string(precision) + " is outside 0..17");
  const int nch = count_channels(sk);
  if (nch != sk.num_channels)
    throw Error("format_bvh: skeleton.num_channels is " + std::to_string(sk.num_channels) +
                " but the joints have " + std::to_string(nch) + " channels (call index_channels)");
  if (motion.num_frames < 0 ||
      motion.values.size() != static_cast<size_t>(motion.num_frames) * static_cast<size_t>(nch))
    throw Error("format_bvh: " + std::to_string(motion.values.size()) + " values for " +
                std::to_string(motion.num_frames) + " frames of " + std::to_string(nch) +
                " channels");
  if (!std::isfinite(motion.frame_time) || !(motion.frame_time > 0))
    throw Error("format_bvh: frame time must be positive");

  std::string out = format_bvh_header(sk);
  out += "MOTION\nFrames: " + std::to_string(motion.num_frames) +
         "\nFrame Time: " + format_frame_time(motion.frame_time) + "\n";
  out.reserve(out.size() + motion.values.size() * static_cast<size_t>(precision + 6));
  char buf[400];  // fixed notation of any finite double with <= 17 decimals fits
  for (int64_t f = 0; f < motion.num_frames; ++f) {
    const double* row = motion.frame(f);
    for (int c = 0; c < nch; ++c) {
      if (!std::isfinite(row[c]))
        throw Error("format_bvh: frame " + std::to_string(f) + " value " + std::to_string(c) +
                    " is NaN or Inf");
      const auto r = std::to_chars(buf, buf + sizeof buf, row[c], std::chars_format::fixed, precision);
      if (c) out += ' ';
      out.append(buf, r.ptr);
    }
    out += '\n';
  }
  return out;
}

void write_bvh(const std::filesystem::path& path, const BvhMotion& motion, int precision) {
  std::string text;
  try {
    text = format_bvh(motion, precision);
  } catch (const Error& e) {
    fail(path, e.what());
  }
  fs_util::write_file_atomic(path, text);
}

}  // namespace llanim::motion

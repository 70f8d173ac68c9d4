// The authors' profile's switches and a config's departures from them (method_profile.h).
#include "train/method_profile.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "core/config/config.h"

namespace llanim::train {

const std::vector<MethodSwitch>& method_switches() {
  // docs/method.md "Profiles and departures" gives the source line and the evidence for each.
  static const std::vector<MethodSwitch> switches = {
      // Data
      {"data.trim_start", "180", "the first 180 frames of every clip are dropped"},
      {"data.trim_to_segment", "true", "every clip is cut to a multiple of the segment length"},
      {"data.swap_roles", "false", "main-agent targets only"},
      {"data.interlocutor_speaker", "main", "the interlocutor's inputs carry the main agent's speaker id"},
      {"train.shuffle", "false", "clips in name order, never shuffled"},
      {"train.last_segment", "drop", "the last segment of every stream is dropped"},
      {"train.clip_boundary", "zero", "memory zeroed when a stream's first clip changes, nothing masked"},
      {"motion.normalizer", "minmax", "MinMaxScaler(-1, 1)"},
      {"features.audio_standardize", "false", "audio features as they are"},
      {"features.text_standardize", "false", "word vectors as they are"},
      {"text.strip_punctuation", ",.!?", "the characters , . ! ? are removed from every word"},
      // Model
      {"model.attention_span", "same_length", "every query sees itself and mem_len - 1 frames back"},
      {"model.lookahead", "0", "causal"},
      {"model.hold_constant", "false", "every pose dimension is predicted"},
      {"model.fusion_axis", "feature", "cross fusion over the feature dimension (the paper's text)"},
      {"model.fusion_causal", "false", "cross fusion unmasked (the paper's formula)"},
      {"model.cross_memory", "main", "the first cross layer's memory is the encoder output"},
      {"model.dropout", "0.2", "dropout 0.2"},
      // Loss
      {"loss.norm", "l1", "L1"},
      {"loss.scale", "none", "raw units"},
      {"loss.detach_positions", "true", "positions from detached predictions: only the rotation term trains"},
      {"loss.rot", "1.0", "weight 1"},
      {"loss.pos", "0.01", "weight 0.01"},
      {"loss.root_pos", "0.01", "weight 0.01"},
      {"loss.vel", "0.5", "weight 0.5"},
      {"loss.root_vel", "0.5", "weight 0.5"},
      {"loss.acc", "0.5", "weight 0.5"},
      {"loss.kinetic", "0.2", "weight 0.2"},
      {"loss.energy", "0", "no bone-energy term"},
      {"loss.end_sites", "true", "end sites in the position terms"},
      {"loss.seams", "true", "the previous segment's last 2 frames are prepended"},
      {"loss.seam_terms", "all", "the prepended frames count in every term's mean"},
      // Optimisation
      {"train.lr", "1.0e-5", "AdamW lr 1e-5"},
      {"train.weight_decay", "0.01", "weight decay 0.01"},
      {"train.betas", "[0.9, 0.999]", "betas (0.9, 0.999)"},
      {"train.eps", "1.0e-8", "eps 1e-8"},
      {"train.batch", "32", "32 streams"},
      {"train.schedule", "constant", "constant learning rate"},
      {"train.warmup", "0", "no warm-up"},
      {"train.grad_clip", "0.0", "no gradient clipping"},
      {"train.epochs", "1300", "1300 epochs (the paper; the authors' config says 1771)"},
      {"train.select", "val_loss", "the checkpoint of the lowest validation loss"},
  };
  return switches;
}

std::string switch_value(const config::Config& cfg, const std::string& key) {
  const YAML::Node n = cfg.node(key);
  if (n.IsNull()) return "~";
  if (n.IsSequence()) {
    std::string s = "[";
    for (size_t i = 0; i < n.size(); ++i) s += (i ? ", " : "") + n[i].Scalar();
    return s + "]";
  }
  return n.Scalar();
}

namespace {

// Numbers compare as numbers ("0.01" equals "1.0e-2"), sequences element by element, the rest
// as text.
bool parse_number(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

bool same_value(const std::string& a, const std::string& b) {
  double x = 0, y = 0;
  if (parse_number(a, x) && parse_number(b, y)) return x == y || std::abs(x - y) <= 1e-12 * std::max(std::abs(x), std::abs(y));
  if (a.size() > 1 && b.size() > 1 && a.front() == '[' && b.front() == '[') {
    const auto items = [](const std::string& s) {
      std::vector<std::string> out;
      std::string cur;
      for (char c : s.substr(1, s.size() - 2)) {
        if (c == ',') out.push_back(cur), cur.clear();
        else if (c != ' ') cur += c;
      }
      if (!cur.empty() || !out.empty()) out.push_back(cur);
      return out;
    };
    const auto ia = items(a), ib = items(b);
    if (ia.size() != ib.size()) return false;
    for (size_t i = 0; i < ia.size(); ++i)
      if (!same_value(ia[i], ib[i])) return false;
    return true;
  }
  return a == b;
}

}  // namespace

std::vector<Departure> departures_from_authors(const config::Config& cfg) {
  std::vector<Departure> out;
  for (const auto& s : method_switches()) {
    const std::string v = switch_value(cfg, s.key);
    if (!same_value(v, s.authors)) out.push_back({s.key, v, s.authors, s.what});
  }
  return out;
}

std::string profile_name(const config::Config& cfg) {
  return cfg.is_null("profile") ? "custom" : cfg.get_string("profile");
}

std::string describe_departures(const config::Config& cfg) {
  const auto d = departures_from_authors(cfg);
  std::string s = "profile " + profile_name(cfg) + ": ";
  if (d.empty()) return s + "no departures from the authors' code (docs/method.md \"Profiles and departures\")";
  s += std::to_string(d.size()) + " departure" + (d.size() == 1 ? "" : "s") + " from the authors' code: ";
  for (size_t i = 0; i < d.size(); ++i)
    s += (i ? ", " : "") + d[i].key + " " + d[i].value + " (authors: " + d[i].authors + ")";
  return s;
}

}  // namespace llanim::train

// The authors' profile and a run's departures from it (docs/method.md "Profiles and departures").
// The authors' profile is the UEA code as it ran (JonathanPWindle/UEA-DH-GENEA23) plus the
// changes the LLAnimation paper states (6 + 2 layers, 1300 epochs, Llama-2 features):
// configs/llanimation_*.yaml set it. Every place where llanim can do otherwise is a config switch
// listed here with the authors' value; a run departs from the profile where its resolved config
// differs on one of them. `llanim train` logs the departures, the sweep's tables note them.
// Torch-free.
#pragma once

#include <string>
#include <vector>

namespace llanim::config {
class Config;
}

namespace llanim::train {

struct MethodSwitch {
  const char* key;       // dotted config key
  const char* authors;   // its value in the authors' profile, as the config prints it
  const char* what;      // what the authors' value means, for logs and tables (one short phrase)
};

// Every switch, in the order docs/method.md's table lists them. tests/test_method_profile.cpp
// checks that configs/llanimation_base.yaml and configs/llanimation_tuned_base.yaml each set every
// one of them explicitly and that the first sets the values here.
const std::vector<MethodSwitch>& method_switches();

struct Departure {
  std::string key, value, authors, what;
};

// The switches whose value in `cfg` differs from the authors' profile.
std::vector<Departure> departures_from_authors(const config::Config& cfg);

// The `profile` key's value ("authors", "tuned", "demo", ...), or "custom" when it is null.
std::string profile_name(const config::Config& cfg);

// One line for logs and table notes: "profile tuned: 12 departures from the authors' code:
// loss.norm l2 (authors: l1), ..." or "profile authors: no departures from the authors' code".
std::string describe_departures(const config::Config& cfg);

// A switch's value as text (sequences as "[a, b]"), as departures_from_authors compares them.
std::string switch_value(const config::Config& cfg, const std::string& key);

}  // namespace llanim::train

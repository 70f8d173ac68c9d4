// `llanim embed-text`: Llama word embeddings of a GENEA corpus into the text feature cache
// (data/text_cache.h), or of one utterance into a .npy file (--text).
#include <cstdio>
#include <sstream>

#include "apps/llanim/command.h"
#include "core/llm/text_embedder.h"
#include "core/util/error.h"
#include "core/util/npy.h"
#include "data/text_cache.h"

namespace llanim::cli {
namespace {

struct EmbedTextArgs {
  std::string model, tokenizer, data, out, text;
  bool per_token = false, words = false;
  int64_t layer = -2;
  ConfigOptions config;
};

Registrar reg("embed-text",
              "Llama word embeddings (hidden state of each word's last BPE token) of a corpus into the text cache, "
              "or of one --text into a .npy",
              [](CLI::App& sub) {
                auto a = std::make_shared<EmbedTextArgs>();
                sub.add_option("--model", a->model, "Llama checkpoint: llama2.c .bin, safetensors file/dir, .gguf (default: llm.model)");
                sub.add_option("--tokenizer", a->tokenizer, "sentencepiece .model (default: llm.tokenizer, else tokenizer.model beside the model)");
                sub.add_option("--data", a->data, "GENEA layout root (default: data.root)");
                sub.add_option("--out", a->out, "cache directory (default: text.out), or the .npy file with --text");
                sub.add_option("--text", a->text, "embed this one utterance instead of a corpus");
                auto* pt = sub.add_flag("--per-token", a->per_token, "with --text: write (T, D) float32 for BOS and every token");
                auto* pw = sub.add_flag("--words", a->words, "with --text: write (n_words, D) float32, one row per whitespace-separated word");
                pt->excludes(pw);
                sub.add_option("--layer", a->layer, "hidden state: -1 = after the final norm, k = after k layers (default: llm.layer)");
                add_config_options(sub, a->config);
                sub.callback([a] {
                  auto cfg = a->config.resolve();
                  if (!a->model.empty()) cfg.set_string("llm.model", a->model);
                  if (!a->tokenizer.empty()) cfg.set_string("llm.tokenizer", a->tokenizer);
                  if (a->layer != -2) cfg.set_int("llm.layer", a->layer);
                  if (cfg.is_null("llm.tokenizer") && !cfg.is_null("llm.model")) {
                    const auto t = llm::default_tokenizer_for(cfg.get_string("llm.model"));
                    if (!t.empty()) cfg.set_string("llm.tokenizer", t.string());
                  }
                  if (!a->text.empty() || a->per_token || a->words) {
                    // Single-utterance mode.
                    if (a->text.empty()) throw Error("embed-text: --per-token/--words need --text");
                    if (!a->per_token && !a->words) throw Error("embed-text: --text needs --per-token or --words");
                    if (a->out.empty()) throw Error("embed-text: --text needs --out FILE.npy");
                    if (cfg.is_null("llm.model") || cfg.is_null("llm.tokenizer"))
                      throw Error("embed-text: --text needs --model and --tokenizer");
                    const auto model = llm::LlamaModel::open(cfg.get_string("llm.model"), llm::LlamaOptions::from_config(cfg));
                    const llm::TextEmbedder embedder(model, llm::Tokenizer::load(cfg.get_string("llm.tokenizer")),
                                                     llm::TextEmbedOptions::from_config(cfg));
                    torch::Tensor out;
                    if (a->per_token) {
                      out = embedder.token_states({embedder.tokenizer().encode(a->text)}).front();
                    } else {
                      std::vector<std::string> words;
                      std::istringstream in(a->text);
                      for (std::string w; in >> w;) words.push_back(w);
                      out = embedder.word_states({llm::align_words(embedder.tokenizer(), words)}).front();
                    }
                    npy::save(a->out, out.to(torch::kFloat32));
                    std::printf("embed-text: (%lld, %lld) float32 -> %s\n", static_cast<long long>(out.size(0)),
                                static_cast<long long>(out.size(1)), a->out.c_str());
                    return;
                  }
                  if (!a->data.empty()) cfg.set_string("data.root", a->data);
                  if (!a->out.empty()) cfg.set_string("text.out", a->out);
                  const auto options = data::EmbedTextOptions::from_config(cfg);
                  const auto report = data::embed_text_cache(options, &cfg);
                  std::printf("embed-text: %s -> %s\n", report.summary().c_str(), options.cache_dir.string().c_str());
                });
              },
              30);

}  // namespace
}  // namespace llanim::cli

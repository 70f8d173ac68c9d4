// `llanim make-tiny-llm --data CORPUS --out DIR`: a small Llama for the demo and tests, made
// here rather than downloaded: a sentencepiece BPE tokenizer trained on the corpus's training
// transcripts (Llama-2's settings: byte fallback, split digits) and seeded random weights in
// the Hugging Face layout. Writes DIR/tokenizer.model, DIR/model.safetensors, DIR/config.json.
// Knobs: llm.tiny in configs/default.yaml. The same corpus and seed give the same files.
#include <cstdio>
#include <regex>

#include <spdlog/spdlog.h>

#include "apps/llanim/command.h"
#include "core/llm/llama_weights.h"
#include "core/llm/tokenizer.h"
#include "core/util/dtype.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/genea.h"
#include "data/tsv.h"

namespace llanim::cli {
namespace {

namespace fs = std::filesystem;

struct MakeTinyArgs {
  std::string data, out;
  int64_t vocab = 0, seed = -1;
  ConfigOptions config;
};

// Training text: the trn transcripts, about 24 words a line (sentencepiece skips lines over
// 4192 bytes, so a whole transcript per line would be lost).
std::string training_text(const fs::path& root) {
  std::string text;
  int64_t words = 0;
  for (const auto& clip : data::read_split(root, data::kTrainSplit))
    for (const auto role : {data::Role::MainAgent, data::Role::Interlocutor}) {
      int n = 0;
      for (const auto& w : data::read_transcript(clip.track(role).tsv)) {
        text += (n ? " " : "") + w.text;
        ++words;
        if (++n == 24) {
          text += "\n";
          n = 0;
        }
      }
      if (n) text += "\n";
    }
  if (words == 0) fail(root / data::kTrainSplit, "no words in the training transcripts: nothing to train a tokenizer on");
  return text;
}

Registrar reg("make-tiny-llm",
              "Train a BPE tokenizer on a corpus's transcripts and write a seeded random tiny Llama (safetensors)",
              [](CLI::App& sub) {
                auto a = std::make_shared<MakeTinyArgs>();
                sub.add_option("--data", a->data, "GENEA layout root whose trn transcripts train the tokenizer")->required();
                sub.add_option("--out", a->out, "output directory")->required();
                sub.add_option("--vocab", a->vocab, "BPE vocabulary size (default: llm.tiny.vocab_size)");
                sub.add_option("--seed", a->seed, "weight seed (default: llm.tiny.seed)");
                add_config_options(sub, a->config);
                sub.callback([a] {
                  const auto cfg = a->config.resolve();
                  const fs::path out = a->out;
                  const std::string text = training_text(a->data);
                  fs::create_directories(out);
                  const fs::path work = fs_util::temp_path_for(out / "tokenizer");
                  fs::create_directories(work);
                  llm::Tokenizer::TrainOptions t;
                  t.input = work / "text.txt";
                  t.model_prefix = work / "tokenizer";
                  t.vocab_size = a->vocab > 0 ? a->vocab : cfg.get_int("llm.tiny.vocab_size");
                  try {
                    fs_util::write_file_atomic(t.input, text);
                    try {
                      llm::Tokenizer::train(t);
                    } catch (const Error& e) {
                      // A small corpus cannot fill a big vocabulary: sentencepiece names the maximum.
                      std::smatch m;
                      const std::string msg = e.what();
                      if (!std::regex_search(msg, m, std::regex("value <= ([0-9]+)"))) throw;
                      spdlog::info("make-tiny-llm: the corpus supports at most {} pieces (asked {}): using {}",
                                   m[1].str(), t.vocab_size, m[1].str());
                      t.vocab_size = std::stoll(m[1].str());
                      llm::Tokenizer::train(t);
                    }
                    fs::rename(work / "tokenizer.model", out / "tokenizer.model");
                  } catch (...) {
                    std::error_code ec;
                    fs::remove_all(work, ec);
                    throw;
                  }
                  std::error_code ec;
                  fs::remove_all(work, ec);
                  const auto tok = llm::Tokenizer::load(out / "tokenizer.model");

                  llm::LlamaConfig c;
                  c.vocab_size = tok.vocab_size();
                  c.dim = cfg.get_int("llm.tiny.dim");
                  c.hidden_dim = cfg.get_int("llm.tiny.hidden_dim");
                  c.n_layers = cfg.get_int("llm.tiny.layers");
                  c.n_heads = cfg.get_int("llm.tiny.heads");
                  c.n_kv_heads = cfg.get_int("llm.tiny.kv_heads");
                  c.head_dim = c.n_heads > 0 ? c.dim / c.n_heads : 0;
                  c.max_seq_len = cfg.get_int("llm.tiny.context");
                  c.bos_id = tok.bos_id();
                  c.eos_id = tok.eos_id();
                  if (c.n_heads <= 0 || c.dim % c.n_heads != 0) fail_config("llm.tiny.dim", "must be a multiple of llm.tiny.heads");
                  const std::string dt = cfg.get_string("llm.tiny.dtype");
                  const auto parsed = parse_float_dtype(dt);
                  if (!parsed || *parsed == torch::kFloat64)
                    fail_config("llm.tiny.dtype", "float32, float16 or bfloat16, got " + dt);
                  const torch::Dtype dtype = *parsed;
                  const uint64_t seed = static_cast<uint64_t>(a->seed >= 0 ? a->seed : cfg.get_int("llm.tiny.seed"));
                  llm::write_random_llama(out, c, dtype, seed, cfg.get_double("llm.tiny.init_std"));
                  cfg.save(out / "make_tiny_llm.yaml");
                  std::printf("make-tiny-llm: tokenizer %lld pieces, model %s (%lld parameters) -> %s\n",
                              static_cast<long long>(c.vocab_size), c.describe().c_str(),
                              static_cast<long long>(c.parameters()), out.string().c_str());
                });
              },
              25);

}  // namespace
}  // namespace llanim::cli

// The bad-input catalogue: malformed files of every format llanim reads and bad command-line
// arguments, each run through the real `llanim` program. Every case must exit non-zero with
// exactly one "llanim: error:" line that names the file or the key (a fixed part of the
// message given per case), and leave nothing in the case's output directory.
#include <gtest/gtest.h>

#include <caffe2/serialize/inline_container.h>

#include <cstring>
#include <functional>
#include <sstream>

#include "core/audio/audio_io.h"
#include "core/llm/llama_weights.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "data/motion_cache.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

// ---- Fixture: a tiny corpus, its caches and a trained run (read-only for the cases) ----

class BadInputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing::ScratchDir();
    testing::build_tiny_corpus(root_->path(), {/*clips=*/2, /*seconds=*/6, /*speakers=*/2});
    testing::train_tiny_run(root_->path(), " --quiet --set model.variant=audio --set train.batch=2 --set train.epochs=1"
                                           " --set train.val_every=0");
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  static fs::path corpus() { return *root_ / "corpus"; }
  static fs::path cache() { return *root_ / "cache"; }
  static fs::path run_dir() { return *root_ / "run"; }
  static testing::ScratchDir* root_;
};
testing::ScratchDir* BadInputs::root_ = nullptr;

// ---- Crafted files ----

std::string u32le(uint32_t n) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  return s;
}
std::string u64le(uint64_t n) { return u32le(static_cast<uint32_t>(n)) + u32le(static_cast<uint32_t>(n >> 32)); }

void write_zip(const fs::path& path, const std::vector<std::pair<std::string, std::string>>& records) {
  caffe2::serialize::PyTorchStreamWriter writer(path.string());
  for (const auto& [name, bytes] : records) writer.writeRecord(name, bytes.data(), bytes.size());
  writer.writeEndOfFile();
}

std::string npy_bytes(const std::string& shape, const std::string& data, const std::string& descr = "<f4") {
  std::string h = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  h += std::string(63 - (10 + h.size()) % 64, ' ') + "\n";
  return std::string("\x93NUMPY\x01\x00", 8) + static_cast<char>(h.size() & 0xff) + static_cast<char>(h.size() >> 8) +
         h + data;
}

// A copy of the corpus, so a case can break one file of it.
fs::path corpus_copy(const fs::path& from, const fs::path& dir) {
  fs::copy(from, dir / "corpus", fs::copy_options::recursive);
  return dir / "corpus";
}

fs::path first_file(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ext) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw std::runtime_error("test bug: no " + ext + " in " + dir.string());
  return files.front();
}

std::string replace_first(std::string s, const std::string& from, const std::string& to) {
  const size_t i = s.find(from);
  if (i == std::string::npos) throw std::runtime_error("test bug: '" + from + "' not found");
  return s.replace(i, from.size(), to);
}

// ---- The cases ----

struct Case {
  std::string name;
  // Writes the bad input under `dir` and returns the llanim arguments ("{d}" stands for `dir`;
  // outputs go to {d}/out).
  std::function<std::string(const fs::path& dir)> setup;
  std::string needle;   // part of the error line: the file name or key, and the problem
};

// A copy of the trained run with one text of its config.yaml replaced (the run trained 1 epoch: a
// resume needs more to do anything).
fs::path edited_run(const fs::path& run, const fs::path& dir, const std::string& from, const std::string& to) {
  fs::copy(run, dir / "run", fs::copy_options::recursive);
  const std::string text = fs_util::read_file(dir / "run" / "config.yaml");
  if (text.find(from) == std::string::npos) throw std::runtime_error("test bug: no '" + from + "' in the run's config.yaml");
  fs_util::write_file_atomic(dir / "run" / "config.yaml", replace_first(text, from, to));
  return dir / "run";
}

fs::path last_checkpoint(const fs::path& run) {
  std::string name = fs_util::read_file(run / "checkpoints" / "last");
  while (!name.empty() && (name.back() == '\n' || name.back() == '\r')) name.pop_back();
  return run / "checkpoints" / name;
}

std::vector<Case> cases(const fs::path& corpus, const fs::path& cache, const fs::path& run) {
  const std::string trn_bvh = "trn/main-agent/bvh", trn_tsv = "trn/main-agent/tsv", trn_wav = "trn/main-agent/wav";
  // A copy of the corpus with the first `ext` file under `sub` edited, run through `command`
  // (prepare, or embed-audio for the WAVs, which prepare does not decode).
  const auto broken_corpus = [&](const std::string& command, const std::string& sub, const std::string& ext,
                                 const std::function<std::string(std::string)>& edit) {
    return [=](const fs::path& d) {
      const fs::path c = corpus_copy(corpus, d);
      const fs::path f = first_file(c / sub, ext);
      fs_util::write_file_atomic(f, edit(fs_util::read_file(f)));
      return command + " --data " + c.string() + " --out " + (d / "out").string();
    };
  };
  const auto break_file = [&](const std::string& sub, const std::string& ext,
                              const std::function<std::string(std::string)>& edit) {
    return broken_corpus("prepare", sub, ext, edit);
  };
  const auto embed_broken = [&](const std::string& sub, const std::string& ext,
                                const std::function<std::string(std::string)>& edit) {
    return broken_corpus("embed-audio --quiet", sub, ext, edit);
  };
  const auto write_then = [](const std::string& file, const std::string& bytes, const std::string& args) {
    return [=](const fs::path& d) {
      fs_util::write_file_atomic(d / file, bytes);
      return args;
    };
  };
  const std::string train = "train --cache " + cache.string() + " --out {d}/out --set train.epochs=1 ";
  const std::string pickle_head = "\x80\x02";
  std::vector<Case> v = {
      // Config files and --set.
      {"config is a directory", [=](const fs::path& d) { fs::create_directories(d / "conf"); return train + "--config " + (d / "conf").string(); }, "conf: is a directory"},
      {"config unknown key", write_then("c.yaml", "train:\n  lrate: 1\n", train + "--config {d}/c.yaml"), "unknown key 'train.lrate'"},
      {"config YAML syntax", write_then("c.yaml", "train: [1,\n", train + "--config {d}/c.yaml"), "c.yaml: YAML syntax error"},
      {"config not a mapping", write_then("c.yaml", "- 1\n", train + "--config {d}/c.yaml"), "c.yaml: a config must be a YAML mapping"},
      {"config inherits a missing file", write_then("c.yaml", "inherit: nothere.yaml\n", train + "--config {d}/c.yaml"), "c.yaml: inherit: 'nothere.yaml' not found"},
      {"config wrong type", write_then("c.yaml", "train:\n  batch: four\n", train + "--config {d}/c.yaml"), "key 'train.batch' expects an integer"},
      {"--set integer too large", write_then("x", "", train + "--set runtime.seed=99999999999999999999"), "config key 'runtime.seed'"},
      {"--set lr NaN", write_then("x", "", train + "--set train.lr=.nan"), "config key 'train.lr'"},
      {"--set beta out of range", write_then("x", "", train + "--set train.betas=[0.9,1.5]"), "config key 'train.betas'"},
      {"--set eps zero", write_then("x", "", train + "--set train.eps=0"), "config key 'train.eps'"},
      // A value rejected after the merge names where it was set; inherit and enum errors name key and file.
      {"config value names its file", write_then("c.yaml", "train:\n  eps: 0\n", train + "--config {d}/c.yaml"), "c.yaml)"},
      {"--set value names the --set", write_then("x", "", train + "--set train.eps=0"), "(from --set train.eps=0)"},
      {"config inherits a directory", [=](const fs::path& d) {
         fs::create_directories(d / "sub");
         fs_util::write_file_atomic(d / "c.yaml", "inherit: sub\n");
         return train + "--config " + (d / "c.yaml").string(); }, "c.yaml: inherit: 'sub' is a directory"},
      {"--set unknown normalizer kind", write_then("x", "", "prepare --data " + corpus.string() + " --out {d}/out --set motion.normalizer=zscore"),
       "config key 'motion.normalizer': unknown normalizer kind 'zscore'"},
      {"--set fps text", write_then("x", "", train + "--set data.fps=fast"), "key 'data.fps' expects a number"},
      {"--set without value", write_then("x", "", train + "--set train.lr"), "expected KEY=VALUE"},
      {"--set unknown key", write_then("x", "", train + "--set model.layers=3"), "unknown key 'model.layers'"},
      {"--set unknown clip boundary", write_then("x", "", train + "--set train.clip_boundary=ignore"), "config key 'train.clip_boundary'"},
      {"--set unknown normaliser", write_then("x", "", train + "--set model.variant=audio --set motion.normalizer=zscore"), "config key 'motion.normalizer'"},
      {"--set trim past every clip", write_then("x", "", train + "--set model.variant=audio --set model.audio_dim=0 --set data.trim_start=100000"), "data.trim_start (100000 frames)"},
      {"--set unknown precision", write_then("x", "", train + "--set runtime.precision=fp16"), "config key 'runtime.precision': unknown precision 'fp16'; valid: auto, 32"},
      {"--set unknown attention span", write_then("x", "", train + "--set model.variant=audio --set model.audio_dim=0 --set model.attention_span=all"), "config key 'model.attention_span'"},
      // The GENEA corpus: BVH, TSV, metadata.csv, WAV.
      {"BVH truncated", break_file(trn_bvh, ".bvh", [](std::string s) { return s.substr(0, s.rfind('\n', s.size() - s.size() / 3) + 1); }), "frame lines (truncated file?)"},
      {"BVH NaN value", break_file(trn_bvh, ".bvh", [](std::string s) { const size_t i = s.rfind('\n', s.size() - 2); return s.substr(0, i + 1) + "nan" + s.substr(s.find(' ', i + 1)); }), "NaN or Inf value"},
      {"BVH huge value", break_file(trn_bvh, ".bvh", [](std::string s) { const size_t i = s.rfind('\n', s.size() - 2); return s.substr(0, i + 1) + "1e300" + s.substr(s.find(' ', i + 1)); }), "joint positions are not finite or beyond"},
      {"BVH no MOTION", break_file(trn_bvh, ".bvh", [](std::string s) { return s.substr(0, s.find("MOTION")); }), "missing MOTION section"},
      {"BVH no channels", break_file(trn_bvh, ".bvh", [](std::string) { return std::string("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 0\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1000000000\nFrame Time: 0.0333333\n"); }), "declares no channels"},
      {"BVH garbage", break_file(trn_bvh, ".bvh", [](std::string) { return std::string("\x7f" "ELF binary\n"); }), ".bvh"},
      {"TSV not UTF-8", break_file(trn_tsv, ".tsv", [](std::string s) { return s + "99\t99.5\tcaf\xe9\n"; }), "text is not valid UTF-8"},
      {"TSV two columns", break_file(trn_tsv, ".tsv", [](std::string s) { return "0.1\t0.2\n" + s; }), "expected 3 tab-separated columns"},
      {"TSV time not a number", break_file(trn_tsv, ".tsv", [](std::string s) { return "abc\t0.2\thi\n" + s; }), "start time 'abc' is not a number"},
      {"TSV out of order", break_file(trn_tsv, ".tsv", [](std::string s) { return s + "5.0\t5.1\tearly\n0.0\t0.1\tlate\n"; }), "transcript is not in time order"},
      {"metadata.csv bad header", break_file("trn", ".csv", [](std::string s) { return "name,a,b,c,d\n" + s.substr(s.find('\n') + 1); }), "metadata.csv"},
      {"metadata.csv bad speaker id", break_file("trn", ".csv", [](std::string s) { const size_t i = s.find('\n') + 1; const size_t c = s.find(',', i); return s.substr(0, c + 1) + "x" + s.substr(s.find(',', c + 1)); }), "is not an integer speaker id"},
      {"metadata.csv prefix with a path", break_file("trn", ".csv", [](std::string s) { const size_t i = s.find('\n') + 1; return s.substr(0, i) + "trn_../../x" + s.substr(s.find(',', i)); }), "contains a path separator"},
      {"WAV garbage", embed_broken(trn_wav, ".wav", [](std::string) { return std::string("RIFF not really a wave file"); }), "cannot read audio"},
      {"WAV empty file", embed_broken(trn_wav, ".wav", [](std::string) { return std::string(); }), ".wav"},
      {"clip without its TSV", [=](const fs::path& d) {
         const fs::path c = corpus_copy(corpus, d);
         fs::remove(first_file(c / trn_tsv, ".tsv"));
         return "prepare --data " + c.string() + " --out " + (d / "out").string();
       }, "BVH has no matching TSV"},
      {"clip without its WAV", [=](const fs::path& d) {
         const fs::path c = corpus_copy(corpus, d);
         fs::remove(first_file(c / trn_wav, ".wav"));
         return "embed-audio --quiet --data " + c.string() + " --out " + (d / "out").string();
       }, "BVH has no matching WAV"},
      {"file not in metadata.csv", [=](const fs::path& d) {
         const fs::path c = corpus_copy(corpus, d);
         fs::copy_file(first_file(c / trn_bvh, ".bvh"), c / trn_bvh / "trn_2023_v0_999_main-agent.bvh");
         return "prepare --data " + c.string() + " --out " + (d / "out").string();
       }, "trn_2023_v0_999_main-agent.bvh: file is not listed in"},
      {"WAV at 4 Hz", [=](const fs::path& d) {
         const fs::path c = corpus_copy(corpus, d);
         audio::write_audio(first_file(c / trn_wav, ".wav"), std::vector<float>(40, 0.1f), 1, 4);
         return "embed-audio --quiet --data " + c.string() + " --out " + (d / "out").string(); }, "sample rate 4 Hz is below 8000 Hz"},
      // npy features.
      {"PASE+ npy with 0 features", [=](const fs::path& d) {
         fs::create_directories(d / "pase");
         for (const auto& e : fs::recursive_directory_iterator(corpus))
           if (e.path().extension() == ".wav")
             fs_util::write_file_atomic(d / "pase" / (e.path().stem().string() + ".npy"), npy_bytes("(180, 0)", ""));
         return "embed-audio --quiet --data " + corpus.string() + " --out " + (d / "out").string() + " --encoder pase-npy:" + (d / "pase").string(); }, "0 features per frame"},
      {"npy shape beyond the file", [=](const fs::path& d) {
         fs::create_directories(d / "pase");
         for (const auto& e : fs::recursive_directory_iterator(corpus))
           if (e.path().extension() == ".wav")
             fs_util::write_file_atomic(d / "pase" / (e.path().stem().string() + ".npy"), npy_bytes("(4294967296, 4294967296, 16)", std::string(64, '\0')));
         return "embed-audio --quiet --data " + corpus.string() + " --out " + (d / "out").string() + " --encoder pase-npy:" + (d / "pase").string(); }, "truncated .npy data: the shape"},
      {"npy bad magic", [=](const fs::path& d) {
         fs::create_directories(d / "pase");
         for (const auto& e : fs::recursive_directory_iterator(corpus))
           if (e.path().extension() == ".wav") fs_util::write_file_atomic(d / "pase" / (e.path().stem().string() + ".npy"), "not numpy");
         return "embed-audio --quiet --data " + corpus.string() + " --out " + (d / "out").string() + " --encoder pase-npy:" + (d / "pase").string(); }, "bad magic"},
      // Torch checkpoints (FGD).
      {"checkpoint not a zip", write_then("f.bin", "hello", "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() + " --fgd-checkpoint {d}/f.bin --out {d}/out"), "f.bin: not a torch zip checkpoint"},
      {"pickle nested 1e6 deep", [=](const fs::path& d) {
         write_zip(d / "f.bin", {{"data.pkl", pickle_head + "N" + std::string(1000000, '\x85') + "."}});
         return "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() + " --fgd-checkpoint " + (d / "f.bin").string() + " --out " + (d / "out").string(); }, "nested more than 200 deep"},
      {"pickle list containing itself", [=](const fs::path& d) {
         write_zip(d / "f.bin", {{"data.pkl", std::string("\x80\x02]q\x00" "h\x00" "a.", 9)}});
         return "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() + " --fgd-checkpoint " + (d / "f.bin").string() + " --out " + (d / "out").string(); }, "contains itself"},
      {"pickle unknown global", [=](const fs::path& d) {
         write_zip(d / "f.bin", {{"data.pkl", pickle_head + "cos\nsystem\nX" + u32le(2) + "ls\x85R."}});
         return "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() + " --fgd-checkpoint " + (d / "f.bin").string() + " --out " + (d / "out").string(); }, "unsupported global os.system"},
      // LLM checkpoints.
      {"GGUF bad magic", write_then("m.gguf", "GGUX" + std::string(60, '\0'), "embed-text --model {d}/m.gguf --tokenizer {d}/m.gguf --text hello --words --out {d}/out/x.npy"), "m.gguf"},
      {"llama2.c garbage", write_then("m.bin", std::string(4096, '\xff'), "embed-text --model {d}/m.bin --tokenizer {d}/m.bin --text hello --words --out {d}/out/x.npy"), "m.bin"},
      {"safetensors header past the end", [=](const fs::path& d) {
         llm::LlamaConfig c;
         c.dim = 64, c.hidden_dim = 128, c.n_layers = 1, c.n_heads = 4, c.n_kv_heads = 4, c.head_dim = 16;
         c.vocab_size = 512, c.max_seq_len = 256;
         fs_util::write_file_atomic(d / "config.json", llm::hf_config_json(c, "float32"));
         fs_util::write_file_atomic(d / "m.safetensors", u64le(uint64_t(1) << 30) + "{}");
         return "embed-text --model " + (d / "m.safetensors").string() + " --tokenizer " + (d / "m.safetensors").string() +
                " --text hello --words --out " + (d / "out" / "x.npy").string(); }, "m.safetensors"},
      // Study CSV.
      {"study CSV bad header", write_then("r.csv", "who,clip,left,right,response\n", "study --responses {d}/r.csv --out {d}/out"), "r.csv"},
      {"study CSV bad response", write_then("r.csv", "participant,clip,left,right,response\np1,c1,A,B,maybe\n", "study --responses {d}/r.csv --out {d}/out"), "r.csv:2"},
      {"study CSV not UTF-8", write_then("r.csv", "participant,clip,left,right,response\np\xE9,c1,A,B,clear_left\n", "study --responses {d}/r.csv --out {d}/out"),
       "r.csv:2: byte 0xE9 at column 2 is not UTF-8"},
      {"safetensors config flag as a string", [=](const fs::path& d) {
         llm::LlamaConfig c;
         c.dim = 64, c.hidden_dim = 128, c.n_layers = 1, c.n_heads = 4, c.n_kv_heads = 4, c.head_dim = 16;
         c.vocab_size = 512, c.max_seq_len = 256;
         fs_util::write_file_atomic(d / "config.json", replace_first(llm::hf_config_json(c, "float32"), "\"tie_word_embeddings\": false", "\"tie_word_embeddings\": \"true\""));
         fs_util::write_file_atomic(d / "m.safetensors", u64le(2) + "{}");
         return "embed-text --model " + (d / "m.safetensors").string() + " --tokenizer " + (d / "m.safetensors").string() +
                " --text hello --words --out " + (d / "out" / "x.npy").string(); }, "config.json: tie_word_embeddings must be true or false"},
      // Runs: generate, animate, evaluate.
      {"generate from no run", write_then("x", "", "generate --run {d}/norun --out {d}/out"), "norun"},
      {"generate truncated model.pt", [=](const fs::path& d) {
         fs::copy(run, d / "run", fs::copy_options::recursive);
         for (const auto& e : fs::recursive_directory_iterator(d / "run"))
           if (e.path().filename() == "model.pt") fs::resize_file(e.path(), 100);
         return "generate --run " + (d / "run").string() + " --checkpoint last --split val --out " + (d / "out").string(); }, "model.pt"},
      {"generate index names a path", [=](const fs::path& d) {
         fs::copy(cache, d / "cache", fs::copy_options::recursive);
         fs_util::write_file_atomic(d / "cache" / "index.json",
                                    replace_first(fs_util::read_file(d / "cache" / "index.json"), "\"val_2023_v0_000\"", "\"../../escape\""));
         return "generate --run " + run.string() + " --data " + (d / "cache").string() + " --split val --out " + (d / "out").string(); }, "track name '../../escape' contains a path separator"},
      {"resume of no run", write_then("x", "", "train --resume {d}"), "is not a run directory"},
      // A resume whose files were edited, or whose config changed a shape, says which file and what works.
      {"resume state.json step past the epoch", [=](const fs::path& d) {
         const fs::path r = edited_run(run, d, "epochs: 1\n", "epochs: 3\n");
         const fs::path state = last_checkpoint(r) / "state.json";
         auto j = read_json_file(state);
         j["step"] = 999999;
         fs_util::write_file_atomic(state, j.dump());
         return "train --resume " + r.string(); }, "state.json: step 999999 is past the end of an epoch"},
      {"resume state.json negative epoch", [=](const fs::path& d) {
         const fs::path r = edited_run(run, d, "epochs: 1\n", "epochs: 3\n");
         const fs::path state = last_checkpoint(r) / "state.json";
         auto j = read_json_file(state);
         j["epoch"] = -1;
         fs_util::write_file_atomic(state, j.dump());
         return "train --resume " + r.string(); }, "state.json: epoch is -1, but must not be negative"},
      {"resume with another train.batch", [=](const fs::path& d) {
         // A run stopped mid-epoch (max_steps), so its checkpoint holds the segment memory of 2 streams.
         const auto t = run_llanim("--threads 1 train --quiet --cache " + cache.string() + " --out " + (d / "run").string() +
                                   testing::kTinyModel + " --set model.variant=audio --set train.batch=2 --set train.epochs=1 --set train.max_steps=3"
                                   " --set train.val_every=0");
         if (t.status != 0) throw std::runtime_error("test bug: the mid-epoch run failed: " + t.output);
         std::string text = fs_util::read_file(d / "run" / "config.yaml");
         text = replace_first(replace_first(text, "max_steps: 3\n", "max_steps: 6\n"), "batch: 2\n", "batch: 4\n");
         fs_util::write_file_atomic(d / "run" / "config.yaml", text);
         return "train --resume " + (d / "run").string(); }, "config.yaml: train.batch is 4, but"},
      {"animate transcript not JSON", [=](const fs::path& d) {
         fs_util::write_file_atomic(d / "t.json", "{\"words\": [");
         return "animate --run " + run.string() + " --wav " + first_file(corpus / "val/main-agent/wav", ".wav").string() +
                " --transcript " + (d / "t.json").string() + " --out " + (d / "out" / "a.bvh").string(); }, "t.json"},
      {"animate WAV at 1 Hz", [=](const fs::path& d) {
         audio::write_audio(d / "slow.wav", std::vector<float>(20000, 0.1f), 1, 1);
         fs_util::write_file_atomic(d / "t.tsv", "0.1\t0.5\thello\n");
         return "animate --run " + run.string() + " --wav " + (d / "slow.wav").string() + " --transcript " + (d / "t.tsv").string() +
                " --out " + (d / "out" / "a.bvh").string(); }, "slow.wav: sample rate 1 Hz is below 8000 Hz"},
      // Word timings: align, transcribe, animate without a transcript (data/speech/).
      {"align WAV garbage", write_then("x.wav", "RIFF not really a wave file",
                                       "align --wav {d}/x.wav --text hello --out {d}/out/w.tsv"), "x.wav: cannot read audio"},
      {"align text file missing", [=](const fs::path& d) {
         audio::write_audio(d / "s.wav", std::vector<float>(16000, 0.0f), 1, 16000);
         return "align --wav " + (d / "s.wav").string() + " --text-file " + (d / "missing.txt").string() +
                " --out " + (d / "out" / "w.tsv").string(); }, "missing.txt: file not found"},
      {"align text of punctuation only", [=](const fs::path& d) {
         audio::write_audio(d / "s.wav", std::vector<float>(16000, 0.0f), 1, 16000);
         fs_util::write_file_atomic(d / "t.txt", "... -- !?\n");
         return "align --wav " + (d / "s.wav").string() + " --text-file " + (d / "t.txt").string() +
                " --out " + (d / "out" / "w.tsv").string(); }, "t.txt: no words to align"},
      {"align silent WAV", [=](const fs::path& d) {
         audio::write_audio(d / "quiet.wav", std::vector<float>(48000, 0.0f), 1, 16000);
         return "align --wav " + (d / "quiet.wav").string() + " --text \"hello there\" --out " + (d / "out" / "w.tsv").string(); },
       "quiet.wav: no speech found"},
      {"transcribe noise WAV", [=](const fs::path& d) {
         std::vector<float> x(48000);
         uint32_t r = 1;
         for (auto& v : x) v = static_cast<float>((r = r * 1664525u + 1013904223u) >> 8) / 16777216.0f * 0.4f - 0.2f;
         audio::write_audio(d / "hiss.wav", x, 1, 16000);
         return "transcribe --wav " + (d / "hiss.wav").string() + " --out " + (d / "out" / "w.tsv").string(); },
       "hiss.wav: no speech found"},
      {"align confidence out of range", [=](const fs::path& d) {
         audio::write_audio(d / "s.wav", std::vector<float>(16000, 0.0f), 1, 16000);
         return "align --wav " + (d / "s.wav").string() + " --text hi --set speech.min_confidence=2 --out " +
                (d / "out" / "w.tsv").string(); }, "config key 'speech.min_confidence'"},
      {"align acoustic model missing", [=](const fs::path& d) {
         audio::write_audio(d / "s.wav", std::vector<float>(16000, 0.0f), 1, 16000);
         return "align --wav " + (d / "s.wav").string() + " --text hi --set speech.acoustic_model=" + (d / "nomodel").string() +
                " --out " + (d / "out" / "w.tsv").string(); }, "config key 'speech.acoustic_model'"},
      {"animate silent WAV without transcript", [=](const fs::path& d) {
         audio::write_audio(d / "quiet.wav", std::vector<float>(48000, 0.0f), 1, 16000);
         return "animate --run " + run.string() + " --wav " + (d / "quiet.wav").string() + " --out " + (d / "out" / "a.bvh").string(); },
       "quiet.wav: no speech found"},
      {"evaluate manifest trigger backwards", [=](const fs::path& d) {
         fs_util::write_file_atomic(d / "m.json", R"({"lexicon": {}, "clips": [{"prefix": "val_2023_v0_000", "roles": {"main-agent": {"triggers": [{"word": "a", "gesture": "nod", "start": 3, "end": 1}]}}}]})");
         return "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() +
                " --manifest " + (d / "m.json").string() + " --out " + (d / "out").string(); }, "m.json: clip val_2023_v0_000: trigger 'a'"},
      {"evaluate manifest trigger after the clip's end", [=](const fs::path& d) {
         fs_util::write_file_atomic(d / "m.json", R"({"lexicon": {}, "clips": [{"prefix": "val_2023_v0_000", "roles": {"main-agent": {"triggers": [{"word": "a", "gesture": "nod", "start": 1e9, "end": 1.5e9}]}}}, {"prefix": "val_2023_v0_001", "roles": {"main-agent": {"triggers": []}}}]})");
         return "evaluate --real " + (corpus / "val/main-agent/bvh").string() + " --generated " + (corpus / "val/main-agent/bvh").string() +
                " --manifest " + (d / "m.json").string() + " --out " + (d / "out").string(); }, "m.json: clip val_2023_v0_000_main-agent: trigger 'a' (nod) starts at 1000000000.000 s, after the clip's end (6.000 s of motion)"},
      {"report of no run", write_then("x", "", "report --runs {d}/none --out {d}/out"), "none"},
      // render: BVH, frame rates, WAV, ffmpeg.
      {"render unreadable BVH", write_then("a.bvh", "HIERARCHY\nROOT a\n{\n", "render --bvh {d}/a.bvh --out {d}/out/a.mp4"), "a.bvh:"},
      {"render frame rates differ", [=](const fs::path& d) {
         const std::string bvh = fs_util::read_file(first_file(corpus / "val/main-agent/bvh", ".bvh"));
         fs_util::write_file_atomic(d / "a.bvh", bvh);
         const size_t i = bvh.find("Frame Time:");
         fs_util::write_file_atomic(d / "b.bvh", bvh.substr(0, i) + "Frame Time: 0.05" + bvh.substr(bvh.find('\n', i)));
         return "render --compare " + (d / "a.bvh").string() + " " + (d / "b.bvh").string() + " --out " + (d / "out" / "c.mp4").string(); },
       "b.bvh: frame time 0.050000 s differs from"},
      {"render WAV garbage", [=](const fs::path& d) {
         fs_util::write_file_atomic(d / "w.wav", "RIFF not really a wave file");
         return "render --bvh " + first_file(corpus / "val/main-agent/bvh", ".bvh").string() + " --wav " + (d / "w.wav").string() +
                " --out " + (d / "out" / "a.mp4").string(); }, "w.wav: cannot read audio"},
      {"render ffmpeg missing", [=](const fs::path& d) {
         return "render --bvh " + first_file(corpus / "val/main-agent/bvh", ".bvh").string() +
                " --set render.ffmpeg=/nonexistent/ffmpeg --out " + (d / "out" / "a.mp4").string(); },
       "/nonexistent/ffmpeg: cannot run ffmpeg"},
      {"render ffmpeg fails", [=](const fs::path& d) {
         return "render --bvh " + first_file(corpus / "val/main-agent/bvh", ".bvh").string() +
                " --set render.preset=nosuchpreset --width 64 --height 48 --out " + (d / "out" / "a.mp4").string(); },
       "a.mp4: ffmpeg failed: "},
      {"render odd width", [=](const fs::path& d) {
         return "render --bvh " + first_file(corpus / "val/main-agent/bvh", ".bvh").string() + " --width 641 --out " +
                (d / "out" / "a.mp4").string(); }, "config key 'render.width'"},

  };
  return v;
}

// Every regular file under `dir` (none when it does not exist).
std::vector<fs::path> files_under(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::exists(dir, ec)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (!e.is_directory()) out.push_back(e.path());
  return out;
}

TEST_F(BadInputs, EveryCaseIsOneLineNamingTheFileOrKeyAndLeavesNoOutput) {
  const auto all = cases(corpus(), cache(), run_dir());
  ASSERT_GE(all.size(), 40u);
  int n = 0;
  for (const Case& c : all) {
    SCOPED_TRACE(c.name);
    testing::ScratchDir d;
    const fs::path dir = d / std::to_string(n++);
    fs::create_directories(dir);
    std::string args = c.setup(dir);
    for (size_t i; (i = args.find("{d}")) != std::string::npos;) args.replace(i, 3, dir.string());
    const auto r = run_llanim("--threads 1 " + args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
    std::istringstream lines(r.output);
    std::vector<std::string> errors;
    for (std::string line; std::getline(lines, line);)
      if (line.rfind("llanim: error: ", 0) == 0) errors.push_back(line);
    EXPECT_EQ(errors.size(), 1u) << args << "\n" << r.output;
    if (errors.size() == 1) {
      EXPECT_NE(errors[0].find(c.needle), std::string::npos) << "expected '" << c.needle << "' in: " << errors[0];
      EXPECT_LT(errors[0].size(), 1000u) << errors[0];
    }
    EXPECT_TRUE(files_under(dir / "out").empty()) << "output left behind: " << files_under(dir / "out").front();
  }
}

TEST_F(BadInputs, AFullDiskKeepsTheFinishedTracksAndTheNextRunResumes) {
  // A file-size limit (ulimit -f, with SIGXFSZ ignored so that writes fail with EFBIG) stands in
  // for a disk that fills: the pose files do not fit, the words of the tst main agent (no BVH)
  // do. The error names the file and says how to resume; the cache keeps an index marked
  // incomplete (readers refuse it), and the next run skips what was finished.
  testing::ScratchDir d;
  const std::string out = (d / "cache").string();
  const std::string limited = "(trap '' XFSZ; ulimit -f 64; " + std::string(LLANIM_BINARY) + " --threads 1 ";
  const auto r = testing::run_command(limited + "prepare --data " + corpus().string() + " --out " + out + ")");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find(".npy: write failed: File too large"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("run `llanim prepare` again to resume"), std::string::npos) << r.output;
  ASSERT_TRUE(fs::exists(d / "cache" / "index.json")) << r.output;
  EXPECT_NE(fs_util::read_file(d / "cache" / "index.json").find("\"complete\": false"), std::string::npos);
  // A disk that fills part way: a directory where the last track's pose file goes makes that
  // one write fail after the others finished. They are kept, and the next run skips them.
  const auto index = read_json_file(cache() / "index.json");
  const auto& last = index["tracks"].back();
  const fs::path blocker =
      d / "cache" /
      (data::MotionCache::track_stem(last["split"], last["prefix"], data::parse_role(last["role"], cache())) +
       ".pose.npy");
  fs::remove_all(d / "cache");
  fs::create_directories(blocker / "x");
  const auto part = run_llanim("--threads 1 prepare --data " + corpus().string() + " --out " + out);
  EXPECT_NE(part.status, 0) << part.output;
  EXPECT_NE(part.output.find("run `llanim prepare` again to resume"), std::string::npos) << part.output;
  fs::remove_all(blocker);
  const auto again = run_llanim("--threads 1 prepare --data " + corpus().string() + " --out " + out);
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_EQ(again.output.find("skipped 0 tracks"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("processed 1, "), std::string::npos) << again.output;
  // embed-audio: every track's features are too big; the run says so and the next one finishes.
  const auto a = testing::run_command(limited + "embed-audio --quiet --data " + corpus().string() + " --out " + out + ")");
  EXPECT_NE(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("write failed: File too large"), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("run `llanim embed-audio` again to resume"), std::string::npos) << a.output;
  const auto b = run_llanim("--threads 1 embed-audio --quiet --data " + corpus().string() + " --out " + out);
  EXPECT_EQ(b.status, 0) << b.output;
}

}  // namespace
}  // namespace llanim

// A minimal reader for PyTorch zip checkpoints written by Python's `torch.save` (pickle protocol
// 2 in `<archive>/data.pkl`, tensor storages in `<archive>/data/<key>`). LibTorch's own unpickler
// rejects the official GENEA 2023 FGD checkpoint (CUDA storages, an OrderedDict with a
// `_metadata` attribute set through BUILD), so this reads exactly what such state-dict files use:
// dicts / OrderedDicts, lists, tuples, ints, floats, bools, strings, None and tensors rebuilt with
// `torch._utils._rebuild_tensor_v2`, every storage mapped to the CPU (LibTorch's
// torch::pickle_save files also read: their `restore_type_tag` wrappers are dropped). Any other
// opcode or global is an error naming the file and the opcode.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

namespace llanim::eval {

struct PickleValue;
// Values are shared like Python objects: the pickle memo and containers refer to one object.
using PickleValuePtr = std::shared_ptr<PickleValue>;

struct PickleValue {
  enum class Kind { None, Bool, Int, Float, String, Tuple, List, Dict, Tensor, Storage, Global };

  // The reader bounds nesting (kMaxDepth) and never builds a cycle, so that printing and
  // destroying a value recurse at most kMaxDepth deep; the destructor itself is iterative.
  static constexpr int kMaxDepth = 200;

  Kind kind = Kind::None;
  bool boolean = false;
  int64_t integer = 0;
  double real = 0.0;
  std::string text;                     // String; Global: "module.name"
  std::vector<PickleValuePtr> items;  // Tuple, List
  std::vector<std::pair<PickleValuePtr, PickleValuePtr>> entries;  // Dict, insertion order
  bool ordered = false;                 // Dict built as collections.OrderedDict
  torch::Tensor tensor;                 // Tensor; Storage: the flat (numel) storage
  // Reader bookkeeping: containers nested below this one (0 for a leaf), and whether this value
  // is already inside another container (then it is complete and may not change).
  int depth = 0;
  bool sealed = false;

  PickleValue() = default;
  PickleValue(const PickleValue&) = default;
  PickleValue(PickleValue&&) = default;
  PickleValue& operator=(const PickleValue&) = default;
  PickleValue& operator=(PickleValue&&) = default;
  ~PickleValue();

  bool is_dict() const { return kind == Kind::Dict; }
  // Entry of a dict with string key `key`, or nullptr (also when this is not a dict).
  const PickleValue* find(const std::string& key) const;
  // Same, but throws llanim::Error naming `key` when absent.
  const PickleValue& at(const std::string& key) const;
  // Typed access; llanim::Error naming the kind found otherwise.
  int64_t as_int() const;
  const std::string& as_string() const;
  const torch::Tensor& as_tensor() const;

  // Python-like one-line description, tensors as "tensor(float32, [128, 168, 3])", cut to about
  // `max_chars` characters (it goes into error messages).
  std::string repr(size_t max_chars = 200) const;
  static const char* kind_name(Kind kind);

 private:
  std::string repr_into(size_t budget) const;   // stops adding items once `budget` is passed
};

// Reads a torch zip checkpoint. Errors (llanim::Error naming the file): not a zip archive, no
// data.pkl record, an opcode or global this reader does not know, a storage record shorter than
// its tensors need, a malformed pickle.
PickleValue read_torch_pickle(const std::filesystem::path& path);

// A dict of string -> tensor (a module's state dict). Error naming `what` (e.g. the file and key)
// when `value` is not a dict or an entry is not string -> tensor.
std::map<std::string, torch::Tensor> state_dict(const PickleValue& value,
                                                const std::string& what = "state dict");

}  // namespace llanim::eval

// Reader for Python `torch.save` zip checkpoints: a pickle-protocol-2 interpreter for the opcodes
// state-dict files use, with tensor storages read from the zip records through LibTorch's
// caffe2::serialize::PyTorchStreamReader and mapped to the CPU.
#include "eval/torch_pickle.h"

#include <caffe2/serialize/inline_container.h>

#include <algorithm>
#include <cstring>
#include <sstream>
#include <unordered_map>

#include "core/util/error.h"

namespace llanim::eval {

namespace {

using Kind = PickleValue::Kind;

PickleValuePtr make(Kind kind) {
  auto v = std::make_shared<PickleValue>();
  v->kind = kind;
  return v;
}

// Names of the pickle opcodes (all protocols) for error messages.
const char* opcode_name(uint8_t op) {
  switch (op) {
    case '(': return "MARK";
    case '.': return "STOP";
    case '0': return "POP";
    case '1': return "POP_MARK";
    case '2': return "DUP";
    case 'F': return "FLOAT";
    case 'I': return "INT";
    case 'J': return "BININT";
    case 'K': return "BININT1";
    case 'L': return "LONG";
    case 'M': return "BININT2";
    case 'N': return "NONE";
    case 'P': return "PERSID";
    case 'Q': return "BINPERSID";
    case 'R': return "REDUCE";
    case 'S': return "STRING";
    case 'T': return "BINSTRING";
    case 'U': return "SHORT_BINSTRING";
    case 'V': return "UNICODE";
    case 'X': return "BINUNICODE";
    case 'a': return "APPEND";
    case 'b': return "BUILD";
    case 'c': return "GLOBAL";
    case 'd': return "DICT";
    case '}': return "EMPTY_DICT";
    case 'e': return "APPENDS";
    case 'g': return "GET";
    case 'h': return "BINGET";
    case 'i': return "INST";
    case 'j': return "LONG_BINGET";
    case 'l': return "LIST";
    case ']': return "EMPTY_LIST";
    case 'o': return "OBJ";
    case 'p': return "PUT";
    case 'q': return "BINPUT";
    case 'r': return "LONG_BINPUT";
    case 's': return "SETITEM";
    case 't': return "TUPLE";
    case ')': return "EMPTY_TUPLE";
    case 'u': return "SETITEMS";
    case 'G': return "BINFLOAT";
    case 'B': return "BINBYTES";
    case 'C': return "SHORT_BINBYTES";
    case 0x80: return "PROTO";
    case 0x81: return "NEWOBJ";
    case 0x82: return "EXT1";
    case 0x83: return "EXT2";
    case 0x84: return "EXT4";
    case 0x85: return "TUPLE1";
    case 0x86: return "TUPLE2";
    case 0x87: return "TUPLE3";
    case 0x88: return "NEWTRUE";
    case 0x89: return "NEWFALSE";
    case 0x8a: return "LONG1";
    case 0x8b: return "LONG4";
    case 0x8c: return "SHORT_BINUNICODE";
    case 0x8d: return "BINUNICODE8";
    case 0x8e: return "BINBYTES8";
    case 0x8f: return "EMPTY_SET";
    case 0x90: return "ADDITEMS";
    case 0x91: return "FROZENSET";
    case 0x92: return "NEWOBJ_EX";
    case 0x93: return "STACK_GLOBAL";
    case 0x94: return "MEMOIZE";
    case 0x95: return "FRAME";
    case 0x96: return "BYTEARRAY8";
    case 0x97: return "NEXT_BUFFER";
    case 0x98: return "READONLY_BUFFER";
    default: return "(not a pickle opcode)";
  }
}

// torch.<X>Storage -> dtype.
bool storage_dtype(const std::string& global, torch::ScalarType* out) {
  static const std::map<std::string, torch::ScalarType> table = {
      {"torch.FloatStorage", torch::kFloat32},   {"torch.DoubleStorage", torch::kFloat64},
      {"torch.HalfStorage", torch::kFloat16},    {"torch.BFloat16Storage", torch::kBFloat16},
      {"torch.LongStorage", torch::kInt64},      {"torch.IntStorage", torch::kInt32},
      {"torch.ShortStorage", torch::kInt16},     {"torch.CharStorage", torch::kInt8},
      {"torch.ByteStorage", torch::kUInt8},      {"torch.BoolStorage", torch::kBool}};
  const auto it = table.find(global);
  if (it == table.end()) return false;
  *out = it->second;
  return true;
}

bool keys_equal(const PickleValue& a, const PickleValue& b) {
  if (a.kind != b.kind) return false;
  switch (a.kind) {
    case Kind::String: return a.text == b.text;
    case Kind::Int: return a.integer == b.integer;
    case Kind::Bool: return a.boolean == b.boolean;
    case Kind::None: return true;
    default: return &a == &b;
  }
}

class Unpickler {
 public:
  Unpickler(std::string name, const std::string& bytes, caffe2::serialize::PyTorchStreamReader& zip)
      : name_(std::move(name)), bytes_(bytes), zip_(zip) {}

  PickleValuePtr run() {
    for (;;) {
      const size_t at = pos_;
      const uint8_t op = byte();
      switch (op) {
        case 0x80: {  // PROTO
          const uint8_t proto = byte();
          if (proto > 2) error(at, "pickle protocol " + std::to_string(proto) + " (only 2 is read)");
          break;
        }
        case '.':  // STOP
          if (stack_.size() != 1 || !marks_.empty())
            error(at, "STOP with " + std::to_string(stack_.size()) + " values on the stack");
          return stack_.back();
        case '(': marks_.push_back(stack_.size()); break;  // MARK
        case 'N': push(make(Kind::None)); break;
        case 0x88: push(boolean(true)); break;   // NEWTRUE
        case 0x89: push(boolean(false)); break;  // NEWFALSE
        case 'K': push(integer(byte())); break;  // BININT1
        case 'M': {                              // BININT2
          const uint32_t lo = byte();
          push(integer(lo | (uint32_t(byte()) << 8)));
          break;
        }
        case 'J': {  // BININT: signed 32-bit little endian
          uint32_t u = 0;
          for (int i = 0; i < 4; ++i) u |= uint32_t(byte()) << (8 * i);
          push(integer(static_cast<int32_t>(u)));
          break;
        }
        case 0x8a: {  // LONG1: n-byte two's complement little endian
          const uint8_t n = byte();
          if (n > 8) error(at, "LONG1 of " + std::to_string(n) + " bytes does not fit int64");
          uint64_t u = 0;
          for (int i = 0; i < n; ++i) u |= uint64_t(byte()) << (8 * i);
          if (n > 0 && n < 8 && (u >> (8 * n - 1)) & 1) u |= ~uint64_t(0) << (8 * n);
          push(integer(static_cast<int64_t>(u)));
          break;
        }
        case 'G': {  // BINFLOAT: big-endian double
          uint64_t u = 0;
          for (int i = 0; i < 8; ++i) u = (u << 8) | byte();
          auto v = make(Kind::Float);
          std::memcpy(&v->real, &u, sizeof u);
          push(v);
          break;
        }
        case 'X': {  // BINUNICODE
          uint32_t n = 0;
          for (int i = 0; i < 4; ++i) n |= uint32_t(byte()) << (8 * i);
          need(n, at);
          auto v = make(Kind::String);
          v->text = bytes_.substr(pos_, n);
          pos_ += n;
          push(v);
          break;
        }
        case ')': push(make(Kind::Tuple)); break;  // EMPTY_TUPLE
        case 't': {                                // TUPLE
          auto v = make(Kind::Tuple);
          for (auto& item : pop_mark(at)) add_item(at, *v, std::move(item));
          push(v);
          break;
        }
        case 0x85: case 0x86: case 0x87: {  // TUPLE1..3
          const size_t n = op - 0x84;
          if (stack_.size() < n || (!marks_.empty() && stack_.size() - n < marks_.back()))
            error(at, "TUPLE" + std::to_string(n) + " on a short stack");
          auto v = make(Kind::Tuple);
          for (auto it = stack_.end() - n; it != stack_.end(); ++it) add_item(at, *v, std::move(*it));
          stack_.resize(stack_.size() - n);
          push(v);
          break;
        }
        case ']': push(make(Kind::List)); break;  // EMPTY_LIST
        case 'a': {                               // APPEND
          auto item = pop(at);
          add_item(at, container(at, Kind::List), std::move(item));
          break;
        }
        case 'e': {  // APPENDS
          auto items = pop_mark(at);
          auto& list = container(at, Kind::List);
          for (auto& item : items) add_item(at, list, std::move(item));
          break;
        }
        case '}': push(make(Kind::Dict)); break;  // EMPTY_DICT
        case 's': {                               // SETITEM
          auto value = pop(at);
          auto key = pop(at);
          set_item(at, container(at, Kind::Dict), key, value);
          break;
        }
        case 'u': {  // SETITEMS
          auto items = pop_mark(at);
          if (items.size() % 2) error(at, "SETITEMS with an odd number of values");
          auto& dict = container(at, Kind::Dict);
          for (size_t i = 0; i < items.size(); i += 2) set_item(at, dict, items[i], items[i + 1]);
          break;
        }
        case 'h': get(at, byte()); break;  // BINGET
        case 'j': get(at, u32()); break;   // LONG_BINGET
        case 'q': put(at, byte()); break;  // BINPUT
        case 'r': put(at, u32()); break;   // LONG_BINPUT
        case 'c': {                        // GLOBAL
          const std::string module = line(at);
          const std::string qualname = line(at);
          push(global(at, module + "." + qualname));
          break;
        }
        case 'R': {  // REDUCE
          auto args = pop(at);
          auto callable = pop(at);
          if (args->kind == Kind::Tuple) args->sealed = true;
          push(reduce(at, *callable, *args));
          break;
        }
        case 'b': {  // BUILD: only OrderedDict's `_metadata` state, which a state dict can ignore
          pop(at);
          if (stack_.empty() || stack_.back()->kind != Kind::Dict)
            error(at, "BUILD on a " + std::string(stack_.empty() ? "empty stack"
                                                                 : PickleValue::kind_name(stack_.back()->kind)) +
                          " (only a dict's state is accepted)");
          break;
        }
        case 'Q': {  // BINPERSID
          auto pid = pop(at);
          push(storage(at, *pid));
          break;
        }
        default: {
          std::ostringstream os;
          os << "unsupported pickle opcode " << opcode_name(op) << " (0x" << std::hex << int(op)
             << ")";
          error(at, os.str());
        }
      }
    }
  }

 private:
  [[noreturn]] void error(size_t at, const std::string& what) const {
    fail(name_, "data.pkl byte " + std::to_string(at) + ": " + what);
  }
  void need(size_t n, size_t at) const {
    if (pos_ + n > bytes_.size()) error(at, "truncated pickle");
  }
  uint8_t byte() {
    need(1, pos_);
    return static_cast<uint8_t>(bytes_[pos_++]);
  }
  uint32_t u32() {
    uint32_t n = 0;
    for (int i = 0; i < 4; ++i) n |= uint32_t(byte()) << (8 * i);
    return n;
  }
  std::string line(size_t at) {
    const size_t end = bytes_.find('\n', pos_);
    if (end == std::string::npos) error(at, "truncated GLOBAL");
    std::string s = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  static PickleValuePtr boolean(bool b) {
    auto v = make(Kind::Bool);
    v->boolean = b;
    return v;
  }
  static PickleValuePtr integer(int64_t i) {
    auto v = make(Kind::Int);
    v->integer = i;
    return v;
  }
  void push(PickleValuePtr v) { stack_.push_back(std::move(v)); }
  PickleValuePtr pop(size_t at) {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back()))
      error(at, "pop from an empty stack");
    auto v = stack_.back();
    stack_.pop_back();
    return v;
  }
  std::vector<PickleValuePtr> pop_mark(size_t at) {
    if (marks_.empty()) error(at, "no MARK on the stack");
    const size_t m = marks_.back();
    marks_.pop_back();
    // Every pop respects the innermost mark, so this holds; kept as a check (found by
    // fuzz_torch_pickle when TUPLE1-3 could still pop below a mark).
    if (m > stack_.size()) error(at, "MARK above the top of the stack");
    std::vector<PickleValuePtr> items(stack_.begin() + m, stack_.end());
    stack_.resize(m);
    return items;
  }
  PickleValue& container(size_t at, Kind kind) {
    if (stack_.empty() || stack_.back()->kind != kind)
      error(at, std::string("expected a ") + PickleValue::kind_name(kind) + " on the stack");
    if (stack_.back()->sealed)
      error(at, std::string("changes a ") + PickleValue::kind_name(kind) +
                    " that is already inside another value (recursive structures are not read)");
    return *stack_.back();
  }
  // Every value placed into a container goes through here. A value inside a container is sealed
  // (complete, never changed again), so no container can come to hold itself: the structure stays
  // a tree of shared values, at most kMaxDepth deep (docs/formats.md "Torch checkpoints").
  void place(size_t at, PickleValue& parent, const PickleValuePtr& child) {
    if (child.get() == &parent) error(at, "a container that contains itself (recursive structures are not read)");
    if (child->depth + 1 > PickleValue::kMaxDepth)
      error(at, "values nested more than " + std::to_string(PickleValue::kMaxDepth) + " deep");
    child->sealed = true;
    parent.depth = std::max(parent.depth, child->depth + 1);
  }
  void add_item(size_t at, PickleValue& parent, PickleValuePtr child) {
    place(at, parent, child);
    parent.items.push_back(std::move(child));
  }
  void set_item(size_t at, PickleValue& dict, const PickleValuePtr& key, const PickleValuePtr& value) {
    place(at, dict, key);
    place(at, dict, value);
    for (auto& e : dict.entries) {
      if (keys_equal(*e.first, *key)) {
        e.second = value;
        return;
      }
    }
    if (dict.entries.size() >= kMaxDictEntries)
      error(at, "a dict of more than " + std::to_string(kMaxDictEntries) + " entries");
    dict.entries.emplace_back(key, value);
  }
  void get(size_t at, uint32_t index) {
    const auto it = memo_.find(index);
    if (it == memo_.end()) error(at, "memo entry " + std::to_string(index) + " not set");
    push(it->second);
  }
  void put(size_t at, uint32_t index) {
    if (stack_.empty()) error(at, "PUT on an empty stack");
    memo_[index] = stack_.back();
  }

  PickleValuePtr global(size_t at, const std::string& name) const {
    torch::ScalarType dtype;
    if (name != "collections.OrderedDict" && name != "torch._utils._rebuild_tensor_v2" &&
        name != "torch._utils._rebuild_parameter" && name != "torch.jit._pickle.restore_type_tag" &&
        !storage_dtype(name, &dtype))
      error(at, "unsupported global " + name);
    auto v = make(Kind::Global);
    v->text = name;
    return v;
  }

  static std::string ints_repr(const std::vector<int64_t>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
    return s + "]";
  }

  static int64_t int_arg(const PickleValue& v, const char* what, const Unpickler& self,
                         size_t at) {
    if (v.kind != Kind::Int && v.kind != Kind::Bool)
      self.error(at, std::string(what) + " is a " + PickleValue::kind_name(v.kind));
    return v.kind == Kind::Int ? v.integer : v.boolean;
  }
  std::vector<int64_t> ints_arg(const PickleValue& v, const char* what, size_t at) const {
    if (v.kind != Kind::Tuple && v.kind != Kind::List)
      error(at, std::string(what) + " is a " + PickleValue::kind_name(v.kind));
    std::vector<int64_t> out;
    for (const auto& i : v.items) out.push_back(int_arg(*i, what, *this, at));
    return out;
  }

  PickleValuePtr reduce(size_t at, const PickleValue& callable,
                            const PickleValue& args) const {
    if (callable.kind != Kind::Global) error(at, "REDUCE of a non-callable");
    if (args.kind != Kind::Tuple) error(at, "REDUCE arguments are not a tuple");
    const auto& a = args.items;
    if (callable.text == "collections.OrderedDict") {
      if (!a.empty()) error(at, "OrderedDict with arguments");
      auto v = make(Kind::Dict);
      v->ordered = true;
      return v;
    }
    if (callable.text == "torch._utils._rebuild_tensor_v2") {
      // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
      if (a.size() != 6 && a.size() != 7)
        error(at, "_rebuild_tensor_v2 with " + std::to_string(a.size()) + " arguments");
      if (a[0]->kind != Kind::Storage) error(at, "_rebuild_tensor_v2 of a non-storage");
      const auto& st = a[0]->tensor;
      const int64_t offset = int_arg(*a[1], "storage offset", *this, at);
      const auto size = ints_arg(*a[2], "tensor size", at);
      const auto stride = ints_arg(*a[3], "tensor stride", at);
      if (size.size() != stride.size()) error(at, "tensor size and stride differ in length");
      // Checked products: a crafted shape must not overflow into a small (or negative) count.
      int64_t last = offset, numel = 1;
      for (size_t i = 0; i < size.size(); ++i) {
        if (size[i] < 0 || stride[i] < 0) error(at, "negative tensor size or stride");
        int64_t reach = 0;
        if (__builtin_mul_overflow(numel, size[i], &numel) ||
            (size[i] > 0 && (__builtin_mul_overflow(size[i] - 1, stride[i], &reach) ||
                             __builtin_add_overflow(last, reach, &last))))
          error(at, "tensor size " + ints_repr(size) + " with stride " + ints_repr(stride) + " overflows int64");
      }
      if (offset < 0 || (numel > 0 && last >= st.numel()))
        error(at, "tensor view reaches element " + std::to_string(last) + " of a storage of " +
                      std::to_string(st.numel()));
      // Zero or overlapping strides would let a small storage expand into a huge copy; state
      // dicts never hold such views.
      if (numel > st.numel())
        error(at, "tensor of " + std::to_string(numel) + " elements over a storage of " + std::to_string(st.numel()) +
                      " (zero or overlapping strides are not read)");
      auto v = make(Kind::Tensor);
      v->tensor = numel == 0 ? torch::empty(size, st.options())
                             : st.as_strided(size, stride, offset).clone();
      return v;
    }
    if (callable.text == "torch._utils._rebuild_parameter") {  // (data, requires_grad, hooks)
      if (a.size() != 3 || a[0]->kind != Kind::Tensor) error(at, "malformed _rebuild_parameter");
      return a[0];
    }
    if (callable.text == "torch.jit._pickle.restore_type_tag") {  // (value, type string)
      if (a.size() != 2) error(at, "malformed restore_type_tag");
      return a[0];
    }
    error(at, "REDUCE of " + callable.text + " (only a callable, not a constructor)");
  }

  // ('storage', storage_type, key, location, numel) -> the storage read from data/<key>.
  PickleValuePtr storage(size_t at, const PickleValue& pid) {
    if (pid.kind != Kind::Tuple || pid.items.size() != 5 || pid.items[0]->kind != Kind::String ||
        pid.items[0]->text != "storage")
      error(at, "persistent id is not ('storage', type, key, location, numel): " + pid.repr());
    const auto& type = *pid.items[1];
    torch::ScalarType dtype;
    if (type.kind != Kind::Global || !storage_dtype(type.text, &dtype))
      error(at, "persistent id with storage type " + type.repr());
    if (pid.items[2]->kind != Kind::String) error(at, "storage key is not a string");
    const std::string key = pid.items[2]->text;
    const int64_t numel = int_arg(*pid.items[4], "storage size", *this, at);
    if (numel < 0) error(at, "negative storage size");
    auto& cached = storages_[key];
    if (!cached) {
      const std::string record = "data/" + key;
      if (!zip_.hasRecord(record)) fail(name_, "missing storage record " + record);
      at::DataPtr data;
      size_t size = 0;
      try {
        std::tie(data, size) = zip_.getRecord(record);
      } catch (const c10::Error& e) {
        fail(name_, "cannot read record " + record + ": " + e.what_without_backtrace());
      }
      if (static_cast<uint64_t>(numel) > size / c10::elementSize(dtype))
        fail(name_, "record " + record + " is truncated: " + std::to_string(size) + " bytes, the storage needs " +
                        std::to_string(numel) + " elements of " + std::to_string(c10::elementSize(dtype)) + " bytes");
      const size_t needed = size_t(numel) * c10::elementSize(dtype);
      if (size < needed)
        fail(name_, "record " + record + " is truncated: " + std::to_string(size) +
                        " bytes, the storage needs " + std::to_string(needed));
      cached = make(Kind::Storage);
      cached->tensor = torch::empty({numel}, torch::TensorOptions().dtype(dtype));
      if (needed) std::memcpy(cached->tensor.data_ptr(), data.get(), needed);
    } else if (cached->tensor.scalar_type() != dtype || cached->tensor.numel() != numel) {
      error(at, "storage " + key + " referenced with two types or sizes");
    }
    return cached;
  }

  // A dict entry is at least two BINUNICODE/BINGET opcodes; this is far beyond any state dict and
  // keeps the linear key search (insertion order matters) from going quadratic on crafted input.
  static constexpr size_t kMaxDictEntries = 100000;

  std::string name_;
  const std::string& bytes_;
  caffe2::serialize::PyTorchStreamReader& zip_;
  size_t pos_ = 0;
  std::vector<PickleValuePtr> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint32_t, PickleValuePtr> memo_;
  std::map<std::string, PickleValuePtr> storages_;
};

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

}  // namespace

const char* PickleValue::kind_name(Kind kind) {
  switch (kind) {
    case Kind::None: return "None";
    case Kind::Bool: return "bool";
    case Kind::Int: return "int";
    case Kind::Float: return "float";
    case Kind::String: return "str";
    case Kind::Tuple: return "tuple";
    case Kind::List: return "list";
    case Kind::Dict: return "dict";
    case Kind::Tensor: return "tensor";
    case Kind::Storage: return "storage";
    case Kind::Global: return "global";
  }
  return "?";
}

const PickleValue* PickleValue::find(const std::string& key) const {
  if (kind != Kind::Dict) return nullptr;
  for (const auto& e : entries)
    if (e.first->kind == Kind::String && e.first->text == key) return e.second.get();
  return nullptr;
}

const PickleValue& PickleValue::at(const std::string& key) const {
  if (kind != Kind::Dict) throw Error(std::string("expected a dict, found a ") + kind_name(kind));
  const auto* v = find(key);
  if (!v) throw Error("no key '" + key + "' in the checkpoint dict");
  return *v;
}

int64_t PickleValue::as_int() const {
  if (kind != Kind::Int) throw Error(std::string("expected an int, found a ") + kind_name(kind));
  return integer;
}

const std::string& PickleValue::as_string() const {
  if (kind != Kind::String) throw Error(std::string("expected a str, found a ") + kind_name(kind));
  return text;
}

const torch::Tensor& PickleValue::as_tensor() const {
  if (kind != Kind::Tensor) throw Error(std::string("expected a tensor, found a ") + kind_name(kind));
  return tensor;
}

PickleValue::~PickleValue() {
  // Children whose last owner is this value are emptied before they die, so that destroying a
  // deep value needs no deep recursion.
  std::vector<PickleValuePtr> pending;
  const auto take = [&](PickleValue& v) {
    for (auto& i : v.items) pending.push_back(std::move(i));
    for (auto& [k, x] : v.entries) {
      pending.push_back(std::move(k));
      pending.push_back(std::move(x));
    }
    v.items.clear();
    v.entries.clear();
  };
  take(*this);
  while (!pending.empty()) {
    PickleValuePtr v = std::move(pending.back());
    pending.pop_back();
    if (v && v.use_count() == 1) take(*v);
  }
}

std::string PickleValue::repr(size_t max_chars) const {
  std::string out = repr_into(max_chars);
  if (out.size() > max_chars) out = out.substr(0, max_chars) + "...";
  return out;
}

std::string PickleValue::repr_into(size_t budget) const {
  std::ostringstream os;
  switch (kind) {
    case Kind::None: os << "None"; break;
    case Kind::Bool: os << (boolean ? "True" : "False"); break;
    case Kind::Int: os << integer; break;
    case Kind::Float: os << real; break;
    case Kind::String: os << "'" << text.substr(0, budget) << "'"; break;
    case Kind::Global: os << text; break;
    case Kind::Tuple:
    case Kind::List: {
      os << (kind == Kind::Tuple ? "(" : "[");
      for (size_t i = 0; i < items.size() && static_cast<size_t>(os.tellp()) <= budget; ++i)
        os << (i ? ", " : "") << items[i]->repr_into(budget);
      if (kind == Kind::Tuple && items.size() == 1) os << ",";
      os << (kind == Kind::Tuple ? ")" : "]");
      break;
    }
    case Kind::Dict: {
      os << (ordered ? "OrderedDict{" : "{");
      for (size_t i = 0; i < entries.size() && static_cast<size_t>(os.tellp()) <= budget; ++i)
        os << (i ? ", " : "") << entries[i].first->repr_into(budget) << ": " << entries[i].second->repr_into(budget);
      os << "}";
      break;
    }
    case Kind::Tensor:
    case Kind::Storage: {
      os << (kind == Kind::Tensor ? "tensor(" : "storage(") << tensor.scalar_type() << ", "
         << tensor.sizes() << ")";
      break;
    }
  }
  return os.str();
}

PickleValue read_torch_pickle(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "cannot open checkpoint (no such file)");
  std::unique_ptr<caffe2::serialize::PyTorchStreamReader> zip;
  try {
    zip = std::make_unique<caffe2::serialize::PyTorchStreamReader>(path.string());
  } catch (const c10::Error& e) {
    fail(path, "not a torch zip checkpoint (" + first_line(e.what_without_backtrace()) + ")");
  }
  if (!zip->hasRecord("data.pkl")) fail(path, "no data.pkl record in the checkpoint archive");
  std::string pickle;
  try {
    auto [data, size] = zip->getRecord("data.pkl");
    pickle.assign(static_cast<const char*>(data.get()), size);
  } catch (const c10::Error& e) {
    fail(path, "cannot read data.pkl (" + first_line(e.what_without_backtrace()) + ")");
  }
  Unpickler unpickler(path.string(), pickle, *zip);
  return *unpickler.run();
}

std::map<std::string, torch::Tensor> state_dict(const PickleValue& value,
                                                const std::string& what) {
  if (value.kind != PickleValue::Kind::Dict)
    throw Error(what + ": expected a dict of tensors, found a " +
                PickleValue::kind_name(value.kind));
  std::map<std::string, torch::Tensor> out;
  for (const auto& [key, v] : value.entries) {
    if (key->kind != PickleValue::Kind::String || v->kind != PickleValue::Kind::Tensor)
      throw Error(what + ": entry " + key->repr() + " -> " + v->repr() + " is not str -> tensor");
    out[key->text] = v->tensor;
  }
  return out;
}

}  // namespace llanim::eval

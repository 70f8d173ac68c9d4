// .npy reader and writer (see npy.h). Header: magic "\x93NUMPY", version, header length,
// then a Python dict literal {'descr': '<f4', 'fortran_order': False, 'shape': (N, D), }.
#include "core/util/npy.h"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::npy {

namespace {

struct DtypeInfo {
  const char* descr;
  torch::ScalarType type;
  size_t size;
};

const DtypeInfo kDtypes[] = {
    {"<f2", torch::kFloat16, 2}, {"<f4", torch::kFloat32, 4}, {"<f8", torch::kFloat64, 8},
    {"<i4", torch::kInt32, 4},   {"<i8", torch::kInt64, 8},   {"|u1", torch::kUInt8, 1},
    {"|b1", torch::kBool, 1},
};

std::string dict_value(const std::string& header, const std::string& key, const std::string& name) {
  const auto k = header.find("'" + key + "'");
  if (k == std::string::npos) fail(name, "npy header has no '" + key + "'");
  auto colon = header.find(':', k);
  if (colon == std::string::npos) fail(name, "malformed npy header");
  size_t start = header.find_first_not_of(' ', colon + 1);
  if (start == std::string::npos) fail(name, "malformed npy header");
  if (header[start] == '\'') {
    const auto end = header.find('\'', start + 1);
    return header.substr(start + 1, end - start - 1);
  }
  if (header[start] == '(') {
    const auto end = header.find(')', start);
    if (end == std::string::npos) fail(name, "malformed npy shape");
    return header.substr(start + 1, end - start - 1);
  }
  const auto end = header.find_first_of(",}", start);
  return header.substr(start, end - start);
}

// The header at the start of `bytes` (at least the whole header), for a file of `file_size`
// bytes: dtype, shape and data offset, the data's size checked against the file's.
Header parse_header(const std::string& bytes, size_t file_size, const std::string& name) {
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0)
    fail(name, "not a .npy file (bad magic)");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) fail(name, "truncated .npy header");
    uint32_t len;
    std::memcpy(&len, bytes.data() + 8, 4);
    header_len = len;
    offset = 12;
  } else {
    fail(name, "unsupported .npy version " + std::to_string(major));
  }
  if (bytes.size() < offset + header_len) fail(name, "truncated .npy header");
  const std::string header = bytes.substr(offset, header_len);
  offset += header_len;

  const std::string descr = dict_value(header, "descr", name);
  const DtypeInfo* info = nullptr;
  for (const auto& d : kDtypes)
    if (descr == d.descr || (descr.size() == 3 && descr[0] == '=' && descr.substr(1) == std::string(d.descr).substr(1)))
      info = &d;
  if (!info) fail(name, "unsupported .npy dtype '" + descr + "'");
  if (dict_value(header, "fortran_order", name) != "False")
    fail(name, "Fortran-order .npy arrays are not supported");

  Header h;
  h.dtype = info->type;
  h.item_size = info->size;
  h.data_offset = offset;
  const std::string shape_text = dict_value(header, "shape", name);
  size_t pos = 0;
  while (pos < shape_text.size()) {
    const auto next = shape_text.find(',', pos);
    std::string item = shape_text.substr(pos, next == std::string::npos ? std::string::npos : next - pos);
    item.erase(0, item.find_first_not_of(' '));
    if (!item.empty()) {
      try {
        h.shape.push_back(std::stoll(item));
      } catch (const std::exception&) {
        fail(name, "malformed .npy shape '" + shape_text + "'");
      }
    }
    if (next == std::string::npos) break;
    pos = next + 1;
  }
  // Checked against the bytes actually there before anything is allocated: a crafted shape must
  // neither overflow nor ask for more than the file holds.
  const size_t available = file_size > offset ? file_size - offset : 0;
  uint64_t count = 1;
  for (auto d : h.shape)
    if (d < 0) fail(name, "negative dimension in .npy shape '" + shape_text + "'");
  if (std::find(h.shape.begin(), h.shape.end(), 0) != h.shape.end()) count = 0;
  for (auto d : h.shape) {
    if (count == 0) break;
    if (__builtin_mul_overflow(count, static_cast<uint64_t>(d), &count) || count > available)
      fail(name, "truncated .npy data: the shape " + shape_text + " needs more than the " + std::to_string(available) +
                     " bytes the file holds");
  }
  const size_t nbytes = static_cast<size_t>(count) * info->size;
  if (file_size < offset + nbytes)
    fail(name, "truncated .npy data: expected " + std::to_string(nbytes) + " bytes, found " + std::to_string(available));
  return h;
}

}  // namespace

torch::Tensor parse(const std::string& bytes, const std::string& name) {
  const Header h = parse_header(bytes, bytes.size(), name);
  auto t = torch::empty(h.shape, torch::TensorOptions().dtype(h.dtype));
  const size_t nbytes = static_cast<size_t>(t.numel()) * h.item_size;
  // An empty tensor has no storage (data_ptr() is null), and memcpy's pointers must never be
  // null, even for 0 bytes (found by fuzz_npy).
  if (nbytes > 0) std::memcpy(t.data_ptr(), bytes.data() + h.data_offset, nbytes);
  return t;
}

Header read_header(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  std::string head(12, '\0');
  ssize_t got = ::fstat(fd, &st) == 0 ? ::pread(fd, head.data(), head.size(), 0) : -1;
  if (got >= 10 && std::memcmp(head.data(), "\x93NUMPY", 6) == 0) {
    // The header's length, then the whole header (at most 4 GB in format 2; bounded by the file).
    size_t len = static_cast<unsigned char>(head[8]) | (static_cast<unsigned char>(head[9]) << 8), offset = 10;
    if (head[6] != 1 && got >= 12) {
      uint32_t l;
      std::memcpy(&l, head.data() + 8, 4);
      len = l;
      offset = 12;
    }
    len = std::min<size_t>(len, static_cast<size_t>(st.st_size) - std::min<size_t>(offset, static_cast<size_t>(st.st_size)));
    head.resize(offset + len);
    got = ::pread(fd, head.data(), head.size(), 0);
  }
  ::close(fd);
  if (got < 0) fail(path, std::string("cannot read: ") + std::strerror(errno));
  head.resize(static_cast<size_t>(got));
  return parse_header(head, static_cast<size_t>(st.st_size), path.string());
}

torch::Tensor read_rows(const std::filesystem::path& path, const Header& h, int64_t lo, int64_t hi) {
  if (h.shape.size() != 2 || lo < 0 || hi < lo || hi > h.shape[0])
    fail(path, "rows [" + std::to_string(lo) + ", " + std::to_string(hi) + ") of a .npy array that is not 2-D or has " +
                   (h.shape.empty() ? std::string("no") : std::to_string(h.shape[0])) + " rows");
  auto t = torch::empty({hi - lo, h.shape[1]}, torch::TensorOptions().dtype(h.dtype));
  const size_t row = static_cast<size_t>(h.shape[1]) * h.item_size, n = static_cast<size_t>(hi - lo) * row;
  if (n == 0) return t;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  size_t done = 0;
  auto* dst = static_cast<char*>(t.data_ptr());
  const off_t at = static_cast<off_t>(h.data_offset + static_cast<size_t>(lo) * row);
  while (done < n) {
    const ssize_t r = ::pread(fd, dst + done, n - done, at + static_cast<off_t>(done));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      const int e = errno;
      ::close(fd);
      fail(path, r == 0 ? "shorter than its .npy header says (changed while in use?)" : std::string("cannot read: ") + std::strerror(e));
    }
    done += static_cast<size_t>(r);
  }
  ::close(fd);
  return t;
}

torch::Tensor load(const std::filesystem::path& path) {
  return parse(fs_util::read_file(path), path.string());
}

std::string serialize(const torch::Tensor& tensor) {
  const auto t = tensor.detach().to(torch::kCPU).contiguous();
  const DtypeInfo* info = nullptr;
  for (const auto& d : kDtypes)
    if (d.type == t.scalar_type()) info = &d;
  if (!info) throw Error(std::string("npy: unsupported tensor dtype ") + c10::toString(t.scalar_type()));
  std::string shape = "(";
  for (int64_t i = 0; i < t.dim(); ++i) shape += std::to_string(t.size(i)) + (t.dim() == 1 || i + 1 < t.dim() ? ", " : "");
  if (t.dim() == 1) shape.pop_back();
  shape += ")";
  std::string header = std::string("{'descr': '") + info->descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Pad so that data starts on a 64-byte boundary; the header ends with '\n'.
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header.push_back('\n');
  std::string out = "\x93NUMPY";
  out.push_back('\x01');
  out.push_back('\x00');
  const uint16_t len = static_cast<uint16_t>(header.size());
  out.push_back(static_cast<char>(len & 0xff));
  out.push_back(static_cast<char>(len >> 8));
  out += header;
  out.append(static_cast<const char*>(t.data_ptr()), static_cast<size_t>(t.numel()) * info->size);
  return out;
}

void save(const std::filesystem::path& path, const torch::Tensor& tensor) {
  fs_util::write_file_atomic(path, serialize(tensor));
}

}  // namespace llanim::npy

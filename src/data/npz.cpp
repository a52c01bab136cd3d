// NumPy .npy / .npz reading and writing (see npz.h).
//
// Reading trusts nothing: every offset and size read from the file is checked against
// the bytes actually present before it is used (the zip directory: core/zip.h), sizes of
// inflated entries are capped by what deflate can possibly produce from the compressed
// bytes and, per file, by NpzLimits, every array's header is read (and checked by the
// caller) before any array is inflated, and every entry's CRC-32 is verified. Writing
// produces deterministic archives (fixed 1980-01-01 timestamps) that numpy's np.load
// reads; ZIP64 records are written only when a size or offset needs them (or when
// forced, for tests).
#include "data/npz.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "core/error.h"
#include "core/file_io.h"
#include "core/zip.h"

namespace cofs {

static_assert(sizeof(float) == 4 && sizeof(double) == 8, "IEEE float/double expected");
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "cofs npz I/O assumes a little-endian host"
#endif

namespace {

// No single array or archive entry may exceed this many bytes (a sane bound far above
// any dataset file; it keeps a corrupt size field from requesting a huge allocation).
constexpr uint64_t kMaxEntryBytes = uint64_t{1} << 34;  // 16 GiB
// Arrays of zero-size elements (<U0) have no bytes to bound their element count.
constexpr int64_t kMaxZeroSizeElements = int64_t{1} << 20;
constexpr int kMaxHeaderDepth = 16;
// An npy header must lie in an entry's first this many bytes (numpy writes < 200; it
// refuses to read headers over 10000 bytes by default).
constexpr uint64_t kHeaderPrefix = 65536 + 12;

const char kMagic[] = "\x93NUMPY";

// ---------------------------------------------------------------- dtypes

int64_t item_size(DType t, int64_t str_len) {
  switch (t) {
    case DType::kF4:
    case DType::kI4:
      return 4;
    case DType::kF8:
    case DType::kI8:
      return 8;
    case DType::kU1:
    case DType::kB1:
      return 1;
    case DType::kU:
      return 4 * str_len;
  }
  return 0;
}

std::string descr_of(const NpyArray& a) {
  switch (a.dtype) {
    case DType::kF4:
      return "<f4";
    case DType::kF8:
      return "<f8";
    case DType::kI4:
      return "<i4";
    case DType::kI8:
      return "<i8";
    case DType::kU1:
      return "|u1";
    case DType::kB1:
      return "|b1";
    case DType::kU:
      return "<U" + std::to_string(a.str_len);
  }
  return "?";
}

const char* dtype_name(DType t) {
  switch (t) {
    case DType::kF4:
      return "float32";
    case DType::kF8:
      return "float64";
    case DType::kI4:
      return "int32";
    case DType::kI8:
      return "int64";
    case DType::kU1:
      return "uint8";
    case DType::kB1:
      return "bool";
    case DType::kU:
      return "unicode string";
  }
  return "?";
}

// Parses a numpy dtype string of the supported kinds; throws a message on failure.
void parse_descr(const std::string& d, DType& t, int64_t& str_len, const std::string& where) {
  auto fail = [&](const std::string& why) { throw_input_error(where, "dtype '" + d + "' " + why); };
  if (d.size() < 2) fail("is not supported (supported: <f4 <f8 <i4 <i8 |u1 |b1 <U)");
  const char order = d[0];
  const std::string code = d.substr(1);
  if (order != '<' && order != '>' && order != '|' && order != '=') {
    fail("has no byte-order prefix (supported: <f4 <f8 <i4 <i8 |u1 |b1 <U)");
  }
  bool multi_byte = true;
  if (code == "u1" || code == "b1") {
    t = code == "u1" ? DType::kU1 : DType::kB1;
    multi_byte = false;
  } else if (code == "f4") {
    t = DType::kF4;
  } else if (code == "f8") {
    t = DType::kF8;
  } else if (code == "i4") {
    t = DType::kI4;
  } else if (code == "i8") {
    t = DType::kI8;
  } else if (code[0] == 'U') {
    const std::string digits = code.substr(1);
    if (digits.empty() || digits.size() > 9 ||
        !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      fail("has a bad string length");
    }
    t = DType::kU;
    str_len = std::stoll(digits);
  } else {
    fail("is not supported (supported: <f4 <f8 <i4 <i8 |u1 |b1 <U)");
  }
  if (multi_byte && order == '>') fail("is big-endian (only little-endian arrays are supported)");
  if (multi_byte && order == '|') fail("has no byte order for a multi-byte type");
}

// ---------------------------------------------------------------- npy header literal
//
// The header is the repr() of a Python dict, e.g.
//   {'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }
// A tiny parser for the literal subset numpy writes (strings, True/False/None, ints,
// tuples and lists) so that spacing, quoting and key order do not matter.

struct PyValue {
  enum Kind { kStr, kBool, kNone, kInt, kSeq } kind = kNone;
  std::string str;
  bool b = false;
  int64_t i = 0;
  std::vector<PyValue> items;
};

class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& where) : s_(text), where_(where) {}

  std::vector<std::pair<std::string, PyValue>> parse_dict() {
    std::vector<std::pair<std::string, PyValue>> out;
    skip_ws();
    expect('{');
    skip_ws();
    while (!at('}')) {
      PyValue key = value(0);
      if (key.kind != PyValue::kStr) fail("dict key is not a string");
      skip_ws();
      expect(':');
      out.emplace_back(key.str, value(0));
      skip_ws();
      if (at(',')) {
        ++p_;
        skip_ws();
      } else if (!at('}')) {
        fail("expected ',' or '}'");
      }
    }
    ++p_;
    skip_ws();
    if (p_ != s_.size()) fail("unexpected text after the dict");
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw_input_error(where_, "npy header: " + why + " at offset " + std::to_string(p_));
  }
  bool at(char c) const { return p_ < s_.size() && s_[p_] == c; }
  void expect(char c) {
    if (!at(c)) fail(std::string("expected '") + c + "'");
    ++p_;
  }
  void skip_ws() {
    while (p_ < s_.size() && (s_[p_] == ' ' || s_[p_] == '\t' || s_[p_] == '\n' || s_[p_] == '\r'))
      ++p_;
  }
  bool word(std::string_view w) {
    if (s_.substr(p_, w.size()) == w) {
      p_ += w.size();
      return true;
    }
    return false;
  }

  PyValue value(int depth) {
    if (depth > kMaxHeaderDepth) fail("nesting too deep");
    skip_ws();
    if (p_ >= s_.size()) fail("unexpected end");
    PyValue v;
    const char c = s_[p_];
    if (c == '\'' || c == '"') {
      v.kind = PyValue::kStr;
      ++p_;
      while (true) {
        if (p_ >= s_.size()) fail("unterminated string");
        char ch = s_[p_++];
        if (ch == c) break;
        if (ch == '\\') {
          if (p_ >= s_.size()) fail("unterminated string");
          ch = s_[p_++];
        }
        v.str += ch;
      }
    } else if (c == '(' || c == '[') {
      const char close = c == '(' ? ')' : ']';
      v.kind = PyValue::kSeq;
      ++p_;
      skip_ws();
      while (!at(close)) {
        v.items.push_back(value(depth + 1));
        skip_ws();
        if (at(',')) {
          ++p_;
          skip_ws();
        } else if (!at(close)) {
          fail(std::string("expected ',' or '") + close + "'");
        }
      }
      ++p_;
    } else if (c == '-' || c == '+' || (c >= '0' && c <= '9')) {
      v.kind = PyValue::kInt;
      bool neg = false;
      if (c == '-' || c == '+') {
        neg = c == '-';
        ++p_;
      }
      if (p_ >= s_.size() || s_[p_] < '0' || s_[p_] > '9') fail("bad number");
      uint64_t x = 0;
      while (p_ < s_.size() && s_[p_] >= '0' && s_[p_] <= '9') {
        x = x * 10 + static_cast<uint64_t>(s_[p_++] - '0');
        if (x > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
          fail("number too large");
      }
      if (at('L')) ++p_;  // Python 2 long literal
      v.i = neg ? -static_cast<int64_t>(x) : static_cast<int64_t>(x);
    } else if (word("True")) {
      v.kind = PyValue::kBool;
      v.b = true;
    } else if (word("False")) {
      v.kind = PyValue::kBool;
    } else if (word("None")) {
      v.kind = PyValue::kNone;
    } else {
      fail(std::string("unexpected character '") + c + "'");
    }
    return v;
  }

  std::string_view s_;
  const std::string& where_;
  size_t p_ = 0;
};

// ---------------------------------------------------------------- little-endian helpers

uint16_t get16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}
uint32_t get32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}

void put16(std::string& s, uint32_t v) {
  s += static_cast<char>(v & 0xff);
  s += static_cast<char>((v >> 8) & 0xff);
}
void put32(std::string& s, uint32_t v) {
  put16(s, v & 0xffff);
  put16(s, v >> 16);
}
void put64(std::string& s, uint64_t v) {
  put32(s, static_cast<uint32_t>(v));
  put32(s, static_cast<uint32_t>(v >> 32));
}

// ---------------------------------------------------------------- npy parsing core

struct NpyHeader {
  DType dtype = DType::kF4;
  int64_t str_len = 0;
  std::vector<int64_t> shape;
  size_t data_offset = 0;
  uint64_t data_bytes = 0;
};

// `b` holds the first `n` bytes of a .npy of `total` bytes (n == total unless only a
// prefix has been inflated yet); the data size the header implies must match `total`.
NpyHeader parse_npy_header(const uint8_t* b, size_t n, uint64_t total, const std::string& where) {
  if (n < 10 || std::memcmp(b, kMagic, 6) != 0)
    throw_input_error(where, "not a .npy file (bad magic)");
  const int major = b[6], minor = b[7];
  size_t header_len = 0, pre = 0;
  if (major == 1) {
    header_len = get16(b + 8);
    pre = 10;
  } else if (major == 2 || major == 3) {
    if (n < 12) throw_input_error(where, "truncated .npy header");
    header_len = get32(b + 8);
    pre = 12;
  } else {
    throw_input_error(where, "unsupported .npy format version " + std::to_string(major) + "." +
                                 std::to_string(minor));
  }
  if (header_len > n - pre) {
    if (n < total) {
      throw_input_error(where, "npy header of " + std::to_string(header_len) +
                                   " bytes is larger than the " + std::to_string(n - pre) +
                                   " supported");
    }
    throw_input_error(where, "truncated .npy header (needs " + std::to_string(header_len) +
                                 " bytes, " + std::to_string(n - pre) + " present)");
  }
  const std::string_view text(reinterpret_cast<const char*>(b + pre), header_len);
  if (major < 3 && std::any_of(text.begin(), text.end(),
                               [](char c) { return static_cast<unsigned char>(c) >= 0x80; })) {
    throw_input_error(where, "npy header has non-ASCII bytes (only allowed in version 3)");
  }
  HeaderParser parser(text, where);
  const auto dict = parser.parse_dict();
  const PyValue* descr = nullptr;
  const PyValue* fortran = nullptr;
  const PyValue* shape = nullptr;
  for (const auto& [k, v] : dict) {
    const PyValue** slot = k == "descr"           ? &descr
                           : k == "fortran_order" ? &fortran
                           : k == "shape"         ? &shape
                                                  : nullptr;
    if (!slot) throw_input_error(where, "npy header has an unexpected key '" + k + "'");
    if (*slot) throw_input_error(where, "npy header repeats the key '" + k + "'");
    *slot = &v;
  }
  if (!descr || !fortran || !shape) {
    throw_input_error(where, std::string("npy header lacks the key '") +
                                 (!descr     ? "descr"
                                  : !fortran ? "fortran_order"
                                             : "shape") +
                                 "'");
  }
  NpyHeader h;
  if (descr->kind == PyValue::kSeq) throw_input_error(where, "structured dtypes are not supported");
  if (descr->kind != PyValue::kStr) throw_input_error(where, "npy header: descr is not a string");
  parse_descr(descr->str, h.dtype, h.str_len, where);
  if (fortran->kind != PyValue::kBool)
    throw_input_error(where, "npy header: fortran_order is not True/False");
  if (shape->kind != PyValue::kSeq) throw_input_error(where, "npy header: shape is not a tuple");
  int64_t numel = 1;
  int dims_above_one = 0;
  for (const auto& d : shape->items) {
    if (d.kind != PyValue::kInt || d.i < 0)
      throw_input_error(where, "npy header: shape has a bad dimension");
    h.shape.push_back(d.i);
    if (d.i > 1) ++dims_above_one;
    if (d.i != 0 && numel > std::numeric_limits<int64_t>::max() / d.i) {
      throw_input_error(where, "shape " + shape_str(h.shape) + " is too large");
    }
    numel *= d.i;
  }
  if (fortran->b && dims_above_one > 1) {
    throw_input_error(where,
                      "Fortran-order arrays are not supported (shape " + shape_str(h.shape) + ")");
  }
  const int64_t isz = item_size(h.dtype, h.str_len);
  if (isz == 0 && numel > kMaxZeroSizeElements) {
    throw_input_error(where, "shape " + shape_str(h.shape) + " is too large for a zero-size dtype");
  }
  if (isz != 0 && static_cast<uint64_t>(numel) > kMaxEntryBytes / static_cast<uint64_t>(isz)) {
    throw_input_error(where, "shape " + shape_str(h.shape) + " is too large");
  }
  h.data_offset = pre + header_len;
  h.data_bytes = static_cast<uint64_t>(numel) * static_cast<uint64_t>(isz);
  const uint64_t have = total - h.data_offset;
  if (have != h.data_bytes) {
    throw_input_error(where, std::string(have < h.data_bytes ? "truncated" : "trailing bytes in") +
                                 " array data: shape " + shape_str(h.shape) + " of " + descr->str +
                                 " needs " + std::to_string(h.data_bytes) + " bytes, " +
                                 std::to_string(have) + " present");
  }
  return h;
}

// Parses an owned .npy buffer, moving its data part into the array (no second copy of
// the payload beyond a memmove over the header).
NpyArray parse_npy_owned(std::vector<uint8_t>&& buf, const std::string& where) {
  const NpyHeader h = parse_npy_header(buf.data(), buf.size(), buf.size(), where);
  NpyArray a;
  a.dtype = h.dtype;
  a.str_len = h.str_len;
  a.shape = h.shape;
  buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(h.data_offset));
  a.data = std::move(buf);
  if (a.dtype == DType::kB1) {
    for (uint8_t& v : a.data) {
      if (v > 1) throw_input_error(where, "bool array holds the byte " + std::to_string(v));
    }
  }
  return a;
}

// ---------------------------------------------------------------- UTF-8 / UTF-32

void append_utf8(std::string& out, uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// Decodes strict UTF-8 into code points; throws std::invalid_argument on bad bytes.
std::vector<uint32_t> decode_utf8(const std::string& s) {
  std::vector<uint32_t> out;
  out.reserve(s.size());
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    int n = 0;
    uint32_t cp = 0, min = 0;
    if (c < 0x80) {
      cp = c;
      n = 0;
    } else if ((c & 0xE0) == 0xC0) {
      cp = c & 0x1F;
      n = 1;
      min = 0x80;
    } else if ((c & 0xF0) == 0xE0) {
      cp = c & 0x0F;
      n = 2;
      min = 0x800;
    } else if ((c & 0xF8) == 0xF0) {
      cp = c & 0x07;
      n = 3;
      min = 0x10000;
    } else
      throw std::invalid_argument("invalid UTF-8 byte at offset " + std::to_string(i));
    if (n > 0 && i + static_cast<size_t>(n) >= s.size()) {
      throw std::invalid_argument("truncated UTF-8 sequence at offset " + std::to_string(i));
    }
    for (int k = 1; k <= n; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + static_cast<size_t>(k)]);
      if ((cc & 0xC0) != 0x80)
        throw std::invalid_argument("invalid UTF-8 sequence at offset " + std::to_string(i));
      cp = (cp << 6) | (cc & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) {
      throw std::invalid_argument("invalid UTF-8 code point at offset " + std::to_string(i));
    }
    out.push_back(cp);
    i += static_cast<size_t>(n) + 1;
  }
  return out;
}

// ---------------------------------------------------------------- deflate

std::vector<uint8_t> inflate_raw(const uint8_t* src, uint64_t src_len, uint64_t out_len,
                                 const std::string& where) {
  // One spare byte: a stream longer than declared shows as total_out > out_len.
  const uint64_t cap = out_len + 1;
  std::vector<uint8_t> out(static_cast<size_t>(cap));
  z_stream zs{};
  if (inflateInit2(&zs, -MAX_WBITS) != Z_OK)
    throw std::runtime_error(where + ": inflateInit2 failed");
  constexpr uint64_t kChunk = uint64_t{1} << 30;  // z_stream counts are 32-bit
  uint64_t in_done = 0, out_done = 0;
  int rc = Z_OK;
  std::string problem;
  while (true) {
    if (zs.avail_in == 0 && in_done < src_len) {
      const uint64_t n = std::min(kChunk, src_len - in_done);
      zs.next_in = const_cast<Bytef*>(src + in_done);
      zs.avail_in = static_cast<uInt>(n);
      in_done += n;
    }
    if (zs.avail_out == 0 && out_done < cap) {
      const uint64_t n = std::min(kChunk, cap - out_done);
      zs.next_out = out.data() + out_done;
      zs.avail_out = static_cast<uInt>(n);
      out_done += n;
    }
    rc = inflate(&zs, Z_NO_FLUSH);
    if (rc == Z_STREAM_END) break;
    if (rc == Z_OK) continue;
    if (rc == Z_BUF_ERROR && zs.avail_in == 0 && in_done >= src_len) {
      problem = "deflate stream is truncated (" + std::to_string(zs.total_out) + " of " +
                std::to_string(out_len) + " bytes)";
    } else if (rc == Z_BUF_ERROR) {
      problem = "deflate stream is longer than the declared size " + std::to_string(out_len);
    } else {
      problem = std::string("deflate stream is corrupt (") + (zs.msg ? zs.msg : "zlib error") + ")";
    }
    break;
  }
  const uint64_t produced = zs.total_out;
  inflateEnd(&zs);
  if (!problem.empty()) throw_input_error(where, problem);
  if (produced != out_len) {
    throw_input_error(where, "inflated to " + std::string(produced > out_len ? "more than " : "") +
                                 std::to_string(std::min(produced, out_len)) + " bytes, declared " +
                                 std::to_string(out_len));
  }
  out.resize(static_cast<size_t>(out_len));
  return out;
}

// The first min(want, stream length) bytes of a raw deflate stream (for reading an npy
// header before deciding to inflate the whole entry). Errors as inflate_raw.
std::vector<uint8_t> inflate_prefix(const uint8_t* src, uint64_t src_len, uint64_t want,
                                    const std::string& where) {
  std::vector<uint8_t> out(static_cast<size_t>(want));
  z_stream zs{};
  if (inflateInit2(&zs, -MAX_WBITS) != Z_OK)
    throw std::runtime_error(where + ": inflateInit2 failed");
  zs.next_in = const_cast<Bytef*>(src);
  zs.avail_in = static_cast<uInt>(std::min<uint64_t>(src_len, uint64_t{1} << 30));
  zs.next_out = out.data();
  zs.avail_out = static_cast<uInt>(want);
  int rc = Z_OK;
  while (zs.avail_out > 0 && (rc = inflate(&zs, Z_NO_FLUSH)) == Z_OK) {
  }
  const std::string msg = zs.msg ? zs.msg : "zlib error";
  out.resize(static_cast<size_t>(zs.total_out));
  inflateEnd(&zs);
  if (rc != Z_OK && rc != Z_STREAM_END && !(rc == Z_BUF_ERROR && zs.avail_out == 0)) {
    throw_input_error(where, rc == Z_BUF_ERROR ? "deflate stream is truncated"
                                               : "deflate stream is corrupt (" + msg + ")");
  }
  return out;
}

std::string deflate_raw(std::string_view src) {
  z_stream zs{};
  if (deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY) !=
      Z_OK) {
    throw std::runtime_error("deflateInit2 failed");
  }
  std::string out;
  out.resize(deflateBound(&zs, static_cast<uLong>(src.size())) + 16);
  size_t in_done = 0;
  int rc = Z_OK;
  constexpr size_t kChunk = size_t{1} << 30;
  while (rc != Z_STREAM_END) {
    if (zs.avail_in == 0 && in_done < src.size()) {
      const size_t n = std::min(kChunk, src.size() - in_done);
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(src.data() + in_done));
      zs.avail_in = static_cast<uInt>(n);
      in_done += n;
    }
    if (zs.total_out >= out.size()) out.resize(out.size() * 2);
    const size_t room = std::min(kChunk, out.size() - static_cast<size_t>(zs.total_out));
    zs.next_out = reinterpret_cast<Bytef*>(&out[static_cast<size_t>(zs.total_out)]);
    zs.avail_out = static_cast<uInt>(room);
    rc = deflate(&zs, in_done >= src.size() && zs.avail_in == 0 ? Z_FINISH : Z_NO_FLUSH);
    if (rc == Z_STREAM_ERROR) {
      deflateEnd(&zs);
      throw std::runtime_error("deflate failed");
    }
  }
  out.resize(static_cast<size_t>(zs.total_out));
  deflateEnd(&zs);
  return out;
}

uint32_t crc_of(const void* p, size_t n) {
  return crc32_of(p, n);
}

// ---------------------------------------------------------------- zip signatures (writing)

constexpr uint32_t kSigLocal = 0x04034b50;
constexpr uint32_t kSigCentral = 0x02014b50;
constexpr uint32_t kSigEnd = 0x06054b50;
constexpr uint32_t kSigEnd64 = 0x06064b50;
constexpr uint32_t kSigEnd64Locator = 0x07064b50;

}  // namespace

// ---------------------------------------------------------------- NpyArray

int64_t NpyArray::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

namespace {

void check_consistent(const NpyArray& a, const std::string& what) {
  int64_t n = 1;
  for (int64_t d : a.shape) {
    if (d < 0 || (d != 0 && n > std::numeric_limits<int64_t>::max() / d)) {
      throw_input_error(what, "bad shape " + shape_str(a.shape));
    }
    n *= d;
  }
  const int64_t isz = item_size(a.dtype, a.str_len);
  if (a.str_len < 0 || (isz != 0 && n > std::numeric_limits<int64_t>::max() / isz) ||
      static_cast<uint64_t>(n * isz) != a.data.size()) {
    throw_input_error(what, "array data size " + std::to_string(a.data.size()) +
                                " does not match shape " + shape_str(a.shape));
  }
}

template <typename Out>
std::vector<Out> convert_numeric(const NpyArray& a, const std::string& what, bool allow_float) {
  check_consistent(a, what);
  const size_t n = static_cast<size_t>(a.numel());
  std::vector<Out> out(n);
  const uint8_t* d = a.data.data();
  auto copy_as = [&](auto tag) {
    using In = decltype(tag);
    if constexpr (std::is_same_v<In, Out>) {
      if (n) std::memcpy(out.data(), d, n * sizeof(In));
    } else {
      for (size_t i = 0; i < n; ++i) {
        In v;
        std::memcpy(&v, d + i * sizeof(In), sizeof(In));
        out[i] = static_cast<Out>(v);
      }
    }
  };
  switch (a.dtype) {
    case DType::kF4:
    case DType::kF8:
      if (!allow_float) {
        throw_input_error(what,
                          std::string("expected an integer array, got ") + dtype_name(a.dtype));
      }
      if (a.dtype == DType::kF4)
        copy_as(float{});
      else
        copy_as(double{});
      break;
    case DType::kI4:
      copy_as(int32_t{});
      break;
    case DType::kI8:
      copy_as(int64_t{});
      break;
    case DType::kU1:
      copy_as(uint8_t{});
      break;
    case DType::kB1:
      for (size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(d[i] != 0);
      break;
    case DType::kU:
      throw_input_error(what, "expected a numeric array, got " + std::string(dtype_name(a.dtype)) +
                                  " (" + descr_of(a) + ")");
  }
  return out;
}

}  // namespace

std::vector<float> NpyArray::to_float(const std::string& what) const {
  return convert_numeric<float>(*this, what, true);
}
std::vector<double> NpyArray::to_double(const std::string& what) const {
  return convert_numeric<double>(*this, what, true);
}
std::vector<int64_t> NpyArray::to_int(const std::string& what) const {
  return convert_numeric<int64_t>(*this, what, false);
}

std::vector<std::string> NpyArray::to_strings(const std::string& what) const {
  if (dtype != DType::kU) {
    throw_input_error(what,
                      std::string("expected a unicode string array, got ") + dtype_name(dtype));
  }
  check_consistent(*this, what);
  const size_t n = static_cast<size_t>(numel());
  const size_t w = static_cast<size_t>(str_len);
  std::vector<std::string> out(n);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* e = data.data() + i * w * 4;
    size_t len = w;
    while (len > 0 && get32(e + (len - 1) * 4) == 0) --len;  // numpy strips trailing NULs
    std::string& s = out[i];
    s.reserve(len);
    for (size_t k = 0; k < len; ++k) {
      const uint32_t cp = get32(e + k * 4);
      if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) {
        throw_input_error(what, "element " + std::to_string(i) + " has the invalid code point " +
                                    std::to_string(cp));
      }
      append_utf8(s, cp);
    }
  }
  return out;
}

std::string NpyArray::to_string(const std::string& what) const {
  if (dtype == DType::kU && numel() != 1) {
    throw_input_error(what, "expected a single string, got shape " + shape_str(shape));
  }
  return to_strings(what).at(0);
}

namespace {
template <typename T>
NpyArray from_pod(const std::vector<T>& v, std::vector<int64_t> shape, DType t) {
  NpyArray a;
  a.dtype = t;
  a.shape = std::move(shape);
  if (a.numel() != static_cast<int64_t>(v.size())) {
    throw std::invalid_argument("NpyArray: " + std::to_string(v.size()) +
                                " values do not fit shape " + shape_str(a.shape));
  }
  a.data.resize(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(a.data.data(), v.data(), a.data.size());
  return a;
}
}  // namespace

NpyArray NpyArray::from_float(const std::vector<float>& v, std::vector<int64_t> shape) {
  return from_pod(v, std::move(shape), DType::kF4);
}
NpyArray NpyArray::from_double(const std::vector<double>& v, std::vector<int64_t> shape) {
  return from_pod(v, std::move(shape), DType::kF8);
}
NpyArray NpyArray::from_int64(const std::vector<int64_t>& v, std::vector<int64_t> shape) {
  return from_pod(v, std::move(shape), DType::kI8);
}
NpyArray NpyArray::from_uint8(const std::vector<uint8_t>& v, std::vector<int64_t> shape) {
  return from_pod(v, std::move(shape), DType::kU1);
}

NpyArray NpyArray::from_strings(const std::vector<std::string>& v, std::vector<int64_t> shape) {
  NpyArray a;
  a.dtype = DType::kU;
  a.shape = std::move(shape);
  if (a.numel() != static_cast<int64_t>(v.size())) {
    throw std::invalid_argument("NpyArray: " + std::to_string(v.size()) +
                                " strings do not fit shape " + shape_str(a.shape));
  }
  std::vector<std::vector<uint32_t>> cps;
  cps.reserve(v.size());
  size_t width = 1;  // numpy's minimum: np.array(['']) is <U1
  for (size_t i = 0; i < v.size(); ++i) {
    try {
      cps.push_back(decode_utf8(v[i]));
    } catch (const std::invalid_argument& e) {
      throw InputError("string " + std::to_string(i) + ": " + e.what());
    }
    width = std::max(width, cps.back().size());
  }
  a.str_len = static_cast<int64_t>(width);
  a.data.assign(v.size() * width * 4, 0);
  for (size_t i = 0; i < cps.size(); ++i) {
    for (size_t k = 0; k < cps[i].size(); ++k) {
      uint8_t* e = a.data.data() + (i * width + k) * 4;
      const uint32_t cp = cps[i][k];
      e[0] = cp & 0xff;
      e[1] = (cp >> 8) & 0xff;
      e[2] = (cp >> 16) & 0xff;
      e[3] = (cp >> 24) & 0xff;
    }
  }
  return a;
}

NpyArray NpyArray::from_string(const std::string& s) {
  return from_strings({s}, {});
}

// ---------------------------------------------------------------- .npy

NpyArray parse_npy(std::string_view bytes, const std::string& where) {
  const auto* b = reinterpret_cast<const uint8_t*>(bytes.data());
  const NpyHeader h = parse_npy_header(b, bytes.size(), bytes.size(), where);
  std::vector<uint8_t> buf(b + h.data_offset, b + bytes.size());
  NpyArray a;
  a.dtype = h.dtype;
  a.str_len = h.str_len;
  a.shape = h.shape;
  a.data = std::move(buf);
  if (a.dtype == DType::kB1) {
    for (uint8_t v : a.data) {
      if (v > 1) throw_input_error(where, "bool array holds the byte " + std::to_string(v));
    }
  }
  return a;
}

std::string serialize_npy(const NpyArray& a) {
  check_consistent(a, "serialize_npy");
  std::string dict = "{'descr': '" + descr_of(a) +
                     "', 'fortran_order': False, 'shape': " + shape_str(a.shape) + ", }";
  // Pad with spaces and a final newline so the data starts 64-byte aligned (as numpy).
  const bool v2 = dict.size() + 1 + 10 > 0xffff;
  const size_t pre = v2 ? 12 : 10;
  const size_t total = (pre + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - pre - dict.size() - 1, ' ');
  dict += '\n';
  std::string out(kMagic, 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += '\0';
  if (v2)
    put32(out, static_cast<uint32_t>(dict.size()));
  else
    put16(out, static_cast<uint32_t>(dict.size()));
  out += dict;
  out.append(reinterpret_cast<const char*>(a.data.data()), a.data.size());
  return out;
}

// ---------------------------------------------------------------- .npz

Npz parse_npz(std::string_view bytes, const std::string& where, const NpzLimits& limits) {
  const auto* base = reinterpret_cast<const uint8_t*>(bytes.data());
  const ZipDirectory dir = read_zip_directory(bytes, where);
  // Entries are read in two passes: headers first (checked against `limits`), then data.
  struct Pending {
    std::string key, where;
    const uint8_t* data;
    uint64_t csize, usize;
    uint16_t method;
    uint32_t crc;
    std::vector<uint8_t> raw;  // the first bytes (or all) of the .npy
    NpyArray header;           // dtype and shape, no data
  };
  std::vector<Pending> pending;
  Npz headers;
  uint64_t total = 0;
  for (const ZipEntry& entry : dir.entries) {
    const std::string& name = entry.name;
    const std::string ewhere = where + ": " + name;
    const uint16_t flags = entry.flags, method = entry.method;
    const uint32_t crc = entry.crc;
    const uint64_t csize = entry.compressed_size, usize = entry.size;
    if (name.size() < 4 || name.compare(name.size() - 4, 4, ".npy") != 0) continue;  // not an array
    const std::string key = name.substr(0, name.size() - 4);
    if (flags & 1) throw_input_error(ewhere, "encrypted entries are not supported");
    if (method != 0 && method != 8) {
      throw_input_error(ewhere, "unsupported compression method " + std::to_string(method));
    }
    if (headers.count(key)) throw_input_error(ewhere, "duplicate entry");
    const uint64_t data = zip_entry_data_offset(bytes, dir, entry, ewhere);
    if (usize > kMaxEntryBytes)
      throw_input_error(ewhere, "entry too large (" + std::to_string(usize) + " bytes)");
    if (method == 0 && csize != usize) {
      throw_input_error(ewhere, "stored entry sizes differ (" + std::to_string(csize) + " vs " +
                                    std::to_string(usize) + ")");
    }
    // Deflate expands at most ~1032:1; a larger declared size is corrupt.
    if (method != 0 && usize > csize * 1032 + 1024) {
      throw_input_error(ewhere, "declared size " + std::to_string(usize) + " is impossible for " +
                                    std::to_string(csize) + " compressed bytes");
    }
    // The declared sizes bound what inflating can produce (inflate_raw stops there), so
    // the cap holds before a byte is inflated.
    total += usize;
    if (total > limits.max_total_bytes) {
      throw_input_error(ewhere, "the arrays inflate to more than the " +
                                    std::to_string(limits.max_total_bytes) +
                                    " bytes allowed per file (this entry alone declares " +
                                    std::to_string(usize) + ")");
    }
    // The npy header (dtype, shape) from the first bytes; small entries are read whole.
    Pending p{key, ewhere, base + data, csize, usize, method, crc, {}, {}};
    const uint64_t head = usize <= kHeaderPrefix ? usize : kHeaderPrefix;
    if (method == 0) {
      p.raw.assign(p.data, p.data + head);
    } else {
      p.raw = head == usize ? inflate_raw(p.data, csize, usize, ewhere)
                            : inflate_prefix(p.data, csize, head, ewhere);
    }
    const NpyHeader h = parse_npy_header(p.raw.data(), p.raw.size(), usize, ewhere);
    p.header.dtype = h.dtype;
    p.header.str_len = h.str_len;
    p.header.shape = h.shape;
    headers.emplace(key, p.header);
    pending.push_back(std::move(p));
  }
  if (limits.check) limits.check(headers);

  Npz out;
  for (Pending& p : pending) {
    if (p.raw.size() != p.usize) {
      if (p.method == 0)
        p.raw.assign(p.data, p.data + p.usize);
      else
        p.raw = inflate_raw(p.data, p.csize, p.usize, p.where);
    }
    const uint32_t actual = crc_of(p.raw.data(), p.raw.size());
    if (actual != p.crc) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "CRC-32 mismatch (stored %08x, computed %08x)", p.crc, actual);
      throw_input_error(p.where, buf);
    }
    out.emplace(p.key, parse_npy_owned(std::move(p.raw), p.where));
  }
  return out;
}

namespace {

std::string serialize_npz_impl(const Npz& arrays, bool compressed, bool force_zip64) {
  struct Entry {
    std::string name;
    uint32_t crc;
    uint64_t csize, usize, offset;
    uint16_t method;
  };
  std::string out;
  std::vector<Entry> entries;
  const uint16_t kDate = (0 << 9) | (1 << 5) | 1;  // 1980-01-01, deterministic output
  for (const auto& [key, arr] : arrays) {
    const std::string npy = serialize_npy(arr);
    Entry en{key + ".npy", crc_of(npy.data(), npy.size()),           0, npy.size(),
             out.size(),   static_cast<uint16_t>(compressed ? 8 : 0)};
    if (en.name.size() > 0xffff) throw std::invalid_argument("npz: key too long: " + key);
    std::string deflated;
    if (compressed) deflated = deflate_raw(npy);
    const std::string& payload = compressed ? deflated : npy;
    en.csize = payload.size();
    const bool z64 = force_zip64 || en.usize >= 0xffffffffu || en.csize >= 0xffffffffu;
    const bool utf8 = std::any_of(en.name.begin(), en.name.end(),
                                  [](char ch) { return static_cast<unsigned char>(ch) >= 0x80; });
    put32(out, kSigLocal);
    put16(out, z64 ? 45 : 20);
    put16(out, utf8 ? 0x0800 : 0);
    put16(out, en.method);
    put16(out, 0);
    put16(out, kDate);
    put32(out, en.crc);
    put32(out, z64 ? 0xffffffffu : static_cast<uint32_t>(en.csize));
    put32(out, z64 ? 0xffffffffu : static_cast<uint32_t>(en.usize));
    put16(out, static_cast<uint32_t>(en.name.size()));
    put16(out, z64 ? 20 : 0);
    out += en.name;
    if (z64) {
      put16(out, 0x0001);
      put16(out, 16);
      put64(out, en.usize);
      put64(out, en.csize);
    }
    out += payload;
    entries.push_back(std::move(en));
  }
  const uint64_t cd_off = out.size();
  bool any64 = force_zip64 || entries.size() >= 0xffff;
  for (const Entry& en : entries) {
    const bool z64 = force_zip64 || en.usize >= 0xffffffffu || en.csize >= 0xffffffffu ||
                     en.offset >= 0xffffffffu;
    any64 = any64 || z64;
    const bool utf8 = std::any_of(en.name.begin(), en.name.end(),
                                  [](char ch) { return static_cast<unsigned char>(ch) >= 0x80; });
    put32(out, kSigCentral);
    put16(out, 45);  // made by: MS-DOS attributes, spec 4.5
    put16(out, z64 ? 45 : 20);
    put16(out, utf8 ? 0x0800 : 0);
    put16(out, en.method);
    put16(out, 0);
    put16(out, kDate);
    put32(out, en.crc);
    put32(out, z64 ? 0xffffffffu : static_cast<uint32_t>(en.csize));
    put32(out, z64 ? 0xffffffffu : static_cast<uint32_t>(en.usize));
    put16(out, static_cast<uint32_t>(en.name.size()));
    put16(out, z64 ? 28 : 0);
    put16(out, 0);  // comment
    put16(out, 0);  // disk
    put16(out, 0);  // internal attributes
    put32(out, 0);  // external attributes
    put32(out, z64 ? 0xffffffffu : static_cast<uint32_t>(en.offset));
    out += en.name;
    if (z64) {
      put16(out, 0x0001);
      put16(out, 24);
      put64(out, en.usize);
      put64(out, en.csize);
      put64(out, en.offset);
    }
  }
  const uint64_t cd_size = out.size() - cd_off;
  any64 = any64 || cd_off >= 0xffffffffu || cd_size >= 0xffffffffu;
  if (any64) {
    const uint64_t z64_off = out.size();
    put32(out, kSigEnd64);
    put64(out, 44);
    put16(out, 45);
    put16(out, 45);
    put32(out, 0);
    put32(out, 0);
    put64(out, entries.size());
    put64(out, entries.size());
    put64(out, cd_size);
    put64(out, cd_off);
    put32(out, kSigEnd64Locator);
    put32(out, 0);
    put64(out, z64_off);
    put32(out, 1);
  }
  put32(out, kSigEnd);
  put16(out, 0);
  put16(out, 0);
  const uint32_t n16 = any64 ? 0xffff : static_cast<uint32_t>(entries.size());
  put16(out, n16);
  put16(out, n16);
  put32(out, any64 ? 0xffffffffu : static_cast<uint32_t>(cd_size));
  put32(out, any64 ? 0xffffffffu : static_cast<uint32_t>(cd_off));
  put16(out, 0);
  return out;
}

}  // namespace

std::string serialize_npz(const Npz& arrays, bool compressed) {
  return serialize_npz_impl(arrays, compressed, false);
}

std::string serialize_npz(const Npz& arrays, bool compressed, bool force_zip64) {
  return serialize_npz_impl(arrays, compressed, force_zip64);
}

Npz read_npz(const std::filesystem::path& path, const NpzLimits& limits) {
  const std::string bytes = read_file(path);
  return parse_npz(bytes, path.string(), limits);
}

void write_npz(const std::filesystem::path& path, const Npz& arrays, bool compressed) {
  write_file_atomic(path, serialize_npz(arrays, compressed));
}

std::string shape_str(const std::vector<int64_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    s += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) s += shape.size() == 1 ? "," : ", ";
  }
  return s + ")";
}

}  // namespace cofs

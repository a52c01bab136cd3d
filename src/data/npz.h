// NumPy .npy arrays and .npz archives (zip, stored or deflated, ZIP64), read and written
// without Python: exactly what np.save / np.savez / np.savez_compressed produce and read.
//
// Supported dtypes: <f4 <f8 <i4 <i8 |u1 |b1 and <U (UTF-32 unicode strings); npy header
// versions 1.0, 2.0, 3.0; C order (fortran_order True is rejected); 0-d arrays.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace cofs {

enum class DType { kF4, kF8, kI4, kI8, kU1, kB1, kU };  // kU: fixed-width UTF-32 strings

struct NpyArray {
  DType dtype = DType::kF4;
  std::vector<int64_t> shape;  // {} for a 0-d array
  int64_t str_len = 0;         // characters per element for kU
  std::vector<uint8_t> data;   // little-endian raw bytes (numeric) / UTF-32LE (kU)

  int64_t numel() const;  // product of shape (1 for 0-d)
  // Typed views; throw InputError naming `what` if the dtype does not fit.
  std::vector<float> to_float(const std::string& what) const;  // from f4/f8/i4/i8/u1/b1
  std::vector<double> to_double(const std::string& what) const;
  std::vector<int64_t> to_int(const std::string& what) const;          // from i4/i8/u1/b1
  std::vector<std::string> to_strings(const std::string& what) const;  // from U (UTF-8 out)
  std::string to_string(const std::string& what) const;                // 0-d or 1-element U

  static NpyArray from_float(const std::vector<float>& v, std::vector<int64_t> shape);
  static NpyArray from_double(const std::vector<double>& v, std::vector<int64_t> shape);
  static NpyArray from_int64(const std::vector<int64_t>& v, std::vector<int64_t> shape);
  static NpyArray from_uint8(const std::vector<uint8_t>& v, std::vector<int64_t> shape);
  static NpyArray from_strings(const std::vector<std::string>& v, std::vector<int64_t> shape);
  static NpyArray from_string(const std::string& s);  // 0-d <U
};

// numpy's spelling of a shape: "()", "(3,)", "(2, 3)".
std::string shape_str(const std::vector<int64_t>& shape);

// .npy bytes <-> array. `where` prefixes every InputError.
NpyArray parse_npy(std::string_view bytes, const std::string& where);
std::string serialize_npy(const NpyArray& a);

using Npz = std::map<std::string, NpyArray>;  // key without the ".npy" suffix

// What a reader accepts of an .npz, checked before any array is inflated (a 1.5 MB zip
// bomb can declare gigabytes): the sizes declared in the zip directory against a cap,
// then every array's dtype and shape (read from its .npy header) by `check`.
struct NpzLimits {
  static constexpr uint64_t kDefaultMaxTotalBytes = uint64_t{256} << 20;  // 256 MiB
  uint64_t max_total_bytes = kDefaultMaxTotalBytes;  // all arrays of the file, inflated
  // Called with every array of the file as a header: dtype, shape and str_len set, no
  // data. Throws InputError to reject the file. Empty: any shape.
  std::function<void(const Npz& headers)> check;
};

Npz parse_npz(std::string_view bytes, const std::string& where, const NpzLimits& limits = {});
// compressed = true writes deflate entries like np.savez_compressed.
std::string serialize_npz(const Npz& arrays, bool compressed = true);
// As above; force_zip64 writes ZIP64 records for every entry (as numpy does), otherwise
// they are written only where a size or offset needs them.
std::string serialize_npz(const Npz& arrays, bool compressed, bool force_zip64);
Npz read_npz(const std::filesystem::path& path, const NpzLimits& limits = {});
void write_npz(const std::filesystem::path& path, const Npz& arrays,
               bool compressed = true);  // atomic

}  // namespace cofs

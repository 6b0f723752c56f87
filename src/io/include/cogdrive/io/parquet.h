// cogdrive/io/parquet.h — the smallest correct Parquet reader for flat tables.
//
// Debian 12 ships no Parquet library, so this reads what pyarrow, fastparquet and other
// common writers produce for flat schemas (Argoverse 2's scenario files):
//   - schema: flat, REQUIRED or OPTIONAL columns (definition level 0/1), no repetition;
//   - physical types BOOLEAN, INT32, INT64, FLOAT, DOUBLE, BYTE_ARRAY;
//   - pages DATA_PAGE (v1) and DATA_PAGE_V2, DICTIONARY_PAGE; encodings PLAIN,
//     PLAIN_DICTIONARY / RLE_DICTIONARY, RLE (levels and booleans), BIT_PACKED levels;
//   - codecs UNCOMPRESSED, SNAPPY, GZIP, ZSTD; any number of row groups; nulls.
// Anything else is refused with a precise InputError, e.g.
//   "x.parquet: column heading: encoding DELTA_BINARY_PACKED not supported".
// Columns are found by name, never by position.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cogdrive::io::parquet {

enum class PhysicalType { kBoolean, kInt32, kInt64, kInt96, kFloat, kDouble, kByteArray, kFixedLenByteArray };
const char* ToString(PhysicalType type);

// One column of the whole file (all row groups), values decoded.
struct Column {
  std::string name;
  PhysicalType type = PhysicalType::kInt64;
  std::vector<uint8_t> valid;        // one per row: 1 = value present, 0 = null
  std::vector<int64_t> ints;         // BOOLEAN (0/1), INT32, INT64 — one per row (0 for null)
  std::vector<double> doubles;       // FLOAT, DOUBLE — one per row (NaN for null)
  std::vector<std::string> strings;  // BYTE_ARRAY — one per row ("" for null)
  int64_t size() const { return static_cast<int64_t>(valid.size()); }
};

struct ColumnInfo {
  std::string name;
  PhysicalType type;
  bool optional;
};

class Reader {
 public:
  // Reads and parses the footer. Throws InputError naming the file on anything malformed.
  explicit Reader(const std::string& path);
  // From bytes already in memory (`name` is used in messages).
  Reader(std::string name, std::vector<uint8_t> bytes);
  ~Reader();
  Reader(Reader&&) noexcept;
  Reader& operator=(Reader&&) noexcept;

  int64_t num_rows() const;
  const std::vector<ColumnInfo>& columns() const;
  bool HasColumn(const std::string& name) const;
  const std::string& created_by() const;
  const std::string& name() const;

  // Decodes one column across all row groups. Throws InputError
  // ("FILE: column NAME: ...") when the column is missing or uses an unsupported feature.
  Column ReadColumn(const std::string& name) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::io::parquet

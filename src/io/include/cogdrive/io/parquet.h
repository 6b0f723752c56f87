// cogdrive/io/parquet.h — the smallest correct Parquet reader for flat tables and lists.
//
// Debian 12 ships no Parquet library, so this reads what pyarrow, fastparquet and other
// common writers produce for flat schemas (Argoverse 2's scenario files) and for one-level
// lists (the Argoverse 2 challenge submission, cogdrive/eval/submission.h):
//   - schema: top-level columns, each either
//       flat: a REQUIRED or OPTIONAL primitive (definition level 0/1, no repetition), or
//       LIST: the standard 3-level list (LogicalType LIST or ConvertedType LIST)
//         <optional|required> group NAME (LIST) {
//           repeated group list { <optional|required> <primitive> element; } }
//         (pyarrow >= 13 names them list/element, older pyarrow list/item; any names are
//         accepted except the legacy 2-level spellings below), definition levels up to 3,
//         repetition level 1;
//   - physical types BOOLEAN, INT32, INT64, FLOAT, DOUBLE, BYTE_ARRAY (flat or as elements);
//   - pages DATA_PAGE (v1) and DATA_PAGE_V2, DICTIONARY_PAGE; encodings PLAIN,
//     PLAIN_DICTIONARY / RLE_DICTIONARY, RLE (levels and booleans), BIT_PACKED levels (flat
//     columns only; a LIST's levels must be RLE);
//   - codecs UNCOMPRESSED, SNAPPY, GZIP, ZSTD; any number of row groups and pages (a list may
//     continue across pages); nulls: null flat values, null lists, empty lists and null
//     elements, each told apart (Column below).
// Anything else is refused with a precise InputError, e.g.
//   "x.parquet: column heading: encoding DELTA_BINARY_PACKED not supported",
//   "x.parquet: column foo: nested type MAP not supported" (MAP / MAP_KEY_VALUE groups),
//   "x.parquet: column foo: nested type LIST of LIST not supported" (lists of lists, of
//     maps, of structs: "LIST of struct"),
//   "x.parquet: column foo: 2-level LIST not supported" (a repeated primitive inside the
//     LIST group, or a repeated group named "array" / "foo_tuple" or with several fields),
//   "x.parquet: footer: column pos is a group: nested schema not supported" (an
//     unannotated group, i.e. a struct) and "... column xs is REPEATED: nested schema not
//     supported" (a repeated top-level primitive).
// Columns are found by name, never by position.
//
// Example:
//   Reader reader("submission.parquet");
//   Column xs = reader.ReadColumn("predicted_trajectory_x");  // a LIST<DOUBLE>
//   for (int64_t r = 0; r < xs.size(); ++r)
//     for (int64_t i = xs.offsets[r]; i < xs.offsets[r + 1]; ++i) use(xs.doubles[i]);
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

namespace cogdrive::io::parquet {

enum class PhysicalType { kBoolean, kInt32, kInt64, kInt96, kFloat, kDouble, kByteArray, kFixedLenByteArray };
const char* ToString(PhysicalType type);

// One column of the whole file (all row groups), values decoded.
// Flat column: the value vector of its type holds one value per row.
// LIST column (list == true): the value vector holds every row's elements back to back;
// row r's elements are [offsets[r], offsets[r + 1]). A null list has valid[r] == 0 and no
// elements; an empty list has valid[r] == 1 and no elements; a null element has
// element_valid[i] == 0 and the type's null value below.
struct Column {
  std::string name;
  PhysicalType type = PhysicalType::kInt64;  // a LIST's: its elements' type
  bool list = false;
  std::vector<uint8_t> valid;        // one per row: 1 = value (or list) present, 0 = null
  std::vector<int64_t> ints;         // BOOLEAN (0/1), INT32, INT64 — one per row/element (0 for null)
  std::vector<double> doubles;       // FLOAT, DOUBLE — one per row/element (NaN for null)
  std::vector<std::string> strings;  // BYTE_ARRAY — one per row/element ("" for null)
  std::vector<int64_t> offsets;      // LIST only: rows + 1 entries, offsets[0] == 0
  std::vector<uint8_t> element_valid;  // LIST only: one per element, 1 = present, 0 = null
  int64_t size() const { return static_cast<int64_t>(valid.size()); }
};

struct ColumnInfo {
  std::string name;
  PhysicalType type;        // a LIST's: its elements' type
  bool optional;            // the value (flat) or the list (LIST) may be null
  bool list = false;        // a 3-level LIST column
  bool element_optional = false;  // LIST only: elements may be null
};

// Checks a decoded column's shape: a LIST exactly when `list`, of one of `types` (for a LIST,
// its element type). Returns `c`; otherwise throws InputError
// ("FILE: column NAME: expected EXPECTED, got [a LIST of ]TYPE").
const Column& RequireType(const std::string& file, const Column& c, bool list,
                          std::initializer_list<PhysicalType> types, const char* expected);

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

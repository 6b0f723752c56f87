// cogdrive/io/parquet_writer.h — a small Parquet writer for flat tables and lists of doubles,
// what the Argoverse 2 challenge submission needs (cogdrive/eval/submission.h).
//
// What it writes (parquet-format: parquet.thrift, Encodings.md):
//   - columns, in the order given:
//       String:  required binary NAME (STRING)   — LogicalType STRING + ConvertedType UTF8
//       Double:  required double NAME
//       Int64:   required int64 NAME
//       DoubleList / OptionalDoubleList:
//                required|optional group NAME (LIST) {   — LogicalType LIST + ConvertedType LIST
//                  repeated group list { required double element; } }
//         (pyarrow >= 13's names; the element is REQUIRED: a list never holds null values);
//   - one row group by default (WriterOptions::rows_per_group splits it, for tests), pages of
//     at most WriterOptions::rows_per_page rows, each starting at a row boundary;
//   - DATA_PAGE (v1), PLAIN values, RLE levels (length-prefixed), no dictionary, no statistics;
//   - codec SNAPPY (what pandas / pyarrow write by default) or UNCOMPRESSED;
//   - the Thrift compact footer, created_by "cogdrive <version>".
// The file is written atomically (core/file_util.h: temporary + rename). cogdrive's Reader
// (parquet.h) reads every file this writes, and so do pyarrow / pandas (av2-api).
//
// Example:
//   std::vector<parquet::WriteColumn> columns = {
//       parquet::WriteColumn::String("scenario_id", {"a", "a"}),
//       parquet::WriteColumn::Double("probability", {0.25, 0.75}),
//       parquet::WriteColumn::DoubleList("xs", {{1.0, 2.0}, {3.0}})};
//   parquet::WriteFile("out.parquet", columns);  // throws Error on bad columns or I/O failure
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cogdrive::io::parquet {

enum class WriteCodec { kUncompressed, kSnappy };

// One column's values. Build it with the factories; the vectors a kind does not use stay
// empty.
struct WriteColumn {
  enum class Kind { kString, kDouble, kInt64, kDoubleList };
  std::string name;
  Kind kind = Kind::kDouble;
  bool optional = false;             // kDoubleList: rows may be null lists
  std::vector<std::string> strings;  // kString: one per row
  std::vector<int64_t> ints;         // kInt64: one per row
  std::vector<double> doubles;       // kDouble: one per row; kDoubleList: every element
  std::vector<int64_t> offsets;      // kDoubleList: rows + 1, row r = [offsets[r], offsets[r+1])
  std::vector<uint8_t> valid;        // kDoubleList, optional: one per row, 0 = null list

  int64_t num_rows() const;

  static WriteColumn String(std::string name, std::vector<std::string> values);
  static WriteColumn Double(std::string name, std::vector<double> values);
  static WriteColumn Int64(std::string name, std::vector<int64_t> values);
  static WriteColumn DoubleList(std::string name, const std::vector<std::vector<double>>& rows);
  // std::nullopt rows are null lists.
  static WriteColumn OptionalDoubleList(std::string name,
                                        const std::vector<std::optional<std::vector<double>>>& rows);
};

struct WriterOptions {
  WriteCodec codec = WriteCodec::kSnappy;  // pandas' / pyarrow's default
  // Rows per data page (>= 1): 8192 keeps a submission's pages near pyarrow's 1 MiB.
  int64_t rows_per_page = 8192;
  // Rows per row group (>= 1); 0: one row group (the default, as the format brief asks).
  int64_t rows_per_group = 0;
  std::string created_by;  // empty: "cogdrive <version>"
  bool IsValid(std::string* why) const;
};

struct WriteSummary {
  int64_t num_rows = 0;
  int num_row_groups = 0;
  int num_pages = 0;
  int64_t bytes = 0;  // the file's size
};

// The file's bytes. Throws Error("NAME: column C: ...") when columns disagree on the row
// count, a name is empty or repeated, offsets are not rows + 1 nondecreasing entries from 0
// to the element count, or a null list holds elements; ConfigError for invalid options.
std::vector<uint8_t> EncodeFile(const std::vector<WriteColumn>& columns,
                                const WriterOptions& options = {}, const std::string& name = "parquet");
// EncodeFile, written atomically to `path` (errors name the path).
WriteSummary WriteFile(const std::string& path, const std::vector<WriteColumn>& columns,
                       const WriterOptions& options = {});

}  // namespace cogdrive::io::parquet

// parquet_writer.cpp — see parquet_writer.h. Format references: apache/parquet-format
// (parquet.thrift field ids in the comments, Encodings.md) and the Thrift compact protocol.
#include "cogdrive/io/parquet_writer.h"

#include <snappy.h>

#include <algorithm>
#include <cstring>
#include <set>
#include <string_view>
#include <utility>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

#ifndef COGDRIVE_VERSION
#define COGDRIVE_VERSION "unknown"
#endif

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "PLAIN values are encoded by copying little-endian bytes");

namespace cogdrive::io::parquet {
namespace {

// parquet.thrift enum values.
constexpr int32_t kTypeInt64 = 2, kTypeDouble = 5, kTypeByteArray = 6;
constexpr int32_t kRequired = 0, kOptional = 1, kRepeated = 2;
constexpr int32_t kConvertedUtf8 = 0, kConvertedList = 3;
constexpr int32_t kEncodingPlain = 0, kEncodingRle = 3;
constexpr int32_t kPageData = 0;
constexpr int32_t kCodecUncompressed = 0, kCodecSnappy = 1;

void PutLe32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>(v >> (8 * i)));
}
void PutVarint(std::string& out, uint64_t v) {
  for (; v >= 0x80; v >>= 7) out.push_back(static_cast<char>(v | 0x80));
  out.push_back(static_cast<char>(v));
}

// Thrift compact protocol: fields in increasing id order within each struct.
class ThriftWriter {
 public:
  enum : uint8_t { kTrue = 1, kI32 = 5, kI64 = 6, kBinary = 8, kList = 9, kStruct = 12 };

  void I32(int16_t id, int64_t v) { Field(id, kI32), ZigZag(v); }
  void I64(int16_t id, int64_t v) { Field(id, kI64), ZigZag(v); }
  void Binary(int16_t id, std::string_view s) { Field(id, kBinary), Str(s); }
  void BeginStruct(int16_t id) { Field(id, kStruct), Open(); }
  void EndStruct() {
    out_.push_back(0);
    last_ = outer_.back();
    outer_.pop_back();
  }
  void BeginList(int16_t id, uint8_t element_type, size_t n) {
    Field(id, kList);
    if (n < 15) {
      out_.push_back(static_cast<char>(n << 4 | element_type));
    } else {
      out_.push_back(static_cast<char>(0xf0 | element_type));
      PutVarint(out_, n);
    }
  }
  void ElementStruct() { Open(); }  // its fields, then EndStruct()
  void ElementI32(int64_t v) { ZigZag(v); }
  void ElementBinary(std::string_view s) { Str(s); }
  void EmptyStruct(int16_t id) { BeginStruct(id), EndStruct(); }
  // The outermost struct's stop byte.
  std::string Finish() && {
    out_.push_back(0);
    return std::move(out_);
  }

 private:
  void Field(int16_t id, uint8_t type) {
    const int delta = id - last_;
    if (delta > 0 && delta <= 15) {
      out_.push_back(static_cast<char>(delta << 4 | type));
    } else {
      out_.push_back(static_cast<char>(type));
      ZigZag(id);
    }
    last_ = id;
  }
  void Open() {
    outer_.push_back(last_);
    last_ = 0;
  }
  void ZigZag(int64_t v) {
    PutVarint(out_, (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63));
  }
  void Str(std::string_view s) {
    PutVarint(out_, s.size());
    out_.append(s);
  }

  std::string out_;
  std::vector<int16_t> outer_;
  int16_t last_ = 0;
};

// RLE runs of the hybrid encoding (Encodings.md), one per stretch of equal levels, levels
// of at most 8 bits (one value byte).
void AppendRleRuns(std::string& out, const std::vector<uint8_t>& levels) {
  for (size_t i = 0; i < levels.size();) {
    size_t j = i;
    while (j < levels.size() && levels[j] == levels[i]) ++j;
    PutVarint(out, static_cast<uint64_t>(j - i) << 1);
    out.push_back(static_cast<char>(levels[i]));
    i = j;
  }
}
// A V1 data page's level block: 4-byte length, then the runs.
void AppendLevels(std::string& out, const std::vector<uint8_t>& levels) {
  std::string runs;
  AppendRleRuns(runs, levels);
  PutLe32(out, static_cast<uint32_t>(runs.size()));
  out += runs;
}

bool IsList(const WriteColumn& c) { return c.kind == WriteColumn::Kind::kDoubleList; }

int32_t PhysicalTypeOf(const WriteColumn& c) {
  switch (c.kind) {
    case WriteColumn::Kind::kString:
      return kTypeByteArray;
    case WriteColumn::Kind::kInt64:
      return kTypeInt64;
    default:
      return kTypeDouble;
  }
}

void CheckColumns(const std::vector<WriteColumn>& columns, const std::string& name) {
  std::set<std::string> names;
  const int64_t rows = columns.empty() ? 0 : columns[0].num_rows();
  for (const WriteColumn& c : columns) {
    const auto fail = [&](const std::string& why) {
      throw Error(name + ": column " + c.name + ": " + why);
    };
    if (c.name.empty()) throw Error(name + ": a column without a name");
    if (!names.insert(c.name).second) fail("appears twice");
    if (c.num_rows() != rows) {
      fail(std::to_string(c.num_rows()) + " rows but column " + columns[0].name + " has " +
           std::to_string(rows));
    }
    if (!IsList(c)) {
      if (c.optional) fail("only LIST columns may be optional");
      continue;
    }
    if (c.offsets.empty() || c.offsets.front() != 0 ||
        c.offsets.back() != static_cast<int64_t>(c.doubles.size()) ||
        !std::is_sorted(c.offsets.begin(), c.offsets.end())) {
      fail("offsets must rise from 0 to the element count (" + std::to_string(c.doubles.size()) +
           ")");
    }
    if (!c.optional && !c.valid.empty()) fail("a required LIST has no null rows");
    if (c.optional && !c.valid.empty()) {
      if (static_cast<int64_t>(c.valid.size()) != rows) fail("valid needs one entry per row");
      for (int64_t r = 0; r < rows; ++r) {
        if (!c.valid[r] && c.offsets[r + 1] != c.offsets[r]) {
          fail("row " + std::to_string(r) + " is a null list with elements");
        }
      }
    }
  }
}

struct ChunkLayout {
  int64_t offset = 0;  // of its first page
  int64_t num_values = 0, uncompressed = 0, compressed = 0;
};

// Writes rows [r0, r1) of column `c` as data pages; returns the chunk's layout.
ChunkLayout WriteChunk(std::string& file, const WriteColumn& c, int64_t r0, int64_t r1,
                       const WriterOptions& o, int& pages) {
  ChunkLayout chunk;
  chunk.offset = static_cast<int64_t>(file.size());
  for (int64_t p0 = r0; p0 < r1; p0 += o.rows_per_page) {
    const int64_t p1 = std::min(r1, p0 + o.rows_per_page);
    std::string body;
    int64_t num_values = p1 - p0;
    if (IsList(c)) {
      // Levels: repetition 0 starts a row, 1 continues it. Definition: 0 null list (optional),
      // list_def empty list, list_def + 1 an element.
      const uint8_t list_def = c.optional ? 1 : 0;
      std::vector<uint8_t> reps, defs;
      for (int64_t r = p0; r < p1; ++r) {
        const int64_t n = c.offsets[r + 1] - c.offsets[r];
        if (c.optional && !c.valid.empty() && !c.valid[r]) {
          reps.push_back(0), defs.push_back(0);
        } else if (n == 0) {
          reps.push_back(0), defs.push_back(list_def);
        } else {
          for (int64_t i = 0; i < n; ++i) reps.push_back(i == 0 ? 0 : 1), defs.push_back(list_def + 1);
        }
      }
      num_values = static_cast<int64_t>(reps.size());
      AppendLevels(body, reps);
      AppendLevels(body, defs);
      const int64_t b = c.offsets[p0], e = c.offsets[p1];
      body.append(reinterpret_cast<const char*>(c.doubles.data() + b), 8 * static_cast<size_t>(e - b));
    } else if (c.kind == WriteColumn::Kind::kString) {
      for (int64_t r = p0; r < p1; ++r) {
        PutLe32(body, static_cast<uint32_t>(c.strings[r].size()));
        body += c.strings[r];
      }
    } else if (c.kind == WriteColumn::Kind::kInt64) {
      body.append(reinterpret_cast<const char*>(c.ints.data() + p0), 8 * static_cast<size_t>(p1 - p0));
    } else {
      body.append(reinterpret_cast<const char*>(c.doubles.data() + p0), 8 * static_cast<size_t>(p1 - p0));
    }
    std::string compressed;
    if (o.codec == WriteCodec::kSnappy) snappy::Compress(body.data(), body.size(), &compressed);
    const std::string& stored = o.codec == WriteCodec::kSnappy ? compressed : body;
    if (body.size() > INT32_MAX || stored.size() > INT32_MAX || num_values > INT32_MAX) {
      throw Error("column " + c.name + ": a data page over 2 GiB (lower rows_per_page)");
    }

    ThriftWriter h;  // PageHeader
    h.I32(1, kPageData);
    h.I32(2, static_cast<int64_t>(body.size()));
    h.I32(3, static_cast<int64_t>(stored.size()));
    h.BeginStruct(5);  // DataPageHeader
    h.I32(1, num_values);
    h.I32(2, kEncodingPlain);
    h.I32(3, kEncodingRle);  // definition levels
    h.I32(4, kEncodingRle);  // repetition levels
    h.EndStruct();
    const std::string header = std::move(h).Finish();
    file += header;
    file += stored;
    chunk.num_values += num_values;
    chunk.uncompressed += static_cast<int64_t>(header.size() + body.size());
    chunk.compressed += static_cast<int64_t>(header.size() + stored.size());
    ++pages;
  }
  return chunk;
}

void WriteSchema(ThriftWriter& w, const std::vector<WriteColumn>& columns) {
  size_t elements = 1;
  for (const WriteColumn& c : columns) elements += IsList(c) ? 3 : 1;
  w.BeginList(2, ThriftWriter::kStruct, elements);
  w.ElementStruct();  // the root
  w.Binary(4, "schema");
  w.I32(5, static_cast<int64_t>(columns.size()));
  w.EndStruct();
  for (const WriteColumn& c : columns) {
    w.ElementStruct();
    if (!IsList(c)) {
      w.I32(1, PhysicalTypeOf(c));
      w.I32(3, kRequired);
      w.Binary(4, c.name);
      if (c.kind == WriteColumn::Kind::kString) {
        w.I32(6, kConvertedUtf8);
        w.BeginStruct(10);  // LogicalType
        w.EmptyStruct(1);   // STRING
        w.EndStruct();
      }
      w.EndStruct();
      continue;
    }
    w.I32(3, c.optional ? kOptional : kRequired);
    w.Binary(4, c.name);
    w.I32(5, 1);
    w.I32(6, kConvertedList);
    w.BeginStruct(10);  // LogicalType
    w.EmptyStruct(3);   // LIST
    w.EndStruct();
    w.EndStruct();
    w.ElementStruct();
    w.I32(3, kRepeated);
    w.Binary(4, "list");
    w.I32(5, 1);
    w.EndStruct();
    w.ElementStruct();
    w.I32(1, kTypeDouble);
    w.I32(3, kRequired);
    w.Binary(4, "element");
    w.EndStruct();
  }
}

std::string Encode(const std::vector<WriteColumn>& columns, const WriterOptions& o,
                   const std::string& name, WriteSummary& summary) {
  std::string why;
  if (!o.IsValid(&why)) throw ConfigError("parquet writer options", why);
  CheckColumns(columns, name);
  const int64_t rows = columns.empty() ? 0 : columns[0].num_rows();
  const int64_t per_group = o.rows_per_group > 0 ? o.rows_per_group : std::max<int64_t>(rows, 1);

  std::string file = "PAR1";
  std::vector<std::pair<int64_t, std::vector<ChunkLayout>>> groups;  // rows, chunks
  for (int64_t r0 = 0; r0 < rows || (r0 == 0 && groups.empty()); r0 += per_group) {
    const int64_t r1 = std::min(rows, r0 + per_group);
    std::vector<ChunkLayout> chunks;
    for (const WriteColumn& c : columns) chunks.push_back(WriteChunk(file, c, r0, r1, o, summary.num_pages));
    groups.emplace_back(r1 - r0, std::move(chunks));
    if (rows == 0) break;
  }

  ThriftWriter w;  // FileMetaData
  w.I32(1, 1);     // version
  WriteSchema(w, columns);
  w.I64(3, rows);
  w.BeginList(4, ThriftWriter::kStruct, groups.size());
  for (const auto& [group_rows, chunks] : groups) {
    w.ElementStruct();  // RowGroup
    w.BeginList(1, ThriftWriter::kStruct, chunks.size());
    int64_t uncompressed = 0, compressed = 0;
    for (size_t i = 0; i < chunks.size(); ++i) {
      const WriteColumn& c = columns[i];
      const ChunkLayout& chunk = chunks[i];
      uncompressed += chunk.uncompressed;
      compressed += chunk.compressed;
      w.ElementStruct();  // ColumnChunk
      w.I64(2, chunk.offset);  // file_offset
      w.BeginStruct(3);        // ColumnMetaData
      w.I32(1, PhysicalTypeOf(c));
      const bool levels = IsList(c);
      w.BeginList(2, ThriftWriter::kI32, levels ? 2 : 1);
      w.ElementI32(kEncodingPlain);
      if (levels) w.ElementI32(kEncodingRle);
      w.BeginList(3, ThriftWriter::kBinary, levels ? 3 : 1);
      w.ElementBinary(c.name);
      if (levels) w.ElementBinary("list"), w.ElementBinary("element");
      w.I32(4, o.codec == WriteCodec::kSnappy ? kCodecSnappy : kCodecUncompressed);
      w.I64(5, chunk.num_values);
      w.I64(6, chunk.uncompressed);
      w.I64(7, chunk.compressed);
      w.I64(9, chunk.offset);  // data_page_offset
      w.EndStruct();
      w.EndStruct();
    }
    w.I64(2, uncompressed);  // total_byte_size
    w.I64(3, group_rows);
    w.I64(5, chunks.empty() ? 4 : chunks.front().offset);  // file_offset
    w.I64(6, compressed);                                   // total_compressed_size
    w.EndStruct();
  }
  w.Binary(6, o.created_by.empty() ? std::string("cogdrive ") + COGDRIVE_VERSION : o.created_by);
  const std::string footer = std::move(w).Finish();
  file += footer;
  PutLe32(file, static_cast<uint32_t>(footer.size()));
  file += "PAR1";
  summary.num_rows = rows;
  summary.num_row_groups = static_cast<int>(groups.size());
  summary.bytes = static_cast<int64_t>(file.size());
  return file;
}

}  // namespace

int64_t WriteColumn::num_rows() const {
  switch (kind) {
    case Kind::kString:
      return static_cast<int64_t>(strings.size());
    case Kind::kInt64:
      return static_cast<int64_t>(ints.size());
    case Kind::kDouble:
      return static_cast<int64_t>(doubles.size());
    case Kind::kDoubleList:
      return offsets.empty() ? 0 : static_cast<int64_t>(offsets.size()) - 1;
  }
  return 0;
}

namespace {

WriteColumn Named(std::string name, WriteColumn::Kind kind) {
  WriteColumn c;
  c.name = std::move(name);
  c.kind = kind;
  return c;
}

}  // namespace

WriteColumn WriteColumn::String(std::string name, std::vector<std::string> values) {
  WriteColumn c = Named(std::move(name), Kind::kString);
  c.strings = std::move(values);
  return c;
}

WriteColumn WriteColumn::Double(std::string name, std::vector<double> values) {
  WriteColumn c = Named(std::move(name), Kind::kDouble);
  c.doubles = std::move(values);
  return c;
}

WriteColumn WriteColumn::Int64(std::string name, std::vector<int64_t> values) {
  WriteColumn c = Named(std::move(name), Kind::kInt64);
  c.ints = std::move(values);
  return c;
}

WriteColumn WriteColumn::DoubleList(std::string name, const std::vector<std::vector<double>>& rows) {
  WriteColumn c = Named(std::move(name), Kind::kDoubleList);
  c.offsets.push_back(0);
  for (const auto& row : rows) {
    c.doubles.insert(c.doubles.end(), row.begin(), row.end());
    c.offsets.push_back(static_cast<int64_t>(c.doubles.size()));
  }
  return c;
}

WriteColumn WriteColumn::OptionalDoubleList(
    std::string name, const std::vector<std::optional<std::vector<double>>>& rows) {
  WriteColumn c = Named(std::move(name), Kind::kDoubleList);
  c.optional = true;
  c.offsets.push_back(0);
  for (const auto& row : rows) {
    c.valid.push_back(row.has_value());
    if (row) c.doubles.insert(c.doubles.end(), row->begin(), row->end());
    c.offsets.push_back(static_cast<int64_t>(c.doubles.size()));
  }
  return c;
}

bool WriterOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (rows_per_page < 1) return fail("rows_per_page: must be >= 1");
  if (rows_per_group < 0) return fail("rows_per_group: must be >= 0 (0: one row group)");
  return true;
}

std::vector<uint8_t> EncodeFile(const std::vector<WriteColumn>& columns, const WriterOptions& options,
                                const std::string& name) {
  WriteSummary summary;
  const std::string bytes = Encode(columns, options, name, summary);
  return std::vector<uint8_t>(bytes.begin(), bytes.end());
}

WriteSummary WriteFile(const std::string& path, const std::vector<WriteColumn>& columns,
                       const WriterOptions& options) {
  WriteSummary summary;
  WriteFileAtomic(path, Encode(columns, options, path, summary));
  return summary;
}

}  // namespace cogdrive::io::parquet

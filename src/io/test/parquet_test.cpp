// Parquet reader: the real AV2 files (facts from an independent reference decoder), files
// from a test-only writer for what the real files do not cover, and corrupted input.
#include "cogdrive/io/parquet.h"

#include <gtest/gtest.h>
#include <snappy.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <ostream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "test_data.h"
#include "test_errors.h"

namespace cogdrive::io::parquet {
namespace {

using cogdrive::testing::Av2Parquet;
using cogdrive::testing::kAv2Ids;

// =======================================================================================
// Real files

// Facts about the four AV2 scenario files, from a separate pure-Python Parquet decoder
// (its own Thrift compact reader, snappy decompressor and RLE/bit-packed decoder, written
// for this check and not derived from the C++ reader): `rows` is the footer's num_rows;
// the sums are over all rows (math.fsum for the doubles).
struct Av2Facts {
  const char* id;
  int64_t rows;
  size_t tracks;
  const char* focal_track;
  const char* city;
  int64_t observed_rows;
  int64_t timestep_sum;
  int64_t category_sum;
  double position_x_sum;   // m, city frame
  double velocity_y_sum;   // m/s
  double start_timestamp;  // ns
};

const Av2Facts kAv2Facts[] = {
    {"24520ce8-038f-4e5e-a455-8c06877504ab", 5864, 100, "71783", "miami", 2650, 320493, 3630,
     38325086.31459043, 1341.295399027258, 3.15973981710144e+17},
    {"f4eaa49a-74a1-4829-81b2-052a650878c3", 6067, 110, "199535", "washington-dc", 2492, 338811,
     2640, 18583749.149061218, -1312.1870789000545, 3.159881244598875e+17},
    {"08a8b0c9-f93f-4ade-bcaa-e5348aeca381", 2000, 43, "69918", "pittsburgh", 910, 110380, 770,
     14403222.449662225, -661.8510128728841, 3.159784988598375e+17},
    {"624a047f-598b-4d2f-ba4b-27e6699896dc", 3327, 70, "29782", "austin", 1351, 184591, 1650,
     -1502332.570084588, 498.7208210101517, 3.159680757098635e+17},
};

// The AV2 scenario schema (docs/DATA.md), every column OPTIONAL.
const std::map<std::string, PhysicalType> kAv2Schema = {
    {"observed", PhysicalType::kBoolean},         {"track_id", PhysicalType::kByteArray},
    {"object_type", PhysicalType::kByteArray},    {"object_category", PhysicalType::kInt64},
    {"timestep", PhysicalType::kInt64},           {"position_x", PhysicalType::kDouble},
    {"position_y", PhysicalType::kDouble},        {"heading", PhysicalType::kDouble},
    {"velocity_x", PhysicalType::kDouble},        {"velocity_y", PhysicalType::kDouble},
    {"scenario_id", PhysicalType::kByteArray},    {"start_timestamp", PhysicalType::kDouble},
    {"end_timestamp", PhysicalType::kDouble},     {"num_timestamps", PhysicalType::kInt64},
    {"focal_track_id", PhysicalType::kByteArray}, {"city", PhysicalType::kByteArray},
};

void PrintTo(const Av2Facts& facts, std::ostream* os) { *os << facts.id; }

class Av2ParquetTest : public ::testing::TestWithParam<Av2Facts> {};

TEST_P(Av2ParquetTest, SchemaMatchesDataDoc) {
  const Reader reader(Av2Parquet(GetParam().id));
  EXPECT_EQ(reader.num_rows(), GetParam().rows);
  EXPECT_EQ(reader.created_by(), "parquet-cpp-arrow version 7.0.0");
  std::map<std::string, PhysicalType> schema;
  for (const ColumnInfo& c : reader.columns()) {
    schema[c.name] = c.type;
    EXPECT_TRUE(c.optional) << c.name;
  }
  EXPECT_EQ(schema, kAv2Schema);
  EXPECT_TRUE(reader.HasColumn("heading"));
  EXPECT_FALSE(reader.HasColumn("map_id"));
}

TEST_P(Av2ParquetTest, ValuesMatchIndependentDecoder) {
  const Av2Facts& facts = GetParam();
  const Reader reader(Av2Parquet(facts.id));
  std::map<std::string, Column> col;
  for (const ColumnInfo& c : reader.columns()) {
    Column column = reader.ReadColumn(c.name);
    ASSERT_EQ(column.size(), facts.rows) << c.name;
    EXPECT_EQ(std::count(column.valid.begin(), column.valid.end(), 1), facts.rows) << c.name;
    col[c.name] = std::move(column);
  }
  const auto& timestep = col["timestep"].ints;
  const auto& observed = col["observed"].ints;
  const auto& track = col["track_id"].strings;
  EXPECT_EQ(std::set<int64_t>(timestep.begin(), timestep.end()).size(), 110u);
  EXPECT_EQ(*std::min_element(timestep.begin(), timestep.end()), 0);
  EXPECT_EQ(*std::max_element(timestep.begin(), timestep.end()), 109);
  int64_t timestep_sum = 0, observed_rows = 0, category_sum = 0, av_rows = 0, focal_rows = 0;
  double position_x_sum = 0, velocity_y_sum = 0;
  std::set<std::string> finished_tracks;  // tracks whose rows have ended
  for (int64_t i = 0; i < facts.rows; ++i) {
    timestep_sum += timestep[i];
    observed_rows += observed[i];
    EXPECT_EQ(observed[i], timestep[i] < 50 ? 1 : 0) << "row " << i;
    EXPECT_EQ(col["num_timestamps"].ints[i], 110);
    EXPECT_EQ(col["scenario_id"].strings[i], facts.id);
    EXPECT_EQ(col["city"].strings[i], facts.city);
    EXPECT_EQ(col["focal_track_id"].strings[i], facts.focal_track);
    EXPECT_EQ(col["start_timestamp"].doubles[i], facts.start_timestamp);
    const int64_t category = col["object_category"].ints[i];
    EXPECT_TRUE(category >= 0 && category <= 3) << "row " << i;
    category_sum += category;
    EXPECT_LE(std::abs(col["heading"].doubles[i]), std::acos(-1.0) + 1e-9);  // rad
    position_x_sum += col["position_x"].doubles[i];
    velocity_y_sum += col["velocity_y"].doubles[i];
    av_rows += track[i] == "AV";
    focal_rows += track[i] == facts.focal_track;
    if (i > 0 && track[i] != track[i - 1]) {
      EXPECT_TRUE(finished_tracks.insert(track[i - 1]).second) << "track " << track[i - 1];
    }
  }
  EXPECT_TRUE(finished_tracks.insert(track.back()).second) << "track " << track.back();
  EXPECT_EQ(finished_tracks.size(), facts.tracks);
  EXPECT_EQ(av_rows, 110);
  EXPECT_EQ(focal_rows, 110);
  EXPECT_EQ(timestep_sum, facts.timestep_sum);
  EXPECT_EQ(observed_rows, facts.observed_rows);
  EXPECT_EQ(category_sum, facts.category_sum);
  // Summation order differs from math.fsum: rounding stays far below 1e-4.
  EXPECT_NEAR(position_x_sum, facts.position_x_sum, 1e-4);
  EXPECT_NEAR(velocity_y_sum, facts.velocity_y_sum, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(RealFiles, Av2ParquetTest, ::testing::ValuesIn(kAv2Facts),
                         [](const auto& info) { return std::string(info.param.id).substr(0, 8); });

TEST(ParquetReaderTest, CoversEveryAv2File) {
  for (const char* id : kAv2Ids) {
    EXPECT_TRUE(std::any_of(std::begin(kAv2Facts), std::end(kAv2Facts), [&](const Av2Facts& f) {
      return std::string(f.id) == id;
    })) << id;
  }
}

TEST(ParquetReaderTest, MissingFileAndColumnThrow) {
  EXPECT_THROW(Reader("/nonexistent/x.parquet"), InputError);
  const Reader reader(Av2Parquet(kAv2Ids[0]));
  try {
    reader.ReadColumn("nope");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "column nope");
    EXPECT_EQ(e.detail(), "no such column");
  }
}

// =======================================================================================
// Test-only Parquet writer: its own Thrift compact encoder and page layout, following
// parquet.thrift and Encodings.md, shares no code with the reader.

enum WireType : uint8_t {
  kTrue = 1,
  kFalse = 2,
  kByte = 3,
  kI16 = 4,
  kI32 = 5,
  kI64 = 6,
  kDouble = 7,
  kBinary = 8,
  kList = 9,
  kSet = 10,
  kMap = 11,
  kStruct = 12
};

void PutVarint(std::vector<uint8_t>& out, uint64_t v) {
  for (; v >= 0x80; v >>= 7) out.push_back(static_cast<uint8_t>(v | 0x80));
  out.push_back(static_cast<uint8_t>(v));
}
void PutLe32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void PutBytes(std::vector<uint8_t>& out, const void* p, size_t n) {
  out.insert(out.end(), static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n);
}
void Append(std::vector<uint8_t>& out, const std::vector<uint8_t>& more) {
  out.insert(out.end(), more.begin(), more.end());
}

class ThriftWriter {
 public:
  // Fields of the current struct, in any id order (long-form headers where needed).
  void Byte(int16_t id, int8_t v) {
    Field(id, kByte);
    out_.push_back(static_cast<uint8_t>(v));
  }
  void I16(int16_t id, int16_t v) {
    Field(id, kI16);
    ZigZag(v);
  }
  void I32(int16_t id, int64_t v) {
    Field(id, kI32);
    ZigZag(v);
  }
  void I64(int16_t id, int64_t v) {
    Field(id, kI64);
    ZigZag(v);
  }
  void Bool(int16_t id, bool v) { Field(id, v ? kTrue : kFalse); }
  void Double(int16_t id, double v) {
    Field(id, kDouble);
    PutBytes(out_, &v, 8);
  }
  void Binary(int16_t id, const std::string& s) {
    Field(id, kBinary);
    Str(s);
  }
  void Struct(int16_t id) {
    Field(id, kStruct);
    Open();
  }  // its fields, then End()
  void List(int16_t id, uint8_t element_type, size_t n, uint8_t wire = kList) {
    Field(id, wire);
    ListHeader(element_type, n);
  }
  void Map(int16_t id, uint8_t key_type, uint8_t value_type, size_t n) {
    Field(id, kMap);
    PutVarint(out_, n);
    if (n) out_.push_back(static_cast<uint8_t>(key_type << 4 | value_type));
  }
  void End() {
    out_.push_back(0);
    if (!outer_.empty()) {
      last_ = outer_.back();
      outer_.pop_back();
    }
  }
  // Container elements.
  void ListHeader(uint8_t element_type, size_t n) {
    if (n < 15) {
      out_.push_back(static_cast<uint8_t>(n << 4 | element_type));
    } else {
      out_.push_back(static_cast<uint8_t>(0xf0 | element_type));
      PutVarint(out_, n);
    }
  }
  void ElementStruct() { Open(); }  // its fields, then End()
  void ElementInt(int64_t v) { ZigZag(v); }
  void ElementBool(bool v) { out_.push_back(v ? 1 : 2); }
  void ElementString(const std::string& s) { Str(s); }

  std::vector<uint8_t>& bytes() { return out_; }

 private:
  void Field(int16_t id, uint8_t type) {
    const int delta = id - last_;
    if (delta > 0 && delta <= 15) {
      out_.push_back(static_cast<uint8_t>(delta << 4 | type));
    } else {
      out_.push_back(type);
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
  void Str(const std::string& s) {
    PutVarint(out_, s.size());
    PutBytes(out_, s.data(), s.size());
  }

  std::vector<uint8_t> out_;
  std::vector<int16_t> outer_;
  int16_t last_ = 0;
};

// Fields of every wire type that no Parquet reader knows, nested: all must be skipped.
void WriteUnknownFields(ThriftWriter& w) {
  w.Bool(20, true);
  w.Bool(21, false);
  w.Byte(22, -3);
  w.I16(23, -300);
  w.I32(24, 123456);
  w.I64(25, -(int64_t{1} << 50));
  w.Double(26, 2.5);
  w.Binary(27, std::string("unknown\0bytes", 13));
  w.List(28, kTrue, 3);  // booleans take a byte each inside containers
  w.ElementBool(true);
  w.ElementBool(false);
  w.ElementBool(true);
  w.List(29, kList, 2);
  w.ListHeader(kI32, 2);
  w.ElementInt(-1);
  w.ElementInt(1 << 20);
  w.ListHeader(kDouble, 0);
  w.List(30, kBinary, 20, kSet);  // long-form list header
  for (int i = 0; i < 20; ++i) w.ElementString(std::string(i, 'x'));
  w.Map(31, kBinary, kStruct, 2);
  for (const char* key : {"a", "bb"}) {
    w.ElementString(key);
    w.ElementStruct();
    w.I32(1, 7);
    w.Struct(2);
    w.List(1, kStruct, 1);
    w.ElementStruct();
    w.Map(3, kI32, kTrue, 1);
    w.ElementInt(5);
    w.ElementBool(false);
    w.End();
    w.End();
    w.End();
  }
  w.Map(32, kI32, kI64, 0);
  w.I32(1000, 1);  // big jump: long-form field header
  w.I32(-7, 1);    // negative field id
}

struct TestColumn {
  TestColumn(std::string name, PhysicalType type, bool optional)
      : name(std::move(name)), type(type), optional(optional) {}
  std::string name;
  PhysicalType type;
  bool optional;
  std::vector<uint8_t> valid;        // 1 = present
  std::vector<int64_t> ints;         // BOOLEAN, INT32, INT64 (INT96 / FIXED: 12-byte values)
  std::vector<double> doubles;       // FLOAT (exact float values), DOUBLE
  std::vector<std::string> strings;  // BYTE_ARRAY
};

struct WriteOptions {
  int32_t codec = 0;  // parquet.thrift CompressionCodec
  size_t rows_per_group = 1 << 30;
  size_t rows_per_page = 1 << 30;
  bool v2 = false;                 // DATA_PAGE_V2 instead of DATA_PAGE
  bool dictionary = false;         // dictionary page + dictionary-indexed data pages
  bool rle_runs = false;           // hybrid streams as RLE runs, else bit-packed groups
  bool bit_packed_levels = false;  // deprecated BIT_PACKED definition levels (v1)
  bool rle_booleans = false;       // booleans RLE (3) instead of PLAIN
  bool zlib_framing = false;       // GZIP codec holding a zlib (not gzip) stream
  bool unknown_fields = false;     // WriteUnknownFields in every struct
  bool index_page = false;         // INDEX_PAGEs between the data pages
  int32_t value_encoding = -1;     // forces the data pages' encoding id
  uint32_t index_bias = 0;         // added to dictionary indices
  bool drop_last_page = false;     // column 0: omit each chunk's last data page
  int64_t num_values_delta = 0;    // column 0: added to the chunk metadata's num_values
  int64_t num_rows_delta = 0;      // added to the footer's num_rows
};

// RLE / bit-packed hybrid: one bit-packed run padded to whole groups of 8 values, or with
// `runs` one RLE run per stretch of equal values.
std::vector<uint8_t> Hybrid(const std::vector<uint32_t>& values, int bit_width, bool runs) {
  std::vector<uint8_t> out;
  if (runs) {
    for (size_t i = 0; i < values.size();) {
      size_t j = i;
      while (j < values.size() && values[j] == values[i]) ++j;
      PutVarint(out, (j - i) << 1);
      for (int b = 0; b < (bit_width + 7) / 8; ++b)
        out.push_back(static_cast<uint8_t>(values[i] >> (8 * b)));
      i = j;
    }
    return out;
  }
  const size_t groups = (values.size() + 7) / 8;
  PutVarint(out, groups << 1 | 1);
  std::vector<uint8_t> packed(groups * bit_width, 0);
  for (size_t i = 0; i < values.size(); ++i) {
    for (int b = 0; b < bit_width; ++b) {
      const size_t bit = i * bit_width + b;
      if (values[i] >> b & 1) packed[bit / 8] |= static_cast<uint8_t>(1 << (bit % 8));
    }
  }
  Append(out, packed);
  return out;
}

std::vector<uint8_t> Compress(const std::vector<uint8_t>& in, const WriteOptions& o) {
  switch (o.codec) {
    case 1: {
      std::string out;
      snappy::Compress(reinterpret_cast<const char*>(in.data()), in.size(), &out);
      return std::vector<uint8_t>(out.begin(), out.end());
    }
    case 2: {
      z_stream z{};
      EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, o.zlib_framing ? MAX_WBITS : 16 + MAX_WBITS, 8,
                             Z_DEFAULT_STRATEGY),
                Z_OK);
      std::vector<uint8_t> out(deflateBound(&z, in.size()) + 32);
      z.next_in = const_cast<Bytef*>(in.data());
      z.avail_in = static_cast<uInt>(in.size());
      z.next_out = out.data();
      z.avail_out = static_cast<uInt>(out.size());
      EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
      out.resize(z.total_out);
      deflateEnd(&z);
      return out;
    }
    case 6: {
      std::vector<uint8_t> out(ZSTD_compressBound(in.size()));
      const size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 3);
      EXPECT_FALSE(ZSTD_isError(n));
      out.resize(n);
      return out;
    }
    default:
      return in;  // UNCOMPRESSED, or a codec the reader must refuse before decoding
  }
}

// One value's PLAIN bytes (booleans are packed by the caller).
std::vector<uint8_t> PlainValue(const TestColumn& c, size_t row) {
  std::vector<uint8_t> out;
  switch (c.type) {
    case PhysicalType::kInt32:
      PutLe32(out, static_cast<uint32_t>(c.ints[row]));
      break;
    case PhysicalType::kInt64:
      PutBytes(out, &c.ints[row], 8);
      break;
    case PhysicalType::kFloat: {
      const float f = static_cast<float>(c.doubles[row]);
      PutBytes(out, &f, 4);
      break;
    }
    case PhysicalType::kDouble:
      PutBytes(out, &c.doubles[row], 8);
      break;
    case PhysicalType::kByteArray:
      PutLe32(out, static_cast<uint32_t>(c.strings[row].size()));
      PutBytes(out, c.strings[row].data(), c.strings[row].size());
      break;
    default:  // INT96, FIXED_LEN_BYTE_ARRAY(12)
      PutBytes(out, &c.ints[row], 8);
      PutLe32(out, 0);
  }
  return out;
}

struct ChunkLayout {
  int64_t data_offset = -1, dictionary_offset = -1, uncompressed = 0, compressed = 0;
  int32_t encoding = 0;
};

// Appends one page (header + body) to `file`; `sub_header` writes the page type's header.
template <class SubHeader>
void WritePage(std::vector<uint8_t>& file, ChunkLayout& chunk, const WriteOptions& o, int32_t type,
               size_t uncompressed, const std::vector<uint8_t>& body, SubHeader&& sub_header) {
  ThriftWriter w;
  if (o.unknown_fields) WriteUnknownFields(w);
  w.I32(1, type);
  w.I32(2, static_cast<int64_t>(uncompressed));
  w.I32(3, static_cast<int64_t>(body.size()));
  sub_header(w);
  w.End();
  chunk.uncompressed += static_cast<int64_t>(w.bytes().size() + uncompressed);
  Append(file, w.bytes());
  Append(file, body);
}

ChunkLayout WriteChunk(std::vector<uint8_t>& file, const TestColumn& c, size_t r0, size_t r1,
                       const WriteOptions& o, bool first_column) {
  ChunkLayout chunk;
  const size_t start = file.size();
  const bool boolean = c.type == PhysicalType::kBoolean;
  const bool dictionary = o.dictionary && !boolean;
  const auto sub = [&o](ThriftWriter& w, int16_t id) {
    w.Struct(id);
    if (o.unknown_fields) WriteUnknownFields(w);
  };

  // Dictionary: the distinct present values in first-seen order.
  std::map<std::vector<uint8_t>, uint32_t> index_of;
  std::vector<uint8_t> dictionary_body;
  if (dictionary) {
    for (size_t r = r0; r < r1; ++r) {
      if (!c.valid[r]) continue;
      std::vector<uint8_t> value = PlainValue(c, r);
      if (index_of.emplace(value, static_cast<uint32_t>(index_of.size())).second) {
        Append(dictionary_body, value);
      }
    }
    chunk.dictionary_offset = static_cast<int64_t>(file.size());
    WritePage(file, chunk, o, 2, dictionary_body.size(), Compress(dictionary_body, o),
              [&](ThriftWriter& w) {
                sub(w, 7);
                w.I32(1, static_cast<int64_t>(index_of.size()));
                w.I32(2, 0);
                w.End();
              });
  }
  int bit_width = 0;
  while ((size_t{1} << bit_width) < index_of.size()) ++bit_width;
  chunk.encoding = o.value_encoding >= 0       ? o.value_encoding
                   : dictionary                ? (o.v2 ? 8 : 2)
                   : boolean && o.rle_booleans ? 3
                                               : 0;
  for (size_t p0 = r0; p0 < r1; p0 += o.rows_per_page) {
    const size_t p1 = std::min(r1, p0 + o.rows_per_page);
    if (o.drop_last_page && first_column && p1 == r1) break;
    std::vector<uint32_t> levels, present_values;
    std::vector<uint8_t> values;
    for (size_t r = p0; r < p1; ++r) {
      levels.push_back(c.valid[r]);
      if (!c.valid[r]) continue;
      if (dictionary) {
        present_values.push_back(index_of.at(PlainValue(c, r)) + o.index_bias);
      } else if (boolean) {
        present_values.push_back(static_cast<uint32_t>(c.ints[r]));
      } else {
        Append(values, PlainValue(c, r));
      }
    }
    if (dictionary) {
      values.push_back(static_cast<uint8_t>(bit_width));
      Append(values, Hybrid(present_values, bit_width, o.rle_runs));
    } else if (boolean && o.rle_booleans) {
      const std::vector<uint8_t> runs = Hybrid(present_values, 1, o.rle_runs);
      PutLe32(values, static_cast<uint32_t>(runs.size()));
      Append(values, runs);
    } else if (boolean) {
      values.assign((present_values.size() + 7) / 8, 0);
      for (size_t i = 0; i < present_values.size(); ++i) {
        values[i / 8] |= static_cast<uint8_t>(present_values[i] << (i % 8));
      }
    }
    if (o.index_page && p0 > r0) {  // between the first data pages
      WritePage(file, chunk, o, 1, 5, {1, 2, 3, 4, 5}, [&](ThriftWriter& w) {
        sub(w, 6);
        w.End();
      });
    }
    const int64_t n = static_cast<int64_t>(p1 - p0);
    const int64_t nulls = n - std::count(c.valid.begin() + p0, c.valid.begin() + p1, 1);
    if (chunk.data_offset < 0) chunk.data_offset = static_cast<int64_t>(file.size());
    if (o.v2) {
      std::vector<uint8_t> body =
          c.optional ? Hybrid(levels, 1, o.rle_runs) : std::vector<uint8_t>{};
      const size_t levels_size = body.size();
      const bool compressed = o.codec != 0;
      Append(body, compressed ? Compress(values, o) : values);
      WritePage(file, chunk, o, 3, levels_size + values.size(), body, [&](ThriftWriter& w) {
        sub(w, 8);
        w.I32(1, n);
        w.I32(2, nulls);
        w.I32(3, n);
        w.I32(4, chunk.encoding);
        w.I32(5, static_cast<int64_t>(levels_size));
        w.I32(6, 0);
        w.Bool(7, compressed);
        w.End();
      });
    } else {
      std::vector<uint8_t> body;
      if (c.optional && o.bit_packed_levels) {
        body.assign((levels.size() + 7) / 8, 0);
        for (size_t i = 0; i < levels.size(); ++i) {
          body[i / 8] |= static_cast<uint8_t>(levels[i] << (7 - i % 8));  // MSB first
        }
      } else if (c.optional) {
        const std::vector<uint8_t> runs = Hybrid(levels, 1, o.rle_runs);
        PutLe32(body, static_cast<uint32_t>(runs.size()));
        Append(body, runs);
      }
      Append(body, values);
      WritePage(file, chunk, o, 0, body.size(), Compress(body, o), [&](ThriftWriter& w) {
        sub(w, 5);
        w.I32(1, n);
        w.I32(2, chunk.encoding);
        w.I32(3, o.bit_packed_levels ? 4 : 3);
        w.I32(4, 3);
        w.End();
      });
    }
  }
  if (chunk.data_offset < 0) chunk.data_offset = static_cast<int64_t>(file.size());
  chunk.compressed = static_cast<int64_t>(file.size() - start);
  return chunk;
}

int32_t TypeId(PhysicalType type) { return static_cast<int32_t>(type); }

std::vector<uint8_t> WriteParquet(const std::vector<TestColumn>& columns, const WriteOptions& o) {
  const size_t rows = columns.empty() ? 0 : columns[0].valid.size();
  std::vector<uint8_t> file = {'P', 'A', 'R', '1'};
  std::vector<std::pair<size_t, std::vector<ChunkLayout>>> groups;  // rows, chunks
  for (size_t r0 = 0; r0 < rows; r0 += o.rows_per_group) {
    const size_t r1 = std::min(rows, r0 + o.rows_per_group);
    std::vector<ChunkLayout> chunks;
    for (size_t c = 0; c < columns.size(); ++c) {
      chunks.push_back(WriteChunk(file, columns[c], r0, r1, o, c == 0));
    }
    groups.emplace_back(r1 - r0, std::move(chunks));
  }
  ThriftWriter w;
  if (o.unknown_fields) WriteUnknownFields(w);
  w.I32(1, 1);
  w.List(2, kStruct, columns.size() + 1);
  w.ElementStruct();
  w.Binary(4, "schema");
  w.I32(5, static_cast<int64_t>(columns.size()));
  w.End();
  for (const TestColumn& c : columns) {
    w.ElementStruct();
    if (o.unknown_fields) WriteUnknownFields(w);
    w.I32(1, TypeId(c.type));
    if (c.type == PhysicalType::kFixedLenByteArray) w.I32(2, 12);
    w.I32(3, c.optional ? 1 : 0);
    w.Binary(4, c.name);
    w.End();
  }
  w.I64(3, static_cast<int64_t>(rows) + o.num_rows_delta);
  w.List(4, kStruct, groups.size());
  for (const auto& [group_rows, chunks] : groups) {
    w.ElementStruct();
    if (o.unknown_fields) WriteUnknownFields(w);
    w.List(1, kStruct, chunks.size());
    int64_t group_bytes = 0;
    for (size_t c = 0; c < chunks.size(); ++c) {
      const ChunkLayout& chunk = chunks[c];
      group_bytes += chunk.uncompressed;
      w.ElementStruct();
      w.I64(2, chunk.data_offset);
      w.Struct(3);
      if (o.unknown_fields) WriteUnknownFields(w);
      w.I32(1, TypeId(columns[c].type));
      w.List(2, kI32, 2);
      w.ElementInt(chunk.encoding);
      w.ElementInt(3);
      w.List(3, kBinary, 1);
      w.ElementString(columns[c].name);
      w.I32(4, o.codec);
      w.I64(5, static_cast<int64_t>(group_rows) + (c == 0 ? o.num_values_delta : 0));
      w.I64(6, chunk.uncompressed);
      w.I64(7, chunk.compressed);
      w.I64(9, chunk.data_offset);
      if (chunk.dictionary_offset >= 0) w.I64(11, chunk.dictionary_offset);
      w.End();
      w.End();
    }
    w.I64(2, group_bytes);
    w.I64(3, static_cast<int64_t>(group_rows));
    w.End();
  }
  w.Binary(6, "cogdrive test writer");
  w.End();
  Append(file, w.bytes());
  PutLe32(file, static_cast<uint32_t>(w.bytes().size()));
  PutBytes(file, "PAR1", 4);
  return file;
}

// Columns of every supported type with nulls: ~20 % at random plus rows [100, 180) all null.
std::vector<TestColumn> MakeColumns(size_t rows, uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<TestColumn> columns = {
      {"flag", PhysicalType::kBoolean, true},  {"count", PhysicalType::kInt32, true},
      {"id", PhysicalType::kInt64, false},     {"ratio", PhysicalType::kFloat, true},
      {"x", PhysicalType::kDouble, true},      {"label", PhysicalType::kByteArray, true},
      {"tag", PhysicalType::kByteArray, false}};
  const int32_t counts[] = {
      0, -1, 7, 42, std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::max()};
  const char* tags[] = {"vehicle", "pedestrian", "", "a much longer tag than sixteen bytes"};
  for (TestColumn& c : columns) {
    for (size_t r = 0; r < rows; ++r) {
      const bool present = !c.optional || (rng() % 5 != 0 && (r < 100 || r >= 180));
      c.valid.push_back(present);
      c.ints.push_back(0);
      c.doubles.push_back(std::numeric_limits<double>::quiet_NaN());
      c.strings.emplace_back();
      if (!present) continue;
      switch (c.type) {
        case PhysicalType::kBoolean:
          c.ints.back() = static_cast<int64_t>(rng() & 1);
          break;
        case PhysicalType::kInt32:
          c.ints.back() = rng() % 2 ? counts[rng() % 6] : static_cast<int32_t>(rng());
          break;
        case PhysicalType::kInt64:
          c.ints.back() = static_cast<int64_t>(rng());
          break;
        case PhysicalType::kFloat:
          c.doubles.back() = static_cast<float>(rng() % 100000) / 64.0f;
          break;
        case PhysicalType::kDouble:
          c.doubles.back() = rng() % 3 ? std::ldexp(static_cast<double>(rng() % 1000000) - 5e5, -7)
                                       : std::numeric_limits<double>::infinity();
          break;
        default:
          if (c.name == "tag") {
            c.strings.back() = tags[rng() % 4];
          } else {
            for (size_t n = rng() % 40; n > 0; --n)
              c.strings.back().push_back(static_cast<char>(rng()));
          }
      }
    }
  }
  return columns;
}

// Every row of `got` against `want`; reports the first differing row.
void ExpectColumnEq(const TestColumn& want, const Column& got) {
  ASSERT_EQ(got.name, want.name);
  ASSERT_EQ(got.type, want.type);
  ASSERT_EQ(got.size(), static_cast<int64_t>(want.valid.size())) << want.name;
  for (size_t r = 0; r < want.valid.size(); ++r) {
    ASSERT_EQ(got.valid[r], want.valid[r]) << want.name << " row " << r;
    switch (want.type) {
      case PhysicalType::kFloat:
      case PhysicalType::kDouble:
        if (want.valid[r]) {
          ASSERT_EQ(got.doubles[r], want.doubles[r]) << want.name << " row " << r;
        } else {
          ASSERT_TRUE(std::isnan(got.doubles[r])) << want.name << " row " << r;
        }
        break;
      case PhysicalType::kByteArray:
        ASSERT_EQ(got.strings[r], want.strings[r]) << want.name << " row " << r;
        break;
      default:
        ASSERT_EQ(got.ints[r], want.ints[r]) << want.name << " row " << r;
    }
  }
}

void ExpectRoundTrip(const std::vector<TestColumn>& columns, const WriteOptions& o) {
  const Reader reader("synthetic.parquet", WriteParquet(columns, o));
  ASSERT_EQ(reader.num_rows(), static_cast<int64_t>(columns[0].valid.size()));
  ASSERT_EQ(reader.created_by(), "cogdrive test writer");
  ASSERT_EQ(reader.columns().size(), columns.size());
  // Read in reverse order: columns are found by name, never by position.
  for (size_t i = columns.size(); i-- > 0;) {
    EXPECT_EQ(reader.columns()[i].optional, columns[i].optional);
    ExpectColumnEq(columns[i], reader.ReadColumn(columns[i].name));
  }
}

struct Variant {
  std::string name;
  WriteOptions options;
};
void PrintTo(const Variant& variant, std::ostream* os) { *os << variant.name; }

std::vector<Variant> RoundTripVariants() {
  std::vector<Variant> variants;
  const std::pair<int32_t, const char*> codecs[] = {
      {0, "Uncompressed"}, {1, "Snappy"}, {2, "Gzip"}, {6, "Zstd"}};
  for (const auto& [codec, codec_name] : codecs) {
    for (const bool v2 : {false, true}) {
      for (const bool dictionary : {false, true}) {
        WriteOptions o;
        o.codec = codec;
        o.v2 = v2;
        o.dictionary = dictionary;
        o.rows_per_group = 257;
        o.rows_per_page = 50;
        o.rle_runs = (codec + v2 + dictionary) % 2 == 1;
        variants.push_back(
            {std::string(codec_name) + (v2 ? "V2" : "V1") + (dictionary ? "Dictionary" : "Plain"),
             o});
      }
    }
  }
  WriteOptions o;
  variants.push_back({"OneGroupOnePage", o});
  o.bit_packed_levels = true;
  variants.push_back({"BitPackedLevels", o});
  o = {};
  o.rle_booleans = true;
  o.rows_per_page = 33;
  variants.push_back({"RleBooleansV1", o});
  o.v2 = true;
  o.rle_runs = true;
  variants.push_back({"RleBooleansV2", o});
  o = {};
  o.codec = 2;
  o.zlib_framing = true;
  variants.push_back({"GzipCodecWithZlibStream", o});
  o = {};
  o.unknown_fields = true;
  o.dictionary = true;
  o.rows_per_group = 400;
  variants.push_back({"UnknownThriftFieldsSkipped", o});
  o = {};
  o.index_page = true;
  o.codec = 1;
  o.rows_per_page = 300;
  variants.push_back({"IndexPageSkipped", o});
  return variants;
}

class ParquetRoundTripTest : public ::testing::TestWithParam<Variant> {};

TEST_P(ParquetRoundTripTest, ValuesAndNullsSurvive) {
  ExpectRoundTrip(MakeColumns(1000, 7), GetParam().options);
}

INSTANTIATE_TEST_SUITE_P(Writers, ParquetRoundTripTest, ::testing::ValuesIn(RoundTripVariants()),
                         [](const auto& info) { return info.param.name; });

TEST(ParquetReaderTest, SingleValueDictionaryUsesZeroBitIndices) {
  TestColumn c{"tag", PhysicalType::kByteArray, false};
  for (int r = 0; r < 30; ++r) {
    c.valid.push_back(1);
    c.strings.push_back("only value");
  }
  WriteOptions o;
  o.dictionary = true;
  ExpectRoundTrip({c}, o);
  o.rle_runs = true;
  ExpectRoundTrip({c}, o);
}

TEST(ParquetReaderTest, EmptyTable) {
  std::vector<TestColumn> columns = MakeColumns(0, 1);
  const Reader reader("empty.parquet", WriteParquet(columns, {}));
  EXPECT_EQ(reader.num_rows(), 0);
  EXPECT_EQ(reader.columns().size(), columns.size());
  EXPECT_EQ(reader.ReadColumn("x").size(), 0);
}

// =======================================================================================
// Refusals and malformed metadata: exact messages.

std::string ErrorOf(const std::function<void()>& f) { return testing::ErrorMessageOf<InputError>(f); }

std::vector<TestColumn> HeadingColumn() {
  TestColumn c{"heading", PhysicalType::kDouble, true};
  for (int r = 0; r < 20; ++r) {
    c.valid.push_back(r % 3 != 0);
    c.doubles.push_back(r % 3 != 0 ? 0.1 * r : std::nan(""));
  }
  return {c};
}

TEST(ParquetReaderTest, RefusesUnsupportedEncodings) {
  const std::pair<int32_t, const char*> encodings[] = {{5, "DELTA_BINARY_PACKED"},
                                                       {6, "DELTA_LENGTH_BYTE_ARRAY"},
                                                       {7, "DELTA_BYTE_ARRAY"},
                                                       {9, "BYTE_STREAM_SPLIT"},
                                                       {42, "42"}};
  for (const auto& [id, name] : encodings) {
    for (const bool v2 : {false, true}) {
      WriteOptions o;
      o.value_encoding = id;
      o.v2 = v2;
      const Reader reader("x.parquet", WriteParquet(HeadingColumn(), o));
      EXPECT_EQ(ErrorOf([&] { reader.ReadColumn("heading"); }),
                std::string("x.parquet: column heading: encoding ") + name + " not supported");
    }
  }
}

TEST(ParquetReaderTest, RefusesUnsupportedCodecs) {
  const std::pair<int32_t, const char*> codecs[] = {
      {3, "LZO"}, {4, "BROTLI"}, {5, "LZ4"}, {7, "LZ4_RAW"}, {99, "99"}};
  for (const auto& [id, name] : codecs) {
    WriteOptions o;
    o.codec = id;
    const Reader reader("x.parquet", WriteParquet(HeadingColumn(), o));
    EXPECT_EQ(ErrorOf([&] { reader.ReadColumn("heading"); }),
              std::string("x.parquet: column heading: codec ") + name + " not supported");
  }
}

TEST(ParquetReaderTest, RefusesInt96AndFixedLengthButReadsOtherColumns) {
  std::vector<TestColumn> columns = HeadingColumn();
  for (const auto& [name, type] : {std::pair{"ts", PhysicalType::kInt96},
                                   std::pair{"uuid", PhysicalType::kFixedLenByteArray}}) {
    TestColumn c{name, type, false};
    for (int r = 0; r < 20; ++r) {
      c.valid.push_back(1);
      c.ints.push_back(r);
    }
    columns.push_back(c);
  }
  const Reader reader("x.parquet", WriteParquet(columns, {}));
  EXPECT_EQ(reader.columns()[1].type, PhysicalType::kInt96);
  EXPECT_EQ(ErrorOf([&] { reader.ReadColumn("ts"); }),
            "x.parquet: column ts: physical type INT96 not supported");
  EXPECT_EQ(ErrorOf([&] { reader.ReadColumn("uuid"); }),
            "x.parquet: column uuid: physical type FIXED_LEN_BYTE_ARRAY not supported");
  ExpectColumnEq(columns[0], reader.ReadColumn("heading"));
}

// A file of no data whose footer holds `schema` (a list of SchemaElement).
std::vector<uint8_t> FileWithSchema(const std::function<void(ThriftWriter&)>& schema) {
  ThriftWriter w;
  schema(w);
  w.I64(3, 0);
  w.List(4, kStruct, 0);
  w.End();
  std::vector<uint8_t> file = {'P', 'A', 'R', '1'};
  Append(file, w.bytes());
  PutLe32(file, static_cast<uint32_t>(w.bytes().size()));
  PutBytes(file, "PAR1", 4);
  return file;
}

TEST(ParquetReaderTest, RefusesNestedSchema) {
  const auto element = [](ThriftWriter& w, const char* name, int children, int repetition) {
    w.ElementStruct();
    if (!children) w.I32(1, 5);
    if (repetition >= 0) w.I32(3, repetition);
    w.Binary(4, name);
    if (children) w.I32(5, children);
    w.End();
  };
  const std::vector<uint8_t> group = FileWithSchema([&](ThriftWriter& w) {
    w.List(2, kStruct, 3);
    element(w, "schema", 1, -1);
    element(w, "pos", 1, 1);
    element(w, "x", 0, 1);
  });
  EXPECT_EQ(ErrorOf([&] { Reader("n.parquet", group); }),
            "n.parquet: footer: column pos is a group: nested schema not supported");
  const std::vector<uint8_t> repeated = FileWithSchema([&](ThriftWriter& w) {
    w.List(2, kStruct, 2);
    element(w, "schema", 1, -1);
    element(w, "xs", 0, 2);
  });
  EXPECT_EQ(ErrorOf([&] { Reader("n.parquet", repeated); }),
            "n.parquet: footer: column xs is REPEATED: nested schema not supported");
  const std::vector<uint8_t> flat = FileWithSchema([&](ThriftWriter& w) {
    w.List(2, kStruct, 2);
    element(w, "schema", 1, -1);
    element(w, "x", 0, 1);
  });
  EXPECT_EQ(Reader("n.parquet", flat).columns().size(), 1u);
}

TEST(ParquetReaderTest, ChecksMagicAndFooterLength) {
  const std::vector<uint8_t> good = WriteParquet(HeadingColumn(), {});
  EXPECT_EQ(ErrorOf([&] { Reader("f", std::vector<uint8_t>(good.begin(), good.begin() + 11)); }),
            "f: footer: 11 bytes cannot hold a Parquet file");
  std::vector<uint8_t> bad = good;
  bad[0] = 'X';
  EXPECT_EQ(ErrorOf([&] { Reader("f", bad); }), "f: footer: no PAR1 magic at the start");
  bad = good;
  bad.back() = 'X';
  EXPECT_EQ(ErrorOf([&] { Reader("f", bad); }), "f: footer: no PAR1 magic at the end");
  bad = good;
  bad.back() = 'E';
  EXPECT_EQ(ErrorOf([&] { Reader("f", bad); }), "f: footer: encrypted footer not supported");
  bad = good;
  const uint32_t too_long = static_cast<uint32_t>(good.size() - 11);
  std::memcpy(bad.data() + bad.size() - 8, &too_long, 4);
  EXPECT_EQ(ErrorOf([&] { Reader("f", bad); }),
            "f: footer: footer length " + std::to_string(too_long) + " exceeds the file's " +
                std::to_string(good.size()) + " bytes");
}

TEST(ParquetReaderTest, ChecksValueCountsAndDictionaryIndices) {
  WriteOptions o;
  o.num_values_delta = 1;
  EXPECT_EQ(ErrorOf([&] { Reader("c", WriteParquet(HeadingColumn(), o)); }),
            "c: column heading: row group 0: 21 values for 20 rows");
  o = {};
  o.num_rows_delta = 5;
  EXPECT_EQ(ErrorOf([&] { Reader("c", WriteParquet(HeadingColumn(), o)); }),
            "c: footer: row groups hold 20 rows, num_rows says 25");
  o.num_rows_delta = -5;
  o.rows_per_group = 10;
  EXPECT_EQ(ErrorOf([&] { Reader("c", WriteParquet(HeadingColumn(), o)); }),
            "c: footer: row group 1: num_rows 10 exceeds the file's num_rows 15");
  o = {};
  o.rows_per_page = 8;
  o.drop_last_page = true;
  const Reader short_chunk("c", WriteParquet(HeadingColumn(), o));
  EXPECT_EQ(ErrorOf([&] { short_chunk.ReadColumn("heading"); }),
            "c: column heading: column chunk ends after 16 of 20 values");
  o = {};
  o.dictionary = true;
  o.index_bias = 13;  // 13 distinct present values: indices 13..25
  const Reader bad_index("c", WriteParquet(HeadingColumn(), o));
  EXPECT_EQ(ErrorOf([&] { bad_index.ReadColumn("heading"); }),
            "c: column heading: dictionary index 13 out of 13 values");
}

// =======================================================================================
// Corrupted input: every case decodes or throws cogdrive::Error, never anything else (and,
// under ASan/UBSan, never touches memory it should not).

// Opens and decodes every column; true when all of it worked.
bool ReadsCleanly(const std::vector<uint8_t>& bytes) {
  try {
    const Reader reader("mutant.parquet", bytes);
    for (const ColumnInfo& c : reader.columns()) {
      const Column column = reader.ReadColumn(c.name);
      EXPECT_EQ(column.size(), reader.num_rows());
    }
    return true;
  } catch (const Error&) {
    return false;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a cogdrive::Error: " << e.what();
    return false;
  }
}

uint32_t FooterSize(const std::vector<uint8_t>& file) {
  uint32_t size;
  std::memcpy(&size, file.data() + file.size() - 8, 4);
  return size;
}

// A file of just `file`'s footer with its FileMetaData cut to `keep` bytes (every parse
// fails inside the footer, so the pages need not come along).
std::vector<uint8_t> TruncatedFooter(const std::vector<uint8_t>& file, size_t keep) {
  const auto footer = file.end() - 8 - FooterSize(file);
  std::vector<uint8_t> out = {'P', 'A', 'R', '1'};
  out.insert(out.end(), footer, footer + static_cast<ptrdiff_t>(keep));
  PutLe32(out, static_cast<uint32_t>(keep));
  PutBytes(out, "PAR1", 4);
  return out;
}

// The smallest real file (2000 rows, ~100 KB).
const std::vector<uint8_t>& SmallRealFile() {
  static const std::vector<uint8_t> bytes = ReadFileBytes(Av2Parquet(kAv2Ids[2]));
  return bytes;
}

TEST(ParquetCorruptionTest, TruncatedFiles) {
  WriteOptions o;
  o.codec = 6;
  o.v2 = true;
  const std::vector<uint8_t> small = WriteParquet(MakeColumns(60, 3), o);
  ASSERT_TRUE(ReadsCleanly(small));
  for (size_t n = 0; n < small.size(); ++n) {
    EXPECT_FALSE(ReadsCleanly(std::vector<uint8_t>(small.begin(), small.begin() + n))) << n;
  }
  const std::vector<uint8_t>& real = SmallRealFile();
  for (size_t n = 0; n < real.size(); n += n + 600 >= real.size() ? 1 : 97) {
    EXPECT_FALSE(ReadsCleanly(std::vector<uint8_t>(real.begin(), real.begin() + n))) << n;
  }
}

TEST(ParquetCorruptionTest, TruncatedFooters) {
  WriteOptions o;
  o.unknown_fields = true;
  o.dictionary = true;
  for (const std::vector<uint8_t>& file : {SmallRealFile(), WriteParquet(MakeColumns(60, 3), o)}) {
    for (size_t keep = 0; keep < FooterSize(file); ++keep) {
      EXPECT_FALSE(ReadsCleanly(TruncatedFooter(file, keep))) << keep;
    }
  }
}

// `mutations` copies of `file`, each with 1-4 random bytes replaced (half of them in the
// footer), decoded; both outcomes must occur.
void FuzzBytes(const std::vector<uint8_t>& file, int mutations, uint32_t seed) {
  std::mt19937 rng(seed);
  const size_t footer_begin = file.size() - 8 - FooterSize(file);
  int clean = 0;
  for (int m = 0; m < mutations; ++m) {
    std::vector<uint8_t> mutant = file;
    for (int k = 1 + rng() % 4; k > 0; --k) {
      const size_t at =
          rng() % 2 ? footer_begin + rng() % (file.size() - footer_begin) : rng() % file.size();
      mutant[at] = rng() % 2 ? static_cast<uint8_t>(rng()) : mutant[at] ^ (1u << rng() % 8);
    }
    clean += ReadsCleanly(mutant);
    if (::testing::Test::HasFailure()) FAIL() << "mutation " << m << " of seed " << seed;
  }
  EXPECT_GT(clean, 0);
  EXPECT_LT(clean, mutations);
}

TEST(ParquetCorruptionTest, RandomByteChangesInRealFile) { FuzzBytes(SmallRealFile(), 3000, 1); }

TEST(ParquetCorruptionTest, RandomByteChangesInSyntheticFiles) {
  for (const Variant& v : RoundTripVariants()) {
    SCOPED_TRACE(v.name);
    FuzzBytes(WriteParquet(MakeColumns(200, 5), v.options), 150, 2);
  }
}

}  // namespace
}  // namespace cogdrive::io::parquet

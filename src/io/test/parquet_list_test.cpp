// Parquet LIST columns and the writer: files made by hand (page bytes written out below, a
// few lines of Thrift compact encoding that share no code with the reader or the writer),
// files from parquet_writer.h read back, and the refusals of other nested types.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"
#include "cogdrive/io/parquet.h"
#include "cogdrive/io/parquet_writer.h"
#include "test_data.h"
#include "test_errors.h"

namespace cogdrive::io::parquet {
namespace {

using Bytes = std::vector<uint8_t>;

// ---------------------------------------------------------------------------------------
// Hand encoding: Thrift compact fields by their wire bytes (header = delta << 4 | type).

struct Hand {
  Bytes out;
  std::vector<int> last{0};
  void Varint(uint64_t v) {
    for (; v >= 0x80; v >>= 7) out.push_back(static_cast<uint8_t>(v | 0x80));
    out.push_back(static_cast<uint8_t>(v));
  }
  void Header(int id, uint8_t type) {
    out.push_back(static_cast<uint8_t>((id - last.back()) << 4 | type));  // ids rise by <= 15
    last.back() = id;
  }
  void Int(int id, int64_t v, uint8_t type = 5) {  // 5: i32, 6: i64
    Header(id, type);
    Varint((static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63));
  }
  void Str(int id, const std::string& s) {
    Header(id, 8);
    Varint(s.size());
    out.insert(out.end(), s.begin(), s.end());
  }
  void Begin(int id) { Header(id, 12), last.push_back(0); }  // struct field
  void BeginElement() { last.push_back(0); }                 // struct inside a list
  void End() { out.push_back(0), last.pop_back(); }
  void List(int id, uint8_t type, size_t n) {
    Header(id, 9);
    out.push_back(static_cast<uint8_t>(n << 4 | type));  // n < 15
  }
};

struct HandPage {
  Bytes body;
  int num_values;
  bool v2 = false;
  int rep_bytes = 0, def_bytes = 0;  // v2: the level block sizes at the start of body
  int encoding = 0;                  // of the values: PLAIN 0, RLE_DICTIONARY 8
  bool dictionary = false;           // a DICTIONARY_PAGE of num_values PLAIN values
};

// One SchemaElement (-1: field absent); logical: the LogicalType union member (-1: none).
void Element(Hand& w, int type, int repetition, const std::string& name, int children,
             int converted, int logical) {
  w.BeginElement();
  if (type >= 0) w.Int(1, type);
  if (repetition >= 0) w.Int(3, repetition);
  w.Str(4, name);
  if (children > 0) w.Int(5, children);
  if (converted >= 0) w.Int(6, converted);
  if (logical >= 0) {
    w.Begin(10);
    w.Begin(logical);
    w.End();
    w.End();
  }
  w.End();
}

// A file of one row group and one column whose pages are given; `schema` writes the
// SchemaElements after the root, `path` is the column's path_in_schema.
Bytes HandFile(int num_rows, int type, const std::vector<std::string>& path,
               const std::function<void(Hand&)>& schema, int num_elements,
               const std::vector<HandPage>& pages) {
  Bytes file = {'P', 'A', 'R', '1'};
  int64_t values = 0;
  for (const HandPage& p : pages) {
    Hand h;
    h.Int(1, p.dictionary ? 2 : p.v2 ? 3 : 0);       // DICTIONARY_PAGE / DATA_PAGE_V2 / DATA_PAGE
    h.Int(2, static_cast<int64_t>(p.body.size()));   // uncompressed size
    h.Int(3, static_cast<int64_t>(p.body.size()));   // compressed size (UNCOMPRESSED)
    if (p.dictionary) {
      h.Begin(7);
      h.Int(1, p.num_values);
      h.Int(2, 0);  // PLAIN
      h.End();
    } else if (!p.v2) {
      h.Begin(5);
      h.Int(1, p.num_values);
      h.Int(2, p.encoding);
      h.Int(3, 3);  // definition levels RLE
      h.Int(4, 3);  // repetition levels RLE
      h.End();
    } else {
      h.Begin(8);
      h.Int(1, p.num_values);
      h.Int(2, 0);  // num_nulls (unused)
      h.Int(3, 0);  // num_rows (unused)
      h.Int(4, 0);  // PLAIN
      h.Int(5, p.def_bytes);
      h.Int(6, p.rep_bytes);
      h.End();
    }
    h.out.push_back(0);
    file.insert(file.end(), h.out.begin(), h.out.end());
    file.insert(file.end(), p.body.begin(), p.body.end());
    if (!p.dictionary) values += p.num_values;
  }
  const int64_t chunk_bytes = static_cast<int64_t>(file.size()) - 4;
  Hand f;  // FileMetaData
  f.Int(1, 1);
  f.List(2, 12, static_cast<size_t>(num_elements) + 1);
  Element(f, -1, -1, "schema", 1, -1, -1);
  schema(f);
  f.Int(3, num_rows, 6);
  f.List(4, 12, 1);
  f.BeginElement();  // RowGroup
  f.List(1, 12, 1);
  f.BeginElement();  // ColumnChunk
  f.Int(2, 4, 6);
  f.Begin(3);  // ColumnMetaData
  f.Int(1, type);
  f.List(2, 5, 1);
  f.Varint(0);
  f.List(3, 8, path.size());
  for (const std::string& p : path) f.Varint(p.size()), f.out.insert(f.out.end(), p.begin(), p.end());
  f.Int(4, 0);  // UNCOMPRESSED
  f.Int(5, values, 6);
  f.Int(6, chunk_bytes, 6);
  f.Int(7, chunk_bytes, 6);
  f.Int(9, 4, 6);
  f.End();
  f.End();
  f.Int(2, chunk_bytes, 6);
  f.Int(3, num_rows, 6);
  f.End();
  f.End();
  f.out.push_back(0);
  file.insert(file.end(), f.out.begin(), f.out.end());
  const uint32_t n = static_cast<uint32_t>(f.out.size());
  for (int i = 0; i < 4; ++i) file.push_back(static_cast<uint8_t>(n >> (8 * i)));
  for (char c : std::string("PAR1")) file.push_back(static_cast<uint8_t>(c));
  return file;
}

// pyarrow's schema for an optional list<int32> with optional elements:
//   optional group v (LIST) { repeated group list { optional int32 element; } }
void OptionalListOfOptionalInt32(Hand& w) {
  Element(w, -1, 1, "v", 1, 3, 3);
  Element(w, -1, 2, "list", 1, -1, -1);
  Element(w, 1, 1, "element", 0, -1, -1);
}

std::string ErrorOf(const std::function<void()>& f) { return testing::ErrorMessageOf<InputError>(f); }

// Rows [1, null], null, [], [7]: max definition level 3 (list present 1, element slot 2,
// element present 3), repetition level 1. Levels bit-packed (one group of 8, LSB first):
//   repetition 0 1 0 0 0      -> 03 02
//   definition 3 2 0 1 3      -> 03 4b 03    (2 bits each: 11 10 00 01 | 11)
// values PLAIN int32 1, 7.
TEST(ParquetListTest, ReadsHandBuiltNullListEmptyListAndNullElement) {
  const HandPage page{{0x02, 0, 0, 0, 0x03, 0x02,         // repetition levels, 2 bytes
                       0x03, 0, 0, 0, 0x03, 0x4b, 0x03,   // definition levels, 3 bytes
                       1, 0, 0, 0, 7, 0, 0, 0},
                      5};
  const Reader reader("hand.parquet",
                      HandFile(4, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {page}));
  ASSERT_EQ(reader.columns().size(), 1u);
  const ColumnInfo& info = reader.columns()[0];
  EXPECT_TRUE(info.list);
  EXPECT_TRUE(info.optional);
  EXPECT_TRUE(info.element_optional);
  EXPECT_EQ(info.type, PhysicalType::kInt32);
  const Column c = reader.ReadColumn("v");
  EXPECT_TRUE(c.list);
  EXPECT_EQ(c.size(), 4);
  EXPECT_EQ(c.valid, (std::vector<uint8_t>{1, 0, 1, 1}));
  EXPECT_EQ(c.offsets, (std::vector<int64_t>{0, 2, 2, 2, 3}));
  EXPECT_EQ(c.element_valid, (std::vector<uint8_t>{1, 0, 1}));
  EXPECT_EQ(c.ints, (std::vector<int64_t>{1, 0, 7}));
}

// The same rows as DATA_PAGE_V2 (levels unprefixed, RLE runs), and a list continued across
// two v1 pages: page 1 holds the first 3 elements of row 0, page 2 its 4th and row 1, [].
TEST(ParquetListTest, ReadsHandBuiltV2PagesAndListsAcrossPages) {
  // RLE runs (count << 1, then the value byte): repetition 0x1 1x1 0x3; definition 3 2 0 1 3.
  const HandPage v2{{0x02, 0, 0x02, 1, 0x06, 0,                     // repetition, 6 bytes
                     0x02, 3, 0x02, 2, 0x02, 0, 0x02, 1, 0x02, 3,   // definition, 10 bytes
                     1, 0, 0, 0, 7, 0, 0, 0},
                    5, true, 6, 10};
  const Column c = Reader("v2.parquet", HandFile(4, 1, {"v", "list", "element"},
                                                 OptionalListOfOptionalInt32, 3, {v2}))
                       .ReadColumn("v");
  EXPECT_EQ(c.valid, (std::vector<uint8_t>{1, 0, 1, 1}));
  EXPECT_EQ(c.offsets, (std::vector<int64_t>{0, 2, 2, 2, 3}));
  EXPECT_EQ(c.element_valid, (std::vector<uint8_t>{1, 0, 1}));
  EXPECT_EQ(c.ints, (std::vector<int64_t>{1, 0, 7}));

  // required group (LIST) { repeated group list { required double item; } } (pyarrow < 13
  // names the element "item"): definition 0 empty list, 1 element.
  const auto schema = [](Hand& w) {
    Element(w, -1, 0, "xs", 1, 3, -1);  // ConvertedType LIST only
    Element(w, -1, 2, "list", 1, -1, -1);
    Element(w, 5, 0, "item", 0, -1, -1);
  };
  const auto le64 = [](double v) {
    Bytes b(8);
    std::memcpy(b.data(), &v, 8);
    return b;
  };
  HandPage p1{{0x04, 0, 0, 0, 0x02, 0, 0x04, 1,  // repetition 0 1 1 as runs 0x1 1x2
               0x02, 0, 0, 0, 0x06, 1},           // definition 1 1 1
              3};
  for (double v : {1.5, -2.0, 3.0}) {
    const Bytes b = le64(v);
    p1.body.insert(p1.body.end(), b.begin(), b.end());
  }
  HandPage p2{{0x04, 0, 0, 0, 0x02, 1, 0x02, 0,  // repetition 1 0
               0x04, 0, 0, 0, 0x02, 1, 0x02, 0},  // definition 1 0
              2};
  const Bytes b = le64(6.25);
  p2.body.insert(p2.body.end(), b.begin(), b.end());
  const Column xs = Reader("pages.parquet", HandFile(2, 5, {"xs", "list", "item"}, schema, 3, {p1, p2}))
                        .ReadColumn("xs");
  EXPECT_EQ(xs.valid, (std::vector<uint8_t>{1, 1}));
  EXPECT_EQ(xs.offsets, (std::vector<int64_t>{0, 4, 4}));
  EXPECT_EQ(xs.doubles, (std::vector<double>{1.5, -2.0, 3.0, 6.25}));
}

// pyarrow's default: dictionary-encoded list elements. Dictionary 0.5, 2.5; rows
// [0.5, 2.5, 0.5], [], null, [null, 2.5] (optional list, optional double elements):
//   repetition 0 1 1 0 0 0 1 -> runs 0x1 1x2 0x3 1x1: 02 00 04 01 06 00 02 01
//   definition 3 3 3 1 0 2 3 -> runs 3x3 1x1 0x1 2x1 3x1: 06 03 02 01 02 00 02 02 02 03
//   indices 0 1 0 1 -> bit width 1, one bit-packed group: 01 03 0a
TEST(ParquetListTest, ReadsHandBuiltDictionaryEncodedElements) {
  HandPage dictionary{{}, 2};
  dictionary.dictionary = true;
  for (double v : {0.5, 2.5}) {
    uint8_t b[8];
    std::memcpy(b, &v, 8);
    dictionary.body.insert(dictionary.body.end(), b, b + 8);
  }
  HandPage data{{0x08, 0, 0, 0, 0x02, 0, 0x04, 1, 0x06, 0, 0x02, 1,
                 0x0a, 0, 0, 0, 0x06, 3, 0x02, 1, 0x02, 0, 0x02, 2, 0x02, 3,
                 0x01, 0x03, 0x0a},
                7};
  data.encoding = 8;
  const auto schema = [](Hand& w) {
    Element(w, -1, 1, "v", 1, 3, 3);
    Element(w, -1, 2, "list", 1, -1, -1);
    Element(w, 5, 1, "element", 0, -1, -1);
  };
  const Column c = Reader("dict.parquet", HandFile(4, 5, {"v", "list", "element"}, schema, 3, {dictionary, data}))
                       .ReadColumn("v");
  EXPECT_EQ(c.valid, (std::vector<uint8_t>{1, 1, 0, 1}));
  EXPECT_EQ(c.offsets, (std::vector<int64_t>{0, 3, 3, 3, 5}));
  EXPECT_EQ(c.element_valid, (std::vector<uint8_t>{1, 1, 1, 0, 1}));
  ASSERT_EQ(c.doubles.size(), 5u);
  EXPECT_EQ(c.doubles[0], 0.5);
  EXPECT_EQ(c.doubles[1], 2.5);
  EXPECT_EQ(c.doubles[2], 0.5);
  EXPECT_TRUE(std::isnan(c.doubles[3]));
  EXPECT_EQ(c.doubles[4], 2.5);
}

TEST(ParquetListTest, RefusesBrokenLevels) {
  // Starts inside a list: repetition 1 first.
  const HandPage inside{{0x02, 0, 0, 0, 0x02, 1, 0x02, 0, 0, 0, 0x02, 3, 1, 0, 0, 0}, 1};
  EXPECT_EQ(ErrorOf([&] {
              Reader("l.parquet", HandFile(1, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {inside}))
                  .ReadColumn("v");
            }),
            "l.parquet: column v: column chunk starts inside a list (repetition level 1)");
  // Continues a null list: levels (0, 0) then (1, 3).
  const HandPage cont{{0x04, 0, 0, 0, 0x02, 0, 0x02, 1, 0x04, 0, 0, 0, 0x02, 0, 0x02, 3, 1, 0, 0, 0}, 2};
  EXPECT_EQ(ErrorOf([&] {
              Reader("l.parquet", HandFile(1, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {cont}))
                  .ReadColumn("v");
            }),
            "l.parquet: column v: repetition level 1 continues a null or empty list");
  // Two rows of levels for a file of one row.
  const HandPage two{{0x02, 0, 0, 0, 0x04, 0, 0x02, 0, 0, 0, 0x04, 1}, 2};
  EXPECT_EQ(ErrorOf([&] {
              Reader("l.parquet", HandFile(1, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {two}))
                  .ReadColumn("v");
            }),
            "l.parquet: column v: more than 1 lists in the column chunk");
  // One row of levels for a file of two rows: fewer level entries than rows fail at open;
  // one list of two elements for two rows fails when read.
  const HandPage one{{0x02, 0, 0, 0, 0x02, 0, 0x02, 0, 0, 0, 0x02, 1}, 1};
  EXPECT_EQ(ErrorOf([&] { Reader("l.parquet", HandFile(2, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {one})); }),
            "l.parquet: column v: row group 0: 1 values for 2 rows");
  const HandPage pair{{0x04, 0, 0, 0, 0x02, 0, 0x02, 1, 0x02, 0, 0, 0, 0x04, 3, 1, 0, 0, 0, 2, 0, 0, 0}, 2};
  EXPECT_EQ(ErrorOf([&] {
              Reader("l.parquet", HandFile(2, 1, {"v", "list", "element"}, OptionalListOfOptionalInt32, 3, {pair}))
                  .ReadColumn("v");
            }),
            "l.parquet: column v: column chunk holds 1 lists for 2 rows");
  // The chunk's path must name the list's three levels.
  EXPECT_EQ(ErrorOf([&] { Reader("l.parquet", HandFile(2, 1, {"v"}, OptionalListOfOptionalInt32, 3, {one})); }),
            "l.parquet: column v: row group 0: column chunk path does not match the schema");
}

// A file of no data whose schema (after the root) `schema` writes.
Bytes SchemaOnly(int top_level_columns, int elements, const std::function<void(Hand&)>& schema) {
  Hand f;
  f.Int(1, 1);
  f.List(2, 12, static_cast<size_t>(elements) + 1);
  Element(f, -1, -1, "schema", top_level_columns, -1, -1);
  schema(f);
  f.Int(3, 0, 6);
  f.List(4, 12, 0);
  f.out.push_back(0);
  Bytes file(f.out.size() + 12);  // PAR1, the footer, its length, PAR1
  std::memcpy(file.data(), "PAR1", 4);
  std::copy(f.out.begin(), f.out.end(), file.begin() + 4);
  file.resize(4 + f.out.size());
  const uint32_t n = static_cast<uint32_t>(f.out.size());
  for (int i = 0; i < 4; ++i) file.push_back(static_cast<uint8_t>(n >> (8 * i)));
  for (char c : std::string("PAR1")) file.push_back(static_cast<uint8_t>(c));
  return file;
}

TEST(ParquetListTest, RefusesOtherNestedTypesNamingTheColumn) {
  const auto open = [](int columns, int elements, const std::function<void(Hand&)>& schema) {
    return ErrorOf([&] { Reader("x.parquet", SchemaOnly(columns, elements, schema)); });
  };
  // pyarrow's map<string, int64>: optional group m (MAP) { repeated group key_value {...} }.
  EXPECT_EQ(open(1, 4,
                 [](Hand& w) {
                   Element(w, -1, 1, "foo", 1, 1, 2);
                   Element(w, -1, 2, "key_value", 2, -1, -1);
                   Element(w, 6, 0, "key", 0, 0, -1);
                   Element(w, 2, 1, "value", 0, -1, -1);
                 }),
            "x.parquet: column foo: nested type MAP not supported");
  // MAP by LogicalType alone, and the legacy MAP_KEY_VALUE.
  EXPECT_EQ(open(1, 2, [](Hand& w) { Element(w, -1, 1, "foo", 1, -1, 2), Element(w, 2, 2, "kv", 0, -1, -1); }),
            "x.parquet: column foo: nested type MAP not supported");
  EXPECT_EQ(open(1, 2, [](Hand& w) { Element(w, -1, 1, "foo", 1, 2, -1), Element(w, 2, 2, "kv", 0, -1, -1); }),
            "x.parquet: column foo: nested type MAP not supported");
  // list<list<double>>.
  EXPECT_EQ(open(1, 5,
                 [](Hand& w) {
                   Element(w, -1, 1, "foo", 1, 3, 3);
                   Element(w, -1, 2, "list", 1, -1, -1);
                   Element(w, -1, 1, "element", 1, 3, 3);
                   Element(w, -1, 2, "list", 1, -1, -1);
                   Element(w, 5, 1, "element", 0, -1, -1);
                 }),
            "x.parquet: column foo: nested type LIST of LIST not supported");
  // list<struct<a: double>>.
  EXPECT_EQ(open(1, 4,
                 [](Hand& w) {
                   Element(w, -1, 1, "foo", 1, 3, 3);
                   Element(w, -1, 2, "list", 1, -1, -1);
                   Element(w, -1, 1, "element", 1, -1, -1);
                   Element(w, 5, 1, "a", 0, -1, -1);
                 }),
            "x.parquet: column foo: nested type LIST of struct not supported");
  // 2-level lists: a repeated primitive, a repeated group named "array" / "foo_tuple", a
  // repeated group of two fields (a legacy list of structs).
  EXPECT_EQ(open(1, 2, [](Hand& w) { Element(w, -1, 1, "foo", 1, 3, -1), Element(w, 5, 2, "element", 0, -1, -1); }),
            "x.parquet: column foo: 2-level LIST not supported");
  for (const char* name : {"array", "foo_tuple"}) {
    EXPECT_EQ(open(1, 3,
                   [&](Hand& w) {
                     Element(w, -1, 1, "foo", 1, 3, -1);
                     Element(w, -1, 2, name, 1, -1, -1);
                     Element(w, 5, 1, "x", 0, -1, -1);
                   }),
              "x.parquet: column foo: 2-level LIST not supported")
        << name;
  }
  EXPECT_EQ(open(1, 4,
                 [](Hand& w) {
                   Element(w, -1, 1, "foo", 1, 3, -1);
                   Element(w, -1, 2, "list", 2, -1, -1);
                   Element(w, 5, 1, "a", 0, -1, -1);
                   Element(w, 5, 1, "b", 0, -1, -1);
                 }),
            "x.parquet: column foo: 2-level LIST not supported");
  // A schema cut short inside the LIST, and a LIST group of two fields.
  EXPECT_EQ(open(1, 2, [](Hand& w) { Element(w, -1, 1, "foo", 1, 3, 3), Element(w, -1, 2, "list", 1, -1, -1); }),
            "x.parquet: column foo: schema ends inside the LIST group");
  EXPECT_EQ(open(1, 1, [](Hand& w) { Element(w, -1, 1, "foo", 2, 3, 3); }),
            "x.parquet: column foo: LIST group with 2 fields (expected 1)");
  // A flat column beside a valid LIST: both read, the LIST's info as written.
  const Bytes ok = SchemaOnly(2, 4, [](Hand& w) {
    Element(w, 2, 0, "id", 0, -1, -1);
    OptionalListOfOptionalInt32(w);
  });
  const Reader reader("x.parquet", ok);
  ASSERT_EQ(reader.columns().size(), 2u);
  EXPECT_FALSE(reader.columns()[0].list);
  EXPECT_TRUE(reader.columns()[1].list);
  EXPECT_EQ(reader.ReadColumn("v").size(), 0);
  EXPECT_EQ(reader.ReadColumn("v").offsets, std::vector<int64_t>{0});
}

// ---------------------------------------------------------------------------------------
// The writer, read back.

struct WriterCase {
  const char* name;
  WriterOptions options;
};
void PrintTo(const WriterCase& c, std::ostream* os) { *os << c.name; }

WriterOptions Options(WriteCodec codec, int64_t per_page, int64_t per_group) {
  WriterOptions o;
  o.codec = codec;
  o.rows_per_page = per_page;
  o.rows_per_group = per_group;
  return o;
}

class ParquetWriterTest : public ::testing::TestWithParam<WriterCase> {};

// Every column kind; lists with null lists, empty lists and long ones, over many pages and
// row groups, values with every bit pattern class (negative zero, infinities, subnormals).
TEST_P(ParquetWriterTest, EveryColumnKindRoundTrips) {
  std::mt19937_64 rng(11);
  const int rows = 203;
  std::vector<std::string> strings;
  std::vector<double> doubles;
  std::vector<int64_t> ints;
  std::vector<std::vector<double>> lists;
  std::vector<std::optional<std::vector<double>>> optional_lists;
  const double specials[] = {0.0, -0.0, std::numeric_limits<double>::infinity(), -1e300,
                             std::numeric_limits<double>::denorm_min(), 1.0 / 3.0};
  for (int r = 0; r < rows; ++r) {
    std::string s;
    for (size_t n = rng() % 30; n > 0; --n) s.push_back(static_cast<char>(rng()));
    strings.push_back(r % 7 == 0 ? std::string() : s);
    doubles.push_back(specials[rng() % 6] + static_cast<double>(r));
    ints.push_back(r % 5 == 0 ? std::numeric_limits<int64_t>::min() + r : static_cast<int64_t>(rng()));
    std::vector<double> list(rng() % 4 == 0 ? 0 : rng() % 70);
    for (double& v : list) v = std::ldexp(static_cast<double>(static_cast<int64_t>(rng() % 2000001) - 1000000), -9);
    lists.push_back(list);
    optional_lists.push_back(r % 6 == 1 ? std::nullopt : std::optional(list));
  }
  const std::vector<WriteColumn> columns = {
      WriteColumn::String("s", strings), WriteColumn::Double("d", doubles), WriteColumn::Int64("i", ints),
      WriteColumn::DoubleList("l", lists), WriteColumn::OptionalDoubleList("ol", optional_lists)};
  const Reader reader("w.parquet", EncodeFile(columns, GetParam().options));
  EXPECT_EQ(reader.num_rows(), rows);
  EXPECT_EQ(reader.created_by(), "cogdrive 0.1.0");
  ASSERT_EQ(reader.columns().size(), 5u);
  const PhysicalType types[] = {PhysicalType::kByteArray, PhysicalType::kDouble, PhysicalType::kInt64,
                                PhysicalType::kDouble, PhysicalType::kDouble};
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(reader.columns()[i].type, types[i]) << i;
    EXPECT_EQ(reader.columns()[i].list, i >= 3) << i;
    EXPECT_EQ(reader.columns()[i].optional, i == 4) << i;
    EXPECT_FALSE(reader.columns()[i].element_optional) << i;
  }
  const Column s = reader.ReadColumn("s"), d = reader.ReadColumn("d"), in = reader.ReadColumn("i");
  EXPECT_EQ(s.strings, strings);
  ASSERT_EQ(d.doubles.size(), doubles.size());
  for (int r = 0; r < rows; ++r) {
    EXPECT_EQ(std::memcmp(&d.doubles[r], &doubles[r], 8), 0) << r;  // bit for bit, -0.0 too
  }
  EXPECT_EQ(in.ints, ints);
  EXPECT_EQ(s.valid, std::vector<uint8_t>(rows, 1));
  for (const char* name : {"l", "ol"}) {
    const Column l = reader.ReadColumn(name);
    ASSERT_EQ(l.size(), rows);
    ASSERT_EQ(l.offsets.size(), static_cast<size_t>(rows) + 1);
    for (int r = 0; r < rows; ++r) {
      const bool null = std::string(name) == "ol" && !optional_lists[r];
      EXPECT_EQ(l.valid[r], null ? 0 : 1) << name << " row " << r;
      const std::vector<double> got(l.doubles.begin() + l.offsets[r], l.doubles.begin() + l.offsets[r + 1]);
      EXPECT_EQ(got, null ? std::vector<double>{} : lists[r]) << name << " row " << r;
    }
    EXPECT_EQ(l.element_valid, std::vector<uint8_t>(l.doubles.size(), 1));
  }
}

INSTANTIATE_TEST_SUITE_P(
    Options, ParquetWriterTest,
    ::testing::Values(WriterCase{"SnappyOneGroup", Options(WriteCodec::kSnappy, 8192, 0)},
                      WriterCase{"UncompressedOneGroup", Options(WriteCodec::kUncompressed, 8192, 0)},
                      WriterCase{"SnappyPagesAndGroups", Options(WriteCodec::kSnappy, 7, 50)},
                      WriterCase{"UncompressedOneRowPages", Options(WriteCodec::kUncompressed, 1, 64)}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(ParquetWriterTest, WritesAtomicallyAndSummarises) {
  const std::string dir = testing::TempDir("parquet_writer");
  const std::string path = dir + "/t.parquet";
  WriterOptions o;
  o.rows_per_page = 2;
  const WriteSummary s = WriteFile(path, {WriteColumn::Double("x", {1, 2, 3}), WriteColumn::DoubleList("l", {{1}, {}, {2, 3}})}, o);
  EXPECT_EQ(s.num_rows, 3);
  EXPECT_EQ(s.num_row_groups, 1);
  EXPECT_EQ(s.num_pages, 4);
  EXPECT_EQ(s.bytes, static_cast<int64_t>(ReadFileBytes(path).size()));
  EXPECT_EQ(Reader(path).ReadColumn("l").offsets, (std::vector<int64_t>{0, 1, 1, 3}));
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(entry.path().filename(), "t.parquet");  // no temporary left
  // An empty table reads back empty.
  const Reader empty("e.parquet", EncodeFile({WriteColumn::String("s", {}), WriteColumn::DoubleList("l", {})}));
  EXPECT_EQ(empty.num_rows(), 0);
  EXPECT_EQ(empty.ReadColumn("l").offsets, std::vector<int64_t>{0});
}

TEST(ParquetWriterTest, RefusesInconsistentColumns) {
  const auto error = [](const std::vector<WriteColumn>& columns) {
    try {
      EncodeFile(columns, {}, "o.parquet");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no Error)");
  };
  EXPECT_EQ(error({WriteColumn::Double("a", {1, 2}), WriteColumn::Double("b", {1})}),
            "o.parquet: column b: 1 rows but column a has 2");
  EXPECT_EQ(error({WriteColumn::Double("a", {1}), WriteColumn::Int64("a", {1})}), "o.parquet: column a: appears twice");
  EXPECT_EQ(error({WriteColumn::Double("", {1})}), "o.parquet: a column without a name");
  WriteColumn bad = WriteColumn::DoubleList("l", {{1, 2}});
  bad.offsets = {0, 3};
  EXPECT_EQ(error({bad}), "o.parquet: column l: offsets must rise from 0 to the element count (2)");
  WriteColumn null_with_elements = WriteColumn::OptionalDoubleList("l", {std::vector<double>{1}});
  null_with_elements.valid = {0};
  EXPECT_EQ(error({null_with_elements}), "o.parquet: column l: row 0 is a null list with elements");
  WriterOptions o;
  o.rows_per_page = 0;
  EXPECT_THROW(EncodeFile({}, o), ConfigError);
}

// Corrupted writer output: decodes or throws cogdrive::Error, nothing else (ASan: no bad
// memory access); both outcomes occur; every truncation fails.
TEST(ParquetWriterTest, CorruptedListFilesFailCleanly) {
  std::vector<std::optional<std::vector<double>>> rows;
  for (int r = 0; r < 40; ++r) rows.push_back(r % 5 == 2 ? std::nullopt : std::optional(std::vector<double>(r % 9, 0.5 * r)));
  const Bytes file = EncodeFile({WriteColumn::String("id", std::vector<std::string>(40, "scene")),
                                 WriteColumn::OptionalDoubleList("xs", rows)},
                                Options(WriteCodec::kSnappy, 6, 25));
  const auto reads = [](const Bytes& bytes) {
    try {
      const Reader reader("mutant.parquet", bytes);
      for (const ColumnInfo& c : reader.columns()) {
        const Column column = reader.ReadColumn(c.name);
        EXPECT_EQ(column.size(), reader.num_rows());
        if (column.list) {
          EXPECT_EQ(column.offsets.size(), column.valid.size() + 1);
          EXPECT_EQ(column.offsets.back(), static_cast<int64_t>(column.element_valid.size()));
          EXPECT_EQ(column.doubles.size(), column.element_valid.size());
        }
      }
      return true;
    } catch (const Error&) {
      return false;
    }
  };
  ASSERT_TRUE(reads(file));
  for (size_t n = 0; n < file.size(); ++n) EXPECT_FALSE(reads(Bytes(file.begin(), file.begin() + n))) << n;
  std::mt19937 rng(3);
  int clean = 0;
  for (int m = 0; m < 3000; ++m) {
    Bytes mutant = file;
    for (int k = 1 + rng() % 3; k > 0; --k) mutant[rng() % mutant.size()] ^= static_cast<uint8_t>(1u << rng() % 8);
    clean += reads(mutant);
  }
  EXPECT_GT(clean, 0);
  EXPECT_LT(clean, 3000);
}

}  // namespace
}  // namespace cogdrive::io::parquet

// parquet.cpp — see parquet.h. Format references: apache/parquet-format (parquet.thrift,
// Encodings.md, Compression.md) and the Thrift compact protocol specification.
//
// Every read is bounds-checked against its buffer, and every size taken from the file is
// checked before anything is allocated (against the bytes that could back it; row counts
// against a generous rows-per-file-byte bound), so corrupt input ends in an InputError.
#include "cogdrive/io/parquet.h"

#include <snappy.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <optional>
#include <string_view>
#include <utility>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "PLAIN values are decoded by copying little-endian bytes");

namespace cogdrive::io::parquet {
namespace {

// parquet.thrift enum values.
enum Encoding : int32_t {
  kPlain = 0,
  kPlainDictionary = 2,
  kRle = 3,
  kBitPacked = 4,
  kRleDictionary = 8
};
enum Codec : int32_t { kUncompressed = 0, kSnappy = 1, kGzip = 2, kZstd = 6 };
enum PageType : int32_t { kDataPage = 0, kIndexPage = 1, kDictionaryPage = 2, kDataPageV2 = 3 };
enum Repetition : int32_t { kRequired = 0, kOptional = 1, kRepeated = 2 };
// ConvertedType and the LogicalType union's field ids that mark nested groups.
enum ConvertedType : int32_t { kConvertedMap = 1, kConvertedMapKeyValue = 2, kConvertedList = 3 };
enum LogicalTypeField : int32_t { kLogicalMap = 2, kLogicalList = 3 };

std::string EncodingName(int32_t encoding) {
  static const char* const kNames[] = {
      "PLAIN",          "GROUP_VAR_INT",       "PLAIN_DICTIONARY",        "RLE",
      "BIT_PACKED",     "DELTA_BINARY_PACKED", "DELTA_LENGTH_BYTE_ARRAY", "DELTA_BYTE_ARRAY",
      "RLE_DICTIONARY", "BYTE_STREAM_SPLIT"};
  if (encoding >= 0 && encoding < 10) return kNames[encoding];
  return std::to_string(encoding);
}

std::string CodecName(int32_t codec) {
  static const char* const kNames[] = {"UNCOMPRESSED", "SNAPPY", "GZIP", "LZO",
                                       "BROTLI",       "LZ4",    "ZSTD", "LZ4_RAW"};
  if (codec >= 0 && codec < 8) return kNames[codec];
  return std::to_string(codec);
}

// Bounds on sizes read from the file, so that corrupt sizes fail before they allocate.
// Rows per byte of file: generous (a constant or all-null column RLE-encodes millions of
// rows in a few bytes) yet keeps a corrupt row count from asking for terabytes.
constexpr int64_t kMaxRowsPerFileByte = 4096;
constexpr int64_t kMaxRowsSlack = int64_t{1} << 20;
// Largest output per input byte each codec can physically produce (snappy: a 3-byte copy
// tag yields 64 bytes; deflate: 1032:1; zstd: a 4-byte RLE block yields 128 KiB).
constexpr size_t kMaxSnappyExpansion = 32;
constexpr size_t kMaxGzipExpansion = 1032;
constexpr size_t kMaxZstdExpansion = 32768;
constexpr size_t kExpansionSlack = 1024;
// Deepest Thrift nesting accepted (the structs read here nest 5 deep).
constexpr int kMaxThriftDepth = 32;

struct Span {
  const uint8_t* data;
  size_t size;
};

// Names the file and the field in every error.
class Context {
 public:
  Context(const std::string& file, std::string field) : file_(file), field_(std::move(field)) {}
  [[noreturn]] void Fail(const std::string& detail) const {
    throw InputError(file_, field_, detail);
  }

 private:
  const std::string& file_;
  std::string field_;
};

// Reads forward through one buffer; `what` prefixes its errors ("page header: truncated").
class Cursor {
 public:
  Cursor(Span bytes, const Context& ctx, const char* what)
      : p_(bytes.data), end_(bytes.data + bytes.size), ctx_(ctx), what_(what) {}

  size_t remaining() const { return static_cast<size_t>(end_ - p_); }
  [[noreturn]] void Fail(const std::string& detail) const {
    ctx_.Fail(std::string(what_) + ": " + detail);
  }

  uint8_t Byte() {
    Need(1);
    return *p_++;
  }
  Span Take(size_t n) {
    Need(n);
    const Span span{p_, n};
    p_ += n;
    return span;
  }
  Span Rest() { return Take(remaining()); }
  uint32_t Le32() {
    uint32_t value;
    std::memcpy(&value, Take(4).data, 4);
    return value;
  }
  // Unsigned LEB128, at most 10 bytes.
  uint64_t Varint() {
    uint64_t value = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const uint8_t byte = Byte();
      value |= static_cast<uint64_t>(byte & 0x7f) << shift;
      if (!(byte & 0x80)) return value;
    }
    Fail("varint longer than 10 bytes");
  }

 private:
  void Need(size_t n) const {
    if (n > remaining()) {
      Fail("truncated (needs " + std::to_string(n) + " bytes, " + std::to_string(remaining()) +
           " left)");
    }
  }

  const uint8_t* p_;
  const uint8_t* end_;
  const Context& ctx_;
  const char* what_;
};

// ---------------------------------------------------------------------------------------
// Thrift compact protocol

enum WireType : uint8_t {
  kStop = 0,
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

class ThriftReader {
 public:
  explicit ThriftReader(Cursor& in) : in_(in) {}

  // Calls on_field(id, wire_type) for each field of a struct; a field it does not read
  // (returns false) is skipped, whatever its type.
  template <class OnField>
  void ReadStruct(OnField&& on_field) {
    const DepthGuard guard(*this);
    int64_t last_id = 0;
    for (;;) {
      const uint8_t header = in_.Byte();
      if (header == kStop) return;
      const uint8_t type = header & 0x0f;
      const int delta = header >> 4;
      const int64_t id = delta ? last_id + delta : ZigZag(in_.Varint());
      if (id < std::numeric_limits<int16_t>::min() || id > std::numeric_limits<int16_t>::max()) {
        in_.Fail("thrift field id out of range");
      }
      last_id = id;
      if (!on_field(static_cast<int16_t>(id), type)) Skip(type, false);
    }
  }

  // Calls on_element(element_type) for each element of a list or set.
  template <class OnElement>
  void ReadList(uint8_t type, OnElement&& on_element) {
    if (type != kList && type != kSet) WrongType(type, "a list");
    const DepthGuard guard(*this);
    const uint8_t header = in_.Byte();
    uint64_t size = header >> 4;
    if (size == 15) size = in_.Varint();
    // Every element takes at least one byte.
    if (size > in_.remaining()) in_.Fail("thrift list of " + std::to_string(size) + " elements");
    for (uint64_t i = 0; i < size; ++i) on_element(static_cast<uint8_t>(header & 0x0f));
  }

  int32_t I32(uint8_t type) {
    const int64_t value = I64(type);
    if (value < std::numeric_limits<int32_t>::min() ||
        value > std::numeric_limits<int32_t>::max()) {
      in_.Fail("thrift i32 out of range");
    }
    return static_cast<int32_t>(value);
  }
  int64_t I64(uint8_t type) {
    if (type != kI16 && type != kI32 && type != kI64) WrongType(type, "an integer");
    return ZigZag(in_.Varint());
  }
  bool Bool(uint8_t type) {  // a struct field's boolean lives in its wire type
    if (type != kTrue && type != kFalse) WrongType(type, "a bool");
    return type == kTrue;
  }
  std::string String(uint8_t type) {
    if (type != kBinary) WrongType(type, "a binary");
    const uint64_t size = in_.Varint();
    if (size > in_.remaining()) in_.Fail("thrift string of " + std::to_string(size) + " bytes");
    const Span bytes = in_.Take(static_cast<size_t>(size));
    return std::string(reinterpret_cast<const char*>(bytes.data), bytes.size);
  }
  void ExpectStruct(uint8_t type) {
    if (type != kStruct) WrongType(type, "a struct");
  }

 private:
  class DepthGuard {
   public:
    explicit DepthGuard(ThriftReader& r) : r_(r) {
      if (++r_.depth_ > kMaxThriftDepth) r_.in_.Fail("thrift nesting too deep");
    }
    ~DepthGuard() { --r_.depth_; }

   private:
    ThriftReader& r_;
  };

  static int64_t ZigZag(uint64_t v) {
    return static_cast<int64_t>(v >> 1) ^ -static_cast<int64_t>(v & 1);
  }
  [[noreturn]] void WrongType(uint8_t type, const char* expected) {
    in_.Fail("thrift wire type " + std::to_string(type) + " where " + expected + " belongs");
  }

  // Skips one value; booleans take a byte inside containers and none as struct fields.
  void Skip(uint8_t type, bool in_container) {
    switch (type) {
      case kTrue:
      case kFalse:
        if (in_container) in_.Byte();
        return;
      case kByte:
        in_.Byte();
        return;
      case kI16:
      case kI32:
      case kI64:
        in_.Varint();
        return;
      case kDouble:
        in_.Take(8);
        return;
      case kBinary:
        String(type);
        return;
      case kList:
      case kSet:
        ReadList(type, [&](uint8_t element) { Skip(element, true); });
        return;
      case kMap: {
        const DepthGuard guard(*this);
        const uint64_t size = in_.Varint();
        if (size == 0) return;
        if (size > in_.remaining()) in_.Fail("thrift map of " + std::to_string(size) + " entries");
        const uint8_t kinds = in_.Byte();
        for (uint64_t i = 0; i < size; ++i) {
          Skip(kinds >> 4, true);
          Skip(kinds & 0x0f, true);
        }
        return;
      }
      case kStruct:
        ReadStruct([](int16_t, uint8_t) { return false; });
        return;
      default:
        in_.Fail("thrift wire type " + std::to_string(type) + " unknown");
    }
  }

  Cursor& in_;
  int depth_ = 0;
};

// The parts of parquet.thrift this reader uses (field ids in comments); -1: absent.
struct SchemaElement {
  int32_t type = -1;            // 1
  int32_t repetition = -1;      // 3
  std::string name;             // 4
  int32_t num_children = 0;     // 5
  int32_t converted_type = -1;  // 6
  int32_t logical_type = -1;    // 10: the id of the LogicalType union's field that is set
};

struct ColumnMetaData {
  int32_t type = -1;                    // 1
  std::vector<std::string> path;        // 3 path_in_schema
  int32_t codec = -1;                   // 4
  int64_t num_values = -1;              // 5
  int64_t total_compressed_size = -1;   // 7
  int64_t data_page_offset = -1;        // 9
  int64_t dictionary_page_offset = -1;  // 11
};

struct ColumnChunkMeta {
  bool external = false;               // 1 file_path
  std::optional<ColumnMetaData> meta;  // 3
};

struct RowGroupMeta {
  std::vector<ColumnChunkMeta> columns;  // 1
  int64_t num_rows = -1;                 // 3
};

struct FileMetaData {
  std::vector<SchemaElement> schema;     // 2
  int64_t num_rows = -1;                 // 3
  std::vector<RowGroupMeta> row_groups;  // 4
  std::string created_by;                // 6
};

struct DataPageHeader {
  int32_t num_values = -1;                 // 1
  int32_t encoding = -1;                   // 2
  int32_t definition_level_encoding = -1;  // 3
  int32_t repetition_level_encoding = -1;  // 4
};

struct DataPageHeaderV2 {
  int32_t num_values = -1;                // 1
  int32_t encoding = -1;                  // 4
  int32_t definition_levels_length = -1;  // 5
  int32_t repetition_levels_length = -1;  // 6
  bool is_compressed = true;              // 7
};

struct DictionaryPageHeader {
  int32_t num_values = -1;  // 1
  int32_t encoding = -1;    // 2
};

struct PageHeader {
  int32_t type = -1;                               // 1
  int32_t uncompressed_size = -1;                  // 2
  int32_t compressed_size = -1;                    // 3
  std::optional<DataPageHeader> v1;                // 5
  std::optional<DictionaryPageHeader> dictionary;  // 7
  std::optional<DataPageHeaderV2> v2;              // 8
};

SchemaElement ParseSchemaElement(ThriftReader& r, uint8_t type) {
  r.ExpectStruct(type);
  SchemaElement e;
  r.ReadStruct([&](int16_t id, uint8_t t) {
    switch (id) {
      case 1:
        e.type = r.I32(t);
        return true;
      case 3:
        e.repetition = r.I32(t);
        return true;
      case 4:
        e.name = r.String(t);
        return true;
      case 5:
        e.num_children = r.I32(t);
        return true;
      case 6:
        e.converted_type = r.I32(t);
        return true;
      case 10:
        r.ExpectStruct(t);
        r.ReadStruct([&](int16_t lid, uint8_t) {
          e.logical_type = lid;
          return false;  // the set member's own struct is skipped
        });
        return true;
      default:
        return false;
    }
  });
  return e;
}

ColumnMetaData ParseColumnMetaData(ThriftReader& r, uint8_t type) {
  r.ExpectStruct(type);
  ColumnMetaData m;
  r.ReadStruct([&](int16_t id, uint8_t t) {
    switch (id) {
      case 1:
        m.type = r.I32(t);
        return true;
      case 3:
        r.ReadList(t, [&](uint8_t et) { m.path.push_back(r.String(et)); });
        return true;
      case 4:
        m.codec = r.I32(t);
        return true;
      case 5:
        m.num_values = r.I64(t);
        return true;
      case 7:
        m.total_compressed_size = r.I64(t);
        return true;
      case 9:
        m.data_page_offset = r.I64(t);
        return true;
      case 11:
        m.dictionary_page_offset = r.I64(t);
        return true;
      default:
        return false;
    }
  });
  return m;
}

RowGroupMeta ParseRowGroup(ThriftReader& r, uint8_t type) {
  r.ExpectStruct(type);
  RowGroupMeta g;
  r.ReadStruct([&](int16_t id, uint8_t t) {
    switch (id) {
      case 1:
        r.ReadList(t, [&](uint8_t et) {
          r.ExpectStruct(et);
          ColumnChunkMeta& c = g.columns.emplace_back();
          r.ReadStruct([&](int16_t cid, uint8_t ct) {
            if (cid == 1) c.external = !r.String(ct).empty();
            if (cid == 3) c.meta = ParseColumnMetaData(r, ct);
            return cid == 1 || cid == 3;
          });
        });
        return true;
      case 3:
        g.num_rows = r.I64(t);
        return true;
      default:
        return false;
    }
  });
  return g;
}

FileMetaData ParseFileMetaData(ThriftReader& r) {
  FileMetaData m;
  r.ReadStruct([&](int16_t id, uint8_t t) {
    switch (id) {
      case 2:
        r.ReadList(t, [&](uint8_t et) { m.schema.push_back(ParseSchemaElement(r, et)); });
        return true;
      case 3:
        m.num_rows = r.I64(t);
        return true;
      case 4:
        r.ReadList(t, [&](uint8_t et) { m.row_groups.push_back(ParseRowGroup(r, et)); });
        return true;
      case 6:
        m.created_by = r.String(t);
        return true;
      default:
        return false;
    }
  });
  return m;
}

PageHeader ParsePageHeader(ThriftReader& r) {
  PageHeader h;
  r.ReadStruct([&](int16_t id, uint8_t t) {
    switch (id) {
      case 1:
        h.type = r.I32(t);
        return true;
      case 2:
        h.uncompressed_size = r.I32(t);
        return true;
      case 3:
        h.compressed_size = r.I32(t);
        return true;
      case 5: {
        r.ExpectStruct(t);
        DataPageHeader& d = h.v1.emplace();
        r.ReadStruct([&](int16_t did, uint8_t dt) {
          switch (did) {
            case 1:
              d.num_values = r.I32(dt);
              return true;
            case 2:
              d.encoding = r.I32(dt);
              return true;
            case 3:
              d.definition_level_encoding = r.I32(dt);
              return true;
            case 4:
              d.repetition_level_encoding = r.I32(dt);
              return true;
            default:
              return false;
          }
        });
        return true;
      }
      case 7: {
        r.ExpectStruct(t);
        DictionaryPageHeader& d = h.dictionary.emplace();
        r.ReadStruct([&](int16_t did, uint8_t dt) {
          switch (did) {
            case 1:
              d.num_values = r.I32(dt);
              return true;
            case 2:
              d.encoding = r.I32(dt);
              return true;
            default:
              return false;
          }
        });
        return true;
      }
      case 8: {
        r.ExpectStruct(t);
        DataPageHeaderV2& d = h.v2.emplace();
        r.ReadStruct([&](int16_t did, uint8_t dt) {
          switch (did) {
            case 1:
              d.num_values = r.I32(dt);
              return true;
            case 4:
              d.encoding = r.I32(dt);
              return true;
            case 5:
              d.definition_levels_length = r.I32(dt);
              return true;
            case 6:
              d.repetition_levels_length = r.I32(dt);
              return true;
            case 7:
              d.is_compressed = r.Bool(dt);
              return true;
            default:
              return false;
          }
        });
        return true;
      }
      default:
        return false;
    }
  });
  return h;
}

// ---------------------------------------------------------------------------------------
// Value decoding

// RLE / bit-packed hybrid (Encodings.md) of `count` values, `bit_width` <= 32 bits each.
// A final bit-packed run may stop short of its padding.
template <class T>
void DecodeHybrid(Cursor& in, int bit_width, size_t count, T* out) {
  const uint64_t max_value = (uint64_t{1} << bit_width) - 1;
  const size_t value_bytes = static_cast<size_t>(bit_width + 7) / 8;
  size_t n = 0;
  while (n < count) {
    const uint64_t header = in.Varint();
    const uint64_t run = header >> 1;  // values (RLE) or groups of 8 values (bit-packed)
    if (header & 1) {
      const size_t take = run > (count - n) / 8 ? count - n : static_cast<size_t>(run) * 8;
      const size_t need = (take * bit_width + 7) / 8;
      const size_t padded =
          static_cast<size_t>(std::min<uint64_t>(run, in.remaining())) * bit_width;
      const Span bits = in.Take(std::max(need, std::min(padded, in.remaining())));
      const uint8_t* p = bits.data;
      uint64_t acc = 0;
      int held = 0;
      for (size_t i = 0; i < take; ++i) {
        while (held < bit_width) {
          acc |= static_cast<uint64_t>(*p++) << held;
          held += 8;
        }
        out[n + i] = static_cast<T>(acc & max_value);
        acc >>= bit_width;
        held -= bit_width;
      }
      n += take;
    } else {
      uint64_t value = 0;
      const Span bytes = in.Take(value_bytes);
      for (size_t i = 0; i < value_bytes; ++i)
        value |= static_cast<uint64_t>(bytes.data[i]) << (8 * i);
      if (value > max_value)
        in.Fail("RLE value " + std::to_string(value) + " wider than " + std::to_string(bit_width) +
                " bits");
      const size_t take = std::min<uint64_t>(run, count - n);
      std::fill(out + n, out + n + take, static_cast<T>(value));
      n += take;
    }
  }
}

enum class Kind { kInts, kDoubles, kStrings };

Kind KindOf(PhysicalType type) {
  switch (type) {
    case PhysicalType::kFloat:
    case PhysicalType::kDouble:
      return Kind::kDoubles;
    case PhysicalType::kByteArray:
      return Kind::kStrings;
    default:
      return Kind::kInts;
  }
}

// Where decoded values go: the one pointer matching the column's Kind is set.
template <class Str>
struct Sink {
  int64_t* ints = nullptr;
  double* doubles = nullptr;
  Str* strings = nullptr;
};

// Fewest bytes `n` PLAIN values of `type` take.
size_t MinPlainBytes(PhysicalType type, size_t n) {
  switch (type) {
    case PhysicalType::kBoolean:
      return (n + 7) / 8;
    case PhysicalType::kInt64:
    case PhysicalType::kDouble:
      return 8 * n;
    default:
      return 4 * n;  // INT32, FLOAT, BYTE_ARRAY's length prefix
  }
}

// PLAIN: little-endian fixed-width values, booleans one bit each (LSB first),
// BYTE_ARRAY a 4-byte length then the bytes.
template <class Str>
void DecodePlain(PhysicalType type, Cursor& in, size_t n, const Sink<Str>& out) {
  if (MinPlainBytes(type, n) > in.remaining()) {
    in.Fail(std::to_string(n) + " values need at least " + std::to_string(MinPlainBytes(type, n)) +
            " bytes, " + std::to_string(in.remaining()) + " left");
  }
  if (n == 0) return;
  switch (type) {
    case PhysicalType::kBoolean: {
      const uint8_t* bits = in.Take((n + 7) / 8).data;
      for (size_t i = 0; i < n; ++i) out.ints[i] = (bits[i >> 3] >> (i & 7)) & 1;
      return;
    }
    case PhysicalType::kInt32: {
      const uint8_t* p = in.Take(4 * n).data;
      for (size_t i = 0; i < n; ++i) {
        int32_t v;
        std::memcpy(&v, p + 4 * i, 4);
        out.ints[i] = v;
      }
      return;
    }
    case PhysicalType::kInt64:
      std::memcpy(out.ints, in.Take(8 * n).data, 8 * n);
      return;
    case PhysicalType::kFloat: {
      const uint8_t* p = in.Take(4 * n).data;
      for (size_t i = 0; i < n; ++i) {
        float v;
        std::memcpy(&v, p + 4 * i, 4);
        out.doubles[i] = v;
      }
      return;
    }
    case PhysicalType::kDouble:
      std::memcpy(out.doubles, in.Take(8 * n).data, 8 * n);
      return;
    case PhysicalType::kByteArray:
      for (size_t i = 0; i < n; ++i) {
        const Span s = in.Take(in.Le32());
        out.strings[i] = Str(reinterpret_cast<const char*>(s.data), s.size);
      }
      return;
    default:
      in.Fail(std::string("physical type ") + ToString(type) + " not supported");
  }
}

// Decompresses a page body into `buffer` when needed; `size` is what the header promises.
Span Decompress(int32_t codec, Span src, size_t size, std::vector<uint8_t>& buffer,
                const Context& ctx) {
  if (codec == kUncompressed) return src;
  const auto fail = [&](const std::string& why) -> void {
    ctx.Fail(CodecName(codec) + " page: " + why);
  };
  const size_t max_expansion = codec == kSnappy ? kMaxSnappyExpansion
                               : codec == kGzip ? kMaxGzipExpansion
                                                : kMaxZstdExpansion;
  if (size > max_expansion * src.size + kExpansionSlack) {
    fail("uncompressed size " + std::to_string(size) + " impossible from " +
         std::to_string(src.size) + " compressed bytes");
  }
  if (buffer.size() < size) buffer.resize(size);
  const char* in = reinterpret_cast<const char*>(src.data);
  char* out = reinterpret_cast<char*>(buffer.data());
  switch (codec) {
    case kSnappy: {
      size_t length = 0;
      if (!snappy::GetUncompressedLength(in, src.size, &length)) fail("corrupt length");
      if (length != size) {
        fail("holds " + std::to_string(length) + " bytes, header says " + std::to_string(size));
      }
      if (!snappy::RawUncompress(in, src.size, out)) fail("corrupt data");
      break;
    }
    case kGzip: {  // gzip framing (as the spec asks) or a bare zlib stream
      z_stream z{};
      if (inflateInit2(&z, 32 + MAX_WBITS) != Z_OK) fail("inflateInit2 failed");
      z.next_in = const_cast<Bytef*>(src.data);
      z.avail_in = static_cast<uInt>(src.size);
      z.next_out = reinterpret_cast<Bytef*>(out);
      z.avail_out = static_cast<uInt>(size);
      const int rc = inflate(&z, Z_FINISH);
      const uLong produced = z.total_out;
      inflateEnd(&z);
      if (rc != Z_STREAM_END || produced != size) {
        fail("corrupt data or not " + std::to_string(size) + " bytes");
      }
      break;
    }
    case kZstd: {
      const size_t produced = ZSTD_decompress(out, size, in, src.size);
      if (ZSTD_isError(produced)) fail(ZSTD_getErrorName(produced));
      if (produced != size) {
        fail("holds " + std::to_string(produced) + " bytes, header says " + std::to_string(size));
      }
      break;
    }
    default:
      ctx.Fail("codec " + CodecName(codec) + " not supported");
  }
  // An empty result still points at real memory.
  return size == 0 ? Span{src.data, 0} : Span{buffer.data(), size};
}

// One column chunk's position and size in the file, checked against the file at open.
struct Chunk {
  int32_t codec;
  int64_t num_values;  // level entries: == num_rows (flat), >= num_rows (LIST)
  int64_t num_rows;    // rows of its row group
  size_t begin, end;   // byte offsets in the file
};

}  // namespace

const char* ToString(PhysicalType type) {
  switch (type) {
    case PhysicalType::kBoolean:
      return "BOOLEAN";
    case PhysicalType::kInt32:
      return "INT32";
    case PhysicalType::kInt64:
      return "INT64";
    case PhysicalType::kInt96:
      return "INT96";
    case PhysicalType::kFloat:
      return "FLOAT";
    case PhysicalType::kDouble:
      return "DOUBLE";
    case PhysicalType::kByteArray:
      return "BYTE_ARRAY";
    case PhysicalType::kFixedLenByteArray:
      return "FIXED_LEN_BYTE_ARRAY";
  }
  return "?";
}

struct Reader::Impl {
  std::string name;
  std::vector<uint8_t> bytes;
  int64_t num_rows = 0;
  std::string created_by;
  std::vector<ColumnInfo> columns;
  std::vector<std::vector<std::string>> paths;  // [column]: path_in_schema
  std::vector<std::vector<Chunk>> chunks;  // [column][row group]

  void Open();
  int Find(const std::string& column) const {
    for (size_t i = 0; i < columns.size(); ++i) {
      if (columns[i].name == column) return static_cast<int>(i);
    }
    return -1;
  }
};

namespace {

bool IsList(const SchemaElement& e) {
  return e.converted_type == kConvertedList || e.logical_type == kLogicalList;
}
bool IsMap(const SchemaElement& e) {
  return e.converted_type == kConvertedMap || e.converted_type == kConvertedMapKeyValue ||
         e.logical_type == kLogicalMap;
}

// A primitive schema element's physical type and repetition, checked.
void CheckPrimitive(const SchemaElement& e, const std::string& column, const Context& ctx) {
  if (e.type < 0 || e.type > static_cast<int32_t>(PhysicalType::kFixedLenByteArray)) {
    ctx.Fail("column " + column + ": physical type " + std::to_string(e.type) + " unknown");
  }
  if (e.repetition != kRequired && e.repetition != kOptional) {
    ctx.Fail("column " + column + ": repetition type " + std::to_string(e.repetition) +
             " unknown");
  }
}

// The standard 3-level LIST at schema[i] (header comment of parquet.h); its path.
ColumnInfo ReadListSchema(const std::vector<SchemaElement>& schema, size_t i,
                          std::vector<std::string>& path, const std::string& file) {
  const SchemaElement& outer = schema[i];
  const Context ctx(file, "column " + outer.name);
  if (outer.repetition != kRequired && outer.repetition != kOptional) {
    ctx.Fail("LIST group with repetition " + std::to_string(outer.repetition) +
             " not supported (expected REQUIRED or OPTIONAL)");
  }
  if (outer.num_children != 1) {
    ctx.Fail("LIST group with " + std::to_string(outer.num_children) + " fields (expected 1)");
  }
  if (i + 1 >= schema.size()) ctx.Fail("schema ends inside the LIST group");
  const SchemaElement& middle = schema[i + 1];
  if (middle.repetition != kRepeated) ctx.Fail("LIST group whose field is not REPEATED");
  if (middle.num_children != 1 || middle.name == "array" ||
      middle.name == outer.name + "_tuple") {
    ctx.Fail("2-level LIST not supported");
  }
  if (i + 2 >= schema.size()) ctx.Fail("schema ends inside the LIST group");
  const SchemaElement& leaf = schema[i + 2];
  if (leaf.num_children > 0) {
    ctx.Fail(std::string("nested type LIST of ") +
             (IsList(leaf) ? "LIST" : IsMap(leaf) ? "MAP" : "struct") + " not supported");
  }
  if (leaf.repetition == kRepeated) ctx.Fail("nested type LIST of repeated element not supported");
  CheckPrimitive(leaf, outer.name, Context(file, "footer"));
  path = {outer.name, middle.name, leaf.name};
  return {outer.name, static_cast<PhysicalType>(leaf.type), outer.repetition == kOptional, true,
          leaf.repetition == kOptional};
}

// Validates the schema (flat columns and 3-level LISTs) and fills `columns` and `paths`.
void ReadSchema(const std::vector<SchemaElement>& schema, const std::string& file,
                std::vector<ColumnInfo>& columns, std::vector<std::vector<std::string>>& paths) {
  const Context ctx(file, "footer");
  if (schema.empty()) ctx.Fail("empty schema");
  for (size_t i = 1; i < schema.size();) {
    const SchemaElement& e = schema[i];
    std::vector<std::string> path = {e.name};
    ColumnInfo info;
    if (e.num_children > 0 && IsMap(e)) {
      Context(file, "column " + e.name).Fail("nested type MAP not supported");
    } else if (e.num_children > 0 && IsList(e)) {
      info = ReadListSchema(schema, i, path, file);
      i += 3;
    } else {
      if (e.num_children > 0 || e.repetition == kRepeated) {
        ctx.Fail("column " + e.name + (e.num_children > 0 ? " is a group" : " is REPEATED") +
                 ": nested schema not supported");
      }
      CheckPrimitive(e, e.name, ctx);
      info = {e.name, static_cast<PhysicalType>(e.type), e.repetition == kOptional};
      i += 1;
    }
    for (const ColumnInfo& c : columns) {
      if (c.name == info.name) ctx.Fail("column " + info.name + " appears twice");
    }
    columns.push_back(std::move(info));
    paths.push_back(std::move(path));
  }
  if (schema[0].num_children != static_cast<int64_t>(columns.size())) {
    ctx.Fail("root has " + std::to_string(schema[0].num_children) + " children, " +
             std::to_string(columns.size()) + " columns follow");
  }
}

}  // namespace

void Reader::Impl::Open() {
  const Context ctx(name, "footer");
  const size_t size = bytes.size();
  if (size < 12) ctx.Fail(std::to_string(size) + " bytes cannot hold a Parquet file");
  if (std::memcmp(bytes.data(), "PAR1", 4) != 0) ctx.Fail("no PAR1 magic at the start");
  if (std::memcmp(bytes.data() + size - 4, "PARE", 4) == 0) {
    ctx.Fail("encrypted footer not supported");
  }
  if (std::memcmp(bytes.data() + size - 4, "PAR1", 4) != 0) ctx.Fail("no PAR1 magic at the end");
  uint32_t footer_size;
  std::memcpy(&footer_size, bytes.data() + size - 8, 4);
  if (footer_size > size - 12) {
    ctx.Fail("footer length " + std::to_string(footer_size) + " exceeds the file's " +
             std::to_string(size) + " bytes");
  }
  const size_t data_end = size - 8 - footer_size;  // pages lie in [4, data_end)

  Cursor in(Span{bytes.data() + data_end, footer_size}, ctx, "FileMetaData");
  ThriftReader thrift(in);
  FileMetaData meta = ParseFileMetaData(thrift);
  created_by = std::move(meta.created_by);
  ReadSchema(meta.schema, name, columns, paths);

  const int64_t max_rows = kMaxRowsSlack + kMaxRowsPerFileByte * static_cast<int64_t>(size);
  if (meta.num_rows < 0 || meta.num_rows > max_rows) {
    ctx.Fail("num_rows " + std::to_string(meta.num_rows) + " implausible for a file of " +
             std::to_string(size) + " bytes");
  }
  num_rows = meta.num_rows;

  chunks.assign(columns.size(), {});
  int64_t rows_seen = 0;
  for (size_t g = 0; g < meta.row_groups.size(); ++g) {
    const RowGroupMeta& group = meta.row_groups[g];
    const std::string where = "row group " + std::to_string(g);
    if (group.num_rows < 0 || group.num_rows > num_rows - rows_seen) {
      ctx.Fail(where + ": num_rows " + std::to_string(group.num_rows) +
               " exceeds the file's num_rows " + std::to_string(num_rows));
    }
    rows_seen += group.num_rows;
    if (group.columns.size() != columns.size()) {
      ctx.Fail(where + ": " + std::to_string(group.columns.size()) + " column chunks for " +
               std::to_string(columns.size()) + " columns");
    }
    for (size_t c = 0; c < columns.size(); ++c) {
      const ColumnInfo& column = columns[c];
      const Context cctx(name, "column " + column.name);
      const ColumnChunkMeta& chunk = group.columns[c];
      if (chunk.external) cctx.Fail(where + ": column chunk in another file not supported");
      if (!chunk.meta) cctx.Fail(where + ": column chunk without metadata (encrypted?)");
      const ColumnMetaData& m = *chunk.meta;
      if (m.path != paths[c]) cctx.Fail(where + ": column chunk path does not match the schema");
      if (m.type != static_cast<int32_t>(column.type)) {
        cctx.Fail(where + ": column chunk type " + std::to_string(m.type) +
                  " disagrees with the schema's " + ToString(column.type));
      }
      // A LIST has one level entry per element and per null or empty list.
      if (column.list ? m.num_values < group.num_rows || m.num_values > max_rows
                      : m.num_values != group.num_rows) {
        cctx.Fail(where + ": " + std::to_string(m.num_values) + " values for " +
                  std::to_string(group.num_rows) + " rows");
      }
      int64_t begin = m.data_page_offset;
      if (m.dictionary_page_offset >= 4 && m.dictionary_page_offset < begin) {
        begin = m.dictionary_page_offset;
      }
      const int64_t end_limit = static_cast<int64_t>(data_end);
      if (begin < 4 || begin > end_limit || m.total_compressed_size < 0 ||
          m.total_compressed_size > end_limit - begin) {
        cctx.Fail(where + ": column chunk at " + std::to_string(begin) + " of " +
                  std::to_string(m.total_compressed_size) + " bytes lies outside the data");
      }
      chunks[c].push_back({m.codec, m.num_values, group.num_rows, static_cast<size_t>(begin),
                           static_cast<size_t>(begin + m.total_compressed_size)});
    }
  }
  if (rows_seen != num_rows) {
    ctx.Fail("row groups hold " + std::to_string(rows_seen) + " rows, num_rows says " +
             std::to_string(num_rows));
  }
}

namespace {

// Decodes one column across all row groups into a Column.
class ColumnDecoder {
 public:
  ColumnDecoder(const std::vector<uint8_t>& file, const std::string& file_name,
                const ColumnInfo& info, int64_t num_rows)
      : file_(file), info_(info), kind_(KindOf(info.type)), ctx_(file_name, "column " + info.name) {
    if (info.type == PhysicalType::kInt96 || info.type == PhysicalType::kFixedLenByteArray) {
      ctx_.Fail(std::string("physical type ") + ToString(info.type) + " not supported");
    }
    out_.name = info.name;
    out_.type = info.type;
    out_.list = info.list;
    if (info.list) {  // grows page by page
      out_.offsets.push_back(0);
      list_def_ = info.optional ? 1 : 0;
      max_def_ = list_def_ + 1 + (info.element_optional ? 1 : 0);
      return;
    }
    const size_t rows = static_cast<size_t>(num_rows);
    out_.valid.resize(rows);
    if (kind_ == Kind::kInts) out_.ints.resize(rows);
    if (kind_ == Kind::kDoubles) out_.doubles.resize(rows);
    if (kind_ == Kind::kStrings) out_.strings.resize(rows);
  }

  Column Decode(const std::vector<Chunk>& chunks) && {
    for (const Chunk& chunk : chunks) ReadChunk(chunk);
    return std::move(out_);
  }

 private:
  void ReadChunk(const Chunk& chunk) {
    if (chunk.codec != kUncompressed && chunk.codec != kSnappy && chunk.codec != kGzip &&
        chunk.codec != kZstd) {
      ctx_.Fail("codec " + CodecName(chunk.codec) + " not supported");
    }
    codec_ = chunk.codec;
    has_dictionary_ = false;
    chunk_rows_ = chunk.num_rows;
    chunk_rows_seen_ = 0;
    Cursor pages(Span{file_.data() + chunk.begin, chunk.end - chunk.begin}, ctx_, "page header");
    int64_t done = 0;
    while (done < chunk.num_values) {
      if (pages.remaining() == 0) {
        ctx_.Fail("column chunk ends after " + std::to_string(done) + " of " +
                  std::to_string(chunk.num_values) + " values");
      }
      ThriftReader thrift(pages);
      const PageHeader h = ParsePageHeader(thrift);
      if (h.compressed_size < 0 || h.uncompressed_size < 0) ctx_.Fail("negative page size");
      const Span body = pages.Take(static_cast<size_t>(h.compressed_size));
      const int64_t left = chunk.num_values - done;
      switch (h.type) {
        case kDictionaryPage:
          if (done > 0 || has_dictionary_) ctx_.Fail("dictionary page after the first page");
          ReadDictionaryPage(h, body);
          break;
        case kDataPage:
          done += ReadDataPageV1(h, body, left);
          break;
        case kDataPageV2:
          done += ReadDataPageV2(h, body, left);
          break;
        case kIndexPage:
          break;
        default:
          ctx_.Fail("page type " + std::to_string(h.type) + " not supported");
      }
    }
    if (info_.list && chunk_rows_seen_ != chunk_rows_) {
      ctx_.Fail("column chunk holds " + std::to_string(chunk_rows_seen_) + " lists for " +
                std::to_string(chunk_rows_) + " rows");
    }
  }

  void ReadDictionaryPage(const PageHeader& h, Span body) {
    if (!h.dictionary) ctx_.Fail("dictionary page without its header");
    const DictionaryPageHeader& d = *h.dictionary;
    if (d.encoding != kPlain && d.encoding != kPlainDictionary) {
      ctx_.Fail("dictionary encoding " + EncodingName(d.encoding) + " not supported");
    }
    if (d.num_values < 0) ctx_.Fail("dictionary page: negative value count");
    Cursor in(Decompress(codec_, body, static_cast<size_t>(h.uncompressed_size), dictionary_buffer_,
                         ctx_),
              ctx_, "dictionary page");
    const size_t n = static_cast<size_t>(d.num_values);
    if (MinPlainBytes(info_.type, n) > in.remaining()) in.Fail("too short for its values");
    Sink<std::string_view> sink;
    if (kind_ == Kind::kInts) sink.ints = Resized(dictionary_ints_, n);
    if (kind_ == Kind::kDoubles) sink.doubles = Resized(dictionary_doubles_, n);
    if (kind_ == Kind::kStrings) sink.strings = Resized(dictionary_strings_, n);
    DecodePlain(info_.type, in, n, sink);
    dictionary_size_ = n;
    has_dictionary_ = true;
  }

  int64_t ReadDataPageV1(const PageHeader& h, Span body, int64_t left) {
    if (!h.v1) ctx_.Fail("data page without its header");
    const DataPageHeader& d = *h.v1;
    const size_t n = CheckCount(d.num_values, left);
    Cursor in(
        Decompress(codec_, body, static_cast<size_t>(h.uncompressed_size), page_buffer_, ctx_),
        ctx_, "data page");
    if (info_.list) {
      for (const auto& [encoding, what] : {std::pair{d.repetition_level_encoding, "repetition"},
                                           std::pair{d.definition_level_encoding, "definition"}}) {
        if (encoding != kRle) {
          ctx_.Fail(std::string(what) + " level encoding " + EncodingName(encoding) +
                    " not supported for a LIST");
        }
      }
      Cursor reps(in.Take(in.Le32()), ctx_, "repetition levels");
      Cursor defs(in.Take(in.Le32()), ctx_, "definition levels");
      ReadListPage(d.encoding, reps, defs, in, n);
      return static_cast<int64_t>(n);
    }
    size_t present = n;
    if (info_.optional) {
      if (d.definition_level_encoding == kRle) {
        Cursor levels(in.Take(in.Le32()), ctx_, "definition levels");
        present = ReadLevels(levels, n);
      } else if (d.definition_level_encoding == kBitPacked) {  // deprecated: MSB first
        const uint8_t* bits = in.Take((n + 7) / 8).data;
        uint8_t* valid = out_.valid.data() + row_;
        for (size_t i = 0; i < n; ++i) valid[i] = (bits[i >> 3] >> (7 - (i & 7))) & 1;
        present = static_cast<size_t>(std::count(valid, valid + n, 1));
      } else {
        ctx_.Fail("definition level encoding " + EncodingName(d.definition_level_encoding) +
                  " not supported");
      }
    } else {
      std::fill_n(out_.valid.begin() + static_cast<ptrdiff_t>(row_), n, 1);
    }
    ReadValues(d.encoding, in, n, present);
    return static_cast<int64_t>(n);
  }

  // Levels come first and uncompressed; only the values after them may be compressed.
  int64_t ReadDataPageV2(const PageHeader& h, Span body, int64_t left) {
    if (!h.v2) ctx_.Fail("data page v2 without its header");
    const DataPageHeaderV2& d = *h.v2;
    const size_t n = CheckCount(d.num_values, left);
    if (d.definition_levels_length < 0 || d.repetition_levels_length < 0 ||
        static_cast<int64_t>(d.definition_levels_length) + d.repetition_levels_length >
            std::min(h.compressed_size, h.uncompressed_size)) {
      ctx_.Fail("data page v2: level lengths exceed the page");
    }
    Cursor in(body, ctx_, "data page v2");
    Cursor reps(in.Take(static_cast<size_t>(d.repetition_levels_length)), ctx_,
                "repetition levels");  // none in a flat column
    Cursor levels(in.Take(static_cast<size_t>(d.definition_levels_length)), ctx_,
                  "definition levels");
    const Span values_body = in.Rest();
    const size_t values_size = static_cast<size_t>(h.uncompressed_size) -
                               d.definition_levels_length - d.repetition_levels_length;
    Cursor values(d.is_compressed ? Decompress(codec_, values_body, values_size, page_buffer_, ctx_)
                                  : values_body,
                  ctx_, "data page v2");
    if (info_.list) {
      ReadListPage(d.encoding, reps, levels, values, n);
      return static_cast<int64_t>(n);
    }
    size_t present = n;
    if (info_.optional) {
      present = ReadLevels(levels, n);
    } else {
      std::fill_n(out_.valid.begin() + static_cast<ptrdiff_t>(row_), n, 1);
    }
    ReadValues(d.encoding, values, n, present);
    return static_cast<int64_t>(n);
  }

  size_t CheckCount(int32_t num_values, int64_t left) const {
    if (num_values < 0 || num_values > left) {
      ctx_.Fail("data page of " + std::to_string(num_values) + " values where " +
                std::to_string(left) + " remain in the column chunk");
    }
    return static_cast<size_t>(num_values);
  }

  // Definition levels (max level 1, so 1 bit each) into valid[row_, row_ + n); returns the
  // number of non-null values.
  size_t ReadLevels(Cursor& in, size_t n) {
    uint8_t* valid = out_.valid.data() + row_;
    DecodeHybrid(in, 1, n, valid);
    return static_cast<size_t>(std::count(valid, valid + n, 1));
  }

  // One page of a LIST column: n repetition and definition levels, then the values of the
  // present elements. Rows may continue from the previous page of the same chunk.
  void ReadListPage(int32_t encoding, Cursor& reps, Cursor& defs, Cursor& values, size_t n) {
    if (rep_levels_.size() < n) rep_levels_.resize(n), def_levels_.resize(n);
    DecodeHybrid(reps, 1, n, rep_levels_.data());
    DecodeHybrid(defs, BitWidth(max_def_), n, def_levels_.data());
    const size_t base = out_.element_valid.size();
    size_t present = 0;
    for (size_t i = 0; i < n; ++i) {
      const int rep = rep_levels_[i], def = def_levels_[i];
      if (def > max_def_) {
        ctx_.Fail("definition level " + std::to_string(def) + " above the maximum " +
                  std::to_string(max_def_));
      }
      if (rep == 0) {  // a new row
        if (chunk_rows_seen_ == chunk_rows_) {
          ctx_.Fail("more than " + std::to_string(chunk_rows_) + " lists in the column chunk");
        }
        ++chunk_rows_seen_;
        out_.valid.push_back(def >= list_def_);
        out_.offsets.push_back(out_.offsets.back());
        row_has_elements_ = def > list_def_;
      } else if (chunk_rows_seen_ == 0) {
        ctx_.Fail("column chunk starts inside a list (repetition level 1)");
      } else if (!row_has_elements_) {
        ctx_.Fail("repetition level 1 continues a null or empty list");
      } else if (def <= list_def_) {
        ctx_.Fail("repetition level 1 with definition level " + std::to_string(def) +
                  " (no element)");
      }
      if (def > list_def_) {  // an element, present or null
        out_.element_valid.push_back(def == max_def_);
        ++out_.offsets.back();
        present += def == max_def_;
      }
    }
    const size_t elements = out_.element_valid.size() - base;
    if (kind_ == Kind::kInts) out_.ints.resize(base + elements);
    if (kind_ == Kind::kDoubles) out_.doubles.resize(base + elements);
    if (kind_ == Kind::kStrings) out_.strings.resize(base + elements);
    ReadValues(encoding, values, base, out_.element_valid.data() + base, elements, present);
  }

  // Flat: the values of rows [row_, row_ + n).
  void ReadValues(int32_t encoding, Cursor& in, size_t n, size_t present) {
    ReadValues(encoding, in, row_, out_.valid.data() + row_, n, present);
    row_ += n;
  }

  // Decodes `present` values into the first slots of [base, base + n) of the value vector,
  // then spreads them over the slots valid[0, n) marks present (back to front, in place)
  // and fills the nulls.
  void ReadValues(int32_t encoding, Cursor& in, size_t base, const uint8_t* valid, size_t n,
                  size_t present) {
    Sink<std::string> sink;
    if (kind_ == Kind::kInts) sink.ints = out_.ints.data() + base;
    if (kind_ == Kind::kDoubles) sink.doubles = out_.doubles.data() + base;
    if (kind_ == Kind::kStrings) sink.strings = out_.strings.data() + base;
    switch (encoding) {
      case kPlain:
        DecodePlain(info_.type, in, present, sink);
        break;
      case kPlainDictionary:
      case kRleDictionary:
        ReadDictionaryIndices(in, present, sink);
        break;
      case kRle: {
        if (info_.type != PhysicalType::kBoolean) {
          ctx_.Fail(std::string("encoding RLE not supported for ") + ToString(info_.type));
        }
        Cursor bits(in.Take(in.Le32()), ctx_, "RLE booleans");
        DecodeHybrid(bits, 1, present, sink.ints);
        break;
      }
      default:
        ctx_.Fail("encoding " + EncodingName(encoding) + " not supported");
    }
    if (present < n) {
      if (sink.ints) Spread(valid, n, present, sink.ints, int64_t{0});
      if (sink.doubles)
        Spread(valid, n, present, sink.doubles, std::numeric_limits<double>::quiet_NaN());
      if (sink.strings) Spread(valid, n, present, sink.strings, std::string());
    }
  }

  static int BitWidth(int max_level) {
    int width = 0;
    while ((1 << width) <= max_level) ++width;
    return width;
  }

  template <class T>
  static void Spread(const uint8_t* valid, size_t n, size_t present, T* values, const T& null) {
    for (size_t i = n, j = present; j < i;) {  // j < i: a null remains in [0, i)
      --i;
      if (valid[i]) {
        values[i] = std::move(values[--j]);
      } else {
        values[i] = null;
      }
    }
  }

  // A 1-byte bit width, then the hybrid-encoded indices into the dictionary page.
  void ReadDictionaryIndices(Cursor& in, size_t n, const Sink<std::string>& out) {
    if (!has_dictionary_) ctx_.Fail("dictionary-encoded page without a dictionary page");
    if (n == 0) return;
    const int bit_width = in.Byte();
    if (bit_width > 32) ctx_.Fail("dictionary index bit width " + std::to_string(bit_width));
    if (indices_.size() < n) indices_.resize(n);
    Cursor runs(in.Rest(), ctx_, "dictionary indices");
    DecodeHybrid(runs, bit_width, n, indices_.data());
    for (size_t i = 0; i < n; ++i) {
      if (indices_[i] >= dictionary_size_) {
        ctx_.Fail("dictionary index " + std::to_string(indices_[i]) + " out of " +
                  std::to_string(dictionary_size_) + " values");
      }
    }
    if (out.ints) {
      for (size_t i = 0; i < n; ++i) out.ints[i] = dictionary_ints_[indices_[i]];
    } else if (out.doubles) {
      for (size_t i = 0; i < n; ++i) out.doubles[i] = dictionary_doubles_[indices_[i]];
    } else {
      for (size_t i = 0; i < n; ++i) out.strings[i] = dictionary_strings_[indices_[i]];
    }
  }

  template <class T>
  static T* Resized(std::vector<T>& v, size_t n) {
    v.resize(n);
    return v.data();
  }

  const std::vector<uint8_t>& file_;
  const ColumnInfo& info_;
  const Kind kind_;
  const Context ctx_;
  Column out_;
  size_t row_ = 0;  // next row of out_ to fill (flat)
  int32_t codec_ = kUncompressed;

  // LIST columns: definition level of an empty list (0 required, 1 optional) and the maximum
  // (a present element); rows of the current chunk and those started so far.
  int list_def_ = 0, max_def_ = 0;
  int64_t chunk_rows_ = 0, chunk_rows_seen_ = 0;
  bool row_has_elements_ = false;  // the current row is a list with elements (may continue)
  std::vector<uint8_t> rep_levels_, def_levels_;  // of one page, reused

  bool has_dictionary_ = false;
  size_t dictionary_size_ = 0;
  std::vector<int64_t> dictionary_ints_;
  std::vector<double> dictionary_doubles_;
  std::vector<std::string_view> dictionary_strings_;  // into the file or dictionary_buffer_
  std::vector<uint8_t> dictionary_buffer_;            // decompressed dictionary page

  std::vector<uint8_t> page_buffer_;  // decompressed data page, reused
  std::vector<uint32_t> indices_;     // dictionary indices of one page, reused
};

}  // namespace

Reader::Reader(const std::string& path) : Reader(path, ReadFileBytes(path)) {}

Reader::Reader(std::string name, std::vector<uint8_t> bytes) : impl_(std::make_unique<Impl>()) {
  impl_->name = std::move(name);
  impl_->bytes = std::move(bytes);
  impl_->Open();
}

Reader::~Reader() = default;
Reader::Reader(Reader&&) noexcept = default;
Reader& Reader::operator=(Reader&&) noexcept = default;

int64_t Reader::num_rows() const { return impl_->num_rows; }
const std::vector<ColumnInfo>& Reader::columns() const { return impl_->columns; }
bool Reader::HasColumn(const std::string& name) const { return impl_->Find(name) >= 0; }
const std::string& Reader::created_by() const { return impl_->created_by; }
const std::string& Reader::name() const { return impl_->name; }

const Column& RequireType(const std::string& file, const Column& c, bool list,
                          std::initializer_list<PhysicalType> types, const char* expected) {
  if (c.list != list || std::find(types.begin(), types.end(), c.type) == types.end())
    throw InputError(file, "column " + c.name,
                     std::string("expected ") + expected + ", got " + (c.list ? "a LIST of " : "") + ToString(c.type));
  return c;
}

Column Reader::ReadColumn(const std::string& name) const {
  const int index = impl_->Find(name);
  if (index < 0) throw InputError(impl_->name, "column " + name, "no such column");
  return ColumnDecoder(impl_->bytes, impl_->name, impl_->columns[index], impl_->num_rows)
      .Decode(impl_->chunks[index]);
}

}  // namespace cogdrive::io::parquet

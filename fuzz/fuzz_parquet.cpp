#include <cstdint>
#include <cstdlib>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/io/parquet.h"

// Every column decoded; a LIST column's shape is checked (a broken invariant aborts, so the
// fuzzer reports it like a crash).
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    cogdrive::io::parquet::Reader reader("fuzz.parquet", std::vector<uint8_t>(data, data + size));
    for (const auto& c : reader.columns()) {
      const cogdrive::io::parquet::Column column = reader.ReadColumn(c.name);
      if (column.size() != reader.num_rows()) std::abort();
      if (!column.list) continue;
      const size_t elements = column.element_valid.size();
      if (column.offsets.size() != column.valid.size() + 1 || column.offsets.front() != 0 ||
          column.offsets.back() != static_cast<int64_t>(elements)) {
        std::abort();
      }
      for (size_t r = 0; r + 1 < column.offsets.size(); ++r) {
        if (column.offsets[r] > column.offsets[r + 1]) std::abort();
        if (!column.valid[r] && column.offsets[r] != column.offsets[r + 1]) std::abort();
      }
      const size_t values = column.ints.size() + column.doubles.size() + column.strings.size();
      if (values != elements) std::abort();
    }
  } catch (const cogdrive::Error&) {
  }
  return 0;
}

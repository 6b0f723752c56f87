#include <cstdint>
#include <vector>

#include "cogdrive/core/error.h"
#include "cogdrive/io/parquet.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    cogdrive::io::parquet::Reader reader("fuzz.parquet", std::vector<uint8_t>(data, data + size));
    for (const auto& c : reader.columns()) reader.ReadColumn(c.name);
  } catch (const cogdrive::Error&) {
  }
  return 0;
}

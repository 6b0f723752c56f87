#include "cogdrive/core/error.h"
#include "cogdrive/io/interaction.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    cogdrive::io::ReadLanelet2Map(FuzzInputFile(data, size, ".osm"));
  } catch (const cogdrive::Error&) {
  }
  return 0;
}

#include "cogdrive/core/error.h"
#include "cogdrive/io/av2.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    cogdrive::io::ReadAv2Map(FuzzInputFile(data, size, ".json"));
  } catch (const cogdrive::Error&) {
  }
  return 0;
}

#include <cstdlib>

#include "cogdrive/core/error.h"
#include "cogdrive/io/interaction.h"
#include "fuzz_input.h"

// Tracks against the real test map (COGDRIVE_FUZZ_OSM), so the CSV parser is what is fuzzed.
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cogdrive::io::InteractionReadOptions options;
  options.map_path = std::getenv("COGDRIVE_FUZZ_OSM") ? std::getenv("COGDRIVE_FUZZ_OSM") : "";
  try {
    cogdrive::io::ReadInteractionTracks(FuzzInputFile(data, size, ".csv"), options);
  } catch (const cogdrive::Error&) {
  }
  return 0;
}

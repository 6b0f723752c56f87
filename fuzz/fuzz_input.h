// The fuzz input as a file (the readers take paths), in /dev/shm when available.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <string>

#include "cogdrive/core/file_util.h"

inline std::string FuzzInputFile(const uint8_t* data, size_t size, const char* suffix) {
  static const std::string path =
      std::string(access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp") + "/cogdrive_fuzz_" +
      std::to_string(getpid()) + suffix;
  cogdrive::WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(data), size));
  return path;
}

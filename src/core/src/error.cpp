#include "cogdrive/core/error.h"

#include <cstdio>
#include <cstdlib>

namespace cogdrive {

namespace {
std::string Compose(const std::string& file, const std::string& field, const std::string& detail) {
  std::string message = file.empty() ? std::string() : file + ": ";
  if (!field.empty()) message += field + ": ";
  return message + detail;
}
}  // namespace

InputError::InputError(std::string file, std::string field, std::string detail)
    : Error(Compose(file, field, detail)),
      file_(std::move(file)),
      field_(std::move(field)),
      detail_(std::move(detail)) {}

void CheckFailed(const char* expr, const char* file, int line, const std::string& msg) {
  std::fprintf(stderr, "cogdrive: internal check failed at %s:%d: %s (%s)\n", file, line, expr,
               msg.c_str());
  std::abort();
}

}  // namespace cogdrive

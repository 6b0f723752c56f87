// cogdrive/core/error.h — the project's one error type for bad input and configuration.
//
// Policy (see docs/STYLE in shared): malformed files, wrong fields and invalid options throw
// cogdrive::Error (or a subclass) whose message names the file, the field and what was
// expected. Solver outcomes ("infeasible", "no route") are results, never exceptions.
// Programmer bugs are COGDRIVE_CHECK failures that abort loudly.
#pragma once

#include <stdexcept>
#include <string>

namespace cogdrive {

// Base of every error the project throws on purpose.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A problem with the content of an input file.
// what() reads "FILE: FIELD: DETAIL" (FIELD omitted when empty).
class InputError : public Error {
 public:
  InputError(std::string file, std::string field, std::string detail);
  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string file_, field_, detail_;
};

// An invalid option or configuration key ("KEY: DETAIL").
class ConfigError : public Error {
 public:
  ConfigError(const std::string& key, const std::string& detail)
      : Error(key + ": " + detail) {}
};

[[noreturn]] void CheckFailed(const char* expr, const char* file, int line, const std::string& msg);

}  // namespace cogdrive

// Aborts (with file:line and the expression) when a programmer invariant is broken.
#define COGDRIVE_CHECK(cond, msg)                                              \
  do {                                                                         \
    if (!(cond)) ::cogdrive::CheckFailed(#cond, __FILE__, __LINE__, (msg));   \
  } while (0)

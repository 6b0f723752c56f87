// tests/test_errors.h — the message of the error a call throws, for tests that check messages.
#pragma once

#include <functional>
#include <string>

#include "cogdrive/core/error.h"

namespace cogdrive::testing {

// What `f` throws as E (default: any cogdrive::Error), or "(no error)" when it throws nothing.
// Another exception type propagates (the test then fails on it).
template <class E = Error>
std::string ErrorMessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace cogdrive::testing

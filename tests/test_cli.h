// tests/test_cli.h — running the `cogdrive` CLI from a test (COGDRIVE_CLI: its path; empty in
// the per-module test binaries, which skip such tests).
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "test_data.h"

namespace cogdrive::testing {

// Runs `cogdrive ARGS` with stdout and stderr into *output; returns the exit status (-1 when
// it did not exit normally). The output file is the running test's own: ctest runs the tests
// of a binary in parallel processes.
inline int RunCli(const std::string& args, std::string* output) {
  const std::string out =
      TempDir(std::string("cli_") + ::testing::UnitTest::GetInstance()->current_test_info()->name()) + "/out.txt";
  const int status = std::system((std::string(COGDRIVE_CLI) + " " + args + " > " + out + " 2>&1").c_str());
  std::ifstream in(out);
  output->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace cogdrive::testing

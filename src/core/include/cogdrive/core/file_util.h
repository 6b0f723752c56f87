// cogdrive/core/file_util.h — whole-file reads and atomic writes.
//
// Every output file of the project is written through WriteFileAtomic (or AtomicFile):
// the bytes go to "PATH.tmp.<pid>" in the same folder, are flushed, and the temporary is
// renamed over PATH, so a crash never leaves a half-written output. Errors throw
// cogdrive::Error naming the path.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace cogdrive {

// Reads a whole file; throws InputError(path, "", "cannot open: <reason>").
std::vector<uint8_t> ReadFileBytes(const std::string& path);
std::string ReadFileText(const std::string& path);

void WriteFileAtomic(const std::string& path, std::string_view bytes);

// For writers that produce output incrementally (e.g. cairo's PNG stream): write to
// temp_path(), then Commit(). Destroying an uncommitted AtomicFile removes the temporary.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  const std::string& temp_path() const { return temp_path_; }
  const std::string& path() const { return path_; }
  void Commit();  // rename temp -> path; throws Error on failure

 private:
  std::string path_, temp_path_;
  bool committed_ = false;
};

}  // namespace cogdrive

// Files written whole or not at all. The bytes go to a temporary name in the same folder,
// are flushed to the disk, and the temporary is renamed over the path: a full disk, an
// error or a stop half-way leaves the old file (or none), never a truncated one. Every
// file splitray writes (images, G-buffer dumps, glTF exports, stats.json) goes through here.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace splitray {

// Who may read a file written: everyone (0666 less the umask), or its owner alone (0600:
// a secret key).
enum class FileAccess { Shared, OwnerOnly };

// Writes `bytes` to `path` whole, replacing what was there (a symbolic link at `path` is
// replaced, its target never written). Throws Error naming the path.
void write_file_atomically(const std::string& path, std::span<const std::uint8_t> bytes);
void write_file_atomically(const std::string& path, std::string_view text, FileAccess access = FileAccess::Shared);

// Throws Error (naming the path and why) unless a file could be written at `path` now: its
// folder exists and may be written, and `path` is not a folder. What a command line
// checks of each output before any work, so that a long run is not lost at its end.
void check_writable(const std::string& path);

// A file written piece by piece (a report that grows frame by frame) that appears under
// its name only at commit(): until then the pieces go to the temporary, which the
// destructor removes if commit() was never reached. Not copyable; one writer.
class AtomicFile {
 public:
  // Creates the temporary; throws Error.
  explicit AtomicFile(std::string path, FileAccess access = FileAccess::Shared);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::string& path() const { return path_; }
  void write(std::string_view text);  // throws Error (the disk is full, ...)
  // Flushes the temporary to the disk and renames it to path(). Throws Error.
  void commit();

 private:
  std::string path_, temp_;
  int fd_ = -1;
};

}  // namespace splitray

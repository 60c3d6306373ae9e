#include "core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <utility>

#include "core/error.h"

namespace splitray {

namespace {

std::string errno_text(int err) { return std::system_category().message(err); }

// ".NAME.partial-PID-N" beside NAME: hidden, and unique among this process's writers and
// any other process's.
std::string temp_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path p(path);
  std::string name(1, '.');
  name += p.filename().string();
  name += ".partial-" + std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
  return (p.parent_path() / name).string();
}

// Syncs the folder, so that the rename itself survives a crash of the host (best effort:
// some file systems do not sync folders).
void sync_folder(const std::string& path) {
  std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (folder.empty()) folder = std::filesystem::current_path();
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  (void)::fsync(fd);
  ::close(fd);
}

}  // namespace

AtomicFile::AtomicFile(std::string path, FileAccess access) : path_(std::move(path)), temp_(temp_name(path_)) {
  if (std::filesystem::is_directory(path_)) throw Error(path_ + ": is a folder, not a file");
  fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, access == FileAccess::OwnerOnly ? 0600 : 0666);
  if (fd_ < 0) throw Error(path_ + ": cannot write: " + errno_text(errno));
}

AtomicFile::~AtomicFile() {
  if (fd_ < 0) return;
  ::close(fd_);
  ::unlink(temp_.c_str());
}

void AtomicFile::write(std::string_view text) {
  if (fd_ < 0) throw Error(path_ + ": already written");
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw Error(path_ + ": cannot write: " + errno_text(n < 0 ? errno : ENOSPC));
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

void AtomicFile::commit() {
  if (fd_ < 0) throw Error(path_ + ": already written");
  // A full disk may show only here (delayed allocation), and close() may report it too.
  if (::fsync(fd_) != 0 && errno != EINVAL) throw Error(path_ + ": cannot write: " + errno_text(errno));
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    throw Error(path_ + ": cannot write: " + errno_text(err));
  }
  if (::rename(temp_.c_str(), path_.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    throw Error(path_ + ": cannot write: " + errno_text(err));
  }
  sync_folder(path_);
}

void check_writable(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error(path + ": is a folder, not a file");
  fs::path folder = fs::path(path).parent_path();
  if (folder.empty()) folder = ".";
  if (!fs::exists(folder, ec)) throw Error(path + ": the folder " + folder.string() + " does not exist");
  if (!fs::is_directory(folder, ec)) throw Error(path + ": " + folder.string() + " is not a folder");
  if (::access(folder.c_str(), W_OK) != 0) throw Error(path + ": cannot write in " + folder.string() + ": " + errno_text(errno));
}

void write_file_atomically(const std::string& path, std::string_view text, FileAccess access) {
  AtomicFile file(path, access);
  file.write(text);
  file.commit();
}

void write_file_atomically(const std::string& path, std::span<const std::uint8_t> bytes) {
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace splitray

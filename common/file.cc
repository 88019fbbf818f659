#include "common/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>

#include "absl/strings/str_cat.h"

namespace sitenav {
namespace {

absl::Status ErrnoStatus(int error, const std::string& what, const std::filesystem::path& path) {
  std::string message = absl::StrCat(what, " '", path.string(), "': ", std::strerror(error));
  switch (error) {
    case ENOENT: return absl::NotFoundError(message);
    case EACCES:
    case EPERM: return absl::PermissionDeniedError(message);
    case ENOSPC:
    case EDQUOT: return absl::ResourceExhaustedError(message);
    default: return absl::InternalError(message);
  }
}

// Closes the descriptor on every path out.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

absl::StatusOr<std::string> ReadFile(const std::filesystem::path& path, uint64_t max_bytes) {
  Fd file{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  if (file.fd < 0) return ErrnoStatus(errno, "cannot open", path);
  struct stat info {};
  if (::fstat(file.fd, &info) != 0) return ErrnoStatus(errno, "cannot stat", path);
  if (!S_ISREG(info.st_mode)) return absl::InvalidArgumentError(absl::StrCat("'", path.string(), "' is not a regular file"));
  if (static_cast<uint64_t>(info.st_size) > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path.string(), "' has ", info.st_size, " bytes, more than the limit of ", max_bytes));
  }
  std::string bytes(static_cast<size_t>(info.st_size), '\0');
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::read(file.fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return ErrnoStatus(errno, "cannot read", path);
    if (n == 0) break;  // the file shrank while we read it
    done += static_cast<size_t>(n);
  }
  bytes.resize(done);
  return bytes;
}

absl::Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes) {
  std::random_device random;
  const std::filesystem::path temporary =
      path.parent_path() / absl::StrCat(".", path.filename().string(), ".tmp-", random());
  {
    Fd file{::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644)};
    if (file.fd < 0) return ErrnoStatus(errno, "cannot create", temporary);
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(file.fd, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        const int error = errno;
        ::unlink(temporary.c_str());
        return ErrnoStatus(error, "cannot write", temporary);
      }
      done += static_cast<size_t>(n);
    }
    if (::fsync(file.fd) != 0) {
      const int error = errno;
      ::unlink(temporary.c_str());
      return ErrnoStatus(error, "cannot flush", temporary);
    }
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    return ErrnoStatus(error, "cannot rename a temporary file to", path);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::filesystem::path> PathInsideFolder(const std::filesystem::path& root, const std::string& relative,
                                                       std::string_view field) {
  const std::string name(field);
  if (relative.empty()) return absl::InvalidArgumentError(absl::StrCat(name, ": required"));
  const std::filesystem::path path(relative);
  if (path.is_absolute()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": '", relative, "' must be relative to the data folder"));
  }
  for (const std::filesystem::path& part : path) {
    if (part == "..") return absl::InvalidArgumentError(absl::StrCat(name, ": '", relative, "' must not contain '..'"));
  }
  std::error_code error;
  const std::filesystem::path base = std::filesystem::weakly_canonical(root, error);
  const std::filesystem::path full = std::filesystem::weakly_canonical(root / path, error);
  if (error) return absl::InvalidArgumentError(absl::StrCat(name, ": '", relative, "': ", error.message()));
  // Symbolic links must not lead out either.
  const std::string base_text = base.string() + "/";
  if (full.string().compare(0, base_text.size(), base_text) != 0) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": '", relative, "' leads out of the data folder"));
  }
  return full;
}

}  // namespace sitenav

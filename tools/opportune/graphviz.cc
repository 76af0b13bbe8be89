#include "tools/opportune/graphviz.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>  // environ

#include <cerrno>
#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"

namespace opportune::cli {

absl::Status RenderSvg(const std::string& dot_file, const std::string& svg_file) {
  std::vector<std::string> args = {"dot", "-Tsvg", dot_file, "-o", svg_file};
  std::vector<char*> argv;
  argv.reserve(args.size() + 1);
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  // glibc's posix_spawnp reports a failed exec (no `dot` on PATH) as its result.
  const int spawned = posix_spawnp(&pid, "dot", nullptr, nullptr, argv.data(), environ);
  if (spawned == ENOENT) {
    return absl::FailedPreconditionError(
        absl::StrCat("--svg needs Graphviz's `dot` (apt-get install graphviz); the "
                     "graph's DOT is in ",
                     dot_file));
  }
  if (spawned != 0) {
    return absl::InternalError(
        absl::StrCat("cannot start `dot`: ", std::strerror(spawned)));
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return absl::InternalError("lost the `dot` process");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return absl::InternalError(absl::StrCat(
        "`dot -Tsvg` failed (", WIFEXITED(status) ? "exit status " : "signal ",
        WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status), ") on ", dot_file));
  }
  return absl::OkStatus();
}

}  // namespace opportune::cli
